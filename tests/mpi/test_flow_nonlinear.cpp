// Nonlinear drying of homogeneous paste (MODEL.md defaults: van Genuchten retention, Mualem k_r,
// storage C(P), RH 50 %, 20 C): cylinders with sealed ends (axisymmetric, no z dependence) against
// the fine 1D finite-volume reference (tests/common/fd_reference.h, 1000 graded cells), the early
// sqrt(t) law, boundedness and the water-volume closure of every step.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "flow_sealed_run.h"
#include "pdshrink/flow.h"
#include "pdshrink/log.h"

using namespace pdshrink;


// A 6 mm cylinder with sealed ends at dx = 0.2 mm, 60 s .. 18000 s (the front reaches the axis).
TEST(FlowNonlinear, SealedCylinderAgainstFD)
{
  const std::vector<double> times = {60, 300, 600, 1800, 3600, 18000};
  const SealedRun           pd    = RunSealed(3.0, 1.4, 0.2, times);
  const std::vector<double> fd    = FdLoss(3.0, times);
  Report("sealed cylinder R 3 mm, dx 0.2 mm", pd, fd, times);
  const double slope_pd = std::log(pd.loss[2] / pd.loss[0]) / std::log(times[2] / times[0]);
  const double slope_fd = std::log(fd[2] / fd[0]) / std::log(times[2] / times[0]);
  PetscPrintf(PETSC_COMM_WORLD, "  log-log slope of the loss, 60..600 s: PD %.4f, FD %.4f\n", slope_pd, slope_fd);
  EXPECT_NEAR(slope_pd, 0.5, 0.05);
  EXPECT_NEAR(slope_fd, 0.5, 0.05);
  EXPECT_LE(pd.totals.max_closure_rel, 1e-10);
  // Nonlocal boundary layer: the PD loses less than the local model while the front is within a
  // few horizons of the face (-18 % at 60 s, front 0.06 mm << delta = 0.6 mm).
  // Measured -6.6 % at 1800 s and -2.9 % at 18000 s (about 1.5 % of it is the time error of
  // backward Euler at dS_max = 0.02, see test_flow_explicit).
  EXPECT_NEAR(pd.loss[3] / fd[3] - 1, -0.066, 0.01);
  EXPECT_NEAR(pd.loss[5] / fd[5] - 1, -0.029, 0.01);
  ExpectBounded(pd);
}

