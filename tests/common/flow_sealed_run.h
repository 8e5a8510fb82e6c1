#pragma once
// Shared fixture of the nonlinear flow tests: a homogeneous paste cylinder with sealed ends run
// by the PD flow, the fine FD reference (fd_reference.h) and a report of their difference.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "pdshrink/reference/fd_reference.h"
#include "pdshrink/flow.h"
#include "pdshrink/log.h"

namespace pdshrink {
inline namespace sealed_run {

struct SealedRun {
  std::vector<double> loss; // water lost per unit paste volume [-] at each time
  FlowTotals          totals;
  double              P_min = 0, P_max = 0, S_min = 1, S_max = 0, P_env = 0, S_env = 0;
};

// Cylinder of radius R and height H drying on the lateral face only; losses at the given times.
inline SealedRun RunSealed(double R, double H, double dx, const std::vector<double> &times, double dS_max = 0)
{
  SealedRun   out;
  GeomOptions g;
  g.specimen.type         = SPECIMEN_CYLINDER;
  g.specimen.diameter     = 2 * R;
  g.specimen.height       = H;
  g.specimen.drying_faces = FACE_LATERAL;
  g.dx                    = dx;
  PartitionOptions p;
  Domain           d;
  Materials        mat;
  FlowOptions      fo;
  Flow             f;
  EXPECT_EQ(LogRegister(), 0);
  EXPECT_EQ(FlowProcessOptions(PETSC_COMM_WORLD, &fo), 0); // -flow_* from the command line
  if (dS_max > 0) fo.dS_max = dS_max;
  EXPECT_EQ(d.Build(PETSC_COMM_WORLD, g, p, nullptr), 0);
  EXPECT_EQ(f.Setup(d, mat, fo), 0);
  const double vol   = (double)f.NumPasteGlobal() * d.volume;
  double       mn[2] = {INFINITY, INFINITY}, mx[2] = {-INFINITY, -INFINITY};
  for (double t : times) {
    EXPECT_EQ(f.Advance(t), 0);
    EXPECT_EQ(f.Time(), t); // output times are hit exactly
    out.loss.push_back(f.WaterLoss() / vol);
    for (PetscInt l = 0; l < d.n_owned; ++l) {
      if (d.phase[l] != PHASE_PASTE) continue;
      mn[0] = std::min(mn[0], f.Pressure()[l]), mx[0] = std::max(mx[0], f.Pressure()[l]);
      mn[1] = std::min(mn[1], f.Saturation()[l]), mx[1] = std::max(mx[1], f.Saturation()[l]);
    }
  }
  MPI_Allreduce(MPI_IN_PLACE, mn, 2, MPI_DOUBLE, MPI_MIN, PETSC_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, mx, 2, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
  out.P_min = mn[0], out.P_max = mx[0], out.S_min = mn[1], out.S_max = mx[1];
  out.P_env  = f.EnvironmentPressure();
  out.S_env  = Saturation(fo.retention, -out.P_env);
  out.totals = f.Totals();
  return out;
}

inline std::vector<double> FdLoss(double R, const std::vector<double> &times)
{
  fdref::FdOptions o;
  o.geometry = fdref::FD_CYLINDER;
  o.length   = R;
  o.cells    = 1000;
  fdref::FdReference  fd(o);
  std::vector<double> loss;
  for (double t : times) {
    EXPECT_TRUE(fd.AdvanceTo(t));
    loss.push_back(fd.MassLoss());
  }
  return loss;
}

inline void Report(const char *name, const SealedRun &pd, const std::vector<double> &fd, const std::vector<double> &times)
{
  PetscPrintf(PETSC_COMM_WORLD, "%s: %d steps, %d rejected, %d nonlinear its, %d KSP its, max closure %.2e; P in [%.3f, %.3g] MPa, S in [%.4f, %.4f]\n", name, (int)pd.totals.steps,
              (int)pd.totals.rejected, (int)pd.totals.nonlinear_its, (int)pd.totals.linear_its, pd.totals.max_closure_rel, pd.P_min, pd.P_max, pd.S_min, pd.S_max);
  for (size_t k = 0; k < times.size(); ++k) PetscPrintf(PETSC_COMM_WORLD, "  t %7.0f s: loss PD %.6f FD %.6f rel diff %+.4f\n", times[k], pd.loss[k], fd[k], pd.loss[k] / fd[k] - 1);
}

inline void ExpectBounded(const SealedRun &pd)
{
  // Without coupling the discrete maximum principle holds: P_env <= P <= 0, S_env <= S <= 1.
  EXPECT_GE(pd.P_min, pd.P_env * (1 + 1e-9));
  EXPECT_LE(pd.P_max, 1e-9);
  EXPECT_GE(pd.S_min, pd.S_env - 1e-9);
  EXPECT_LE(pd.S_max, 1.0);
}

} // namespace sealed_run
} // namespace pdshrink
