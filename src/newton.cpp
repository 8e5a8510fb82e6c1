#include "pdshrink/newton.h"

#include <algorithm>
#include <cmath>

#include "pdshrink/breaking.h"
#include "pdshrink/log.h"

namespace pdshrink {

namespace {
/// Bond stiffness block T0 = k/|xi|^3 xi xi^T of one bond (6 entries: xx, yy, zz, xy, xz, yz).
inline void BondBlock(const double *tab4, double k, double T[9])
{
  const double w = k * tab4[3] * tab4[3] * tab4[3];
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) T[3 * a + c] = w * tab4[a] * tab4[c];
}
/// Stencil entries with |xi| <= sqrt(3) dx (plus round-off): the 26 nearest lattice neighbours.
/// Krylov iterations of one Newton step of an ADR tail: a tail that needs more sits on a nearly
/// singular (cracked) stiffness, where the step is not trusted; the ADR then finishes alone.
constexpr PetscInt kTailKrylovMax = 300;
inline bool        NearEntry(const double *tab4, double dx) { return tab4[0] * tab4[0] + tab4[1] * tab4[1] + tab4[2] * tab4[2] <= 3.0 * dx * dx * (1 + 1e-9); }
} // namespace

NewtonSolver::~NewtonSolver()
{
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (finalized) return;
  MatDestroy(&A_);
  MatDestroy(&P_);
  KSPDestroy(&ksp_);
  VecDestroy(&b_);
  VecDestroy(&x_);
  VecDestroy(&vg_);
  MatNullSpaceDestroy(&ns_);
}

PetscErrorCode NewtonSolver::Setup(const BondOperator &op, const MechOptions &opt)
{
  PetscFunctionBeginUser;
  op_                = &op;
  opt_               = opt;
  rtol_              = opt.rtol;
  const Domain  &dom = op.Dom();
  const PetscInt n   = op.NumOwned();
  PetscCall(MatDestroy(&A_));
  PetscCall(MatDestroy(&P_));
  PetscCall(KSPDestroy(&ksp_));
  PetscCall(VecDestroy(&b_));
  PetscCall(VecDestroy(&x_));
  PetscCall(VecDestroy(&vg_));
  PetscCall(MatNullSpaceDestroy(&ns_));
  PetscCall(dom.CreateGhostVec(3, &vg_));
  u_step_.assign(3 * (size_t)n, 0.0);
  PetscCall(VecCreateMPI(op.Comm(), 3 * n, PETSC_DETERMINE, &b_));
  PetscCall(VecSetBlockSize(b_, 3));
  PetscCall(VecDuplicate(b_, &x_));
  PetscCall(MatCreateShell(op.Comm(), 3 * n, 3 * n, PETSC_DETERMINE, PETSC_DETERMINE, this, &A_));
  PetscCall(MatShellSetOperation(A_, MATOP_MULT, (void (*)(void))Mult));
  PetscCall(MatShellSetOperation(A_, MATOP_GET_DIAGONAL, (void (*)(void))Diagonal));
  PetscCall(MatSetOption(A_, MAT_SYMMETRIC, PETSC_TRUE));

  PetscCall(KSPCreate(op.Comm(), &ksp_));
  PetscCall(KSPSetOptionsPrefix(ksp_, "mech_newton_"));
  PetscCall(KSPSetType(ksp_, KSPCG));
  PetscCall(KSPSetNormType(ksp_, KSP_NORM_UNPRECONDITIONED));
  {
    PC pc;
    PetscCall(KSPGetPC(ksp_, &pc));
    PetscCall(PCSetType(pc, opt_.newton_pmat == MECH_PMAT_NONE ? PCJACOBI : PCGAMG));
  }
  PetscCall(KSPSetTolerances(ksp_, 1e-3, 0.0, 1e300, opt_.newton_ksp_max_it));
  PetscCall(KSPSetFromOptions(ksp_));
  need_build_      = true;
  broken_at_build_ = -1;
  matvecs_ = krylov_its_ = newton_steps_ = pc_builds_ = 0;
  stats_                                              = EquilibriumStats();
  if (opt_.newton_pmat == MECH_PMAT_NONE) PetscFunctionReturn(0);
  // P: blocks of 3, preallocated for every bond of the chosen pattern (broken ones stay as zeros).
  const int32_t        *start = op.Start();
  const uint8_t        *sten  = op.StencilIndex();
  std::vector<PetscInt> dnz(n, 1), onz(n, 0);
  for (PetscInt i = 0; i < n; ++i)
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      if (opt_.newton_pmat == MECH_PMAT_NEAR && !NearEntry(op.Table(sten[b]), dom.dx)) continue;
      (op.PartnerOf(i, b) < n ? dnz[i] : onz[i])++;
    }
  PetscCall(MatCreate(op.Comm(), &P_));
  PetscCall(MatSetSizes(P_, 3 * n, 3 * n, PETSC_DETERMINE, PETSC_DETERMINE));
  PetscCall(MatSetType(P_, MATAIJ));
  PetscCall(MatSetBlockSize(P_, 3));
  PetscCall(MatXAIJSetPreallocation(P_, 3, dnz.data(), onz.data(), nullptr, nullptr));
  PetscCall(MatSetOption(P_, MAT_SYMMETRIC, PETSC_TRUE));
  PetscCall(MatSetOption(P_, MAT_NEW_NONZERO_ALLOCATION_ERR, PETSC_TRUE));
  PetscFunctionReturn(0);
}

PetscErrorCode NewtonSolver::Diagonal(Mat A, Vec d)
{
  PetscFunctionBeginUser;
  NewtonSolver *s;
  PetscCall(MatShellGetContext(A, &s));
  const BondOperator &op    = *s->op_;
  const int32_t      *start = op.Start();
  const uint8_t      *sten  = op.StencilIndex();
  double             *da;
  PetscCall(VecGetArray(d, &da));
  for (PetscInt i = 0; i < op.NumOwned(); ++i) {
    double D[3] = {0, 0, 0};
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      const double *t = op.Table(sten[b]);
      const double  w = (double)op.K(i, b) * t[3] * t[3] * t[3];
      for (int a = 0; a < 3; ++a) D[a] += w * t[a] * t[a];
    }
    // Fixed dofs and dofs without stiffness: 1 (the identity rows of Apply, or an inert dof).
    for (int a = 0; a < 3; ++a) da[3 * i + a] = ((*s->fixed_)[3 * i + a] || !(D[a] > 0.0)) ? 1.0 : D[a];
  }
  PetscCall(VecRestoreArray(d, &da));
  PetscFunctionReturn(0);
}

PetscErrorCode NewtonSolver::Mult(Mat A, Vec x, Vec y)
{
  PetscFunctionBeginUser;
  NewtonSolver *s;
  PetscCall(MatShellGetContext(A, &s));
  const double *xa;
  double       *ya;
  PetscCall(VecGetArrayRead(x, &xa));
  PetscCall(VecGetArray(y, &ya));
  PetscCall(s->Apply(xa, ya, *s->fixed_));
  PetscCall(VecRestoreArrayRead(x, &xa));
  PetscCall(VecRestoreArray(y, &ya));
  PetscFunctionReturn(0);
}

PetscErrorCode NewtonSolver::Apply(const double *x, double *y, const std::vector<uint8_t> &fixed)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.mech_tangent, 0, 0, 0, 0));
  const BondOperator &op = *op_;
  const PetscInt      n  = op.NumOwned();
  Vec                 lf;
  double             *v;
  PetscCall(VecGetArray(vg_, &v));
  for (PetscInt k = 0; k < 3 * n; ++k) v[k] = fixed[k] ? 0.0 : x[k];
  PetscCall(VecRestoreArray(vg_, &v));
  PetscCall(VecGhostUpdateBegin(vg_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(vg_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostGetLocalForm(vg_, &lf));
  const double *vl;
  PetscCall(VecGetArrayRead(lf, &vl));
  const int32_t *start = op.Start();
  const uint8_t *sten  = op.StencilIndex();
  for (PetscInt i = 0; i < n; ++i) {
    const double vi0 = vl[3 * i], vi1 = vl[3 * i + 1], vi2 = vl[3 * i + 2];
    double       a0 = 0, a1 = 0, a2 = 0;
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      const double *t = op.Table(sten[b]);
      const int32_t j = op.PartnerOf(i, b);
      const double  d = t[0] * (vi0 - vl[3 * j]) + t[1] * (vi1 - vl[3 * j + 1]) + t[2] * (vi2 - vl[3 * j + 2]);
      const double  w = (double)op.K(i, b) * t[3] * t[3] * t[3] * d;
      a0 += w * t[0], a1 += w * t[1], a2 += w * t[2];
    }
    y[3 * i]     = fixed[3 * i] ? x[3 * i] : a0;
    y[3 * i + 1] = fixed[3 * i + 1] ? x[3 * i + 1] : a1;
    y[3 * i + 2] = fixed[3 * i + 2] ? x[3 * i + 2] : a2;
  }
  PetscCall(VecRestoreArrayRead(lf, &vl));
  PetscCall(VecGhostRestoreLocalForm(vg_, &lf));
  ++matvecs_;
  PetscCall(PetscLogEventEnd(g_log.mech_tangent, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode NewtonSolver::AssemblePmat(const std::vector<uint8_t> &fixed)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.mech_pc_build, 0, 0, 0, 0));
  const BondOperator &op  = *op_;
  const Domain       &dom = op.Dom();
  const PetscInt      n   = op.NumOwned();
  // The fixed flags of the ghosts (a coupling to a fixed dof is dropped, as in Apply).
  Vec     lf;
  double *v;
  PetscCall(VecGetArray(vg_, &v));
  for (PetscInt k = 0; k < 3 * n; ++k) v[k] = fixed[k] ? 1.0 : 0.0;
  PetscCall(VecRestoreArray(vg_, &v));
  PetscCall(VecGhostUpdateBegin(vg_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(vg_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostGetLocalForm(vg_, &lf));
  const double *fl;
  PetscCall(VecGetArrayRead(lf, &fl));
  const int32_t *start = op.Start();
  const uint8_t *sten  = op.StencilIndex();
  PetscCall(MatZeroEntries(P_));
  for (PetscInt i = 0; i < n; ++i) {
    const PetscInt gi   = dom.rstart + i;
    double         D[9] = {0};
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      const double *t = op.Table(sten[b]);
      const int32_t j = op.PartnerOf(i, b);
      double        T[9];
      BondBlock(t, (double)op.K(i, b), T);
      for (int e = 0; e < 9; ++e) D[e] += T[e];
      if (opt_.newton_pmat == MECH_PMAT_NEAR && !NearEntry(t, dom.dx)) continue;
      const PetscInt gj = j < n ? dom.rstart + j : dom.ghosts[j - n];
      double         O[9];
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c < 3; ++c) O[3 * a + c] = (fixed[3 * i + a] || fl[3 * j + c] != 0.0) ? 0.0 : -T[3 * a + c];
      PetscCall(MatSetValuesBlocked(P_, 1, &gi, 1, &gj, O, INSERT_VALUES));
    }
    // Fixed dofs and dofs without stiffness (every bond broken): identity rows and columns.
    for (int a = 0; a < 3; ++a) {
      const bool ident = fixed[3 * i + a] || !(D[4 * a] > 0.0);
      for (int c = 0; c < 3; ++c)
        if (ident || fixed[3 * i + c] || !(D[4 * c] > 0.0)) D[3 * a + c] = (a == c && ident) ? 1.0 : (a == c ? D[4 * a] : 0.0);
    }
    PetscCall(MatSetValuesBlocked(P_, 1, &gi, 1, &gi, D, INSERT_VALUES));
  }
  PetscCall(VecRestoreArrayRead(lf, &fl));
  PetscCall(VecGhostRestoreLocalForm(vg_, &lf));
  PetscCall(MatAssemblyBegin(P_, MAT_FINAL_ASSEMBLY));
  PetscCall(MatAssemblyEnd(P_, MAT_FINAL_ASSEMBLY));
  ++pc_builds_;
  PetscCall(PetscLogEventEnd(g_log.mech_pc_build, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode NewtonSolver::BuildNullSpace(const std::vector<uint8_t> &fixed, bool rigid)
{
  PetscFunctionBeginUser;
  // Rigid translations and linearised rotations on the free dofs of active points, orthonormal.
  const BondOperator &op = *op_;
  const double       *X  = op.Dom().x.data();
  const PetscInt      n  = op.NumOwned();
  Vec                 w[6];
  double              xbar[3] = {0, 0, 0}, cnt = 0;
  for (PetscInt i = 0; i < n; ++i)
    if (op.Active()[i]) {
      for (int a = 0; a < 3; ++a) xbar[a] += X[3 * i + a];
      cnt += 1;
    }
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, xbar, 3, MPI_DOUBLE, MPI_SUM, op.Comm()));
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &cnt, 1, MPI_DOUBLE, MPI_SUM, op.Comm()));
  for (int a = 0; a < 3; ++a) xbar[a] = cnt > 0 ? xbar[a] / cnt : 0.0;
  for (int m = 0; m < 6; ++m) {
    PetscCall(VecDuplicate(b_, &w[m]));
    double *p;
    PetscCall(VecGetArray(w[m], &p));
    for (PetscInt i = 0; i < n; ++i) {
      const double r[3] = {X[3 * i] - xbar[0], X[3 * i + 1] - xbar[1], X[3 * i + 2] - xbar[2]};
      double       e[3] = {0, 0, 0};
      if (m < 3) e[m] = 1;
      else {
        const int    q     = m - 3; // (e_q x r)
        const double eq[3] = {q == 0 ? 1.0 : 0.0, q == 1 ? 1.0 : 0.0, q == 2 ? 1.0 : 0.0};
        e[0] = eq[1] * r[2] - eq[2] * r[1], e[1] = eq[2] * r[0] - eq[0] * r[2], e[2] = eq[0] * r[1] - eq[1] * r[0];
      }
      for (int a = 0; a < 3; ++a) p[3 * i + a] = (op.Active()[i] && !fixed[3 * i + a]) ? e[a] : 0.0;
    }
    PetscCall(VecRestoreArray(w[m], &p));
    for (int q = 0; q < m; ++q) { // Gram-Schmidt (twice for orthogonality to round-off)
      for (int pass = 0; pass < 2; ++pass) {
        PetscScalar d;
        PetscCall(VecDot(w[m], w[q], &d));
        PetscCall(VecAXPY(w[m], -d, w[q]));
      }
    }
    PetscCall(VecNormalize(w[m], nullptr));
  }
  PetscCall(MatNullSpaceDestroy(&ns_));
  PetscCall(MatNullSpaceCreate(op.Comm(), PETSC_FALSE, 6, w, &ns_));
  if (P_) PetscCall(MatSetNearNullSpace(P_, ns_));
  PetscCall(MatSetNullSpace(A_, rigid ? ns_ : nullptr));
  PetscCall(MatSetTransposeNullSpace(A_, rigid ? ns_ : nullptr));
  for (int m = 0; m < 6; ++m) PetscCall(VecDestroy(&w[m]));
  PetscFunctionReturn(0);
}

PetscErrorCode NewtonSolver::Solve(BondOperator &op, const MechLoad &load, bool rigid)
{
  PetscFunctionBeginUser;
  const MPI_Comm comm = op.Comm();
  const PetscInt n    = op.NumOwned();
  const double   tol  = rtol_ * stats_.load;
  double        *u4   = op.State();
  fixed_              = &load.fixed;
  // Rebuild P when the fixed dofs changed or bonds broke since it was built (the latter only once
  // the Krylov iterations have grown past -mech_newton_rebuild x those after the last build).
  int changed = fixed_pmat_ != load.fixed;
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &changed, 1, MPI_INT, MPI_MAX, comm));
  if (changed) {
    fixed_pmat_ = load.fixed;
    need_build_ = true;
    PetscCall(BuildNullSpace(load.fixed, rigid));
  }
  // A step that raises the residual (a soft, nearly detached part of a cracked body makes K0
  // nearly singular there, and the modified Newton step is then far off) is undone: u goes back to
  // the step's start and the solve ends with MECH_DIVERGED_STEP.
  double r_prev = INFINITY;
  for (PetscInt step = 0;; ++step) {
    PetscCall(op.Evaluate(load.Body()));
    bool   bad;
    double red[2] = {FreeMaxNorm(op.Force(), load.fixed, &bad), (interrupt_ && interrupt_()) ? 1.0 : 0.0};
    if (bad) red[0] = INFINITY;
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, red, 2, MPI_DOUBLE, MPI_MAX, comm));
    stats_.residual = red[0];
    if (opt_.monitor) PetscCall(PetscPrintf(comm, "  %" PetscInt_FMT " Newton residual norm %14.12e (load %g)\n", step, red[0], stats_.load));
    PetscCheck(std::isfinite(red[0]) || std::isfinite(r_prev), comm, PETSC_ERR_FP, "Mechanics Newton diverged: non-finite force at step %" PetscInt_FMT " (load norm %g N/mm^3)", step, stats_.load);
    if (!(red[0] <= 2 * r_prev)) {
      for (PetscInt i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) u4[4 * i + a] = u_step_[3 * i + a];
      PetscCall(op.GhostUpdate());
      PetscCall(op.Evaluate(load.Body()));
      stats_.residual = r_prev;
      stats_.reason   = MECH_DIVERGED_STEP;
      break;
    }
    r_prev = red[0];
    if (red[0] <= tol) {
      stats_.reason = MECH_CONVERGED_RTOL;
      break;
    }
    if (red[1] > 0) {
      stats_.reason = MECH_INTERRUPTED;
      break;
    }
    if (step >= opt_.newton_max_it) {
      stats_.reason = MECH_DIVERGED_MAX_IT;
      break;
    }
    ++newton_steps_;
    if (need_build_) {
      if (P_) PetscCall(AssemblePmat(load.fixed));
      PetscCall(KSPSetOperators(ksp_, A_, P_ ? P_ : A_));
      PetscCall(KSPSetReusePreconditioner(ksp_, PETSC_FALSE));
      PetscInt64 nb = op.LocalBrokenBonds();
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &nb, 1, MPIU_INT64, MPI_SUM, comm)); // global, as the test below
      broken_at_build_ = nb;
    }
    // Right-hand side: F on the free dofs. The Krylov tolerance asks for the max norm the test
    // needs (the 2-norm's reduction standing in for the max norm's), at least the modified
    // Newton contraction -mech_newton_eta.
    double *bb;
    PetscCall(VecGetArray(b_, &bb));
    for (PetscInt k = 0; k < 3 * n; ++k) bb[k] = load.fixed[k] ? 0.0 : op.Force()[k];
    PetscCall(VecRestoreArray(b_, &bb));
    const double eta = std::min(0.1, std::max(opt_.newton_eta, 0.5 * tol / red[0]));
    PetscCall(KSPSetTolerances(ksp_, eta, 0.0, 1e300, tail_mode_ ? std::min<PetscInt>(opt_.newton_ksp_max_it, kTailKrylovMax) : opt_.newton_ksp_max_it));
    PetscCall(KSPSolve(ksp_, b_, x_));
    PetscCall(KSPSetReusePreconditioner(ksp_, PETSC_TRUE));
    KSPConvergedReason kr;
    PetscInt           its;
    PetscCall(KSPGetConvergedReason(ksp_, &kr));
    PetscCall(KSPGetIterationNumber(ksp_, &its));
    krylov_its_ += its;
    stats_.iterations += its;
    if (tail_mode_ && !(kr > 0)) { // the ADR goes on from here (a tail that needs more is not worth it)
      stats_.reason = MECH_DIVERGED_MAX_IT;
      break;
    }
    PetscCheck(kr > 0 || kr == KSP_DIVERGED_ITS, comm, PETSC_ERR_NOT_CONVERGED, "Mechanics Newton: the Krylov solve failed (%s after %" PetscInt_FMT " iterations)", KSPConvergedReasons[kr], its);
    if (need_build_) {
      its_after_build_ = its;
      need_build_      = false;
    } else if (its > opt_.newton_rebuild * std::max<PetscInt>(its_after_build_, 1)) {
      PetscInt64 nb = op.LocalBrokenBonds();
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &nb, 1, MPIU_INT64, MPI_SUM, comm));
      int stale = nb != broken_at_build_;
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &stale, 1, MPI_INT, MPI_MAX, comm));
      need_build_ = stale;
    }
    if (rigid) PetscCall(MatNullSpaceRemove(ns_, x_));
    const double *xa;
    for (PetscInt i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a) u_step_[3 * i + a] = u4[4 * i + a];
    PetscCall(VecGetArrayRead(x_, &xa));
    for (PetscInt i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a)
        if (!load.fixed[3 * i + a]) u4[4 * i + a] += xa[3 * i + a];
    PetscCall(VecRestoreArrayRead(x_, &xa));
    PetscCall(op.GhostUpdate());
  }
  PetscFunctionReturn(0);
}

PetscErrorCode NewtonSolver::SolveTail(BondOperator &op, const MechLoad &load, double load_norm, bool rigid)
{
  PetscFunctionBeginUser;
  PetscCheck(op_ == &op, PETSC_COMM_SELF, PETSC_ERR_ORDER, "NewtonSolver::Setup() must come before SolveTail() on this operator");
  stats_      = EquilibriumStats();
  stats_.load = load_norm;
  // A changed bond set makes the preconditioner stale: rebuild it (cheap without P).
  if (!P_) need_build_ = true;
  tail_mode_ = true;
  PetscCall(Solve(op, load, rigid));
  tail_mode_ = false;
  PetscFunctionReturn(0);
}

PetscErrorCode NewtonSolver::Equilibrate(BondOperator &op, const MechLoad &load, BondBreaking *breaking, PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscCheck(op_ == &op, PETSC_COMM_SELF, PETSC_ERR_ORDER, "NewtonSolver::Setup() must come before Equilibrate() on this operator");
  PetscCall(PetscLogEventBegin(g_log.mech_relax, 0, 0, 0, 0));
  const MPI_Comm      comm  = op.Comm();
  const PetscInt      n     = op.NumOwned();
  const bool          rigid = opt_.remove_rigid && !load.has_bc;
  double             *u4    = op.State();
  std::vector<double> u_save(3 * (size_t)n);
  for (size_t k = 0; k < u_save.size(); ++k) {
    if (load.fixed[k]) u4[4 * (k / 3) + k % 3] = load.Prescribed(k);
    u_save[k] = u4[4 * (k / 3) + k % 3];
  }
  bool zero = false;
  PetscCall(load.IsZero(op, &zero));
  stats_                   = EquilibriumStats();
  PetscInt64 total         = 0;
  passes_                  = 0;
  const PetscInt64 builds0 = pc_builds_, mv0 = matvecs_, sw0 = op.Sweeps();
  if (!zero) {
    PetscCall(ReferenceLoadNorm(op, load, u_save, &stats_.load));
    PetscCheck(std::isfinite(stats_.load), comm, PETSC_ERR_FP, "Mechanics::Relax: the load at u = 0 is not finite (NaN or Inf in the free stretch or body force)");
  }
  if (zero || stats_.load == 0) {
    PetscCall(SetReferenceState(op, load));
    PetscCall(op.Evaluate(load.Body()));
    stats_.reason = MECH_CONVERGED_ZERO_LOAD;
  } else {
    PetscCall(op.GhostUpdate());
    PetscInt64 nb = 0;
    for (PetscInt pass = 1; pass <= (breaking ? opt_.max_passes : 1); ++pass) {
      passes_ = pass;
      PetscCall(Solve(op, load, rigid));
      if (!breaking || stats_.reason != MECH_CONVERGED_RTOL) break;
      PetscCall(breaking->Break(op, &nb));
      total += nb;
      if (!nb) break;
    }
    if (breaking && nb && stats_.reason == MECH_CONVERGED_RTOL) {
      PetscCall(Solve(op, load, rigid));
      PetscCall(PetscPrintf(comm,
                            "WARNING: Mechanics Newton hit -mech_max_passes %" PetscInt_FMT " with %" PetscInt64_FMT " bond pairs broken in the last pass; the state is relaxed but not crack-stable\n",
                            opt_.max_passes, nb));
    }
  }
  PetscCall(PetscLogEventEnd(g_log.mech_relax, 0, 0, 0, 0));
  if (n_broken) *n_broken = total;
  const MechConvergedReason reason = stats_.reason;
  if (opt_.converged_reason)
    PetscCall(PetscPrintf(comm,
                          "Mechanics Newton %s due to %s Krylov iterations %" PetscInt_FMT " (residual %g, load %g N/mm^3); %" PetscInt_FMT " passes, %" PetscInt64_FMT
                          " pairs broken, %" PetscInt64_FMT " PC builds, %" PetscInt64_FMT " products + %" PetscInt64_FMT " sweeps\n",
                          reason > 0                   ? "converged"
                          : reason == MECH_INTERRUPTED ? "stopped"
                                                       : "diverged",
                          MechConvergedReasonName(reason), stats_.iterations, stats_.residual, stats_.load, passes_, total, pc_builds_ - builds0, matvecs_ - mv0, op.Sweeps() - sw0));
  PetscCheck(reason != MECH_DIVERGED_STEP, comm, PETSC_ERR_NOT_CONVERGED,
             "Mechanics Newton diverged: a step raised the residual from %g (load %g N/mm^3); the bond stiffness is nearly singular in a cracked part. Use -mech_solver adr", stats_.residual,
             stats_.load);
  PetscCheck(reason != MECH_DIVERGED_MAX_IT || !opt_.error_if_not_converged, comm, PETSC_ERR_NOT_CONVERGED,
             "Mechanics Newton did not converge in -mech_newton_max_it %" PetscInt_FMT " steps: residual %g > rtol %g x load %g N/mm^3", opt_.newton_max_it, stats_.residual, rtol_, stats_.load);
  PetscFunctionReturn(0);
}

} // namespace pdshrink
