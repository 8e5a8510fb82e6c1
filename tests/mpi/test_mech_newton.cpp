// The Newton-Krylov mechanics (-mech_solver newton, newton.h) and the ADR's Krylov tail
// (-mech_adr_krylov_tail) against exact answers and against the ADR of record:
//   - K0 is the tangent of the force at u = 0, h = 0: (F(eps v) - F(0))/eps = -K0 v to O(eps);
//     K0 is symmetric and annihilates the rigid modes;
//   - free hygral shrinkage: the exact homogeneous contraction within 10 rtol (both
//     preconditioners: matrix-free Jacobi and GAMG on the near-neighbour matrix);
//   - a box pulled by prescribed end displacements with a free stretch in a sphere: the Newton and
//     ADR equilibria agree within the tolerance of the two solves;
//   - a cracking case (a shrinking paste box around a stiff aggregate): Newton's passes and the
//     ADR's passes break the same bond pairs (within 1 %) and give the same field (within 1e-3),
//     and the ADR with the Krylov tail gives the crack of the plain ADR (during) within 2 %.
#include <gtest/gtest.h>

#include "mech_test_util.h"
#include "pdshrink/reference/free_shrinkage.h"
#include "pdshrink/materials.h"

using namespace pdshrink;
using mechtest::BuildBox;
using mechtest::SpherePhase;

namespace {

constexpr double kStar = -1e-3;

SpherePhase Sphere()
{
  SpherePhase s;
  s.c[0] = 1.5, s.c[1] = 1.0, s.c[2] = 1.0, s.a = 0.65;
  return s;
}

double GlobalDot(MPI_Comm comm, const std::vector<double> &a, const std::vector<double> &b)
{
  double s = 0, g = 0;
  for (size_t k = 0; k < a.size(); ++k) s += a[k] * b[k];
  MPI_Allreduce(&s, &g, 1, MPI_DOUBLE, MPI_SUM, comm);
  return g;
}

/// max |a - b| / max |b| over all ranks.
double RelMaxDiff(MPI_Comm comm, const std::vector<double> &a, const std::vector<double> &b)
{
  double e = 0, m = 0;
  for (size_t k = 0; k < a.size(); ++k) e = std::max(e, std::fabs(a[k] - b[k])), m = std::max(m, std::fabs(b[k]));
  return mechtest::GlobalMax(comm, e) / mechtest::GlobalMax(comm, m);
}

} // namespace

TEST(MechNewton, TangentIsTheLinearisedForceSymmetricWithRigidNullSpace)
{
  SpherePhase sph = Sphere();
  Domain      d;
  ASSERT_EQ(BuildBox(PETSC_COMM_WORLD, 3.0, 2.0, 2.0, 0.2, 0, true, &sph, &d), 0);
  Materials   mat;
  MechOptions opt;
  opt.solver = MECH_SOLVER_NEWTON;
  Mechanics mech;
  ASSERT_EQ(mech.Setup(d, mat, opt), 0);
  NewtonSolver        &nw = const_cast<NewtonSolver &>(mech.Newton());
  const PetscInt       n  = d.n_owned;
  std::vector<uint8_t> fixed(3 * n, 0);
  for (PetscInt i = 0; i < n; ++i)
    if (d.phase[i] == PHASE_SHELL) fixed[3 * i] = fixed[3 * i + 1] = fixed[3 * i + 2] = 1;
  // Two smooth fields (no rigid part needed) and a rigid motion.
  std::vector<double> v(3 * n), w(3 * n), rig(3 * n), kv(3 * n), kw(3 * n), kr(3 * n);
  const double        om[3] = {0.3, -0.2, 0.5}, t[3] = {0.1, 0.2, -0.3};
  for (PetscInt i = 0; i < n; ++i) {
    const double *x = &d.x[3 * i];
    v[3 * i] = std::sin(x[0] + 0.3 * x[1]), v[3 * i + 1] = std::cos(0.7 * x[2]) * x[0], v[3 * i + 2] = x[1] * x[2] - x[0];
    w[3 * i] = x[1] * x[1], w[3 * i + 1] = std::sin(2 * x[2]), w[3 * i + 2] = std::cos(x[0] - x[1]);
    rig[3 * i]     = t[0] + om[1] * x[2] - om[2] * x[1];
    rig[3 * i + 1] = t[1] + om[2] * x[0] - om[0] * x[2];
    rig[3 * i + 2] = t[2] + om[0] * x[1] - om[1] * x[0];
    for (int a = 0; a < 3; ++a)
      if (fixed[3 * i + a]) v[3 * i + a] = w[3 * i + a] = rig[3 * i + a] = 0;
  }
  ASSERT_EQ(nw.Apply(v.data(), kv.data(), fixed), 0);
  ASSERT_EQ(nw.Apply(w.data(), kw.data(), fixed), 0);
  ASSERT_EQ(nw.Apply(rig.data(), kr.data(), fixed), 0);
  const double vkw = GlobalDot(d.comm, v, kw), wkv = GlobalDot(d.comm, w, kv), vkv = GlobalDot(d.comm, v, kv);
  // Symmetry: the same products summed in another order (round-off ~1e-15 relative).
  EXPECT_LE(std::fabs(vkw - wkv), 1e-12 * std::fabs(vkw));
  EXPECT_GT(vkv, 0.0);
  // Rigid modes: exactly in the null space up to round-off of the bond sums.
  double kvmax = 0, krmax = 0;
  for (PetscInt k = 0; k < 3 * n; ++k)
    if (!fixed[k]) kvmax = std::max(kvmax, std::fabs(kv[k])), krmax = std::max(krmax, std::fabs(kr[k]));
  kvmax = mechtest::GlobalMax(d.comm, kvmax), krmax = mechtest::GlobalMax(d.comm, krmax);
  EXPECT_LE(krmax, 1e-12 * kvmax);
  // Linearisation: F(eps v) = -eps K0 v + O(eps^2); with two eps the O(eps) error must halve.
  double err[2];
  for (int q = 0; q < 2; ++q) {
    const double        eps = q == 0 ? 1e-5 : 5e-6;
    std::vector<double> u(3 * n);
    for (PetscInt k = 0; k < 3 * n; ++k) u[k] = eps * v[k];
    ASSERT_EQ(mech.SetDisplacement(u.data()), 0);
    ASSERT_EQ(mech.EvaluateForce(), 0);
    double e = 0;
    for (PetscInt k = 0; k < 3 * n; ++k)
      if (!fixed[k]) e = std::max(e, std::fabs(mech.Force()[k] / eps + kv[k]));
    err[q] = mechtest::GlobalMax(d.comm, e) / kvmax;
  }
  PetscPrintf(PETSC_COMM_WORLD, "  symmetry |vKw - wKv|/|vKw| %.2e, rigid |K r|/|K v| %.2e, linearisation error %.3e / %.3e (eps 1e-5 / 5e-6)\n", std::fabs(vkw - wkv) / std::fabs(vkw), krmax / kvmax,
              err[0], err[1]);
  EXPECT_LE(err[0], 1e-3);                 // O(eps |v|/|xi|): |v| ~ 3, |xi| ~ 0.2 -> ~1e-4
  EXPECT_NEAR(err[1] / err[0], 0.5, 0.05); // first order in eps (round-off ~1e-16/eps is far below)
}

TEST(MechNewton, FreeShrinkageReachesExactField)
{
  const double rtol = 1e-8;
  for (MechPmat pm : {MECH_PMAT_NONE, MECH_PMAT_NEAR}) {
    for (int two_phase = 0; two_phase < 2; ++two_phase) {
      SpherePhase sph = Sphere();
      Domain      d;
      ASSERT_EQ(BuildBox(PETSC_COMM_WORLD, 3.0, 2.0, 2.0, 0.2, two_phase ? 0 : 3, true, two_phase ? &sph : nullptr, &d), 0);
      Materials   mat;
      MechOptions opt;
      opt.rtol        = rtol;
      opt.solver      = MECH_SOLVER_NEWTON;
      opt.newton_pmat = pm;
      Mechanics mech;
      ASSERT_EQ(mech.Setup(d, mat, opt), 0);
      ASSERT_EQ(mech.SetFreeStretch(kStar), 0);
      ASSERT_EQ(mech.Relax(), 0);
      EXPECT_EQ(mech.Reason(), MECH_CONVERGED_RTOL);
      double err;
      ASSERT_EQ(reference::ContractionError(d, mech, kStar, &err), 0);
      PetscPrintf(PETSC_COMM_WORLD, "  [%s, %s] Krylov iterations %d, products %lld, max |u - u_exact|/max |u_exact| = %.3e\n", pm == MECH_PMAT_NONE ? "jacobi" : "gamg",
                  two_phase ? "paste + aggregate" : "paste + shell", (int)mech.Iterations(), (long long)mech.Newton().MatVecs(), err);
      // The residual test is a max norm of the force at rtol x load; the displacement error of
      // the ADR test of the same problem is bounded by 10 rtol, and so is this one.
      EXPECT_LE(err, 10 * rtol);
    }
  }
}

namespace {
/// The 3 x 2 x 2 mm box at dx 0.2 with the sphere aggregate, no shell, surface correction.
PetscErrorCode SphereBox(MPI_Comm comm, Domain *d)
{
  SpherePhase sph = Sphere();
  return BuildBox(comm, 3.0, 2.0, 2.0, 0.2, 0, true, &sph, d);
}

/// Box 3 x 2 x 2 mm, sphere aggregate, ends x = 0 and x = 3 pulled apart by +-1e-3 mm, free stretch
/// kStar in the paste: returns the owned displacement.
PetscErrorCode PulledBox(MPI_Comm comm, MechSolverType solver, double rtol, std::vector<double> *u)
{
  PetscFunctionBeginUser;
  Domain d;
  PetscCall(SphereBox(comm, &d));
  Materials   mat;
  MechOptions opt;
  opt.rtol   = rtol;
  opt.solver = solver;
  Mechanics mech;
  PetscCall(mech.Setup(d, mat, opt));
  PetscCall(mech.SetFreeStretch(kStar, [](const double *, int phase) { return phase == PHASE_PASTE; }));
  MechRegion   lo, hi;
  const double dl[3] = {-1e-3, 0, 0}, dh[3] = {1e-3, 0, 0};
  lo.hi[0] = 0.15, hi.lo[0] = 2.85;
  PetscCall(mech.AddDisplacementBC(lo, 7, dl));
  PetscCall(mech.AddDisplacementBC(hi, 7, dh));
  PetscCall(mech.Relax());
  PetscCheck(mech.Reason() == MECH_CONVERGED_RTOL, comm, PETSC_ERR_NOT_CONVERGED, "not converged");
  *u = mechtest::OwnedDisplacement(d, mech);
  PetscFunctionReturn(0);
}
} // namespace

TEST(MechNewton, PrescribedDisplacementsMatchAdr)
{
  std::vector<double> ua, un;
  ASSERT_EQ(PulledBox(PETSC_COMM_WORLD, MECH_SOLVER_ADR, 1e-9, &ua), 0);
  ASSERT_EQ(PulledBox(PETSC_COMM_WORLD, MECH_SOLVER_NEWTON, 1e-9, &un), 0);
  const double diff = RelMaxDiff(PETSC_COMM_WORLD, un, ua);
  PetscPrintf(PETSC_COMM_WORLD, "  pulled box: max |u_newton - u_adr|/max |u_adr| = %.3e (both at rtol 1e-9)\n", diff);
  // Each solve is within ~10 rtol of the exact equilibrium (the free-shrinkage tests): 2e-8.
  EXPECT_LE(diff, 2e-8);
}

namespace {
struct CrackResult {
  PetscInt64          pairs = 0;
  PetscInt64          ops   = 0;
  std::vector<double> u;
};
/// A paste box shrinking by 4e-3 around a stiff aggregate: the ITZ and the paste crack.
PetscErrorCode CrackingBox(MPI_Comm comm, MechSolverType solver, MechBreakMode mode, double tail, CrackResult *res)
{
  PetscFunctionBeginUser;
  Domain d;
  PetscCall(SphereBox(comm, &d));
  Materials   mat;
  MechOptions opt;
  opt.rtol            = 1e-7;
  opt.solver          = solver;
  opt.break_mode      = mode;
  opt.adr_krylov_tail = tail;
  Mechanics mech;
  PetscCall(mech.Setup(d, mat, opt));
  PetscCall(mech.SetFreeStretch(-4e-3, [](const double *, int phase) { return phase == PHASE_PASTE; }));
  PetscInt passes;
  PetscCall(mech.RelaxAndBreak(&passes, &res->pairs));
  res->ops = mech.OperatorApplications();
  res->u   = mechtest::OwnedDisplacement(d, mech);
  PetscFunctionReturn(0);
}
} // namespace

TEST(MechNewton, BreakingAtEquilibriumMatchesAdrPasses)
{
  CrackResult a, n, dr, tl;
  ASSERT_EQ(CrackingBox(PETSC_COMM_WORLD, MECH_SOLVER_ADR, MECH_BREAK_PASSES, 0, &a), 0);
  ASSERT_EQ(CrackingBox(PETSC_COMM_WORLD, MECH_SOLVER_NEWTON, MECH_BREAK_PASSES, 0, &n), 0);
  ASSERT_EQ(CrackingBox(PETSC_COMM_WORLD, MECH_SOLVER_ADR, MECH_BREAK_DURING, 0, &dr), 0);
  ASSERT_EQ(CrackingBox(PETSC_COMM_WORLD, MECH_SOLVER_ADR, MECH_BREAK_DURING, 20, &tl), 0);
  const double du = RelMaxDiff(PETSC_COMM_WORLD, n.u, a.u), dt = RelMaxDiff(PETSC_COMM_WORLD, tl.u, dr.u);
  PetscPrintf(PETSC_COMM_WORLD,
              "  cracking box: pairs ADR passes %lld (%lld sweeps), Newton passes %lld (%lld applications), ADR during %lld (%lld), ADR during + Krylov tail %lld (%lld); |u_N - u_A|/|u_A| %.3e, "
              "|u_tail - u_during|/|u_during| %.3e\n",
              (long long)a.pairs, (long long)a.ops, (long long)n.pairs, (long long)n.ops, (long long)dr.pairs, (long long)dr.ops, (long long)tl.pairs, (long long)tl.ops, du, dt);
  ASSERT_GT(a.pairs, 100); // the case cracks
  // The same rule (break at equilibrium, all over-stretched at once) on states that agree to
  // ~1e-6: only near-ties can differ.
  EXPECT_LE(std::fabs((double)(n.pairs - a.pairs)), 0.01 * (double)a.pairs);
  EXPECT_LE(du, 1e-3);
  // The tail changes where the relaxation stands when bonds are checked after the cascade (at
  // equilibrium rather than on the ADR iterate): the crack within 2 %.
  EXPECT_LE(std::fabs((double)(tl.pairs - dr.pairs)), 0.02 * (double)dr.pairs);
}
