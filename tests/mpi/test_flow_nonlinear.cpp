// Nonlinear drying of homogeneous paste (docs/model.md §4 defaults: van Genuchten retention, Mualem k_r,
// storage C(P), RH 50 %, 20 C): cylinders with sealed ends (axisymmetric, no z dependence) against
// the fine 1D finite-volume reference (include/pdshrink/reference/fd_reference.h, 1000 graded cells), the early
// sqrt(t) law, boundedness and the water-volume closure of every step.
//
// The PD water loss differs from the local model by the nonlocal boundary layer of the drying
// shell (first order in delta, docs/model.md §4.5, §8.4) plus the time error of backward Euler
// at dS_max = 0.02 (first order in the step; -1.5 % on the R 2 mm cylinder of test_flow_explicit,
// its bound 2 %). Instead of pinning the gap, the test runs dx = 0.3 and 0.2 mm at fixed m and
// requires: the gap shrinks with dx, and the loss extrapolated to delta = 0 at the first order of
// the boundary layer, L_ext = L_0.2 + 2 (L_0.2 - L_0.3), agrees with the FD reference within the
// time-error bound 2 % plus half the extrapolation's own correction (the next-order remainder).
// (dx 0.4 is outside the asymptotic range here: delta = 1.2 mm = 0.4 R.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "flow_sealed_run.h"
#include "pdshrink/flow.h"
#include "pdshrink/log.h"

using namespace pdshrink;

// A 6 mm cylinder with sealed ends, 60 s .. 18000 s (the front reaches the axis).
TEST(FlowNonlinear, SealedCylinderAgainstFD)
{
  const std::vector<double> times = {60, 300, 600, 1800, 3600, 18000};
  SealedRun                 pd[2] = {RunSealed(3.0, 1.2, 0.3, times), RunSealed(3.0, 1.2, 0.2, times)};
  const std::vector<double> fd    = FdLoss(3.0, times);
  Report("sealed cylinder R 3 mm, dx 0.3 mm", pd[0], fd, times);
  Report("sealed cylinder R 3 mm, dx 0.2 mm", pd[1], fd, times);
  const SealedRun &fine     = pd[1];
  const double     slope_pd = std::log(fine.loss[2] / fine.loss[0]) / std::log(times[2] / times[0]);
  const double     slope_fd = std::log(fd[2] / fd[0]) / std::log(times[2] / times[0]);
  PetscPrintf(PETSC_COMM_WORLD, "  log-log slope of the loss, 60..600 s: PD %.4f, FD %.4f\n", slope_pd, slope_fd);
  EXPECT_NEAR(slope_pd, 0.5, 0.05);
  EXPECT_NEAR(slope_fd, 0.5, 0.05);
  for (int i = 0; i < 2; ++i) {
    EXPECT_LE(pd[i].totals.max_closure_rel, 1e-10);
    ExpectBounded(pd[i]);
  }
  for (size_t k = 2; k < times.size(); ++k) { // from 600 s on: the front is beyond a horizon
    const double L1 = pd[0].loss[k], L2 = pd[1].loss[k];
    const double ext = L2 + 2 * (L2 - L1); // delta 0.905 -> 0.603 mm: first-order extrapolation to 0
    const double tol = 0.02 + 0.5 * std::fabs(ext - L2) / fd[k];
    PetscPrintf(PETSC_COMM_WORLD, "  t %5.0f s: gap to FD %+.4f / %+.4f at dx 0.3 / 0.2, extrapolated to delta = 0 %+.4f (bound %.4f)\n", times[k], L1 / fd[k] - 1, L2 / fd[k] - 1, ext / fd[k] - 1,
                tol);
    EXPECT_LT(std::fabs(L2 / fd[k] - 1), std::fabs(L1 / fd[k] - 1)) << "t " << times[k];
    EXPECT_LE(std::fabs(ext / fd[k] - 1), tol) << "t " << times[k];
  }
}
