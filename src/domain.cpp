#include "pdshrink/domain.h"

#include <malloc.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pdshrink/log.h"

namespace pdshrink {

bool g_memory_phases = false;

void ResidentMemory(double *current_mb, double *peak_mb)
{
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  *peak_mb    = ru.ru_maxrss / 1024.0;
  long  pages = 0, resident = 0;
  FILE *f = std::fopen("/proc/self/statm", "r");
  if (f) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  *current_mb = (double)resident * (double)sysconf(_SC_PAGESIZE) / (1024.0 * 1024.0);
}

PetscErrorCode MemoryPhase(MPI_Comm comm, const char *phase)
{
  PetscFunctionBeginUser;
  if (!g_memory_phases) PetscFunctionReturn(0);
  double v[3] = {0, 0, -1}, s[3];
  ResidentMemory(&v[0], &v[1]);
#if defined(__GLIBC__)
  const struct mallinfo2 mi = mallinfo2(); // what the heap holds for the program, freed blocks not counted
  v[2] = (double)(mi.uordblks + mi.hblkhd) / (1024.0 * 1024.0);
#endif
  PetscCallMPI(MPI_Allreduce(v, s, 3, MPI_DOUBLE, MPI_SUM, comm));
  if (v[2] >= 0) PetscCall(PetscPrintf(comm, "memory after %-28s now %8.1f MB, peak %8.1f MB, heap in use %8.1f MB (sums over ranks)\n", phase, s[0], s[1], s[2]));
  else PetscCall(PetscPrintf(comm, "memory after %-28s now %8.1f MB, peak %8.1f MB (sums over ranks)\n", phase, s[0], s[1]));
  PetscFunctionReturn(0);
}

Domain::~Domain() = default;

PetscErrorCode Domain::Build(MPI_Comm c, const GeomOptions &g, const PartitionOptions &part, const PhaseFunction *phases)
{
  PetscFunctionBeginUser;
  comm = c;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCallMPI(MPI_Comm_size(comm, &size));
  geom   = g;
  dx     = g.dx;
  delta  = g.Delta();
  volume = dx * dx * dx;
  PetscCall(PetscLogEventBegin(g_log.lattice_build, 0, 0, 0, 0));
  PetscCall(MemoryPhase(c, "start of the Domain"));
  PetscCall(lattice.Build(g));
  stencil = Stencil::Build(g);
  PetscCall(PetscLogEventEnd(g_log.lattice_build, 0, 0, 0, 0));
  PetscCall(MemoryPhase(c, "lattice"));
  calibration = g.calibrate ? M_PI * std::pow(delta, 4) / stencil.bulk_sum_xi : 1.0;
  PetscCall(partition.Build(comm, part, lattice, stencil));
  PetscCall(MemoryPhase(c, "partition"));
  n_owned  = partition.NumOwned();
  rstart   = partition.RankStart(rank);
  n_global = (PetscInt)lattice.NumPoints();
  PetscCall(BuildBonds(phases));
  PetscCall(MemoryPhase(c, "Domain bonds"));
  PetscCall(SurfaceCorrection());
  PetscCall(MemoryPhase(c, "surface correction"));
  PetscFunctionReturn(0);
}

namespace {
inline uint8_t PhaseAt(const Lattice &lat, const PhaseFunction *phases, int i, int j, int k, int32_t *pid)
{
  *pid = -1;
  if (!lat.IsSpecimen(i, j, k)) return PHASE_SHELL;
  if (!phases) return PHASE_PASTE;
  double x[3];
  lat.Coordinates(i, j, k, x);
  *pid = phases->ParticleAt(x);
  return *pid >= 0 ? PHASE_AGGREGATE : PHASE_PASTE;
}
} // namespace

PetscErrorCode Domain::BuildBonds(const PhaseFunction *phases)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.bond_build, 0, 0, 0, 0));
  struct Cell {
    int i, j, k;
  };
  std::vector<Cell> cells;
  cells.reserve(n_owned);
  natural.clear();
  for (int64_t b : partition.OwnedBlocks())
    partition.ForEachInBlock(b, [&](int i, int j, int k, int64_t id) {
      cells.push_back({i, j, k});
      natural.push_back(id);
    });
  PetscCheck((PetscInt)cells.size() == n_owned, PETSC_COMM_SELF, PETSC_ERR_PLIB, "owned point count mismatch");
  phase.resize(n_owned);
  particle.resize(n_owned);
  for (PetscInt l = 0; l < n_owned; ++l) phase[l] = PhaseAt(lattice, phases, cells[l].i, cells[l].j, cells[l].k, &particle[l]);

  // A local cell grid over the owned cells' bounding box plus the bond reach: -2 inactive cell,
  // -1 active but not yet numbered, >= 0 local index (owned) or -3 - slot (ghost). Every bond
  // partner is then one array lookup; each point's phase is computed once.
  const int ns = (int)stencil.entries.size(), R = stencil.reach_cells;
  int       lo[3] = {INT32_MAX, INT32_MAX, INT32_MAX}, hi[3] = {INT32_MIN, INT32_MIN, INT32_MIN};
  for (const Cell &c : cells) {
    lo[0] = std::min(lo[0], c.i), hi[0] = std::max(hi[0], c.i);
    lo[1] = std::min(lo[1], c.j), hi[1] = std::max(hi[1], c.j);
    lo[2] = std::min(lo[2], c.k), hi[2] = std::max(hi[2], c.k);
  }
  for (int a = 0; a < 3; ++a) lo[a] -= R, hi[a] += R;
  const int64_t        gi = hi[0] - lo[0] + 1, gj = hi[1] - lo[1] + 1, gk = hi[2] - lo[2] + 1;
  std::vector<int32_t> grid((size_t)(gi * gj * gk));
  auto                 at = [&](int i, int j, int k) -> int32_t                 &{ return grid[((size_t)(k - lo[2]) * gj + (j - lo[1])) * gi + (i - lo[0])]; };
  for (int k = lo[2]; k <= hi[2]; ++k)
    for (int j = lo[1]; j <= hi[1]; ++j)
      for (int i = lo[0]; i <= hi[0]; ++i) at(i, j, k) = lattice.NaturalId(i, j, k) < 0 ? -2 : -1;
  for (PetscInt l = 0; l < n_owned; ++l) at(cells[l].i, cells[l].j, cells[l].k) = (int32_t)l;

  std::vector<Cell>     ghost_cells;
  std::vector<PetscInt> ghost_global;
  std::vector<uint8_t>  ghost_phase;
  std::vector<int32_t>  ghost_particle;
  int64_t               missing = 0;
  bond_start.assign(n_owned + 1, 0);
  // Every row explicit first; full rows drop theirs at the end.
  std::vector<int32_t> &bond_partner = x_partner_;
  std::vector<uint8_t> &bond_stencil = x_stencil_;
  bond_partner.clear();
  bond_stencil.clear();
  bond_partner.reserve((size_t)n_owned * ns);
  bond_stencil.reserve((size_t)n_owned * ns);
  for (PetscInt l = 0; l < n_owned; ++l) {
    const Cell   &c  = cells[l];
    const uint8_t pi = phase[l];
    for (int s = 0; s < ns; ++s) {
      const int *d  = stencil.entries[s].d;
      const int  qi = c.i + d[0], qj = c.j + d[1], qk = c.k + d[2];
      int32_t   &slot = at(qi, qj, qk);
      if (slot == -2) {
        if (pi == PHASE_PASTE && lattice.BeyondDryingFacesOnly(qi, qj, qk)) ++missing;
        continue;
      }
      if (slot == -1) { // first sight of an off-rank point: classify it once
        int32_t       qpid;
        const uint8_t pq = PhaseAt(lattice, phases, qi, qj, qk, &qpid);
        slot             = -3 - (int32_t)ghost_global.size();
        ghost_global.push_back(partition.GlobalIndex(qi, qj, qk));
        ghost_cells.push_back({qi, qj, qk});
        ghost_phase.push_back(pq);
        ghost_particle.push_back(qpid);
      }
      const uint8_t pq   = slot >= 0 ? phase[slot] : ghost_phase[-3 - slot];
      const int32_t qpid = slot >= 0 ? particle[slot] : ghost_particle[-3 - slot];
      if (!BondFlags(pi, pq, particle[l], qpid)) continue;
      bond_partner.push_back(slot >= 0 ? slot : -1 - (-3 - slot));
      bond_stencil.push_back((uint8_t)s);
    }
    bond_start[l + 1] = (int32_t)bond_partner.size();
  }
  // Off-rank points seen only through bonds that are not stored (shell-shell) are not ghosts.
  {
    std::vector<char> used(ghost_global.size(), 0);
    for (int32_t p : bond_partner)
      if (p < 0) used[-1 - p] = 1;
    std::vector<int32_t> renum(ghost_global.size(), -1);
    size_t               n = 0;
    for (size_t g = 0; g < used.size(); ++g)
      if (used[g]) {
        renum[g]          = (int32_t)n;
        ghost_global[n]   = ghost_global[g];
        ghost_cells[n]    = ghost_cells[g];
        ghost_phase[n]    = ghost_phase[g];
        ghost_particle[n] = ghost_particle[g];
        ++n;
      }
    ghost_global.resize(n);
    ghost_cells.resize(n);
    ghost_phase.resize(n);
    ghost_particle.resize(n);
    for (auto &p : bond_partner)
      if (p < 0) p = -1 - renum[-1 - p];
  }

  // Shell check (docs/model.md §2.2): every flow partner of a paste point must exist. Collective.
  int64_t missing_all = 0;
  PetscCallMPI(MPI_Allreduce(&missing, &missing_all, 1, MPI_INT64_T, MPI_SUM, comm));
  PetscCheck(missing_all == 0, comm, PETSC_ERR_USER_INPUT,
             "-geom_shell_layers %" PetscInt_FMT " is too thin for the horizon %g mm: %" PetscInt64_FMT " flow partners of paste points lie outside the drying shell; use at least %d layers",
             geom.shell_layers, delta, (PetscInt64)missing_all, stencil.reach_cells);

  // Ghosts sorted by global index; remap provisional slots.
  n_ghost = (PetscInt)ghost_global.size();
  std::vector<int> order(n_ghost);
  for (PetscInt g = 0; g < n_ghost; ++g) order[g] = (int)g;
  std::sort(order.begin(), order.end(), [&](int a, int b) { return ghost_global[a] < ghost_global[b]; });
  std::vector<int32_t> slot_to_local(n_ghost);
  ghosts.resize(n_ghost);
  for (PetscInt r = 0; r < n_ghost; ++r) {
    slot_to_local[order[r]] = (int32_t)(n_owned + r);
    ghosts[r]               = ghost_global[order[r]];
  }
  for (auto &p : bond_partner)
    if (p < 0) p = slot_to_local[-1 - p];

  const PetscInt nloc = n_owned + n_ghost;
  natural.resize(nloc);
  phase.resize(nloc);
  particle.resize(nloc);
  x.resize(3 * (size_t)nloc);
  for (PetscInt l = 0; l < n_owned; ++l) lattice.Coordinates(cells[l].i, cells[l].j, cells[l].k, &x[3 * l]);
  for (PetscInt r = 0; r < n_ghost; ++r) {
    const Cell    &c = ghost_cells[order[r]];
    const PetscInt l = n_owned + r;
    natural[l]       = lattice.NaturalId(c.i, c.j, c.k);
    phase[l]         = ghost_phase[order[r]];
    particle[l]      = ghost_particle[order[r]];
    lattice.Coordinates(c.i, c.j, c.k, &x[3 * l]);
  }

  // Global counts.
  int64_t loc[7] = {0, 0, 0, 0, 0, 0, 0}; // specimen, shell, shell without bond, mech directed, flow directed, cut directed, full rows
  for (PetscInt l = 0; l < n_owned; ++l) {
    if (phase[l] == PHASE_SHELL) {
      ++loc[1];
      if (bond_start[l + 1] == bond_start[l]) ++loc[2];
    } else ++loc[0];
    for (int32_t b = bond_start[l]; b < bond_start[l + 1]; ++b) {
      const uint8_t f = FlagsOf(l, bond_partner[b]);
      if (f & BOND_MECH) ++loc[3];
      if (f & BOND_FLOW) ++loc[4];
      if (bond_partner[b] >= n_owned) ++loc[5];
    }
    loc[6] += bond_start[l + 1] - bond_start[l] == ns;
  }
  int64_t glob[7];
  PetscCallMPI(MPI_Allreduce(loc, glob, 7, MPI_INT64_T, MPI_SUM, comm));
  n_specimen_points    = glob[0];
  n_shell_points       = glob[1];
  n_shell_without_bond = glob[2];
  n_bonds_mech         = glob[3] / 2;
  n_bonds_flow         = glob[4] / 2;
  cut_pairs            = glob[5] / 2;
  n_full_rows          = glob[6];

  // Full rows keep nothing per bond: their partners come from the cell grid, which now holds
  // every local point's final index (ghosts are within the reach of an owned point, so inside it).
  for (auto &v : grid) v = -1;
  cell_.resize(n_owned);
  for (PetscInt l = 0; l < n_owned; ++l) {
    int32_t &g = at(cells[l].i, cells[l].j, cells[l].k);
    g          = (int32_t)l;
    cell_[l]   = (int32_t)(&g - grid.data());
  }
  for (PetscInt r = 0; r < n_ghost; ++r) {
    const Cell &c = ghost_cells[order[r]];
    at(c.i, c.j, c.k) = (int32_t)(n_owned + r);
  }
  grid_off_.resize(ns), iota32_.resize(ns), iota8_.resize(ns);
  for (int s = 0; s < ns; ++s) {
    iota32_[s] = s, iota8_[s] = (uint8_t)s;
    const int *d = stencil.entries[s].d;
    grid_off_[s] = (int32_t)(((int64_t)d[2] * gj + d[1]) * gi + d[0]);
  }
  row_x_.resize(n_owned);
  size_t  w        = 0;
  int64_t disagree = 0; // full-row bonds whose grid partner is not the stored one (checked once here, so the accessors need no check)
  for (PetscInt l = 0; l < n_owned; ++l) {
    const int32_t b0 = bond_start[l], n = bond_start[l + 1] - b0;
    if (n == ns) {
      for (int q = 0; q < ns; ++q) disagree += grid[(size_t)cell_[l] + grid_off_[q]] != bond_partner[b0 + q] || bond_stencil[b0 + q] != q;
      row_x_[l] = -1;
      continue;
    }
    row_x_[l] = (int32_t)w;
    if (w != (size_t)b0) std::copy(bond_partner.begin() + b0, bond_partner.begin() + b0 + n, bond_partner.begin() + w);
    if (w != (size_t)b0) std::copy(bond_stencil.begin() + b0, bond_stencil.begin() + b0 + n, bond_stencil.begin() + w);
    w += n;
  }
  std::vector<int32_t>(bond_partner.begin(), bond_partner.begin() + w).swap(x_partner_);
  std::vector<uint8_t>(bond_stencil.begin(), bond_stencil.begin() + w).swap(x_stencil_);
  grid_.swap(grid);
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &disagree, 1, MPI_INT64_T, MPI_SUM, comm));
  PetscCheck(disagree == 0, comm, PETSC_ERR_PLIB, "%" PetscInt64_FMT " bonds of full rows disagree with the cell grid", (PetscInt64)disagree);
  PetscCall(PetscLogEventEnd(g_log.bond_build, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode Domain::CreateGhostVec(PetscInt bs, Vec *v) const
{
  PetscFunctionBeginUser;
  PetscCall(VecCreateGhostBlock(comm, bs, bs * n_owned, PETSC_DECIDE, n_ghost, ghosts.data(), v));
  PetscFunctionReturn(0);
}

PetscErrorCode Domain::SurfaceCorrection()
{
  PetscFunctionBeginUser;
  gm_point_.clear(), gf_point_.clear(), unit_.clear();
  if (!geom.surface_corr) PetscFunctionReturn(0);
  PetscCall(PetscLogEventBegin(g_log.surface_correction, 0, 0, 0, 0));
  // Energy method (Madenci & Oterkus): mechanics under u = eps x_a e_a gives a bond energy
  // proportional to beta V xi_a^4/|xi|^3; flow under P = x_a gives beta V xi_a^2/|xi|. The
  // reference is the same discrete sum of a bulk point, so g = 1 in the bulk.
  const int ns        = (int)stencil.entries.size();
  double    bulk_m[3] = {0, 0, 0}, bulk_f[3] = {0, 0, 0};
  for (int s = 0; s < ns; ++s) {
    const auto &e = stencil.entries[s];
    for (int a = 0; a < 3; ++a) {
      const double xa = e.d[a] * dx;
      bulk_m[a] += e.beta * volume * std::pow(xa, 4) / std::pow(e.length, 3);
      bulk_f[a] += e.beta * volume * xa * xa / e.length;
    }
  }
  std::vector<double> wm(3 * ns), wf(3 * ns), nrm(3 * ns);
  for (int s = 0; s < ns; ++s) {
    const auto &e = stencil.entries[s];
    for (int a = 0; a < 3; ++a) {
      const double xa = e.d[a] * dx;
      wm[3 * s + a]   = e.beta * volume * xa * xa * xa * xa / (e.length * e.length * e.length);
      wf[3 * s + a]   = e.beta * volume * xa * xa / e.length;
      nrm[3 * s + a]  = xa / e.length;
    }
  }
  Vec gm, gf;
  PetscCall(CreateGhostVec(3, &gm));
  PetscCall(CreateGhostVec(3, &gf));
  {
    PetscScalar *am, *af;
    PetscCall(VecGetArray(gm, &am));
    PetscCall(VecGetArray(gf, &af));
    for (PetscInt l = 0; l < n_owned; ++l) {
      double sm[3] = {0, 0, 0}, sf[3] = {0, 0, 0};
      for (int32_t b = bond_start[l]; b < bond_start[l + 1]; ++b) {
        const int     s  = StencilOf(l, b);
        const uint8_t f  = Flags(l, b);
        const double  fm = (f & BOND_MECH) ? 1.0 : 0.0, ff = (f & BOND_FLOW) ? 1.0 : 0.0;
        for (int a = 0; a < 3; ++a) {
          sm[a] += fm * wm[3 * s + a];
          sf[a] += ff * wf[3 * s + a];
        }
      }
      for (int a = 0; a < 3; ++a) {
        am[3 * l + a] = (phase[l] != PHASE_SHELL && sm[a] > 0) ? bulk_m[a] / sm[a] : 1.0;
        // Shell points are the environment: g = 1, so bonds next to a drying face keep g = 1.
        af[3 * l + a] = (phase[l] == PHASE_PASTE && sf[a] > 0) ? bulk_f[a] / sf[a] : 1.0;
      }
    }
    PetscCall(VecRestoreArray(gm, &am));
    PetscCall(VecRestoreArray(gf, &af));
  }
  PetscCall(VecGhostUpdateBegin(gm, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(gm, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateBegin(gf, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(gf, INSERT_VALUES, SCATTER_FORWARD));
  Vec lm, lf;
  PetscCall(VecGhostGetLocalForm(gm, &lm));
  PetscCall(VecGhostGetLocalForm(gf, &lf));
  const PetscScalar *am, *af;
  PetscCall(VecGetArrayRead(lm, &am));
  PetscCall(VecGetArrayRead(lf, &af));
  // The factor per bond comes from the per-point factors on demand (MechCorrection, FlowCorrection).
  const PetscInt nloc = n_owned + n_ghost;
  gm_point_.assign(am, am + 3 * (size_t)nloc);
  gf_point_.assign(af, af + 3 * (size_t)nloc);
  unit_ = nrm;
  PetscCall(VecRestoreArrayRead(lm, &am));
  PetscCall(VecRestoreArrayRead(lf, &af));
  PetscCall(VecGhostRestoreLocalForm(gm, &lm));
  PetscCall(VecGhostRestoreLocalForm(gf, &lf));
  PetscCall(VecDestroy(&gm));
  PetscCall(VecDestroy(&gf));
  PetscCall(PetscLogEventEnd(g_log.surface_correction, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

float Domain::CorrectionOf(const double *fi, const double *fj, const double *n)
{
  double sf = 0;
  for (int a = 0; a < 3; ++a) {
    const double bf = 0.5 * (fi[a] + fj[a]);
    sf += (n[a] / bf) * (n[a] / bf);
  }
  return (float)(1.0 / std::sqrt(sf));
}

PetscErrorCode Domain::PrintSummary() const
{
  PetscFunctionBeginUser;
  PetscInt64 owned = n_owned, gh = n_ghost, bonds = (PetscInt64)NumBonds();
  PetscInt64 mx[3], mn[3], sm[3];
  PetscInt64 v[3] = {owned, gh, bonds};
  PetscCallMPI(MPI_Allreduce(v, mx, 3, MPIU_INT64, MPI_MAX, comm));
  PetscCallMPI(MPI_Allreduce(v, mn, 3, MPIU_INT64, MPI_MIN, comm));
  PetscCallMPI(MPI_Allreduce(v, sm, 3, MPIU_INT64, MPI_SUM, comm));
  PetscCall(PetscPrintf(comm, "Lattice: dx %g mm, horizon %g mm (m = %g), %d bonds per bulk point, partial volume %s, calibration %.6f (bulk sum %.4f dx^4)\n", dx, delta, geom.m,
                        (int)stencil.entries.size(), PartialVolumes[geom.volume], calibration, stencil.bulk_sum_xi / std::pow(dx, 4)));
  PetscCall(PetscPrintf(comm, "Points: %" PetscInt64_FMT " specimen + %" PetscInt64_FMT " shell (%" PetscInt_FMT " layers) = %" PetscInt_FMT " total; %" PetscInt64_FMT " shell points carry no bond\n",
                        (PetscInt64)n_specimen_points, (PetscInt64)n_shell_points, geom.shell_layers, n_global, (PetscInt64)n_shell_without_bond));
  PetscCall(PetscPrintf(comm, "Bonds: %" PetscInt64_FMT " mechanical, %" PetscInt64_FMT " flow (pairs); %.1f %% of the points' rows full (no per-bond storage)\n", (PetscInt64)n_bonds_mech,
                        (PetscInt64)n_bonds_flow, 100.0 * (double)n_full_rows / (double)std::max<int64_t>(1, n_global)));
  const double mean_owned = (double)sm[0] / size, mean_bonds = (double)sm[2] / size;
  PetscCall(PetscPrintf(comm,
                        "Partition: %d ranks, load imbalance %.3f (points) %.3f (bonds), edge cut %" PetscInt64_FMT " bond pairs (%.2f %%), ghosts per rank %" PetscInt64_FMT "..%" PetscInt64_FMT "\n",
                        size, mx[0] / mean_owned, mx[2] / mean_bonds, (PetscInt64)cut_pairs, 100.0 * (double)cut_pairs / std::max<double>(1.0, (double)(n_bonds_mech + n_bonds_flow)), mn[1], mx[1]));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
