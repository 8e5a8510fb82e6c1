// Hard cases of the mechanics: 100x stiffness contrast, an avalanche where most bonds break in one
// pass, and the errors: NaN input, ADR divergence (SF below the stability bound), max_it, options.
#include <gtest/gtest.h>

#include "mech_test_util.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

namespace {
mechtest::SpherePhase Sphere()
{
  mechtest::SpherePhase s;
  s.c[0] = s.c[1] = s.c[2] = 1.2;
  s.a                      = 0.7;
  return s;
}
} // namespace

TEST(MechHard, StiffnessContrast100Converges)
{
  mechtest::SpherePhase sph = Sphere();
  Domain                d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 2.4, 2.4, 2.4, 0.2, 0, true, &sph, &d), 0);
  Materials mat;
  mat.agg.E = 100 * mat.paste.E;
  MechOptions opt;
  opt.rtol = 1e-8;
  Mechanics mech;
  ASSERT_EQ(mech.Setup(d, mat, opt), 0);
  ASSERT_EQ(mech.SetFreeStretch(-1e-3, [](const double *, int phase) { return phase == PHASE_PASTE; }), 0);
  ASSERT_EQ(mech.Relax(), 0);
  PetscPrintf(PETSC_COMM_WORLD, "  contrast 100: %s after %d ADR iterations, residual %.3e of the load\n", MechConvergedReasonName(mech.Reason()), (int)mech.Iterations(),
              mech.ResidualNorm() / mech.LoadNorm());
  EXPECT_EQ(mech.Reason(), MECH_CONVERGED_RTOL);
  // A stiff inclusion barely strains: its centre-to-surface displacement is << |s*| a.
  double loc = 0;
  for (PetscInt i = 0; i < d.n_owned; ++i)
    if (d.phase[i] == PHASE_AGGREGATE) {
      const double *x = &d.x[3 * i], *u = &mech.State()[4 * i];
      const double  r = std::sqrt((x[0] - 1.2) * (x[0] - 1.2) + (x[1] - 1.2) * (x[1] - 1.2) + (x[2] - 1.2) * (x[2] - 1.2));
      if (r > 0) loc = std::max(loc, std::fabs((u[0] * (x[0] - 1.2) + u[1] * (x[1] - 1.2) + u[2] * (x[2] - 1.2)) / r) / (1e-3 * r));
    }
  const double ratio = mechtest::GlobalMax(d.comm, loc);
  PetscPrintf(PETSC_COMM_WORLD, "  contrast 100: max inclusion radial strain / |s*| = %.3f\n", ratio);
  EXPECT_LT(ratio, 0.2);
}

// Breaking strategies: relax/break passes, breaking on the ADR iterate with a separate check
// sweep, and with the test fused into the force sweep (the default), also with -mech_adr_stiffness_damping.
struct BreakVariant {
  MechBreakMode mode;
  bool          fused;
  const char   *name;
  double        beta = 0; // -mech_adr_stiffness_damping
};
class Avalanche : public ::testing::TestWithParam<BreakVariant> {};

TEST_P(Avalanche, BreaksMostBondsAndStops)
{
  Domain d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 2.4, 1.2, 1.2, 0.2, 0, true, nullptr, &d), 0);
  Materials   mat;
  MechOptions opt;
  opt.rtol                  = 1e-5;
  opt.break_mode            = GetParam().mode;
  opt.break_fused           = GetParam().fused ? PETSC_TRUE : PETSC_FALSE;
  opt.adr_stiffness_damping = GetParam().beta;
  Mechanics mech;
  ASSERT_EQ(mech.Setup(d, mat, opt), 0);
  // Shrinkage 6 s0 restrained by clamped end slabs: nearly every bond is over-stretched at once.
  const BondConstants bc = mat.Constants(d.delta, d.calibration);
  ASSERT_EQ(mech.SetFreeStretch(-6 * bc.s0[BOND_PASTE]), 0);
  MechRegion left, right;
  left.hi[0]           = d.delta;
  right.lo[0]          = 2.4 - d.delta;
  const double zero[3] = {0, 0, 0};
  ASSERT_EQ(mech.AddDisplacementBC(left, 7u, zero), 0);
  ASSERT_EQ(mech.AddDisplacementBC(right, 7u, zero), 0);
  ASSERT_EQ(mech.Relax(), 0);
  PetscInt64 first;
  ASSERT_EQ(mech.Break(&first), 0);
  PetscInt   passes;
  PetscInt64 more;
  ASSERT_EQ(mech.RelaxAndBreak(&passes, &more), 0);
  ASSERT_EQ(mech.ComputeDamage(), 0);
  PetscReal dmax;
  ASSERT_EQ(VecMax(mech.Damage(), nullptr, &dmax), 0);
  PetscPrintf(PETSC_COMM_WORLD, "  avalanche (break mode %s): %lld of %lld pairs broke in the first pass, %lld more in %d further passes; max damage %.3f; residual %.2e of load\n", GetParam().name,
              (long long)first, (long long)mech.NumBondPairs(), (long long)more, (int)passes, (double)dmax, mech.ResidualNorm() / std::max(mech.LoadNorm(), 1e-300));
  EXPECT_GT(first, mech.NumBondPairs() / 2);
  EXPECT_LT(passes, opt.max_passes);
  EXPECT_TRUE(std::isfinite(mech.ResidualNorm()));
  EXPECT_LE(dmax, 1.0);
}

INSTANTIATE_TEST_SUITE_P(MechHard, Avalanche,
                         ::testing::Values(BreakVariant{MECH_BREAK_PASSES, false, "passes"}, BreakVariant{MECH_BREAK_DURING, false, "during_separate"},
                                           BreakVariant{MECH_BREAK_DURING, true, "during_fused"}, BreakVariant{MECH_BREAK_DURING, true, "during_fused_stiffness_damped", 0.1}),
                         [](const ::testing::TestParamInfo<BreakVariant> &i) { return std::string(i.param.name); });

TEST(MechHard, ErrorsAreCollectiveAndClear)
{
  Domain d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 1.6, 1.6, 1.6, 0.2, 0, true, nullptr, &d), 0);
  Materials mat;
  PetscPushErrorHandler(PetscReturnErrorHandler, nullptr);
  {
    // NaN in the hygral input.
    MechOptions opt;
    Mechanics   mech;
    ASSERT_EQ(mech.Setup(d, mat, opt), 0);
    std::vector<double> s(d.n_owned, -1e-3);
    if (d.rank == d.size - 1 && d.n_owned) s[0] = NAN;
    EXPECT_EQ(mech.SetFreeStretch(s.data()), PETSC_ERR_FP);
    EXPECT_EQ(mech.SetHygralInput(s.data()), PETSC_ERR_FP);
  }
  {
    // SF = 0.3 (below the Gershgorin bound; the options reject it, a direct caller may not):
    // ADR blows up, Relax reports it and restores u.
    MechOptions opt;
    opt.sf     = 0.3;
    opt.max_it = 100000;
    Mechanics mech;
    ASSERT_EQ(mech.Setup(d, mat, opt), 0);
    ASSERT_EQ(mech.SetFreeStretch(-1e-3), 0);
    EXPECT_EQ(mech.Relax(), PETSC_ERR_FP);
    EXPECT_EQ(mech.Reason(), MECH_DIVERGED_NANORINF);
    double umax = 0;
    for (PetscInt i = 0; i < 4 * d.n_owned; ++i) umax = std::max(umax, std::fabs(mech.State()[i] * ((i % 4) != 3)));
    EXPECT_EQ(mechtest::GlobalMax(d.comm, umax), 0.0); // u restored (it was zero)
    PetscPrintf(PETSC_COMM_WORLD, "  SF 0.3: diverged (NaN/Inf) at iteration %d, u restored\n", (int)mech.Iterations());
  }
  {
    MechOptions opt;
    opt.max_it = 3;
    Mechanics mech;
    ASSERT_EQ(mech.Setup(d, mat, opt), 0);
    ASSERT_EQ(mech.SetFreeStretch(-1e-3), 0);
    EXPECT_EQ(mech.Relax(), PETSC_ERR_NOT_CONVERGED);
    EXPECT_EQ(mech.Reason(), MECH_DIVERGED_MAX_IT);
    opt.error_if_not_converged = PETSC_FALSE;
    Mechanics quiet;
    ASSERT_EQ(quiet.Setup(d, mat, opt), 0);
    ASSERT_EQ(quiet.SetFreeStretch(-1e-3), 0);
    EXPECT_EQ(quiet.Relax(), 0);
    EXPECT_EQ(quiet.Reason(), MECH_DIVERGED_MAX_IT);
  }
  {
    const char *bad[][2] = {{"-mech_sf", "1.0"}, {"-mech_rtol", "2"}, {"-mech_break_fraction", "0"}, {"-mech_max_it", "0"}, {"-mech_break_rtol", "1e-9"}, {"-mech_break_interval", "0"}};
    for (auto &kv : bad) {
      PetscOptionsSetValue(nullptr, kv[0], kv[1]);
      MechOptions opt;
      EXPECT_EQ(MechProcessOptions(PETSC_COMM_WORLD, &opt), PETSC_ERR_USER_INPUT) << kv[0];
      PetscOptionsClearValue(nullptr, kv[0]);
    }
  }
  PetscPopErrorHandler();
}
