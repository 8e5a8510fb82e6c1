#pragma once
/// METIS partition of the lattice into contiguous PETSc ownership ranges (options prefix -part_).
///
/// METIS k-way runs on the bond graph coarsened to blocks of b^3 lattice cells (vertex weight: the
/// stored rows of the block's points; edge weight: lattice bonds between two blocks),
/// balanced to 1 + ufactor/1000. The graph stays small for 1e7 points and no rank holds a global
/// per-point or per-bond array. Rank 0 partitions and broadcasts one owner per block. Each rank
/// numbers its points block by block (blocks in natural block order, points in natural order inside
/// a block), so the global PETSc index of any cell is computed locally in O(b^3) from O(n_blocks)
/// tables.
#include <cstdint>
#include <vector>

#include "pdshrink/lattice.h"

namespace pdshrink {

enum PartBalance { PART_BALANCE_LATTICE, PART_BALANCE_STORED };
extern const char *const PartBalances[];

struct PartitionOptions {
  PetscInt    block      = 2;                   // coarsening block edge [cells], [1, 16]
  PetscInt    seed       = 7;                   // METIS seed
  PetscBool   contiguous = PETSC_TRUE;          // ask METIS for connected parts
  PartBalance balance    = PART_BALANCE_STORED; // METIS vertex weights: lattice neighbours, or stored rows
  PetscInt    ufactor    = 3;                   // METIS imbalance tolerance 1 + ufactor/1000 [-], [1, 500] (METIS's own default is 30)
};

PetscErrorCode PartitionProcessOptions(MPI_Comm comm, PartitionOptions *opt);

/// Phase of a lattice cell, as a function the meso-structure provides (PASTE or AGGREGATE and a
/// particle id); shell cells are classified by the lattice itself.
struct PhaseFunction {
  virtual ~PhaseFunction()                        = default;
  virtual int ParticleAt(const double x[3]) const = 0; // particle id or -1
};

class Partition {
public:
  /// Collective. Builds the block graph on rank 0, runs METIS, broadcasts the owners.
  PetscErrorCode Build(MPI_Comm comm, const PartitionOptions &opt, const Lattice &lat, const Stencil &st);

  /// Global PETSc index of an active cell. Not collective.
  PetscInt    GlobalIndex(int i, int j, int k) const;
  PetscMPIInt Owner(int i, int j, int k) const { return block_owner_[BlockOf(i, j, k)]; }
  PetscInt    RankStart(PetscMPIInt r) const { return rank_start_[r]; }
  PetscInt    NumOwned() const { return n_owned_; }
  /// Owned blocks of this rank in numbering order.
  const std::vector<int64_t> &OwnedBlocks() const { return owned_blocks_; }
  /// Visit the cells of a block in numbering order: f(i, j, k, natural_id).
  template <class F> void ForEachInBlock(int64_t b, F &&f) const
  {
    const int bi = (int)(b % nbi_), bj = (int)((b / nbi_) % nbj_), bk = (int)(b / ((int64_t)nbi_ * nbj_));
    const int ilo = lat_->I0() + bi * bs_, jlo = lat_->J0() + bj * bs_, klo = lat_->K0() + bk * bs_;
    for (int k = klo; k < klo + bs_; ++k)
      for (int j = jlo; j < jlo + bs_; ++j)
        for (int i = ilo; i < ilo + bs_; ++i) {
          const int64_t id = lat_->NaturalId(i, j, k);
          if (id >= 0) f(i, j, k, id);
        }
  }
  int64_t BlockOf(int i, int j, int k) const { return ((int64_t)((k - lat_->K0()) / bs_) * nbj_ + (j - lat_->J0()) / bs_) * nbi_ + (i - lat_->I0()) / bs_; }
  int64_t NumBlocks() const { return (int64_t)nbi_ * nbj_ * nbk_; }
  /// METIS edge cut of the block graph (bonds between parts), rank 0's value broadcast.
  int64_t MetisEdgeCut() const { return metis_cut_; }

private:
  const Lattice        *lat_ = nullptr;
  int                   bs_ = 2, nbi_ = 0, nbj_ = 0, nbk_ = 0;
  std::vector<int32_t>  block_owner_;  // per block
  std::vector<int32_t>  block_offset_; // first local index of the block on its owner
  std::vector<PetscInt> rank_start_;   // size+1
  std::vector<int64_t>  owned_blocks_;
  PetscInt              n_owned_   = 0;
  int64_t               metis_cut_ = 0;
};

} // namespace pdshrink
