/// The flow's Krylov solve with partition-independent bits (-flow_reproducible): the operator a
/// matrix-free product that sums each row in the Domain's bond order (the AIJ product sums the
/// diagonal block and then the off-diagonal block, whose split depends on the partition), and the
/// Krylov vectors' dot products and norms as pre-rounded fold sums (ReproSums), exact in any order.
/// With a pointwise preconditioner (Jacobi, the default) and PETSc's own vector updates
/// (pointwise), every Krylov iterate is then the same bits on any rank count. The preconditioner
/// still reads the AIJ matrix (Pmat). The vectors' operations are set through PETSc's private
/// vecimpl.h (VecSetOperation names only duplicate, view and load).
#include <petsc/private/vecimpl.h>

#include <cmath>
#include <vector>

#include "pdshrink/flow.h"

namespace pdshrink {

namespace {

/// Order-independent global sums by pre-rounding (Demmel and Nguyen's K-fold scheme): with M the
/// global max |t_i| and N the global count, fold k rounds every term to a multiple of a unit u_k
/// (q = (sigma_k + t) - sigma_k, sigma_k = 1.5 2^(w + e_k), 2^e_1 > M, w = ceil(log2 N) + 1) and passes
/// the remainder t - q (exact) to the next fold, e_(k+1) = e_k + w - 52. Each fold's partial sums
/// are multiples of u_k below sigma_k, so they are exact in any order, across ranks too (MPI_SUM):
/// the result (S_1 + S_2) + S_3 is the same bits on any partition. A double-double sum is not:
/// under the cancellation of Gram-Schmidt (dot products 1e-16 of the terms) its rounding depends
/// on the order. Three folds keep about 3 (52 - w) bits below M.
constexpr int kFolds = 3;

struct FoldSum {
  double unit_sigma[kFolds];
  double s[kFolds] = {0, 0, 0};
  FoldSum(double M, double N)
  {
    int e;
    std::frexp(M, &e); // M < 2^e
    const int w = (int)std::ceil(std::log2(N + 1)) + 1;
    // 1.5 x a power of two: sigma + t stays in sigma's binade for |t| <= 2^-w sigma, so q is a
    // multiple of its ulp.
    for (int k = 0; k < kFolds; ++k) unit_sigma[k] = std::ldexp(1.5, e + w - k * (52 - w));
  }
  void Add(double t)
  {
    for (int k = 0; k < kFolds; ++k) {
      const double q = (unit_sigma[k] + t) - unit_sigma[k];
      s[k] += q;
      t -= q;
    }
  }
};

/// term(i): the i-th local term. Two passes (max, folds) and two reductions. Collective.
template <class Term> PetscErrorCode ReproSums(MPI_Comm comm, PetscInt n, PetscInt N, int nv, const Term &term, double *out)
{
  PetscFunctionBeginUser;
  std::vector<double> mx(nv, 0.0), fs(kFolds * nv, 0.0);
  for (int k = 0; k < nv; ++k)
    for (PetscInt i = 0; i < n; ++i) {
      const double a = std::fabs(term(k, i));
      if (!(a <= mx[k])) mx[k] = a; // NaN propagates
    }
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, mx.data(), nv, MPI_DOUBLE, MPI_MAX, comm));
  for (int k = 0; k < nv; ++k) {
    if (!(mx[k] > 0) || !std::isfinite(mx[k])) continue; // 0, or inf/NaN (below)
    FoldSum f(mx[k], (double)N);
    for (PetscInt i = 0; i < n; ++i) f.Add(term(k, i));
    for (int j = 0; j < kFolds; ++j) fs[kFolds * k + j] = f.s[j];
  }
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, fs.data(), kFolds * nv, MPI_DOUBLE, MPI_SUM, comm)); // exact
  for (int k = 0; k < nv; ++k) out[k] = std::isfinite(mx[k]) ? (fs[kFolds * k] + fs[kFolds * k + 1]) + fs[kFolds * k + 2] : mx[k];
  PetscFunctionReturn(0);
}

PetscErrorCode ReproMDot(Vec x, PetscInt nv, const Vec y[], PetscScalar *z)
{
  const PetscScalar               *a;
  PetscInt                         n, N;
  std::vector<const PetscScalar *> b(nv);
  std::vector<double>              s(nv);
  PetscFunctionBeginUser;
  PetscCall(VecGetLocalSize(x, &n));
  PetscCall(VecGetSize(x, &N));
  PetscCall(VecGetArrayRead(x, &a));
  for (PetscInt k = 0; k < nv; ++k) PetscCall(VecGetArrayRead(y[k], &b[k]));
  PetscCall(ReproSums(PetscObjectComm((PetscObject)x), n, N, (int)nv, [&](int k, PetscInt i) { return PetscRealPart(a[i]) * PetscRealPart(b[k][i]); }, s.data()));
  for (PetscInt k = 0; k < nv; ++k) PetscCall(VecRestoreArrayRead(y[k], &b[k]));
  PetscCall(VecRestoreArrayRead(x, &a));
  for (PetscInt k = 0; k < nv; ++k) z[k] = s[k];
  PetscFunctionReturn(0);
}

PetscErrorCode ReproDot(Vec x, Vec y, PetscScalar *z) { return ReproMDot(x, 1, &y, z); }

PetscErrorCode ReproNorm(Vec x, NormType type, PetscReal *z)
{
  const PetscScalar *a;
  PetscInt           n, N;
  PetscFunctionBeginUser;
  PetscCall(VecGetLocalSize(x, &n));
  PetscCall(VecGetSize(x, &N));
  PetscCall(VecGetArrayRead(x, &a));
  const MPI_Comm comm = PetscObjectComm((PetscObject)x);
  double         s[2] = {0, 0};
  if (type == NORM_INFINITY) {
    double mx = 0;
    for (PetscInt i = 0; i < n; ++i) {
      const double v = std::fabs(PetscRealPart(a[i]));
      if (!(v <= mx)) mx = v; // NaN propagates
    }
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &mx, 1, MPI_DOUBLE, MPI_MAX, comm));
    *z = mx;
  } else {
    // k = 0: |a_i| (NORM_1), k = 1: a_i^2 (NORM_2)
    PetscCall(ReproSums(comm, n, N, 2, [&](int k, PetscInt i) { const double v = PetscRealPart(a[i]); return k ? v * v : std::fabs(v); }, s));
    if (type == NORM_1) *z = s[0];
    else if (type == NORM_1_AND_2) z[0] = s[0], z[1] = std::sqrt(s[1]);
    else *z = std::sqrt(s[1]); // NORM_2, NORM_FROBENIUS
  }
  PetscCall(VecRestoreArrayRead(x, &a));
  PetscFunctionReturn(0);
}

PetscErrorCode ReproMult(Mat A, Vec x, Vec y)
{
  Flow *flow;
  PetscFunctionBeginUser;
  PetscCall(MatShellGetContext(A, &flow));
  PetscCall(flow->FixedOrderMult(x, y));
  PetscFunctionReturn(0);
}

/// The shell's vectors are duplicates of the flow's x_ (right) and r_ (left), so that every Krylov
/// work vector carries the operations above: KSPSetUp outside a solve (a restart restoring the
/// preconditioner) takes its work vectors from here, a solve from x_.
PetscErrorCode ReproCreateVecs(Mat A, Vec *right, Vec *left)
{
  Flow *flow;
  PetscFunctionBeginUser;
  PetscCall(MatShellGetContext(A, &flow));
  if (right) PetscCall(VecDuplicate(flow->SolutionVec(), right));
  if (left) PetscCall(VecDuplicate(flow->ResidualVec(), left));
  PetscFunctionReturn(0);
}

} // namespace

PetscErrorCode Flow::SetupReproducible()
{
  PetscFunctionBeginUser;
  PetscCall(MatCreateShell(d_->comm, n_, n_, N_, N_, this, &Js_));
  PetscCall(MatShellSetOperation(Js_, MATOP_MULT, (void (*)(void))ReproMult));
  PetscCall(MatShellSetOperation(Js_, MATOP_CREATE_VECS, (void (*)(void))ReproCreateVecs));
  // The Krylov work vectors are duplicates of x_ (VECMPI, also on one rank: MatSetVecType in
  // CreateMatrix) and inherit its operations.
  for (Vec v : {x_, r_}) {
    v->ops->dot   = ReproDot;
    v->ops->tdot  = ReproDot;
    v->ops->mdot  = ReproMDot;
    v->ops->mtdot = ReproMDot;
    v->ops->norm  = ReproNorm;
  }
  xl_.assign(d_->n_owned + d_->n_ghost, 0.0);
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::FixedOrderMult(Vec x, Vec y)
{
  const PetscInt no = d_->n_owned;
  PetscFunctionBeginUser;
  {
    const PetscScalar *xa;
    PetscCall(VecGetArrayRead(x, &xa));
    for (PetscInt r = 0; r < n_; ++r) xl_[paste_[r]] = PetscRealPart(xa[r]);
    PetscCall(VecRestoreArrayRead(x, &xa));
  }
  PetscCall(UpdateGhosts(xl_));
  Mat             A = J_, B = nullptr;
  PetscBool       mpi;
  const PetscScalar *aa, *ba = nullptr;
  PetscCall(PetscObjectTypeCompare((PetscObject)J_, MATMPIAIJ, &mpi));
  if (mpi) PetscCall(MatMPIAIJGetSeqAIJ(J_, &A, &B, nullptr));
  PetscCall(MatSeqAIJGetArrayRead(A, &aa));
  if (B) PetscCall(MatSeqAIJGetArrayRead(B, &ba));
  PetscScalar *ya;
  PetscCall(VecGetArrayWrite(y, &ya));
  for (PetscInt r = 0; r < n_; ++r) {
    const int32_t      l  = paste_[r];
    const PetscScalar *ar = aa + a_start_[r], *br = ba ? ba + b_start_[r] : nullptr;
    double             s  = PetscRealPart(ar[diag_slot_[r]]) * xl_[l];
    // The row's flow bonds in the Domain's order (AssembleJacobian's loop).
    const Domain::BondRow row = d_->Row(l);
    for (int32_t e = 0, k = row_start_[r]; e < row.n; ++e) {
      const int32_t j = row.Partner(e);
      if (!d_->FlowFromPaste(j)) continue;
      const int32_t b = k++;
      if (fb_slot_[b] == kShellSlot) continue;
      s += PetscRealPart((j < no ? ar : br)[fb_slot_[b]]) * xl_[j];
    }
    ya[r] = s;
  }
  PetscCall(VecRestoreArrayWrite(y, &ya));
  if (B) PetscCall(MatSeqAIJRestoreArrayRead(B, &ba));
  PetscCall(MatSeqAIJRestoreArrayRead(A, &aa));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
