/// The flow's Krylov solve with partition-independent bits (-flow_reproducible): the operator a
/// matrix-free product that sums each row in the Domain's bond order (the AIJ product sums the
/// diagonal block and then the off-diagonal block, whose split depends on the partition), and the
/// Krylov vectors' dot products and norms as pre-rounded fold sums (ReproSums), exact in any order.
/// With a pointwise preconditioner (Jacobi, the default) and PETSc's own vector updates
/// (pointwise), every Krylov iterate is then the same bits on any rank count. The preconditioner
/// reads the matrix diagonal only; then the Jacobian is kept in bond order without an AIJ matrix
/// (CreateBondMatrix, BondOrderRows) and the shell is the preconditioner's matrix too. Any other
/// preconditioner reads the AIJ matrix (Pmat). The vectors' operations are set through PETSc's private
/// vecimpl.h (VecSetOperation names only duplicate, view and load).
#include <petsc/private/vecimpl.h>

#include <algorithm>
#include <cmath>
#include <utility>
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
/// on the order. K folds keep about K (52 - w) bits below M: two, 66 bits at N = 143,730, so a dot
/// product 1e-16 of its largest term still comes to 1e-4 (a plain sum's error is about
/// sqrt(N) eps M, 6e-14 M). Three folds cost 1.25x in VecMDot (paper sphere at dx 0.3, 1 rank).
constexpr int kFolds = 2;

/// The fold units: sigma_k = 1.5 x a power of two, so sigma + t stays in sigma's binade for
/// |t| <= 2^-w sigma and q is a multiple of its ulp.
void FoldSigmas(double M, double N, double sigma[kFolds])
{
  int e;
  std::frexp(M, &e); // M < 2^e
  const int w = (int)std::ceil(std::log2(N + 1)) + 1;
  for (int k = 0; k < kFolds; ++k) sigma[k] = std::ldexp(1.5, e + w - k * (52 - w));
}

/// term(k, i): the i-th local term of sum k. Two passes (max, folds) in 8 independent lanes (the
/// fold sums are exact in any order, so lanes change nothing) and two reductions. Collective.
template <class Term> PetscErrorCode ReproSums(MPI_Comm comm, PetscInt n, PetscInt N, int nv, const Term &term, double *out)
{
  constexpr int L = 8;
  PetscFunctionBeginUser;
  // Scratch kept between calls (no allocation per Krylov iteration once the largest nv was seen).
  static thread_local std::vector<double> mx, fs;
  mx.assign(2 * nv, 0.0), fs.assign(kFolds * nv, 0.0);
  for (int k = 0; k < nv; ++k) {
    double m[L] = {0}, p[L] = {0}; // max |t| and a plain sum (it carries inf and NaN)
    PetscInt i = 0;
    for (; i + L <= n; i += L)
      for (int l = 0; l < L; ++l) {
        const double t = term(k, i + l), a = std::fabs(t);
        m[l]           = a > m[l] ? a : m[l];
        p[l] += t;
      }
    for (int l = 0; i < n; ++i, ++l) {
      const double t = term(k, i), a = std::fabs(t);
      m[l]           = a > m[l] ? a : m[l];
      p[l] += t;
    }
    double mm = 0, pp = 0;
    for (int l = 0; l < L; ++l) mm = std::max(mm, m[l]), pp += p[l];
    mx[2 * k] = mm, mx[2 * k + 1] = std::isfinite(pp) ? 0.0 : INFINITY; // a non-finite term: the sum is NaN (the Krylov solver stops, diverged)
  }
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, mx.data(), 2 * nv, MPI_DOUBLE, MPI_MAX, comm));
  for (int k = 0; k < nv; ++k) {
    if (!(mx[2 * k] > 0) || mx[2 * k + 1] != 0) continue; // all terms 0, or a non-finite one
    double sg[kFolds], acc[kFolds][L] = {{0}};
    FoldSigmas(mx[2 * k], (double)N, sg);
    PetscInt i = 0;
    for (; i + L <= n; i += L)
      for (int l = 0; l < L; ++l) {
        double t = term(k, i + l);
        for (int f = 0; f < kFolds; ++f) {
          const double q = (sg[f] + t) - sg[f];
          acc[f][l] += q;
          t -= q;
        }
      }
    for (int l = 0; i < n; ++i, ++l) {
      double t = term(k, i);
      for (int f = 0; f < kFolds; ++f) {
        const double q = (sg[f] + t) - sg[f];
        acc[f][l] += q;
        t -= q;
      }
    }
    for (int f = 0; f < kFolds; ++f)
      for (int l = 0; l < L; ++l) fs[kFolds * k + f] += acc[f][l]; // exact
  }
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, fs.data(), kFolds * nv, MPI_DOUBLE, MPI_SUM, comm)); // exact
  for (int k = 0; k < nv; ++k) {
    double r = fs[kFolds * k];
    for (int f = 1; f < kFolds; ++f) r += fs[kFolds * k + f]; // in fold order: the same bits on every rank
    out[k] = mx[2 * k + 1] != 0 ? NAN : r;
  }
  PetscFunctionReturn(0);
}

PetscErrorCode ReproMDot(Vec x, PetscInt nv, const Vec y[], PetscScalar *z)
{
  const PetscScalar                                     *a;
  PetscInt                                               n, N;
  static thread_local std::vector<const PetscScalar *> b; // scratch kept between calls
  static thread_local std::vector<double>              s;
  PetscFunctionBeginUser;
  b.resize(nv), s.resize(nv);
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
    // Only the sums the norm needs: s[0] = sum |a_i| (NORM_1), s[1] = sum a_i^2 (NORM_2).
    const bool one = type == NORM_1 || type == NORM_1_AND_2, two = type != NORM_1;
    const int  k0 = one ? 0 : 1, nk = (int)one + (int)two;
    PetscCall(ReproSums(comm, n, N, nk, [&](int k, PetscInt i) { const double v = PetscRealPart(a[i]); return k + k0 ? v * v : std::fabs(v); }, s + k0));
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

/// The AIJ arrays of the two blocks and their arguments (FixedOrderMult).
struct RowArrays {
  const PetscInt    *ia, *ja;
  const PetscScalar *aa, *xa;
  const PetscInt    *ib, *jb; // null on one rank
  const PetscScalar *ba, *xb;
};

/// The sum of a row's terms t[0 .. len) in four interleaved partial sums (place p into p mod 4): a
/// fixed order of the row's own entries whatever the partition, without one add's latency per
/// entry. t: room for len + 3 (zero padding).
inline double InterleavedSum(double *t, PetscInt len)
{
  for (PetscInt p = len; p < ((len + 3) & ~(PetscInt)3); ++p) t[p] = 0.0;
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  for (PetscInt p = 0; p < len; p += 4) s0 += t[p], s1 += t[p + 1], s2 += t[p + 2], s3 += t[p + 3];
  return (s0 + s1) + (s2 + s3);
}

/// y_r = the row's products summed in its bond order: each entry's product goes to its place, then
/// the interleaved sum. t: at least the longest row + 3.
template <class Place> void FixedOrderRows(PetscInt n, const RowArrays &m, const Place *pa, const Place *pb, double *t, PetscScalar *y)
{
  for (PetscInt r = 0; r < n; ++r) {
    const PetscInt a0 = m.ia[r], a1 = m.ia[r + 1];
    for (PetscInt k = a0; k < a1; ++k) t[pa[k]] = PetscRealPart(m.aa[k]) * PetscRealPart(m.xa[m.ja[k]]);
    PetscInt len = a1 - a0;
    if (m.ib) {
      const PetscInt b0 = m.ib[r], b1 = m.ib[r + 1];
      for (PetscInt k = b0; k < b1; ++k) t[pb[k]] = PetscRealPart(m.ba[k]) * PetscRealPart(m.xb[m.jb[k]]);
      len += b1 - b0;
    }
    y[r] = InterleavedSum(t, len);
  }
}

/// The same product from the bond-order Jacobian: row r's diagonal, then its matrix bonds in the
/// Domain's order, each against the Krylov vector's value at its partner's place in xx (owned
/// values, then gathered ghosts). The terms and their places are those of the AIJ form's, so the
/// bits are too.
void BondOrderRows(PetscInt n, const int32_t *row_start, const int32_t *col, const double *val, const double *diag, const double *xx, double *t, PetscScalar *y)
{
  for (PetscInt r = 0; r < n; ++r) {
    const int32_t m0 = row_start[r], len = row_start[r + 1] - m0 + 1;
    t[0]                                 = diag[r] * xx[r];
    for (int32_t p = 1; p < len; ++p) t[p] = val[m0 + p - 1] * xx[col[m0 + p - 1]];
    y[r] = InterleavedSum(t, len);
  }
}

PetscErrorCode ReproGetDiagonal(Mat A, Vec d)
{
  Flow *flow;
  PetscFunctionBeginUser;
  PetscCall(MatShellGetContext(A, &flow));
  PetscCall(flow->CopyDiagonal(d));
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
  PetscMPIInt size;
  PetscCallMPI(MPI_Comm_size(d_->comm, &size));
  if (bond_matrix_) {
    // The preconditioner's matrix is the shell too (its diagonal); the ghost partners' values are
    // gathered from the Krylov vector straight behind its owned copy in xx_.
    PetscCall(MatShellSetOperation(Js_, MATOP_GET_DIAGONAL, (void (*)(void))ReproGetDiagonal));
    if (size > 1) { // collective: every rank takes part, with or without ghosts
      IS is;
      PetscCall(ISCreateGeneral(PETSC_COMM_SELF, (PetscInt)xg_cols_.size(), xg_cols_.data(), PETSC_COPY_VALUES, &is));
      PetscCall(VecCreateSeqWithArray(PETSC_COMM_SELF, 1, (PetscInt)xg_cols_.size(), xx_.data() + n_, &xg_));
      PetscCall(VecScatterCreate(x_, is, xg_, nullptr, &xg_scatter_));
      PetscCall(ISDestroy(&is));
    }
    std::vector<PetscInt>().swap(xg_cols_);
    PetscFunctionReturn(0);
  }
  // The off-diagonal block's compressed columns (garray: global flow indices) gathered from the
  // Krylov vector into a sequential vector, as PETSc's own MPIAIJ product does.
  Mat             B = nullptr;
  const PetscInt *garray = nullptr;
  PetscBool       mpi;
  PetscCall(PetscObjectTypeCompare((PetscObject)J_, MATMPIAIJ, &mpi));
  if (mpi) {
    PetscInt ncol;
    IS       is;
    PetscCall(MatMPIAIJGetSeqAIJ(J_, nullptr, &B, &garray));
    PetscCall(MatGetSize(B, nullptr, &ncol));
    PetscCall(ISCreateGeneral(PETSC_COMM_SELF, ncol, garray, PETSC_COPY_VALUES, &is));
    PetscCall(VecCreateSeq(PETSC_COMM_SELF, ncol, &xg_));
    PetscCall(VecScatterCreate(x_, is, xg_, nullptr, &xg_scatter_));
    PetscCall(ISDestroy(&is));
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::MarkBondMatrixChanged() { return PetscObjectStateIncrease((PetscObject)Js_); }

PetscErrorCode Flow::CopyDiagonal(Vec d) const
{
  PetscScalar *a;
  PetscFunctionBeginUser;
  PetscCall(VecGetArrayWrite(d, &a));
  std::copy(diag_.begin(), diag_.end(), a);
  PetscCall(VecRestoreArrayWrite(d, &a));
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::FixedOrderMult(Vec x, Vec y)
{
  PetscFunctionBeginUser;
  if (bond_matrix_) {
    if (xg_scatter_) { // the same on every rank (more than one)
      PetscCall(VecScatterBegin(xg_scatter_, x, xg_, INSERT_VALUES, SCATTER_FORWARD));
      PetscCall(VecScatterEnd(xg_scatter_, x, xg_, INSERT_VALUES, SCATTER_FORWARD));
    }
    const PetscScalar *xa;
    PetscScalar       *ya;
    PetscCall(VecGetArrayRead(x, &xa));
    std::copy(xa, xa + n_, xx_.begin());
    PetscCall(VecRestoreArrayRead(x, &xa));
    PetscCall(VecGetArrayWrite(y, &ya));
    BondOrderRows(n_, mrow_start_.data(), mcol_.data(), mv_.data(), diag_.data(), xx_.data(), row_terms_.data(), ya);
    PetscCall(VecRestoreArrayWrite(y, &ya));
    PetscFunctionReturn(0);
  }
  Mat               A = J_, B = nullptr;
  PetscBool         mpi, done;
  const PetscScalar *xa, *aa, *ba = nullptr;
  const PetscInt    *ia, *ja, *ib = nullptr, *jb = nullptr;
  PetscInt           nr;
  PetscCall(PetscObjectTypeCompare((PetscObject)J_, MATMPIAIJ, &mpi)); // the same on every rank
  if (mpi) { // collective: every rank takes part, with or without off-diagonal columns
    PetscCall(VecScatterBegin(xg_scatter_, x, xg_, INSERT_VALUES, SCATTER_FORWARD));
    PetscCall(VecScatterEnd(xg_scatter_, x, xg_, INSERT_VALUES, SCATTER_FORWARD));
  }
  PetscCall(VecGetArrayRead(x, &xa));
  const PetscScalar *xga = nullptr;
  if (mpi) PetscCall(VecGetArrayRead(xg_, &xga));
  if (mpi) PetscCall(MatMPIAIJGetSeqAIJ(J_, &A, &B, nullptr));
  PetscCall(MatSeqAIJGetArrayRead(A, &aa));
  PetscCall(MatGetRowIJ(A, 0, PETSC_FALSE, PETSC_FALSE, &nr, &ia, &ja, &done));
  if (B) {
    PetscCall(MatSeqAIJGetArrayRead(B, &ba));
    PetscCall(MatGetRowIJ(B, 0, PETSC_FALSE, PETSC_FALSE, &nr, &ib, &jb, &done));
  }
  PetscScalar *ya;
  PetscCall(VecGetArrayWrite(y, &ya));
  const RowArrays arr{ia, ja, aa, xa, ib, jb, ba, xga};
  if (place16_.a.empty() && place16_.b.empty()) FixedOrderRows(n_, arr, place8_.a.data(), place8_.b.data(), row_terms_.data(), ya);
  else FixedOrderRows(n_, arr, place16_.a.data(), place16_.b.data(), row_terms_.data(), ya);
  PetscCall(VecRestoreArrayWrite(y, &ya));
  if (B) {
    PetscCall(MatRestoreRowIJ(B, 0, PETSC_FALSE, PETSC_FALSE, &nr, &ib, &jb, &done));
    PetscCall(MatSeqAIJRestoreArrayRead(B, &ba));
  }
  PetscCall(MatRestoreRowIJ(A, 0, PETSC_FALSE, PETSC_FALSE, &nr, &ia, &ja, &done));
  PetscCall(MatSeqAIJRestoreArrayRead(A, &aa));
  if (mpi) PetscCall(VecRestoreArrayRead(xg_, &xga));
  PetscCall(VecRestoreArrayRead(x, &xa));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
