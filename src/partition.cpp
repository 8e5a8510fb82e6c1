#include "pdshrink/partition.h"

#include <metis.h>

#include <algorithm>

#include "pdshrink/config.h"
#include "pdshrink/log.h"

namespace pdshrink {

const char *const PartBalances[] = {"lattice", "stored", "PartBalance", "PART_BALANCE_", nullptr};

PetscErrorCode PartitionProcessOptions(MPI_Comm comm, PartitionOptions *opt)
{
  PetscFunctionBeginUser;
  PetscOptionsBegin(comm, "part_", "Partition (METIS on the block-coarsened bond graph)", "");
  PetscCall(PetscOptionsInt("-block", "Edge of the lattice blocks METIS partitions [cells], [1, 16]", "", opt->block, &opt->block, nullptr));
  PetscCall(PetscOptionsInt("-seed", "METIS random seed [-], >= 0", "", opt->seed, &opt->seed, nullptr));
  PetscCall(PetscOptionsBool("-contiguous", "Ask METIS for connected parts", "", opt->contiguous, &opt->contiguous, nullptr));
  PetscCall(PetscOptionsEnum("-balance", "Vertex weights: lattice (1 + active lattice neighbours per cell) or stored (1 + the padded row of stencil lanes per specimen cell, 1 per shell cell)", "",
                             PartBalances, (PetscEnum)opt->balance, (PetscEnum *)&opt->balance, nullptr));
  PetscCall(PetscOptionsInt("-ufactor", "METIS load-imbalance tolerance: heaviest part / mean part <= 1 + ufactor/1000 [-], [1, 500]", "", opt->ufactor, &opt->ufactor, nullptr));
  PetscOptionsEnd();
  PetscCall(CheckRange(comm, "-part_ufactor", (double)opt->ufactor, "[1, 500]"));
  PetscCall(CheckRange(comm, "-part_block", (double)opt->block, "[1, 16]", "cells"));
  PetscCall(CheckRange(comm, "-part_seed", (double)opt->seed, "[0, inf)"));
  PetscFunctionReturn(0);
}

PetscErrorCode Partition::Build(MPI_Comm comm, const PartitionOptions &opt, const Lattice &lat, const Stencil &st)
{
  PetscMPIInt rank, size;

  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.partition, 0, 0, 0, 0));
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCallMPI(MPI_Comm_size(comm, &size));
  lat_             = &lat;
  bs_              = (int)opt.block;
  nbi_             = (lat.NI() + bs_ - 1) / bs_;
  nbj_             = (lat.NJ() + bs_ - 1) / bs_;
  nbk_             = (lat.NK() + bs_ - 1) / bs_;
  const int64_t nb = NumBlocks();

  // Active cells per block (every rank, O(N)).
  std::vector<int32_t> count(nb, 0);
  for (int64_t b = 0; b < nb; ++b) ForEachInBlock(b, [&](int, int, int, int64_t) { ++count[b]; });
  std::vector<int64_t> vertex_block; // non-empty blocks = graph vertices
  for (int64_t b = 0; b < nb; ++b)
    if (count[b]) vertex_block.push_back(b);
  const int64_t        nv = (int64_t)vertex_block.size();
  std::vector<int32_t> part(nv, 0);

  if (size > 1) {
    if (rank == 0) {
      // -part_balance stored (vertex weights; the edges stay every lattice pair, so the graph stays
      // connected): a specimen cell weighs 1 + ns, since the force sweep pads every specimen row to the
      // full stencil of lanes (surface rows included) and each row holds the cell's flow bonds too; a
      // shell cell weighs 1, since it is no unknown and its bonds are stored in the rows of specimen
      // cells. With -part_balance lattice (1 + all lattice neighbours per cell) the ranks holding the
      // end caps' shell get too few specimen points.
      const bool           stored = opt.balance == PART_BALANCE_STORED;
      std::vector<int64_t> vertex_of(nb, -1);
      for (int64_t v = 0; v < nv; ++v) vertex_of[vertex_block[v]] = v;
      const int            rb = (st.reach_cells + bs_ - 1) / bs_, w = 2 * rb + 1;
      std::vector<idx_t>   xadj(1, 0), adj, adjw, vw(nv, 0);
      std::vector<int64_t> scratch((size_t)w * w * w, 0);
      std::vector<int>     touched;
      // slot_of[(local cell) * ns + s]: the neighbour-block slot that stencil entry s reaches from a
      // cell at a given position inside its block (avoids divisions in the bond loop).
      const int            ns = (int)st.entries.size();
      std::vector<int32_t> slot_of((size_t)bs_ * bs_ * bs_ * ns);
      auto                 fdiv = [](int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); };
      for (int lk = 0; lk < bs_; ++lk)
        for (int lj = 0; lj < bs_; ++lj)
          for (int li = 0; li < bs_; ++li)
            for (int s = 0; s < ns; ++s) {
              const int *d  = st.entries[s].d;
              const int  qi = fdiv(li + d[0], bs_) + rb, qj = fdiv(lj + d[1], bs_) + rb, qk = fdiv(lk + d[2], bs_) + rb;
              slot_of[((size_t)(lk * bs_ + lj) * bs_ + li) * ns + s] = (qk * w + qj) * w + qi;
            }
      const int self_slot = (rb * w + rb) * w + rb;
      for (int64_t v = 0; v < nv; ++v) {
        const int64_t b  = vertex_block[v];
        const int     bi = (int)(b % nbi_), bj = (int)((b / nbi_) % nbj_), bk = (int)(b / ((int64_t)nbi_ * nbj_));
        const int     ilo = lat.I0() + bi * bs_, jlo = lat.J0() + bj * bs_, klo = lat.K0() + bk * bs_;
        int64_t       weight = 0;
        ForEachInBlock(b, [&](int i, int j, int k, int64_t) {
          const bool spec = stored && lat.IsSpecimen(i, j, k);
          weight += 1 + (spec ? ns : 0); // (lattice: 1 + each active neighbour, below)
          const int32_t *so = &slot_of[((size_t)((k - klo) * bs_ + (j - jlo)) * bs_ + (i - ilo)) * ns];
          for (int s = 0; s < ns; ++s) {
            const int *d = st.entries[s].d;
            if (lat.NaturalId(i + d[0], j + d[1], k + d[2]) < 0) continue;
            if (!stored) ++weight;
            const int slot = so[s];
            if (slot == self_slot) continue;
            if (!scratch[slot]) touched.push_back(slot);
            ++scratch[slot];
          }
        });
        vw[v] = (idx_t)weight;
        std::sort(touched.begin(), touched.end());
        for (int slot : touched) {
          const int     qi = slot % w, qj = (slot / w) % w, qk = slot / (w * w);
          const int64_t pb = ((int64_t)(bk + qk - rb) * nbj_ + (bj + qj - rb)) * nbi_ + (bi + qi - rb);
          adj.push_back((idx_t)vertex_of[pb]);
          adjw.push_back((idx_t)scratch[slot]);
          scratch[slot] = 0;
        }
        touched.clear();
        xadj.push_back((idx_t)adj.size());
      }
      idx_t nvtx = (idx_t)nv, ncon = 1, nparts = size, objval = 0;
      idx_t options[METIS_NOPTIONS];
      METIS_SetDefaultOptions(options);
      options[METIS_OPTION_UFACTOR]   = (idx_t)opt.ufactor;
      options[METIS_OPTION_SEED]      = (idx_t)opt.seed;
      options[METIS_OPTION_CONTIG]    = opt.contiguous ? 1 : 0;
      options[METIS_OPTION_NUMBERING] = 0;
      std::vector<idx_t> p(nv, 0);
      int                status = METIS_PartGraphKway(&nvtx, &ncon, xadj.data(), adj.data(), vw.data(), nullptr, adjw.data(), &nparts, nullptr, nullptr, options, &objval, p.data());
      if (status != METIS_OK && opt.contiguous) { // a disconnected block graph cannot have connected parts
        options[METIS_OPTION_CONTIG] = 0;
        status                       = METIS_PartGraphKway(&nvtx, &ncon, xadj.data(), adj.data(), vw.data(), nullptr, adjw.data(), &nparts, nullptr, nullptr, options, &objval, p.data());
      }
      metis_cut_ = status == METIS_OK ? (int64_t)objval / 1 : -1;
      for (int64_t v = 0; v < nv; ++v) part[v] = status == METIS_OK ? (int32_t)p[v] : (int32_t)((v * size) / nv);
    }
    PetscCallMPI(MPI_Bcast(part.data(), (int)nv, MPI_INT32_T, 0, comm));
    PetscCallMPI(MPI_Bcast(&metis_cut_, 1, MPI_INT64_T, 0, comm));
    PetscCheck(metis_cut_ >= 0, comm, PETSC_ERR_LIB, "METIS_PartGraphKway failed on the block graph (%" PetscInt64_FMT " vertices)", (PetscInt64)nv);
  }

  block_owner_.assign(nb, -1);
  block_offset_.assign(nb, 0);
  for (int64_t v = 0; v < nv; ++v) block_owner_[vertex_block[v]] = part[v];
  std::vector<PetscInt> running(size, 0);
  owned_blocks_.clear();
  for (int64_t b = 0; b < nb; ++b) {
    const int32_t o = block_owner_[b];
    if (o < 0) continue;
    block_offset_[b] = (int32_t)running[o];
    running[o] += count[b];
    if (o == rank) owned_blocks_.push_back(b);
  }
  rank_start_.assign(size + 1, 0);
  for (PetscMPIInt r = 0; r < size; ++r) rank_start_[r + 1] = rank_start_[r] + running[r];
  n_owned_           = running[rank];
  PetscInt min_owned = 0;
  PetscCallMPI(MPI_Allreduce(&n_owned_, &min_owned, 1, MPIU_INT, MPI_MIN, comm));
  PetscCheck(min_owned > 0, comm, PETSC_ERR_USER_INPUT, "a rank owns no points: too many ranks (%d) for %" PetscInt64_FMT " points", size, (PetscInt64)lat.NumPoints());
  PetscCall(PetscLogEventEnd(g_log.partition, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscInt Partition::GlobalIndex(int i, int j, int k) const
{
  const int64_t b     = BlockOf(i, j, k);
  PetscInt      local = 0, found = -1;
  ForEachInBlock(b, [&](int ii, int jj, int kk, int64_t) {
    if (ii == i && jj == j && kk == k) found = local;
    ++local;
  });
  return rank_start_[block_owner_[b]] + block_offset_[b] + found;
}

} // namespace pdshrink
