// 1D finite-volume drying reference (include/pdshrink/reference/fd_reference.h): the linear limit against the
// analytic solutions, mass closure, self-convergence of the nonlinear mass-loss curve (moderate vs
// twice finer, and vs the fine reference of docs/NOTES_flowref.md), and early sqrt(t) mass loss.
#include <gtest/gtest.h>

#include <cmath>

#include "analytic_diffusion.h"
#include "pdshrink/reference/fd_reference.h"

using namespace pdshrink;

namespace {

double Rel(double a, double b) { return std::fabs(a - b) / std::fabs(b); }

fdref::FdOptions Moderate(int level)
{
  fdref::FdOptions o;
  o.cells   = 200 << level;
  o.grading = 1000;
  o.dt_rel  = 0.04 / (1 << level);
  o.dS_max  = 0.04 / (1 << level);
  return o;
}

} // namespace

TEST(FdReference, LinearLimitMatchesAnalytic)
{
  for (fdref::Geometry g : {fdref::FD_CYLINDER, fdref::FD_SLAB}) {
    fdref::FdOptions o;
    o.geometry      = g;
    o.cells         = 100;
    o.grading       = 20;
    o.dt_rel        = 0.005;
    o.retention.eps = 1e-30; // S = 1, k_r = 1: constant C = C(0), D = k/(mu C)
    fdref::FdReference fd(o);
    const double       C = Storage(o.retention, o.storage, 0.0), D = o.k / (o.mu * C);
    for (double t : {1.0, 10.0, 100.0, 300.0}) {
      ASSERT_TRUE(fd.AdvanceTo(t));
      const double lost = g == fdref::FD_CYLINDER ? analytic::CylinderMassLost(o.length, D, t) : analytic::SlabMassLost(2 * o.length, D, t);
      // backward Euler at dt = 0.005 t: ~5e-4 relative (first order, measured)
      EXPECT_LT(Rel(fd.MassLoss() / (C * (o.P0 - o.P_env)), lost), 1.5e-3) << g << " t=" << t;
    }
  }
}

TEST(FdReference, NonlinearConvergenceAndClosure)
{
  fdref::FdReference coarse(Moderate(0)), fine(Moderate(1));
  // fine reference: N = 1000, grading 1000, dt_rel = dS_max = 0.005 and 0.0025, Richardson-extrapolated
  // in time (space error at N = 1000 is 1e-6 relative); uncertainty ~1e-5 (docs/NOTES_flowref.md)
  const double times[3] = {1800, 3600, 18000};
  const double ref[3]   = {6.333160e-02, 8.350675e-02, 1.392342e-01};
  double       err_c[3], err_f[3];
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(coarse.AdvanceTo(times[k]));
    ASSERT_TRUE(fine.AdvanceTo(times[k]));
    err_c[k] = Rel(coarse.MassLoss(), ref[k]);
    err_f[k] = Rel(fine.MassLoss(), ref[k]);
    // first order (backward Euler dominates): halving dt and dr halves the error (measured 1.97,
    // 1.95, 1.35: at 18000 s the profile spans the radius and the coarse cells add space error)
    EXPECT_GT(err_c[k] / err_f[k], 1.3) << times[k];
    EXPECT_LT(err_c[k] / err_f[k], 2.5) << times[k];
    EXPECT_LT(err_c[k], 6e-3) << times[k];
    EXPECT_LT(err_f[k], 3e-3) << times[k];
    EXPECT_LT(Rel(coarse.MassLoss(), fine.MassLoss()), 4e-3) << times[k];
    // water lost = time-integrated outflow, up to the Newton residual
    EXPECT_LT(Rel(fine.Outflow(), fine.MassLoss()), 1e-10) << times[k];
    EXPECT_LT(Rel(coarse.Outflow(), coarse.MassLoss()), 1e-10) << times[k];
  }
  // the loss cannot exceed the full drying W0 - W(P_env)
  WaterContent W;
  EXPECT_LT(fine.MassLoss(), W(0.0) - W(KelvinPressure(0.5, 293.15)));
}

TEST(FdReference, EarlyLossGrowsLikeSqrtT)
{
  fdref::FdReference fd(Moderate(0));
  double             t[3] = {0.01, 0.1, 1.0}, m[3];
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(fd.AdvanceTo(t[k]));
    m[k] = fd.MassLoss();
  }
  for (int k = 0; k < 2; ++k) EXPECT_NEAR(std::log(m[k + 1] / m[k]) / std::log(t[k + 1] / t[k]), 0.5, 0.05);
  EXPECT_NEAR(std::log(m[2] / m[0]) / std::log(t[2] / t[0]), 0.5, 0.01);
}
