// Breaking fused into the force sweep (-mech_break_fused, the default of break_mode during).
// At a given u, the fused sweep must break exactly the bonds that Mechanics::Break breaks (the
// same stretch test on the same bits with the portable kernel; the AVX-512 kernel forms r from
// rsqrt, so a bond within round-off of s0 may differ), and its force must be the force of the new
// bond set. The scene: a stiff spherical aggregate in a shrinking paste box, relaxed without
// breaking, so the bonds around the aggregate are over-stretched and the rest are not.
#include <cstring>

#include <gtest/gtest.h>

#include "mech_test_util.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

namespace {
PetscErrorCode SetupShrunk(const Domain &d, const Materials &mat, MechOptions opt, Mechanics *m)
{
  PetscFunctionBeginUser;
  PetscCall(m->Setup(d, mat, opt));
  const BondConstants bc = mat.Constants(d.delta, d.calibration);
  PetscCall(m->SetFreeStretch(-4.0 * bc.s0[BOND_PASTE], [](const double *, int phase) { return phase == PHASE_PASTE; }));
  PetscFunctionReturn(0);
}

struct Scene {
  mechtest::SpherePhase sph;
  Domain                d;
  Materials             mat;
};

PetscErrorCode BuildScene(Scene *s)
{
  PetscFunctionBeginUser;
  s->sph.c[0] = 1.2, s->sph.c[1] = s->sph.c[2] = 0.8, s->sph.a = 0.5;
  PetscCall(mechtest::BuildBox(PETSC_COMM_WORLD, 2.4, 1.6, 1.6, 0.2, 0, true, &s->sph, &s->d));
  PetscFunctionReturn(0);
}
} // namespace

class FusedBreak : public ::testing::TestWithParam<MechKernel> {};

TEST_P(FusedBreak, BreaksTheSameBondsAsBreak)
{
  Scene s;
  ASSERT_EQ(BuildScene(&s), 0);
  MechOptions opt;
  opt.rtol   = 1e-8;
  opt.kernel = GetParam();
  Mechanics a, b;
  ASSERT_EQ(SetupShrunk(s.d, s.mat, opt, &a), 0);
  ASSERT_EQ(SetupShrunk(s.d, s.mat, opt, &b), 0);
  ASSERT_EQ(a.Relax(), 0);
  ASSERT_EQ(b.Relax(), 0);
  PetscInt64 na = 0, nb = 0;
  ASSERT_EQ(a.Break(&na), 0);
  ASSERT_EQ(a.EvaluateForce(), 0);
  ASSERT_EQ(b.EvaluateForceAndBreak(&nb), 0);
  // Force of the new bond set, and damage.
  double loc[2] = {0, 0};
  for (size_t k = 0; k < a.Force().size(); ++k) loc[0] = std::max(loc[0], std::fabs(a.Force()[k] - b.Force()[k])), loc[1] = std::max(loc[1], std::fabs(a.Force()[k]));
  double glob[2];
  MPI_Allreduce(loc, glob, 2, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
  ASSERT_EQ(a.ComputeDamage(), 0);
  ASSERT_EQ(b.ComputeDamage(), 0);
  Vec diff;
  ASSERT_EQ(VecDuplicate(a.Damage(), &diff), 0);
  ASSERT_EQ(VecWAXPY(diff, -1.0, a.Damage(), b.Damage()), 0);
  PetscReal ddmg;
  ASSERT_EQ(VecNorm(diff, NORM_INFINITY, &ddmg), 0);
  ASSERT_EQ(VecDestroy(&diff), 0);
  PetscPrintf(PETSC_COMM_WORLD, "  kernel %s: Break %lld pairs, fused sweep %lld pairs of %lld; max |F_break - F_fused| = %.3e of max |F|; max damage difference %.3e\n", MechKernels[GetParam()],
              (long long)na, (long long)nb, (long long)a.NumBondPairs(), glob[0] / glob[1], (double)ddmg);
  EXPECT_GT(na, 0);
  EXPECT_LT(na, a.NumBondPairs() / 2); // the test scene breaks some, not all
  if (GetParam() == MECH_KERNEL_BOTH_ENDS_PORTABLE) {
    EXPECT_EQ(na, nb);
    EXPECT_EQ(glob[0], 0.0); // bitwise: the same arithmetic, the same bonds
    EXPECT_EQ(ddmg, 0.0);
  } else {
    EXPECT_LE(std::llabs((long long)(na - nb)), std::max(1LL, (long long)na / 1000));
    EXPECT_LE(glob[0], 1e-12 * glob[1]);
  }
  // A second fused sweep at the same u breaks none and leaves F unchanged.
  const std::vector<double> f1    = b.Force();
  PetscInt64                again = -1;
  ASSERT_EQ(b.EvaluateForceAndBreak(&again), 0);
  EXPECT_EQ(again, 0);
  double d2 = 0;
  for (size_t k = 0; k < f1.size(); ++k) d2 = std::max(d2, std::fabs(f1[k] - b.Force()[k]));
  EXPECT_EQ(mechtest::GlobalMax(PETSC_COMM_WORLD, d2), 0.0);
}

// One ADR run that breaks as it goes, with the test fused into the sweep and as a separate check:
// the two take different iterates, so they agree to the scatter of breaking on an unconverged
// iterate, not bitwise. Both converge, and end crack-stable (a further Break finds nothing).
TEST(FusedBreak, RelaxAndBreakAgreesWithSeparateCheck)
{
  Scene s;
  ASSERT_EQ(BuildScene(&s), 0);
  PetscInt64 pairs[2], sweeps[2];
  double     energy[2];
  for (int v = 0; v < 2; ++v) {
    MechOptions opt;
    opt.rtol           = 1e-6;
    opt.break_mode     = MECH_BREAK_DURING;
    opt.break_fused    = v ? PETSC_TRUE : PETSC_FALSE;
    opt.break_interval = v ? 1 : 10;
    Mechanics m;
    ASSERT_EQ(SetupShrunk(s.d, s.mat, opt, &m), 0);
    PetscInt   passes;
    PetscInt64 nb;
    ASSERT_EQ(m.RelaxAndBreak(&passes, &nb), 0);
    EXPECT_EQ(m.Reason(), MECH_CONVERGED_RTOL);
    PetscInt64 extra = -1;
    ASSERT_EQ(m.Break(&extra), 0);
    EXPECT_EQ(extra, 0);
    double wg, w0;
    ASSERT_EQ(m.BrokenBondEnergy(&wg, &w0), 0);
    pairs[v] = m.NumBrokenPairs(), sweeps[v] = m.ForceSweeps(), energy[v] = wg;
    PetscPrintf(PETSC_COMM_WORLD, "  during, %s check (interval %d): %lld pairs broken, broken-bond energy %.6e N mm, %lld force sweeps\n", v ? "fused" : "separate", (int)opt.break_interval,
                (long long)pairs[v], wg, (long long)sweeps[v]);
  }
  EXPECT_GT(pairs[0], 0);
  EXPECT_NEAR((double)pairs[1] / (double)pairs[0], 1.0, 0.05);
  EXPECT_NEAR(energy[1] / energy[0], 1.0, 0.05);
}

INSTANTIATE_TEST_SUITE_P(MechBreak, FusedBreak, ::testing::Values(MECH_KERNEL_BOTH_ENDS, MECH_KERNEL_BOTH_ENDS_PORTABLE),
                         [](const ::testing::TestParamInfo<MechKernel> &i) { return std::string(MechKernels[i.param]); });

// Point groups (-mech_point_groups, both_ends built with AVX-512 or AVX2 + FMA): rows padded to the
// full stencil (k = 0 where a bond is absent), swept 8 points at a time with contiguous loads from a
// lattice-ordered copy of the state. Every directed bond must be in a group. With AVX-512 the forces
// must be bitwise those of the row kernel, which sums a surface row in the same padded order
// (stencil octets): at the same u, with and without the fused breaking test (which must break the
// same bonds), and along a whole ADR relaxation. With AVX2 the rows run the portable kernel, whose
// sums differ by round-off (FMA, order): forces within 1e-12 of the load (test_mech_kernels' bound
// against the portable kernel), the same broken pairs up to bonds within round-off of s0 (0.1 %),
// and ADR iterates that differ by the propagated round-off only (1e-9 of max |u|, 1e4 times the
// force round-off, far below the rtol 1e-6 of the relaxation), in about the same iterations.
TEST(PointGroups, TheRowKernelForces)
{
  mechtest::SpherePhase sph;
  sph.c[0] = 2.0, sph.c[1] = sph.c[2] = 1.0, sph.a = 0.5;
  Domain d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 4.0, 2.0, 2.0, 0.2, 0, true, &sph, &d), 0);
  Materials   mat;
  Mechanics   m[2];
  MechOptions opt;
  for (int v = 0; v < 2; ++v) {
    opt.point_groups = v ? PETSC_TRUE : PETSC_FALSE;
    ASSERT_EQ(SetupShrunk(d, mat, opt, &m[v]), 0);
  }
  PetscInt64 l[3] = {m[1].LocalGroupedBonds(), m[1].LocalDirectedBonds(), m[1].LocalGroupSlots()}, g[3] = {0, 0, 0};
  MPI_Allreduce(l, g, 3, MPIU_INT64, MPI_SUM, PETSC_COMM_WORLD);
  if (g[0] == 0) GTEST_SKIP() << "no point-group kernel in this build (needs AVX-512, or AVX2 and FMA)";
  const bool bitwise = m[1].SweepUsesAvx512();
  PetscPrintf(PETSC_COMM_WORLD, "  sweeps: %s (groups) against %s (rows)\n", m[1].SweepKind(), m[0].SweepKind());
  PetscPrintf(PETSC_COMM_WORLD, "  point groups hold %lld of %lld directed bonds in %lld lane slots\n", (long long)g[0], (long long)g[1], (long long)g[2]);
  EXPECT_EQ(g[0], g[1]) << "every bond in a group";
  EXPECT_EQ(m[0].LocalGroupedBonds(), 0);
  // The scale of the bond-force sums: max |F| at u = 0 (the hygral load).
  ASSERT_EQ(m[0].EvaluateForce(), 0);
  double load = 0;
  for (PetscInt k = 0; k < 3 * d.n_owned; ++k) load = std::max(load, std::fabs(m[0].Force()[k]));
  load = mechtest::GlobalMax(PETSC_COMM_WORLD, load);
  // Relaxed separately: the same iterates.
  for (int v = 0; v < 2; ++v) ASSERT_EQ(m[v].Relax(), 0);
  if (bitwise) EXPECT_EQ(m[0].Iterations(), m[1].Iterations());
  else EXPECT_NEAR((double)m[1].Iterations(), (double)m[0].Iterations(), 0.02 * (double)m[0].Iterations() + 2);
  double du = 0, umax = 0;
  for (PetscInt i = 0; i < d.n_owned; ++i)
    for (int a = 0; a < 3; ++a) du = std::max(du, std::fabs(m[0].State()[4 * i + a] - m[1].State()[4 * i + a])), umax = std::max(umax, std::fabs(m[0].State()[4 * i + a]));
  du = mechtest::GlobalMax(PETSC_COMM_WORLD, du), umax = mechtest::GlobalMax(PETSC_COMM_WORLD, umax);
  PetscPrintf(PETSC_COMM_WORLD, "  ADR: %lld (rows) and %lld (groups) iterations, max |du| %.3g of max |u| %.3g\n", (long long)m[0].Iterations(), (long long)m[1].Iterations(), du, umax);
  if (bitwise) EXPECT_EQ(du, 0.0) << "ADR iterates";
  else EXPECT_LE(du, 1e-9 * umax) << "ADR iterates";
  // The same u in both, then the forces and the fused test at this partly over-stretched state.
  std::vector<double> u3(3 * (size_t)d.n_owned);
  for (PetscInt i = 0; i < d.n_owned; ++i)
    for (int a = 0; a < 3; ++a) u3[3 * i + a] = m[0].State()[4 * i + a];
  ASSERT_EQ(m[1].SetDisplacement(u3.data()), 0);
  auto compare = [&](const char *what) {
    double dfull = 0, dall = 0;
    for (PetscInt i = 0; i < d.n_owned; ++i)
      for (int a = 0; a < 3; ++a) {
        const double e = std::fabs(m[0].Force()[3 * i + a] - m[1].Force()[3 * i + a]);
        dall           = std::max(dall, e);
        if (m[1].FullRow(i)) dfull = std::max(dfull, e);
      }
    dfull = mechtest::GlobalMax(PETSC_COMM_WORLD, dfull), dall = mechtest::GlobalMax(PETSC_COMM_WORLD, dall);
    PetscPrintf(PETSC_COMM_WORLD, "  %s: max |F_groups - F_rows| %.3g (full rows %.3g), load %.3g N/mm^3\n", what, dall, dfull, load);
    if (bitwise) {
      EXPECT_EQ(dfull, 0.0) << what << ": full rows";
      EXPECT_EQ(dall, 0.0) << what << ": surface rows";
    } else EXPECT_LE(dall, 1e-12 * load) << what;
  };
  PetscInt64 nb[2];
  for (int pass = 0; pass < 2; ++pass) {
    for (int v = 0; v < 2; ++v) ASSERT_EQ(pass ? m[v].EvaluateForceAndBreak(&nb[v]) : m[v].EvaluateForce(), 0);
    compare(pass ? "with the fused breaking test" : "force sweep");
  }
  PetscPrintf(PETSC_COMM_WORLD, "  fused test broke %lld (rows) and %lld (groups) pairs\n", (long long)nb[0], (long long)nb[1]);
  if (bitwise) EXPECT_EQ(nb[0], nb[1]);
  else EXPECT_LE(std::llabs((long long)(nb[0] - nb[1])), std::max(1LL, (long long)nb[0] / 1000));
  EXPECT_GT(nb[0], 0);
  EXPECT_LT(nb[0], g[1] / 4);
  // After breaking, the group copy of k is in step: the next sweep agrees too.
  for (int v = 0; v < 2; ++v) ASSERT_EQ(m[v].EvaluateForce(), 0);
  compare("after breaking");
}

// -mech_skip_empty_entries (AVX2 point groups): the sweep skips the stencil entries where none of
// the 4 points of a half group has an intact bond. Such an entry adds t y = +-0 to accumulators that
// start at +0, so skipping it must change no bit: the same ADR iterates, the same broken pairs and
// bitwise the same forces as the sweep over every entry, through a cracking relaxation that breaks
// enough bonds (over 1/200 of the group slots) for the entry lists to be rebuilt, after which the
// sweep must visit fewer entries than at the start.
TEST(PointGroups, SkippingEmptyEntriesChangesNoBit)
{
  Scene s;
  ASSERT_EQ(BuildScene(&s), 0);
  Mechanics   m[2];
  MechOptions opt;
  for (int v = 0; v < 2; ++v) {
    opt.skip_empty_entries = v ? PETSC_TRUE : PETSC_FALSE;
    ASSERT_EQ(SetupShrunk(s.d, s.mat, opt, &m[v]), 0);
  }
  auto global = [](PetscInt64 x) {
    MPI_Allreduce(MPI_IN_PLACE, &x, 1, MPIU_INT64, MPI_SUM, PETSC_COMM_WORLD);
    return x;
  };
  const PetscInt64 all = global(m[1].LocalHalfEntries()), swept0 = global(m[1].LocalSweptEntries());
  if (all == 0 || m[1].SweepUsesAvx512()) GTEST_SKIP() << "no AVX2 point-group kernel in this build (" << m[1].SweepKind() << ")";
  EXPECT_EQ(global(m[0].LocalSweptEntries()), all) << "without the option every entry is swept";
  EXPECT_LT(swept0, all) << "the surface rows' padding leaves entries empty";
  auto differing = [&] {
    PetscInt64 nd = 0;
    for (size_t k = 0; k < m[0].Force().size(); ++k) nd += std::memcmp(&m[0].Force()[k], &m[1].Force()[k], sizeof(double)) != 0;
    return global(nd);
  };
  for (int v = 0; v < 2; ++v) ASSERT_EQ(m[v].EvaluateForce(), 0);
  EXPECT_EQ(differing(), 0) << "force at u = 0";
  PetscInt   passes[2];
  PetscInt64 nb[2];
  for (int v = 0; v < 2; ++v) ASSERT_EQ(m[v].RelaxAndBreak(&passes[v], &nb[v]), 0);
  const PetscInt64 swept1 = global(m[1].LocalSweptEntries()), slots = global(m[1].LocalGroupSlots());
  PetscPrintf(PETSC_COMM_WORLD, "  %lld (all entries) and %lld (skipping) iterations, %lld and %lld pairs broken; entries swept %lld of %lld at the start, %lld after\n",
              (long long)m[0].Iterations(), (long long)m[1].Iterations(), (long long)nb[0], (long long)nb[1], (long long)swept0, (long long)all, (long long)swept1);
  EXPECT_EQ(m[0].Iterations(), m[1].Iterations());
  EXPECT_EQ(nb[0], nb[1]);
  ASSERT_GT(2 * nb[1] * 200, slots) << "the scene must break enough bonds for a rebuild of the lists";
  EXPECT_LT(swept1, swept0) << "the rebuilt lists drop the entries that breaking emptied";
  for (int v = 0; v < 2; ++v) ASSERT_EQ(m[v].EvaluateForce(), 0);
  EXPECT_EQ(differing(), 0) << "force after breaking";
  PetscInt64 nd = 0;
  for (PetscInt i = 0; i < s.d.n_owned; ++i)
    for (int a = 0; a < 3; ++a) nd += std::memcmp(&m[0].State()[4 * i + a], &m[1].State()[4 * i + a], sizeof(double)) != 0;
  EXPECT_EQ(global(nd), 0) << "displacement";
}
