// The breaking load of a notched specimen converges with dx (fixed m = 3.015): a cheap version of
// the study tools/bench_notched.cpp (method in include/pdshrink/reference/notched_study.h). Single-edge-notched bar,
// gauge 3.6 mm x 1.2 mm x 1.2 mm between clamped grips, notch depth a = 0.3 mm = w/4, pulled by
// prescribed end displacements; peak of the force through the notch plane at dx = 0.3, 0.15, 0.1.
//
// Measured (break_mode during; bench_notched at 1, 2, 3 ranks gives the same bits; this file's
// build differs from the tool's in compile flags, which moves the step sequence and the peaks by
// up to 0.2 %; rel. change to the previous dx; the breaking test fused into every force sweep,
// the default, and in brackets a separate check every 10 iterations):
//   dx     delta/a  peak [N]          change   P/P_C'   sigma/sigma_Tada
//   0.3    3.015    18.84 (18.88)       -      0.80     0.87
//   0.15   1.507    20.65 (20.74)    +9.6 %    0.88     0.95
//   0.1    1.005    20.75 (20.94)    +0.5 %    0.89     0.95
// P_C' = sqrt(2 B G0 / C'(a)) is the LEFM load of the same lattice and clamped boundary conditions
// from the compliance derivative (23.3 .. 23.6 N at these dx); sigma_Tada = sqrt(E' G0)/(sqrt(pi a)
// F(a/w)), E' = E/(1 - nu^2), F = Tada's SENT factor (free rotation, 1.494): 15.10 MPa, 21.75 N.
// The study continues (bench_notched): dx 0.075, 0.06, 0.05 give 22.25, 23.11, 23.97 N (+6.3, +3.9,
// +3.7 %), P/P_C' 0.94, 0.97, 0.98: the ratio to LEFM rises monotonically; the raw changes have not
// settled into an asymptotic order yet, so this test asserts the coarse pair trend and the bands.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "pdshrink/reference/notched_study.h"

using namespace pdshrink;

TEST(MechNotched, PeakLoadConvergesWithDx)
{
  notched::Study st; // L 3.6, w 1.2, a 0.3, m 3.015, hmin 0.25 %, stop at 0.5 x peak
  st.mech.break_mode               = MECH_BREAK_DURING;
  const std::vector<double>    dxs = {0.3, 0.15, 0.1};
  std::vector<notched::Result> rs;
  const PasteParams           &pp   = st.mat.paste;
  const double                 sig  = std::sqrt(pp.E / (1 - pp.nu * pp.nu) * pp.G0) / (std::sqrt(M_PI * st.a) * notched::TadaSENT(st.a / st.w));
  const double                 area = st.w * st.w;
  for (double dx : dxs) {
    notched::Result r;
    ASSERT_EQ(notched::Run(PETSC_COMM_WORLD, st, dx, &r), 0);
    PetscPrintf(PETSC_COMM_WORLD, "  dx %-5g delta/a %.3f points %5lld: peak %.5f N (bracket +%.3f %%), sigma %.3f MPa = %.4f x LEFM(Tada), P_C' %.4f N, P/P_C' %.4f, steps %d, %.1f s\n", dx,
                r.delta / st.a, (long long)r.points, r.peak, 100 * (r.peak_hi / r.peak - 1), r.peak / area, r.peak / area / sig, r.P_compliance, r.peak / r.P_compliance, (int)r.steps, r.seconds);
    rs.push_back(r);
  }
  for (const auto &r : rs) {
    EXPECT_TRUE(r.reached_stop);              // the crack ran: force below half the peak
    EXPECT_LT(r.peak_hi / r.peak - 1, 0.01);  // peak bracketed to < 1 %
    EXPECT_GT(r.broken_pairs, r.notch_pairs); // bonds broke beyond the notch
    // LEFM load of the same BCs from the compliance: clamping raises it above the Tada (free
    // rotation) load 21.75 N by 7 .. 12 % (measured 23.3 .. 24.5 N for dx 0.3 .. 0.05); band
    // [1.0, 1.15] x Tada.
    const double pc = r.P_compliance / area / sig;
    EXPECT_GT(pc, 1.0);
    EXPECT_LT(pc, 1.15);
    // Size effect: with a finite horizon the PD peak lies below LEFM. Written as
    // P/P_C' = 1/sqrt(1 + kappa delta/a), the study gives kappa 0.19, 0.19, 0.24, 0.18, 0.12, 0.09
    // for dx 0.3 .. 0.05; bound with kappa = 0.3 below and LEFM (1) above.
    const double ratio = r.peak / r.P_compliance;
    EXPECT_LT(ratio, 1.0);
    EXPECT_GT(ratio, 1.0 / std::sqrt(1 + 0.3 * r.delta / st.a));
  }
  // Convergence: the relative change between successive dx decreases (9.9 % then 1.0 %), and the
  // peak approaches the LEFM load from below (P/P_C' rises with refinement).
  const double c1 = std::fabs(rs[1].peak / rs[0].peak - 1), c2 = std::fabs(rs[2].peak / rs[1].peak - 1);
  PetscPrintf(PETSC_COMM_WORLD, "  relative changes %.4f then %.4f\n", c1, c2);
  EXPECT_LT(c2, c1);
  EXPECT_LT(c2, 0.05);
  for (size_t k = 1; k < rs.size(); ++k) EXPECT_GT(rs[k].peak / rs[k].P_compliance, rs[k - 1].peak / rs[k - 1].P_compliance);
  // Nominal strength at the finest dx against LEFM (Tada, plane strain): 0.963 measured; the PD
  // value rises towards the clamped LEFM value (1.07 .. 1.12 x Tada) as delta/a -> 0: band [0.85, 1.1].
  EXPECT_GT(rs.back().peak / area / sig, 0.85);
  EXPECT_LT(rs.back().peak / area / sig, 1.10);
}
