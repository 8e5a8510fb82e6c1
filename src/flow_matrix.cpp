/// The flow's Jacobian storage: an AIJ matrix preallocated exactly, whose values the assembly
/// writes in place through a slot per bond (docs/NOTES_memory.md).
#include <algorithm>
#include <cmath>
#include <utility>

#include "pdshrink/flow.h"

namespace pdshrink {

PetscErrorCode Flow::CreateMatrix()
{
  const Domain &d = *d_;
  PetscFunctionBeginUser;
  if (bond_matrix_) {
    PetscCall(CreateBondMatrix());
    PetscFunctionReturn(0);
  }
  // Row r of the diagonal block holds the diagonal and the owned paste partners, the off-diagonal
  // block the ghost paste partners; both in increasing global column (AIJ order), which fixes the
  // slot of every bond. The pattern is set once with zeros; later values go straight into the
  // AIJ arrays (AssembleJacobian), so no COO map or value buffer is kept.
  std::vector<PetscInt> dnnz(n_), onnz(n_);
  a_start_.assign(n_ + 1, 0), b_start_.assign(n_ + 1, 0), diag_slot_.assign(n_, 0), diag_.assign(n_, 0.0), pc_diag_.assign(n_, 0.0);
  PetscInt max_row = 1;
  for (PetscInt r = 0; r < n_; ++r) {
    dnnz[r] = 1, onnz[r] = 0;
    for (int32_t e = d.bond_start[paste_[r]], k = row_start_[r]; e < d.bond_start[paste_[r] + 1]; ++e) {
      const int32_t q = d.Partner(paste_[r], e);
      if (!d.FlowFromPaste(q)) continue;
      if (fb_slot_[k++] != kShellSlot) ++(q < d.n_owned ? dnnz[r] : onnz[r]);
    }
    PetscCheck(dnnz[r] < kShellSlot && onnz[r] < kShellSlot, PETSC_COMM_SELF, PETSC_ERR_SUP, "a flow row of %" PetscInt_FMT " entries: the flow stores a two-byte matrix slot per bond",
               dnnz[r] + onnz[r]);
    a_start_[r + 1] = a_start_[r] + (int32_t)dnnz[r];
    b_start_[r + 1] = b_start_[r] + (int32_t)onnz[r];
    max_row         = std::max(max_row, dnnz[r] + onnz[r]);
  }
  PetscCall(MatCreate(d.comm, &J_));
  PetscCall(MatSetSizes(J_, n_, n_, N_, N_));
  // -flow_reproducible: the matrix's vectors are VECMPI on one rank too, whose duplicates inherit the
  // reproducible operations (a VECSEQ duplicate does not).
  PetscCall(MatSetType(J_, MATAIJ));
  if (opt_.reproducible && opt_.scheme == FLOW_IMPLICIT) PetscCall(MatSetVecType(J_, VECMPI));
  PetscCall(MatSeqAIJSetPreallocation(J_, 0, dnnz.data()));
  PetscCall(MatMPIAIJSetPreallocation(J_, 0, dnnz.data(), 0, onnz.data()));
  PetscCall(MatSetOption(J_, MAT_NEW_NONZERO_ALLOCATION_ERR, PETSC_TRUE));
  // The flow column of each bond's partner: a ghost exchange of the flow numbering (Pg_ holds it).
  std::vector<PetscInt>                     cols(max_row);
  std::vector<PetscScalar>                  zeros(max_row, 0.0);
  std::vector<std::pair<PetscInt, int32_t>> ent(max_row); // (global column, bond or -1 for the diagonal)
  // -flow_reproducible: per matrix entry its place in the row's bond order (the diagonal first,
  // then the matrix bonds in the Domain's order), one byte each when every row has at most 256
  // entries, else two (a row has fewer than kShellSlot entries, above; FixedOrderMult).
  const bool repro = opt_.reproducible && opt_.scheme == FLOW_IMPLICIT;
  if (repro && max_row <= 256) place8_.a.assign(a_start_[n_], 0), place8_.b.assign(b_start_[n_], 0);
  else if (repro) place16_.a.assign(a_start_[n_], 0), place16_.b.assign(b_start_[n_], 0);
  if (repro) row_terms_.assign(max_row + 3, 0.0);
  std::vector<uint16_t> place(repro ? row_start_[n_] : 0); // per flow bond: its place in its row
  {
    Vec                lv;
    const PetscScalar *fi;
    PetscCall(VecGhostGetLocalForm(Pg_, &lv));
    PetscCall(VecGetArrayRead(lv, &fi));
    for (PetscInt r = 0; r < n_; ++r) {
      size_t na = 0;
      ent[na++] = {fstart_ + r, -1};
      if (repro) {
        int p = 0;
        for (int32_t b = row_start_[r]; b < row_start_[r + 1]; ++b)
          if (fb_slot_[b] != kShellSlot) place[b] = (uint16_t)++p;
      }
      size_t nb = 0;
      for (int pass = 0; pass < 2; ++pass) { // owned partners (diagonal block), then ghosts
        for (int32_t e = d.bond_start[paste_[r]], k = row_start_[r]; e < d.bond_start[paste_[r] + 1]; ++e) {
          const int32_t q = d.Partner(paste_[r], e);
          if (!d.FlowFromPaste(q)) continue;
          const int32_t b = k++;
          if (fb_slot_[b] != kShellSlot && (q < d.n_owned) == (pass == 0)) ent[na + nb++] = {(PetscInt)std::llround(PetscRealPart(fi[q])), b};
        }
        if (pass == 0) na += nb, nb = 0;
      }
      nb += na;
      std::sort(ent.begin(), ent.begin() + na);
      std::sort(ent.begin() + na, ent.begin() + nb);
      for (size_t k = 0; k < nb; ++k) {
        const size_t slot = k < na ? k : k - na;
        if (ent[k].second < 0) diag_slot_[r] = (uint16_t)slot;
        else fb_slot_[ent[k].second] = (uint16_t)slot;
        if (repro) {
          const uint16_t pl = ent[k].second < 0 ? 0 : place[ent[k].second];
          const size_t   at = k < na ? a_start_[r] + slot : b_start_[r] + slot;
          if (max_row <= 256) (k < na ? place8_.a : place8_.b)[at] = (uint8_t)pl;
          else (k < na ? place16_.a : place16_.b)[at] = pl;
        }
        cols[k] = ent[k].first;
      }
      const PetscInt row = fstart_ + r;
      PetscCall(MatSetValues(J_, 1, &row, (PetscInt)nb, cols.data(), zeros.data(), INSERT_VALUES));
    }
    PetscCall(VecRestoreArrayRead(lv, &fi));
    PetscCall(VecGhostRestoreLocalForm(Pg_, &lv));
  }
  PetscCall(MatAssemblyBegin(J_, MAT_FINAL_ASSEMBLY));
  PetscCall(MatAssemblyEnd(J_, MAT_FINAL_ASSEMBLY));
  // The slots assume the blocks' rows are stored back to back in the preallocated sizes: check.
  {
    Mat             A = J_, B = nullptr;
    const PetscInt *ia, *ja;
    PetscInt        nr;
    PetscBool       done, mpi;
    PetscCall(PetscObjectTypeCompare((PetscObject)J_, MATMPIAIJ, &mpi));
    if (mpi) PetscCall(MatMPIAIJGetSeqAIJ(J_, &A, &B, nullptr));
    bool ok = true;
    for (Mat M : {A, B}) {
      if (!M) continue;
      const std::vector<int32_t> &st = M == A ? a_start_ : b_start_;
      PetscCall(MatGetRowIJ(M, 0, PETSC_FALSE, PETSC_FALSE, &nr, &ia, &ja, &done));
      ok = ok && done && nr == n_;
      for (PetscInt r = 0; ok && r <= n_; ++r) ok = ia[r] == st[r];
      PetscCall(MatRestoreRowIJ(M, 0, PETSC_FALSE, PETSC_FALSE, &nr, &ia, &ja, &done));
    }
    PetscCheck(ok, PETSC_COMM_SELF, PETSC_ERR_PLIB, "the flow matrix rows are not stored as preallocated");
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::CreateBondMatrix()
{
  const Domain &d = *d_;
  PetscFunctionBeginUser;
  // Row r's terms in its bond order: the diagonal (place 0), then its paste partners in the
  // Domain's order, each read from the Krylov vector's owned values (the partner's flow row) or
  // from its gathered ghosts (after them, in the order first met). Shell bonds have no entry.
  diag_.assign(n_, 0.0), pc_diag_.assign(n_, 0.0);
  mrow_start_.assign(n_ + 1, 0);
  for (PetscInt r = 0; r < n_; ++r) {
    int32_t m = 0;
    for (int32_t e = d.bond_start[paste_[r]]; e < d.bond_start[paste_[r] + 1]; ++e) m += d.phase[d.Partner(paste_[r], e)] == PHASE_PASTE;
    mrow_start_[r + 1] = mrow_start_[r] + m;
  }
  mv_.assign(mrow_start_[n_], 0.0), mcol_.assign(mrow_start_[n_], -1);
  std::vector<int32_t> pos(d.n_owned + d.n_ghost, -1); // per Domain local point: its place in xx_
  for (PetscInt r = 0; r < n_; ++r) pos[paste_[r]] = (int32_t)r;
  xg_cols_.clear();
  PetscInt           max_row = 1;
  Vec                lv;
  const PetscScalar *fi; // the flow numbering of the local points (Pg_ holds it)
  PetscCall(VecGhostGetLocalForm(Pg_, &lv));
  PetscCall(VecGetArrayRead(lv, &fi));
  for (PetscInt r = 0; r < n_; ++r) {
    int32_t m = mrow_start_[r];
    for (int32_t e = d.bond_start[paste_[r]]; e < d.bond_start[paste_[r] + 1]; ++e) {
      const int32_t q = d.Partner(paste_[r], e);
      if (d.phase[q] != PHASE_PASTE) continue; // aggregate: no flow bond; shell: no matrix entry
      if (pos[q] < 0) {
        PetscCheck(q >= d.n_owned, PETSC_COMM_SELF, PETSC_ERR_PLIB, "an owned paste partner without a flow row");
        pos[q] = (int32_t)(n_ + (PetscInt)xg_cols_.size());
        xg_cols_.push_back((PetscInt)std::llround(PetscRealPart(fi[q])));
      }
      mcol_[m++] = pos[q];
    }
    max_row = std::max(max_row, (PetscInt)(1 + m - mrow_start_[r]));
  }
  PetscCall(VecRestoreArrayRead(lv, &fi));
  PetscCall(VecGhostRestoreLocalForm(Pg_, &lv));
  xx_.assign(n_ + xg_cols_.size(), 0.0);
  row_terms_.assign(max_row + 3, 0.0);
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::GetMatrixArrays(PetscScalar **a, PetscScalar **b)
{
  Mat       A = J_, B = nullptr;
  PetscBool mpi;
  PetscFunctionBeginUser;
  PetscCall(PetscObjectTypeCompare((PetscObject)J_, MATMPIAIJ, &mpi));
  if (mpi) PetscCall(MatMPIAIJGetSeqAIJ(J_, &A, &B, nullptr));
  PetscCall(MatSeqAIJGetArrayWrite(A, a));
  *b = nullptr;
  if (B) PetscCall(MatSeqAIJGetArrayWrite(B, b));
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::RestoreMatrixArrays(PetscScalar **a, PetscScalar **b)
{
  Mat       A = J_, B = nullptr;
  PetscBool mpi;
  PetscFunctionBeginUser;
  PetscCall(PetscObjectTypeCompare((PetscObject)J_, MATMPIAIJ, &mpi));
  if (mpi) PetscCall(MatMPIAIJGetSeqAIJ(J_, &A, &B, nullptr));
  PetscCall(MatSeqAIJRestoreArrayWrite(A, a));
  if (B) PetscCall(MatSeqAIJRestoreArrayWrite(B, b));
  // The blocks changed under the parallel matrix: an assembly (no stash, same pattern) moves its
  // state so the KSP sees new values. Collective, as every caller is.
  if (mpi) {
    PetscCall(MatAssemblyBegin(J_, MAT_FINAL_ASSEMBLY));
    PetscCall(MatAssemblyEnd(J_, MAT_FINAL_ASSEMBLY));
  }
  PetscFunctionReturn(0);
}

} // namespace pdshrink
