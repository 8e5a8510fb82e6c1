// Hard cases of the nonlinear flow: a saturated specimen stepped to RH 50 % with the largest
// allowed step, RH 10 %, a very fine lattice, 40 % impermeable aggregates, and the other k_r bond
// averages. Each must finish with 0 <= S <= 1 and P_env <= P <= 0 (no coupling: discrete maximum
// principle) and the water-volume closure <= 1e-10 in every step.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "pdshrink/flow.h"
#include "pdshrink/log.h"

using namespace pdshrink;

namespace {

struct Bounds {
  double P_min = INFINITY, P_max = -INFINITY, S_min = INFINITY, S_max = -INFINITY;
};

/// Eight spheres on a 2 x 2 x 2 grid in a 4 mm cube: radius 0.914 mm gives 40 % by volume.
struct EightSpheres : PhaseFunction {
  double r = 0.914;
  int    ParticleAt(const double x[3]) const override
  {
    for (int p = 0; p < 8; ++p) {
      const double c[3] = {1.0 + 2.0 * (p & 1), 1.0 + 2.0 * ((p >> 1) & 1), 1.0 + 2.0 * ((p >> 2) & 1)};
      const double dx = x[0] - c[0], dy = x[1] - c[1], dz = x[2] - c[2];
      if (dx * dx + dy * dy + dz * dz <= r * r) return p;
    }
    return -1;
  }
};

// Advance output by output, tracking bounds over the paste points after every output time and the
// closure of every step (Totals().max_closure_rel is the maximum over all accepted steps).
void RunAndCheck(const char *name, const GeomOptions &g, const PhaseFunction *phases, const FlowOptions &fo, const std::vector<double> &times)
{
  PartitionOptions p;
  Domain           d;
  Materials        mat;
  Flow             f;
  ASSERT_EQ(LogRegister(), 0);
  ASSERT_EQ(d.Build(PETSC_COMM_WORLD, g, p, phases), 0);
  ASSERT_EQ(f.Setup(d, mat, fo), 0);
  Bounds b;
  for (double t : times) {
    ASSERT_EQ(f.Advance(t), 0);
    for (PetscInt l = 0; l < d.n_owned; ++l) {
      if (d.phase[l] != PHASE_PASTE) continue;
      b.P_min = std::min(b.P_min, f.Pressure()[l]), b.P_max = std::max(b.P_max, f.Pressure()[l]);
      b.S_min = std::min(b.S_min, f.Saturation()[l]), b.S_max = std::max(b.S_max, f.Saturation()[l]);
    }
  }
  double mn[2] = {b.P_min, b.S_min}, mx[2] = {b.P_max, b.S_max};
  MPI_Allreduce(MPI_IN_PLACE, mn, 2, MPI_DOUBLE, MPI_MIN, PETSC_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, mx, 2, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
  double loss = f.WaterLoss(), water;
  ASSERT_EQ(f.WaterVolume(&water), 0);
  const FlowTotals &tt = f.Totals();
  PetscPrintf(PETSC_COMM_WORLD,
              "%s: %lld paste points, %d steps (%d rejected), %d nonlinear / %d KSP its, max closure %.2e, P in [%.3f, %.3g] MPa (P_env %.3f), S in [%.4f, %.6f], lost %.4f of %.4f mm^3\n", name,
              (long long)f.NumPasteGlobal(), (int)tt.steps, (int)tt.rejected, (int)tt.nonlinear_its, (int)tt.linear_its, tt.max_closure_rel, mn[0], mx[0], f.EnvironmentPressure(), mn[1], mx[1], loss,
              water + loss);
  EXPECT_LE(tt.max_closure_rel, 1e-10);
  EXPECT_GE(mn[0], f.EnvironmentPressure() * (1 + 1e-9));
  EXPECT_LE(mx[0], 1e-9);
  EXPECT_GE(mn[1], 0.0);
  EXPECT_LE(mx[1], 1.0);
  EXPECT_GT(loss, 0.0);
}

GeomOptions SmallCylinder(double dx, double D = 3.0, double H = 3.0)
{
  GeomOptions g;
  g.specimen.diameter = D, g.specimen.height = H, g.dx = dx;
  return g;
}

} // namespace

// Saturated -> RH 50 % with the largest allowed step: no |dS| control (dS_max = 1) and the first
// step at dt_max = 600 s; failures of the nonlinear solve must be caught by rejection and retry.
TEST(FlowHard, StepChangeLargestStep)
{
  FlowOptions fo;
  fo.dS_max = 1.0, fo.dt_initial = 600, fo.dt_max = 600;
  RunAndCheck("RH 50 %, dS_max 1, first step 600 s", SmallCylinder(0.2), nullptr, fo, {600, 1800});
}

TEST(FlowHard, RH10)
{
  FlowOptions fo;
  fo.rh = 0.1;
  RunAndCheck("RH 10 %", SmallCylinder(0.2), nullptr, fo, {60, 600});
}

TEST(FlowHard, VeryFineLattice)
{
  FlowOptions fo;
  RunAndCheck("dx 0.05 mm, cylinder 1 x 1 mm", SmallCylinder(0.05, 1.0, 1.0), nullptr, fo, {10, 60});
}

TEST(FlowHard, FortyPercentAggregates)
{
  GeomOptions g;
  g.specimen.type = SPECIMEN_BOX;
  g.specimen.lx = g.specimen.ly = g.specimen.lz = 4.0;
  g.dx                                          = 0.2;
  EightSpheres spheres;
  FlowOptions  fo;
  RunAndCheck("box 4 mm, 8 spheres (40 %)", g, &spheres, fo, {60, 600});
}

TEST(FlowHard, OtherAveragesAndPicard)
{
  const KrAverage     avg[3]   = {KR_HARMONIC, KR_UPWIND, KR_ARITHMETIC};
  const FlowNonlinear nl[3]    = {FLOW_PICARD, FLOW_NEWTON, FLOW_PICARD};
  const char         *names[3] = {"harmonic k_r, Picard (CG)", "upwind k_r, Newton (GMRES)", "arithmetic k_r, Picard (CG)"};
  for (int i = 0; i < 3; ++i) {
    FlowOptions fo;
    fo.kr_average = avg[i], fo.nonlinear = nl[i];
    RunAndCheck(names[i], SmallCylinder(0.25), nullptr, fo, {60, 300});
  }
}
