// Free hygral shrinkage of a box under a uniform free stretch s*: the exact solution is the
// homogeneous contraction u = s* (x - xbar) with zero bond forces and dilatation 3 s* everywhere
// (surfaces, aggregates and ITZ included), for any beta, g and bond class. ADR from u = 0 must find
// it, with the same iteration count and the same field (bitwise) on 1, 2 and 3 ranks.
#include <gtest/gtest.h>

#include "mech_test_util.h"
#include "pdshrink/reference/free_shrinkage.h"
#include "pdshrink/materials.h"

using namespace pdshrink;
using mechtest::BuildBox;
using mechtest::SpherePhase;

namespace {

constexpr double kStar = -1e-3;

struct Case {
  const char *name;
  int         shell;
  bool        surface;
  bool        two_phase;
};
const Case kCases[] = {
  {"paste, 3 shell layers, surface correction", 3, true, false},
  {"paste + aggregate, no shell, surface correction", 0, true, true},
  {"paste + aggregate, no shell, no correction", 0, false, true},
};

SpherePhase Sphere()
{
  SpherePhase s;
  s.c[0] = 1.5, s.c[1] = 1.0, s.c[2] = 1.0, s.a = 0.65;
  return s;
}

} // namespace

TEST(MechHygral, ExactFieldHasZeroBondForceAndThetaThreeSstar)
{
  for (const Case &c : kCases) {
    SCOPED_TRACE(c.name);
    SpherePhase sph = Sphere();
    Domain      d;
    ASSERT_EQ(BuildBox(PETSC_COMM_WORLD, 3.0, 2.0, 2.0, 0.2, c.shell, c.surface, c.two_phase ? &sph : nullptr, &d), 0);
    Materials   mat;
    MechOptions opt;
    Mechanics   mech;
    ASSERT_EQ(mech.Setup(d, mat, opt), 0);
    ASSERT_EQ(mech.SetFreeStretch(kStar), 0);
    std::vector<double> u(3 * d.n_owned);
    const double        x0[3] = {1.3, 0.7, 1.1}; // any centre: a rigid translation changes nothing
    for (PetscInt i = 0; i < d.n_owned; ++i)
      for (int a = 0; a < 3; ++a) u[3 * i + a] = kStar * (d.x[3 * i + a] - x0[a]);
    ASSERT_EQ(mech.SetDisplacement(u.data()), 0);
    const BondConstants bc    = mat.Constants(d.delta, d.calibration);
    const double        scale = bc.c[BOND_PASTE] * std::fabs(kStar) * d.volume;
    double              fmax;
    ASSERT_EQ(mech.MaxBondForce(&fmax), 0);
    ASSERT_EQ(mech.EvaluateForce(), 0);
    double floc = 0;
    for (PetscInt i = 0; i < d.n_owned; ++i)
      if (d.phase[i] != PHASE_SHELL)
        for (int a = 0; a < 3; ++a) floc = std::max(floc, std::fabs(mech.Force()[3 * i + a]));
    const double fpoint = mechtest::GlobalMax(d.comm, floc);
    ASSERT_EQ(mech.ComputeDilatation(), 0);
    const PetscScalar *th;
    double             tloc = 0;
    ASSERT_EQ(VecGetArrayRead(mech.Dilatation(), &th), 0);
    for (PetscInt i = 0; i < d.n_owned; ++i)
      if (d.phase[i] != PHASE_SHELL) tloc = std::max(tloc, std::fabs(th[i] - 3 * kStar));
    ASSERT_EQ(VecRestoreArrayRead(mech.Dilatation(), &th), 0);
    const double terr = mechtest::GlobalMax(d.comm, tloc);
    PetscPrintf(PETSC_COMM_WORLD, "  [%s] max bond force %.3e c|s*|V, max point force %.3e c|s*|V, max |theta - 3s*| %.3e |s*|\n", c.name, fmax / scale, fpoint / scale, terr / std::fabs(kStar));
    EXPECT_LE(fmax, 1e-12 * scale);
    EXPECT_LE(fpoint, 1e-12 * scale * (double)d.stencil.entries.size());
    EXPECT_LE(terr, 1e-12 * std::fabs(kStar));
  }
}

namespace {
struct AdrResult {
  PetscInt            iterations = 0;
  PetscInt64          raised     = 0; // points whose fictitious mass the stiffness damping raised
  PetscInt64          remassed   = 0; // points -mech_adr_remass made lighter
  double              err        = 0; // max |u - u_exact| / max |u_exact|
  std::vector<double> u_natural;      // on rank 0 of the communicator
};

// The damaged point of MechHygral.DamagedPointAdrReachesExactField: the lattice point within half a
// cell of kDamaged (exactly one: the offset keeps it off the cell faces for either lattice offset).
const double kDamaged[3] = {1.53, 1.03, 1.03};
bool         IsDamaged(const double *x, double dx)
{
  for (int a = 0; a < 3; ++a)
    if (!(std::fabs(x[a] - kDamaged[a]) < 0.5 * dx)) return false;
  return true;
}

// damaged: the damaged point keeps only its 6 nearest bonds (along the axes) before the solve;
// remass: -mech_adr_remass.
PetscErrorCode SolveFromZero(MPI_Comm comm, const Case &c, double rtol, AdrResult *res, double beta = 0, MechAdrMass mass = MECH_ADR_MASS_SPEC, bool damaged = false, double remass = 0)
{
  PetscFunctionBeginUser;
  SpherePhase sph = Sphere();
  Domain      d;
  PetscCall(BuildBox(comm, 3.0, 2.0, 2.0, 0.2, c.shell, c.surface, c.two_phase ? &sph : nullptr, &d));
  Materials   mat;
  MechOptions opt;
  opt.rtol                  = rtol;
  opt.adr_stiffness_damping = beta;
  opt.adr_mass              = mass;
  opt.adr_remass            = remass;
  Mechanics mech;
  PetscCall(mech.Setup(d, mat, opt));
  if (damaged) {
    PetscInt64   cut = 0;
    const double dx  = d.dx;
    PetscCall(mech.BreakBondsIf(
      [dx](const double *xi, const double *xj) {
        const double r = std::sqrt((xi[0] - xj[0]) * (xi[0] - xj[0]) + (xi[1] - xj[1]) * (xi[1] - xj[1]) + (xi[2] - xj[2]) * (xi[2] - xj[2]));
        return (IsDamaged(xi, dx) || IsDamaged(xj, dx)) && r > 1.01 * dx;
      },
      &cut));
    PetscCheck(cut > 100, comm, PETSC_ERR_PLIB, "the damaged point lost only %lld bonds", (long long)cut);
  }
  PetscCall(mech.SetFreeStretch(kStar));
  PetscCall(mech.Relax());
  PetscCheck(mech.Reason() == MECH_CONVERGED_RTOL, comm, PETSC_ERR_NOT_CONVERGED, "ADR did not converge");
  res->iterations = mech.Iterations();
  res->raised     = mech.NumRaisedMass();
  res->remassed   = mech.NumRemassed();
  // Exact field about the centroid of the mechanical points (rigid modes removed).
  PetscCall(reference::ContractionError(d, mech, kStar, &res->err));
  const std::vector<double> u = mechtest::OwnedDisplacement(d, mech);
  PetscCall(mechtest::GatherNatural(d, u.data(), 3, &res->u_natural));
  PetscFunctionReturn(0);
}
} // namespace

TEST(MechHygral, AdrFromZeroReachesExactField)
{
  const double rtol = 1e-8;
  for (const Case &c : kCases) {
    SCOPED_TRACE(c.name);
    AdrResult r;
    ASSERT_EQ(SolveFromZero(PETSC_COMM_WORLD, c, rtol, &r), 0);
    PetscPrintf(PETSC_COMM_WORLD, "  [%s] ADR iterations %d, max |u - u_exact|/max |u_exact| = %.3e (rtol %.0e)\n", c.name, (int)r.iterations, r.err, rtol);
    EXPECT_LE(r.err, 10 * rtol);
  }
}

// Stiffness-proportional damping (-mech_adr_stiffness_damping beta) leaves the fixed point alone:
// the exact field within 10 rtol at beta 0.1. beta = 1 is the hard case: with the spec's lambda
// the bulk has rho(Lambda^-1 K) = 1.86 (SF 1.1, from the lattice's Fourier symbol), above the
// 4/(1 + 2 beta) = 1.33 the damped step needs, so it converges only because every point's lambda
// is raised to (1 + 2 beta) SF/2 lambda_max(D_i) (without the raise it diverges: checked by hand).
// At beta = 0.1 the spec's lambda already suffices in the bulk (raised only where the stencil is
// cut: fewer points than at beta = 1).
TEST(MechHygral, StiffnessDampedAdrReachesExactField)
{
  const double rtol = 1e-8;
  for (const Case &c : kCases) {
    SCOPED_TRACE(c.name);
    AdrResult r0, r1, r10;
    ASSERT_EQ(SolveFromZero(PETSC_COMM_WORLD, c, rtol, &r0), 0);
    ASSERT_EQ(SolveFromZero(PETSC_COMM_WORLD, c, rtol, &r1, 0.1), 0);
    ASSERT_EQ(SolveFromZero(PETSC_COMM_WORLD, c, rtol, &r10, 1.0), 0);
    PetscPrintf(PETSC_COMM_WORLD, "  [%s] ADR iterations %d / %d / %d, error %.3e / %.3e / %.3e at beta 0 / 0.1 / 1; masses raised %lld / %lld\n", c.name, (int)r0.iterations, (int)r1.iterations,
                (int)r10.iterations, r0.err, r1.err, r10.err, (long long)r1.raised, (long long)r10.raised);
    EXPECT_LE(r1.err, 10 * rtol);
    // beta = 1 damps the fast modes hard, so the residual left at the stop sits in the slowest
    // modes, whose displacement per unit residual is the largest: twice the bound (measured 1.01e-7).
    EXPECT_LE(r10.err, 20 * rtol);
    EXPECT_EQ(r0.raised, 0);
    EXPECT_LT(r1.raised, r10.raised);
  }
}

// The mass of the stability bound (-mech_adr_mass bound) has the same fixed point: the exact field
// within 10 rtol at beta 0 and 0.1 (the bound keeps rho(Lambda^-1 K) <= 4/((1 + 2 beta) SF), so the
// same argument as for the spec's mass holds). The iteration counts are printed, not asserted: on
// these small boxes the cut stencils of the surface, where the bound's mass exceeds the spec's,
// weigh as much as the bulk, where it is 2/3 of it (measured: 88 against 92, 98 against 82, 72
// against 64 iterations); the speed is measured by tools/bench_verify_grid.cpp and the paper scene.
TEST(MechHygral, BoundMassAdrReachesExactField)
{
  const double rtol = 1e-8;
  for (const Case &c : kCases) {
    SCOPED_TRACE(c.name);
    for (double beta : {0.0, 0.1}) {
      AdrResult spec, bound;
      ASSERT_EQ(SolveFromZero(PETSC_COMM_WORLD, c, rtol, &spec, beta), 0);
      ASSERT_EQ(SolveFromZero(PETSC_COMM_WORLD, c, rtol, &bound, beta, MECH_ADR_MASS_BOUND), 0);
      PetscPrintf(PETSC_COMM_WORLD, "  [%s] beta %.1f: ADR iterations %d (spec's mass) / %d (bound), error %.3e / %.3e\n", c.name, beta, (int)spec.iterations, (int)bound.iterations, spec.err,
                  bound.err);
      EXPECT_LE(bound.err, 10 * rtol);
    }
  }
}

// A point that lost most of its bonds (here 116 of 122: the 6 along the axes left) keeps the spec's
// mass over all of them, about 14 x the stability bound's over its 6 (SF/4 sum_j s_ij = 15 s_nn
// against SF/2 lambda_max(D) = SF/2 x 2 s_nn = 1.1 s_nn, s_nn of a nearest bond), as the
// paper runs' stalled points do (docs/NOTES_mech.md, "A lighter mass for a point that lost most of
// its bonds"). The free shrinkage's exact field has no bond force, so it is still the solution.
// -mech_adr_remass 0.5 gives that point the stability bound's mass over its intact bonds once the
// rest has converged: it must keep the exact field and the step stable; with a threshold below its
// 6/122 = 4.9 % intact it must not act (the ADR's iteration, bitwise). rtol 1e-10, so that the solve
// is long enough for the check every 100 iterations to find the point. The error bound is 30 rtol,
// not the intact box's 10: at the damaged point the displacement per unit residual is its
// compliance 1/(2 s_nn), about 9 x a bulk point's 3/sum_j s_ij = 1/(18 s_nn) (measured 0.9-1.2e-9). The
// iteration counts are printed, not asserted: in this small box the point is not the slowest mode
// (the speed is measured on the paper file's last equilibrium, results/remass_s29).
TEST(MechHygral, DamagedPointAdrReachesExactField)
{
  const double rtol = 1e-10;
  const Case  &c    = kCases[0];
  for (double beta : {0.0, 0.1}) {
    AdrResult spec, light, off;
    ASSERT_EQ(SolveFromZero(PETSC_COMM_WORLD, c, rtol, &spec, beta, MECH_ADR_MASS_SPEC, true), 0);
    ASSERT_EQ(SolveFromZero(PETSC_COMM_WORLD, c, rtol, &light, beta, MECH_ADR_MASS_SPEC, true, 0.5), 0);
    ASSERT_EQ(SolveFromZero(PETSC_COMM_WORLD, c, rtol, &off, beta, MECH_ADR_MASS_SPEC, true, 0.04), 0);
    PetscPrintf(PETSC_COMM_WORLD, "  beta %.1f: ADR iterations %d (spec's mass) / %d (-mech_adr_remass 0.5, %lld points lighter) / %d (0.04), error %.3e / %.3e / %.3e\n", beta,
                (int)spec.iterations, (int)light.iterations, (long long)light.remassed, (int)off.iterations, spec.err, light.err, off.err);
    EXPECT_LE(spec.err, 30 * rtol);
    EXPECT_LE(light.err, 30 * rtol);
    EXPECT_GE(light.remassed, 1);
    EXPECT_EQ(off.remassed, 0);
    EXPECT_EQ(off.iterations, spec.iterations);
    EXPECT_EQ(off.u_natural, spec.u_natural);
  }
}

// Runs the same problem on sub-communicators of 1 .. size ranks inside one program and compares
// iteration counts and fields (natural order) with the 1-rank run.
TEST(MechHygral, IterationsAndFieldIndependentOfRankCount)
{
  PetscMPIInt rank, size;
  MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
  MPI_Comm_size(PETSC_COMM_WORLD, &size);
  const Case &c = kCases[1];
  AdrResult   ref;
  int         ok = 1;
  for (double beta : {0.0, 0.5}) // the spec's ADR and the stiffness-damped one
    for (int k = 1; k <= size; ++k) {
      MPI_Comm sub;
      MPI_Comm_split(PETSC_COMM_WORLD, rank < k ? 0 : MPI_UNDEFINED, rank, &sub);
      PetscInt its  = 0;
      double   diff = 0;
      if (sub != MPI_COMM_NULL) {
        AdrResult r;
        ASSERT_EQ(SolveFromZero(sub, c, 1e-6, &r, beta), 0);
        its = r.iterations;
        if (rank == 0) {
          if (k == 1) ref = r;
          double m = 0;
          for (size_t q = 0; q < r.u_natural.size(); ++q) {
            diff = std::max(diff, std::fabs(r.u_natural[q] - ref.u_natural[q]));
            m    = std::max(m, std::fabs(ref.u_natural[q]));
          }
          diff /= m;
        }
        MPI_Comm_free(&sub);
      }
      MPI_Bcast(&its, 1, MPIU_INT, 0, PETSC_COMM_WORLD);
      MPI_Bcast(&diff, 1, MPI_DOUBLE, 0, PETSC_COMM_WORLD);
      PetscInt ref_its = its;
      if (k == 1) MPI_Bcast(&ref_its, 1, MPIU_INT, 0, PETSC_COMM_WORLD);
      static PetscInt its1 = 0;
      if (k == 1) its1 = ref_its;
      PetscPrintf(PETSC_COMM_WORLD, "  beta %g, %d rank(s): %d ADR iterations, max |u - u(1 rank)|/max|u| = %.3e\n", beta, k, (int)its, diff);
      EXPECT_EQ(its, its1);
      EXPECT_LE(diff, 1e-12);
      if (its != its1 || diff > 1e-12) ok = 0;
    }
  EXPECT_TRUE(ok);
}
