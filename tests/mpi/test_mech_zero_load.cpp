// A zero load is an equilibrium at once: with no free stretch (h = 0, e.g. -flow_rh 1 or no
// drying face), no body force and zero prescribed displacements, u = 0 solves F(u) = 0 for any
// bond set, so a relaxation returns MECH_CONVERGED_ZERO_LOAD without iterating, with u = 0 exactly
// (before, the ADR chased the round-off of F(0), ~1e-16 of the bond forces, to max_it).
#include <gtest/gtest.h>

#include "mech_test_util.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

namespace {
double MaxAbsU(const Domain &d, const Mechanics &m)
{
  double e = 0;
  for (PetscInt i = 0; i < d.n_owned; ++i)
    for (int a = 0; a < 3; ++a) e = std::max(e, std::fabs(m.Displacement(i, a)));
  return mechtest::GlobalMax(d.comm, e);
}
} // namespace

TEST(MechZeroLoad, ConvergesAtOnceWithUZero)
{
  Domain d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 1.8, 1.2, 1.2, 0.2, 3, true, nullptr, &d), 0);
  Materials   mat;
  MechOptions opt;
  opt.max_it = 2000; // far fewer than the old 200,000 round-off chase; reached = an error
  for (MechBreakMode mode : {MECH_BREAK_DURING, MECH_BREAK_PASSES}) {
    opt.break_mode = mode;
    Mechanics mech;
    ASSERT_EQ(mech.Setup(d, mat, opt), 0);
    // The hygral input of a saturated specimen (RH 1: P = 0, S = 1, so pi = 0 everywhere).
    std::vector<double> pi(d.n_owned, 0.0);
    ASSERT_EQ(mech.SetHygralInput(pi.data()), 0);
    // A displacement from an earlier state: the equilibrium of the zero load is u = 0 regardless.
    std::vector<double> u0(3 * d.n_owned);
    for (PetscInt i = 0; i < d.n_owned; ++i)
      for (int a = 0; a < 3; ++a) u0[3 * i + a] = 1e-4 * std::sin(3.0 * d.x[3 * i + a] + a);
    ASSERT_EQ(mech.SetDisplacement(u0.data()), 0);
    PetscInt         passes  = 0;
    PetscInt64       nb      = -1;
    const PetscInt64 sweeps0 = mech.ForceSweeps();
    ASSERT_EQ(mech.RelaxAndBreak(&passes, &nb), 0);
    EXPECT_EQ(mech.Reason(), MECH_CONVERGED_ZERO_LOAD);
    EXPECT_EQ(mech.Iterations(), 0);
    EXPECT_EQ(mech.LoadNorm(), 0.0);
    EXPECT_EQ(nb, 0);
    EXPECT_EQ(MaxAbsU(d, mech), 0.0); // exactly u_ref = 0
    // One force evaluation (Force() current at the returned u), no iteration.
    EXPECT_LE(mech.ForceSweeps() - sweeps0, (PetscInt64)passes);
    // The force at u = 0 with h = 0 is round-off of the bond forces: not a load.
    double fmax = 0;
    for (double f : mech.Force()) fmax = std::max(fmax, std::fabs(f));
    const BondConstants bc = mat.Constants(d.delta, d.calibration);
    EXPECT_LT(mechtest::GlobalMax(d.comm, fmax), 1e-12 * bc.c[BOND_PASTE] * d.volume * d.delta);
  }
}

TEST(MechZeroLoad, PrescribedZeroIsZeroLoadButABodyForceIsNot)
{
  Domain d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 1.8, 1.2, 1.2, 0.2, 0, true, nullptr, &d), 0);
  Materials   mat;
  MechOptions opt;
  opt.rtol = 1e-6;
  Mechanics mech;
  ASSERT_EQ(mech.Setup(d, mat, opt), 0);
  MechRegion left;
  left.hi[0]           = d.delta;
  const double zero[3] = {0, 0, 0};
  ASSERT_EQ(mech.AddDisplacementBC(left, 7u, zero), 0);
  ASSERT_EQ(mech.Relax(), 0);
  EXPECT_EQ(mech.Reason(), MECH_CONVERGED_ZERO_LOAD);
  EXPECT_EQ(mech.Iterations(), 0);
  // A body force is a load: the ADR iterates to rtol and the bar sags.
  const double b[3] = {0, 0, -1e-3};
  ASSERT_EQ(mech.AddBodyForce(MechRegion(), b), 0);
  ASSERT_EQ(mech.Relax(), 0);
  EXPECT_EQ(mech.Reason(), MECH_CONVERGED_RTOL);
  EXPECT_GT(mech.Iterations(), 10);
  EXPECT_GT(MaxAbsU(d, mech), 0.0);
  // A nonzero prescribed displacement is a load too.
  ASSERT_EQ(mech.ClearLoads(), 0);
  MechRegion right;
  right.lo[0]          = 1.8 - d.delta;
  const double pull[3] = {1e-4, 0, 0};
  ASSERT_EQ(mech.AddDisplacementBC(left, 7u, zero), 0);
  ASSERT_EQ(mech.AddDisplacementBC(right, 1u, pull), 0);
  ASSERT_EQ(mech.Relax(), 0);
  EXPECT_EQ(mech.Reason(), MECH_CONVERGED_RTOL);
}
