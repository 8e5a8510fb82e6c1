// Forward Euler (the paper's fixed 0.1 s step) in the mixed form: the computed stability limit is
// enforced with a clear error, a run just below it stays bounded, and the explicit and the adaptive
// implicit runs agree with each other and with the 1D reference; both close the water balance.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "pdshrink/reference/fd_reference.h"
#include "pdshrink/flow.h"
#include "pdshrink/log.h"

using namespace pdshrink;

namespace {

GeomOptions SealedCylinder(double R, double H, double dx)
{
  GeomOptions g;
  g.specimen.diameter = 2 * R, g.specimen.height = H, g.specimen.drying_faces = FACE_LATERAL, g.dx = dx;
  return g;
}

struct FlowRun {
  double     loss = 0, P_min = 0, P_max = 0, dt_stable = 0;
  FlowTotals totals;
};

FlowRun RunFlow(const Domain &d, const FlowOptions &fo, double t_end)
{
  FlowRun   r;
  Materials mat;
  Flow      f;
  EXPECT_EQ(f.Setup(d, mat, fo), 0);
  EXPECT_EQ(f.Advance(t_end), 0);
  double mn = INFINITY, mx = -INFINITY;
  for (PetscInt l = 0; l < d.n_owned; ++l)
    if (d.phase[l] == PHASE_PASTE) mn = std::min(mn, f.Pressure()[l]), mx = std::max(mx, f.Pressure()[l]);
  MPI_Allreduce(MPI_IN_PLACE, &mn, 1, MPI_DOUBLE, MPI_MIN, PETSC_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, &mx, 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
  r.loss  = f.WaterLoss() / ((double)f.NumPasteGlobal() * d.volume);
  r.P_min = mn, r.P_max = mx, r.dt_stable = f.ExplicitStableDt(), r.totals = f.Totals();
  EXPECT_GE(mn, f.EnvironmentPressure() * (1 + 1e-9));
  EXPECT_LE(mx, 1e-9);
  return r;
}

} // namespace

TEST(FlowExplicit, StabilityLimitEnforced)
{
  Domain           d;
  PartitionOptions p;
  Materials        mat;
  ASSERT_EQ(LogRegister(), 0);
  ASSERT_EQ(d.Build(PETSC_COMM_WORLD, SealedCylinder(2.0, 1.4, 0.2), p, nullptr), 0);
  double limit;
  {
    Flow        f;
    FlowOptions fo;
    ASSERT_EQ(f.Setup(d, mat, fo), 0);
    limit = f.ExplicitStableDt();
  }
  // C(0) V / max_i sum_j a_ij with C(0) = 1.695e-4 1/MPa: 0.1 s, the paper's step, is inside.
  PetscPrintf(PETSC_COMM_WORLD, "forward-Euler stability limit at dx 0.2 mm: %.4f s\n", limit);
  EXPECT_GT(limit, 0.1);
  EXPECT_LT(limit, 1.0);
  {
    Flow        f;
    FlowOptions fo;
    fo.scheme = FLOW_EXPLICIT, fo.dt_explicit = 1.01 * limit;
    ASSERT_EQ(PetscPushErrorHandler(PetscReturnErrorHandler, nullptr), 0);
    const PetscErrorCode ierr = f.Setup(d, mat, fo);
    ASSERT_EQ(PetscPopErrorHandler(), 0);
    EXPECT_EQ(ierr, PETSC_ERR_USER_INPUT);
  }
  // Just below the limit: bounded (RunFlow checks P_env <= P <= 0).
  FlowOptions fo;
  fo.scheme = FLOW_EXPLICIT, fo.dt_explicit = 0.99 * limit;
  const FlowRun r = RunFlow(d, fo, 30.0);
  EXPECT_LE(r.totals.max_closure_rel, 1e-10);
}

TEST(FlowExplicit, AgreesWithImplicitAndFD)
{
  Domain           d;
  PartitionOptions p;
  ASSERT_EQ(LogRegister(), 0);
  ASSERT_EQ(d.Build(PETSC_COMM_WORLD, SealedCylinder(2.0, 1.4, 0.2), p, nullptr), 0);
  const double t_end = 120;
  FlowOptions  fe;
  fe.scheme = FLOW_EXPLICIT, fe.dt_explicit = 0.1;
  const FlowRun ex = RunFlow(d, fe, t_end);
  FlowOptions   fi;
  const FlowRun im         = RunFlow(d, fi, t_end);
  fi.dS_max                = 0.005;
  const FlowRun    im_fine = RunFlow(d, fi, t_end);
  fdref::FdOptions o;
  o.geometry = fdref::FD_CYLINDER, o.length = 2.0, o.cells = 1000;
  fdref::FdReference fd(o);
  ASSERT_TRUE(fd.AdvanceTo(t_end));
  PetscPrintf(PETSC_COMM_WORLD, "sealed cylinder R 2 mm, dx 0.2 mm, t %.0f s: loss explicit %.6f (%d steps), implicit dS_max 0.02 %.6f (%d steps), 0.005 %.6f (%d steps), FD %.6f\n", t_end, ex.loss,
              (int)ex.totals.steps, im.loss, (int)im.totals.steps, im_fine.loss, (int)im_fine.totals.steps, fd.MassLoss());
  PetscPrintf(PETSC_COMM_WORLD, "  explicit vs implicit(0.005): %+.2e, implicit(0.02) vs implicit(0.005): %+.2e, explicit closure %.2e\n", ex.loss / im_fine.loss - 1, im.loss / im_fine.loss - 1,
              ex.totals.max_closure_rel);
  // Both schemes discretise the same PD equations in space, so they differ by their time errors
  // only. Backward Euler is first order in the step, which the step control ties to dS_max: the
  // two implicit runs give the time-converged loss by Richardson extrapolation in dS_max (ratio 4),
  // im_0 = im_fine + (im_fine - im)/3. Forward Euler at 0.1 s takes 1200 steps against the fine
  // implicit run's 69 (a mean step 17 times shorter; both first order, errors of opposite sign), so
  // its time error is required to be below the fine implicit one, |im_fine - im_0|; backward Euler
  // approaches from below (less water lost).
  const double im0 = im_fine.loss + (im_fine.loss - im.loss) / 3, e_fine = std::fabs(im_fine.loss - im0);
  PetscPrintf(PETSC_COMM_WORLD, "  time-converged implicit %.6f: explicit %+.2e, implicit(0.005) %+.2e\n", im0, ex.loss / im0 - 1, im_fine.loss / im0 - 1);
  EXPECT_LT(im.loss, im_fine.loss);
  EXPECT_LE(std::fabs(ex.loss - im0), e_fine);
  // Against the local model the PD loses less water: the nonlocal boundary layer (first order in
  // delta, see test_flow_nonlinear); it never gains.
  EXPECT_LT(ex.loss, fd.MassLoss());
  EXPECT_LE(ex.totals.max_closure_rel, 1e-10);
  EXPECT_LE(im.totals.max_closure_rel, 1e-10);
}
