static const char help[] = "Breaking load of a single-edge-notched bar in tension (fixed grips) against the lattice spacing dx at fixed m:\n"
                           "does the peak load converge with dx, and how close is it to LEFM? (include/pdshrink/reference/notched_study.h has the method.)\n"
                           "Run:  mpirun -n 2 ./bench_notched [-bench_dx 0.3,0.15,0.1,0.075,0.06,0.05] [-bench_modes during,passes]\n"
                           "      [-bench_L 3.6] [-bench_w 1.2] [-bench_a 0.3] [-bench_m 3.015] [-bench_hmin 0.0025] [-bench_stop 0.5]\n"
                           "      [-bench_compliance 1] [-bench_verbose 0] [-mech_* and -paste_* options]\n"
                           "  -bench_dx      lattice spacings (coarse to fine); L/dx even, w/dx and a/dx whole numbers\n"
                           "  -bench_modes   break modes to run (passes: relax, break, re-relax; during: break on the ADR iterate)\n"
                           "  -bench_L       free gauge length between the grips [mm] (grips of ceil(m) layers are added)\n"
                           "  -bench_w       width = thickness [mm];  -bench_a notch depth [mm] from the face y = 0\n"
                           "  -bench_hmin    relative displacement step before the peak (the peak is bracketed to about this)\n"
                           "  -bench_stop    stop once the force is below this fraction of the peak\n"
                           "  -bench_compliance  also the LEFM load from the compliance derivative (2 extra elastic solves per dx)\n";
//
// Measured (mpirun -n 2, Release, break_mode during, hmin 0.25 %; 2-core machine shared with another
// job, 25 min wall in all; LEFM: Tada plane strain sigma_c 15.10 MPa = 21.75 N):
//   dx     delta   points  peak[N]  F/w2[MPa] change  order P/PTada P_C'[N] P/P_C' wall[s]
//   0.3    0.9045     320  18.8777  13.110     -       -    0.868  23.626  0.799     0.6
//   0.15   0.4522    2048  20.7379  14.401   +9.85 %   -    0.953  23.543  0.881    14
//   0.1    0.3015    6336  20.9378  14.540   +0.96 %  2.89  0.963  23.299  0.899   108
//   0.075  0.2261   14336  22.2454  15.448   +6.25 %  n/m   1.023  23.680  0.939   230
//   0.06   0.1809   27200  23.1100  16.049   +3.89 %  0.62  1.063  23.918  0.966   428
//   0.05   0.1508   46080  23.9750  16.649   +3.74 %  n/m   1.102  24.458  0.980   729
// The peak rises with refinement (monotone from dx 0.15) but the changes have not settled into an
// asymptotic order by delta/a = 0.5; its ratio to the same-lattice LEFM load P_C' rises
// monotonically towards 1 (0.80 .. 0.98). break_mode passes (dx 0.3, 0.15, 0.1, hmin 0.1 %):
// 18.897, 20.782, 20.962 N, within 0.7 % of during, at 2.5-3x the force sweeps.
#include <cmath>
#include <vector>

#include <petscsys.h>

#include "pdshrink/reference/notched_study.h"

using namespace pdshrink;

int main(int argc, char **argv)
{
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  MPI_Comm    comm = PETSC_COMM_WORLD;
  PetscMPIInt size;
  PetscCallMPI(MPI_Comm_size(comm, &size));
  notched::Study st;
  PetscCall(MaterialsProcessOptions(comm, &st.mat));
  st.mech.break_mode = MECH_BREAK_DURING; // explicit; -mech_break_mode / -bench_modes override
  PetscCall(MechProcessOptions(comm, &st.mech));

  PetscReal dxs[16] = {0.3, 0.15, 0.1, 0.075, 0.06, 0.05};
  PetscInt  ndx     = 16;
  PetscBool set     = PETSC_FALSE;
  PetscCall(PetscOptionsGetRealArray(nullptr, nullptr, "-bench_dx", dxs, &ndx, &set));
  if (!set) ndx = 6;
  PetscInt modes[2] = {(PetscInt)st.mech.break_mode, 0};
  PetscInt nmodes   = 2;
  PetscCall(PetscOptionsGetEnumArray(nullptr, nullptr, "-bench_modes", MechBreakModes, (PetscEnum *)modes, &nmodes, &set));
  if (!set) nmodes = 1;
  PetscBool comp = PETSC_TRUE, verbose = PETSC_FALSE;
  PetscCall(PetscOptionsGetReal(nullptr, nullptr, "-bench_L", &st.L, nullptr));
  PetscCall(PetscOptionsGetReal(nullptr, nullptr, "-bench_w", &st.w, nullptr));
  PetscCall(PetscOptionsGetReal(nullptr, nullptr, "-bench_a", &st.a, nullptr));
  PetscCall(PetscOptionsGetReal(nullptr, nullptr, "-bench_m", &st.m, nullptr));
  PetscCall(PetscOptionsGetReal(nullptr, nullptr, "-bench_hmin", &st.hmin, nullptr));
  PetscCall(PetscOptionsGetReal(nullptr, nullptr, "-bench_stop", &st.stop, nullptr));
  PetscCall(PetscOptionsGetBool(nullptr, nullptr, "-bench_compliance", &comp, nullptr));
  PetscCall(PetscOptionsGetBool(nullptr, nullptr, "-bench_verbose", &verbose, nullptr));
  st.compliance = comp, st.verbose = verbose;

  const PasteParams &pp = st.mat.paste;
  const double       al = st.a / st.w, Fg = notched::TadaSENT(al), area = st.w * st.w;
  const double       Epe    = pp.E / (1 - pp.nu * pp.nu); // plane strain E'
  const double       sig_pe = std::sqrt(Epe * pp.G0) / (std::sqrt(M_PI * st.a) * Fg);
  const double       sig_ps = std::sqrt(pp.E * pp.G0) / (std::sqrt(M_PI * st.a) * Fg);
  PetscCall(PetscPrintf(comm,
                        "SENT bar, fixed grips: gauge L %g mm, w = B %g mm, notch a %g mm (a/w %.3f), m %g, %d ranks\n"
                        "paste E %g MPa nu %g G0 %g N/mm; LEFM (Tada F(a/w) = %.4f, free rotation): K_Ic = sqrt(E' G0),\n"
                        "  sigma_c = K_Ic/(sqrt(pi a) F) = %.3f MPa with E' = E/(1-nu^2) (plane strain), %.3f MPa with E' = E (plane stress)\n",
                        st.L, st.w, st.a, al, st.m, (int)size, pp.E, pp.nu, pp.G0, Fg, sig_pe, sig_ps));

  for (PetscInt q = 0; q < nmodes; ++q) {
    st.mech.break_mode = (MechBreakMode)modes[q];
    PetscCall(PetscPrintf(comm, "\nbreak_mode %s (break_rtol %g, break_interval %d), rtol %g, hmin %g\n", MechBreakModes[st.mech.break_mode], st.mech.break_rtol, (int)st.mech.break_interval,
                          st.mech.rtol, st.hmin));
    std::vector<notched::Result> rs;
    for (PetscInt k = 0; k < ndx; ++k) {
      notched::Result r;
      PetscCall(notched::Run(comm, st, dxs[k], &r));
      rs.push_back(r);
      PetscCall(PetscPrintf(comm,
                            "  dx %-7g delta %.4f points %7lld: peak %.5f N (bracket +%.2f %%, sampled %.5f) at D %.4e mm, K %.2f N/mm, steps %d, broken %lld, sweeps %lld, %.1f s (peak %.1f s)%s\n",
                            r.dx, r.delta, (long long)r.points, r.peak, 100 * (r.peak_hi / r.peak - 1), r.peak_sampled, r.D_peak, r.stiffness, (int)r.steps, (long long)r.broken_pairs,
                            (long long)r.sweeps, r.seconds, r.seconds_peak, r.reached_stop ? "" : "  (did not reach the stop force)"));
    }
    PetscCall(PetscPrintf(comm, "\n  %-6s %-6s %6s %9s %9s %8s %7s %8s %8s %7s %6s %8s %7s\n", "dx", "delta", "points", "peak[N]", "F/w2[MPa]", "change", "order", "P/PTada", "P_C'[N]", "P/P_C'",
                          "Gd/G0", "P_end[N]", "wall[s]"));
    for (size_t k = 0; k < rs.size(); ++k) {
      const auto &r       = rs[k];
      char        chg[32] = "-", ord[32] = "-", pc[32] = "-", rpc[32] = "-";
      if (k >= 1) PetscCall(PetscSNPrintf(chg, sizeof chg, "%+.2f%%", 100 * (r.peak / rs[k - 1].peak - 1)));
      if (k >= 2) {
        const double p = notched::ObservedOrder(rs[k - 2].dx, rs[k - 1].dx, r.dx, rs[k - 2].peak, rs[k - 1].peak, r.peak);
        if (std::isfinite(p)) PetscCall(PetscSNPrintf(ord, sizeof ord, "%.2f", p));
        else PetscCall(PetscSNPrintf(ord, sizeof ord, "n/m"));
      }
      if (r.P_compliance > 0) {
        PetscCall(PetscSNPrintf(pc, sizeof pc, "%.4f", r.P_compliance));
        PetscCall(PetscSNPrintf(rpc, sizeof rpc, "%.3f", r.peak / r.P_compliance));
      }
      PetscCall(PetscPrintf(comm, "  %-6g %-6.4f %6lld %9.5f %9.3f %8s %7s %8.3f %8s %7s %6.3f %8.3f %7.1f\n", r.dx, r.delta, (long long)r.points, r.peak, r.peak / area, chg, ord,
                            r.peak / area / sig_pe, pc, rpc, r.G_diss, r.P_end, r.seconds));
    }
    PetscCall(PetscPrintf(comm, "  order: from this and the two coarser rows, (h1^p - h2^p)/(h2^p - h3^p) = |F1 - F2|/|F2 - F3| (n/m: the changes do not shrink)\n"
                                "  P_C': LEFM load of the same lattice and clamped BCs from the compliance derivative, G_c = G0; P/PTada: nominal stress over\n"
                                "  the Tada plane-strain value; Gd: energy of the bonds broken by the loading per ligament area w (w - a) at the last step,\n"
                                "  whose force is P_end (a full separation when P_end ~ 0)\n"));
    if (rs.size() >= 3) {
      const size_t n = rs.size();
      const double p = notched::ObservedOrder(rs[n - 3].dx, rs[n - 2].dx, rs[n - 1].dx, rs[n - 3].peak, rs[n - 2].peak, rs[n - 1].peak);
      if (std::isfinite(p)) {
        const double rr = std::pow(rs[n - 2].dx / rs[n - 1].dx, p), Finf = rs[n - 1].peak + (rs[n - 1].peak - rs[n - 2].peak) / (rr - 1);
        PetscCall(PetscPrintf(comm, "  Richardson (last three, p = %.2f): peak(dx -> 0) = %.4f N = %.3f MPa = %.3f x LEFM(Tada, plane strain)\n", p, Finf, Finf / area, Finf / area / sig_pe));
      }
    }
  }
  PetscCall(PetscFinalize());
  return 0;
}
