// The lagged theta-dot coupling (docs/model.md §5.2) of the production Simulation against a
// poroelastic consolidation solution (the bar's run: include/pdshrink/reference/consolidation_bar.h).
//
// Problem the code can pose: it has no external mechanical load (the load is the pore pressure
// itself), so Terzaghi's column under a surcharge is posed in its drained form. A free paste bar
// (1 x 1 x 8 mm, dx 0.2), saturated at P = 0, has its two end faces z = 0, L held at the ambient
// pressure Pb from t = 0 (lateral faces sealed; linear flow mode: S = 1, k_r = 1, C = C(0); the
// surface boundary treatment). Removing a uniform undrained state maps this onto Terzaghi's
// problem (an initial excess pressure -Pb that drains through both ends). The bar is free and
// slender, so its total stress stays zero to leading order and its dilatation follows the
// pressure, theta = 3 s* = 3 alpha gamma P = alpha P/K (gamma = (1 - 2 nu)/E): the fluid content
// C P + alpha theta = (C + alpha^2/K) P, and the coupled problem is exactly linear diffusion
// with the storage C_eff = C + alpha^2/K = 2.092e-4 1/MPa (the coupling adds 23 % to C(0)) and
// Terzaghi's consolidation coefficient D = (k/mu)/C_eff (include/pdshrink/reference/consolidation.h).
//
// Reference: the same flow without mechanics, with the storage C_eff (flow only). It carries the
// same spatial error of the PD flow as the coupled runs, so their difference is the coupling's
// own error; its distance from Terzaghi's series (+2.1 % in water loss at dx 0.2, the PD flow's
// error, tested in test_flow_linear) is printed and bounds the coupled run's distance too.
// The two-way runs use -time_mech_dsp = 0.04, 0.02, 0.01 |Pb|: the rate is lagged by one
// equilibrium interval, whose length is proportional to dsp, so the error is first order in dsp.
// Observed order and Richardson extrapolation: see the test body.
//
// The first coupling interval is the default 1 s. The first equilibrium sees the step at the
// drained faces, and the interval after it differs in length from t1: the flow is charged what
// the equilibria owe it, not the rate times the next interval (docs/model.md §5.2). With the
// earlier form, theta(t1)/t1 over the next interval, the extrapolated water loss here was 1.00 %
// below the reference (the test failed unless t1 was cut to 0.01 s); with the owed charge it is
// within 0.01 %.
#include <gtest/gtest.h>

#include <cmath>

#include "pdshrink/reference/consolidation_bar.h"

using namespace pdshrink;

namespace {

using reference::consolidation_bar::BarRun;
using reference::consolidation_bar::kL;
using reference::consolidation_bar::kW;

PetscErrorCode RunBar(double dsp, CouplingKind kind, double storage, double t_end, BarRun *r)
{
  return reference::consolidation_bar::RunBar(PETSC_COMM_WORLD, dsp, kind, storage, t_end, MechOptions(), r);
}

} // namespace

TEST(CoupledConsolidation, FreeBarAgainstTerzaghi)
{
  Materials    mat;
  const auto  &p    = mat.paste;
  const double C0   = (p.alpha - p.phi) / p.Ks + p.phi / p.Kf; // C(0) at S = 1
  const double Ceff = C0 + 3 * p.alpha * p.alpha * p.Gamma();  // + alpha^2/K (gamma_factor 1)
  const double D    = p.k / p.mu / Ceff;                       // 0.0478 mm^2/s
  const double t    = 0.1 * kL * kL / D;                       // T_v = D t/L^2 = 0.1: 70 % consolidated
  BarRun       R, A[3];
  ASSERT_EQ(RunBar(1.0, COUPLING_FLOW_ONLY, Ceff, t, &R), 0);
  reference::Consolidation1D ref;
  ref.L = kL, ref.D = D, ref.Pb = R.Pb;
  const double V = kW * kW * kL, loss_ref = -Ceff * V * ref.MeanPressure(t), centre_ref = ref.Pressure(0.5 * kL, t);
  const double eR_loss = R.loss / loss_ref - 1, eR_centre = R.centre / centre_ref - 1;
  PetscPrintf(
    PETSC_COMM_WORLD,
    "  flow only, storage C + alpha^2/K = %.4e 1/MPa, t = %.2f s: loss %.6e mm^3 (Terzaghi %.6e: %+.3f %%), centre P/Pb %.5f (Terzaghi %.5f: %+.3f %%); relaxed theta / 3 alpha gamma P = %.5f\n", Ceff,
    t, R.loss, loss_ref, 100 * eR_loss, R.centre / R.Pb, centre_ref / R.Pb, 100 * eR_centre, R.theta_ratio);
  // The premise theta = alpha P/K of the free bar (measured 0.9984): it enters the loss through
  // the coupling's share of C_eff (19 %), so 1 % here is 0.2 % of the loss, within the bound below.
  EXPECT_NEAR(R.theta_ratio, 1.0, 0.01);
  double e[2][3]; // relative to the flow-only reference: loss, centre pressure
  for (int k = 0; k < 3; ++k) {
    const double f = 0.04 / (1 << k);
    ASSERT_EQ(RunBar(f * std::fabs(R.Pb), COUPLING_TWO_WAY, 0, t, &A[k]), 0);
    e[0][k] = A[k].loss / R.loss - 1, e[1][k] = A[k].centre / R.centre - 1;
    PetscPrintf(PETSC_COMM_WORLD, "  two-way, dsp %.3f |Pb|: loss %.6e mm^3 (%+.3f %% of flow only, Terzaghi %+.3f %%), centre P/Pb %.5f (%+.3f %% of flow only, Terzaghi %+.3f %%)\n", f, A[k].loss,
                100 * e[0][k], 100 * (A[k].loss / loss_ref - 1), A[k].centre / R.Pb, 100 * e[1][k], 100 * (A[k].centre / centre_ref - 1));
  }
  // Without the coupling term the same bar loses 11.9 % less water and its centre pressure is
  // 17 % higher (one_way, measured): the bounds below are 50 times finer than that.
  const char *name[2] = {"water loss", "centre pressure"};
  for (int q = 0; q < 2; ++q) {
    // Observed order in dsp: first order expected (measured 1.07 loss, 0.90 centre). The window
    // [0.7, 1.3] requires the runs to be in the asymptotic range, where the extrapolation holds:
    // starting at dsp 0.08 (pre-asymptotic, centre order 0.77) the extrapolation is off by 0.34 %.
    const double d1 = e[q][0] - e[q][1], d2 = e[q][1] - e[q][2];
    const double order = std::log2(d1 / d2);
    const double ext   = e[q][2] - d2 / (std::pow(2.0, order) - 1);
    PetscPrintf(PETSC_COMM_WORLD, "  %s: observed order %.2f in dsp; extrapolated to dsp -> 0: %+.4f %% of the flow-only reference, %+.3f %% of Terzaghi\n", name[q], order, 100 * ext,
                100 * ((1 + ext) * (q ? R.centre / centre_ref : R.loss / loss_ref) - 1));
    EXPECT_GT(order, 0.7);
    EXPECT_LT(order, 1.3);
    // dsp -> 0 leaves the errors that are not the lag: the flow's time error (steps differ
    // between runs, about 0.02 % at dS_max 0.005), theta against alpha P/K (0.16 % of theta,
    // 0.03 % of the loss) and the ADR (rtol 1e-6 of the full load, at most 10 rtol / 0.01 of
    // each increment: 1e-3 of the coupling term, 0.02 % of the loss): 0.07 %, doubled for the
    // extrapolation itself (observed orders 0.9-1.07, not 1): 0.15 %.
    EXPECT_LE(std::fabs(ext), 1.5e-3);
    // The finest run: its lag error from the observed order plus that remainder.
    EXPECT_LE(std::fabs(e[q][2]), std::fabs(d2) / (std::pow(2.0, order) - 1) + 1.5e-3);
  }
}
