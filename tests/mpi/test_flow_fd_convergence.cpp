// Nonlinear drying of homogeneous paste (docs/model.md §4 defaults: van Genuchten retention, Mualem k_r,
// storage C(P), RH 50 %, 20 C): cylinders with sealed ends (axisymmetric, no z dependence) against
// the fine 1D finite-volume reference (include/pdshrink/reference/fd_reference.h, 1000 graded cells): halving
// dx (and delta) shrinks the PD - FD difference (time error kept small by dS_max = 0.005).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "flow_sealed_run.h"
#include "pdshrink/flow.h"
#include "pdshrink/log.h"

using namespace pdshrink;

TEST(FlowNonlinear, SealedCylinderConvergesToFD)
{
  const std::vector<double> times = {150, 600};
  const std::vector<double> fd    = FdLoss(1.5, times);
  const SealedRun           c     = RunSealed(1.5, 1.4, 0.2, times, 0.005);
  const SealedRun           f     = RunSealed(1.5, 0.7, 0.1, times, 0.005);
  Report("sealed cylinder R 1.5 mm, dx 0.2 mm, dS_max 0.005", c, fd, times);
  Report("sealed cylinder R 1.5 mm, dx 0.1 mm, dS_max 0.005", f, fd, times);
  for (size_t k = 0; k < times.size(); ++k) {
    const double ec = c.loss[k] / fd[k] - 1, ef = f.loss[k] / fd[k] - 1;
    PetscPrintf(PETSC_COMM_WORLD, "  t %5.0f s: observed order %.2f\n", times[k], std::log(ec / ef) / std::log(2.0));
    EXPECT_LT(std::fabs(ef), 0.7 * std::fabs(ec));
  }
  EXPECT_LE(c.totals.max_closure_rel, 1e-10);
  EXPECT_LE(f.totals.max_closure_rel, 1e-10);
  ExpectBounded(c);
  ExpectBounded(f);
}
