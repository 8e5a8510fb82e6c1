#include "pdshrink/bond_operator.h"

#include <algorithm>
#include <cmath>

#include "pdshrink/log.h"

namespace pdshrink {

namespace {
constexpr double kFlopsPerBond = 22; // y (6), r^2 (5), sqrt, t (4), f (3), lane sums (3)
/// Empty a vector and give its buffer back.
template <class V> void Release(V &v) { V().swap(v); }
} // namespace

BondOperator::~BondOperator()
{
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (finalized) return;
  VecDestroy(&state_);
}

PetscErrorCode BondOperator::Setup(const Domain &dom, const Materials &mat, const MechOptions &opt, const std::function<bool(const double *x)> &keep)
{
  PetscFunctionBeginUser;
  dom_            = &dom;
  kernel_         = opt.kernel;
  point_groups_   = opt.point_groups;
  skip_empty_     = opt.skip_empty_entries;
  comm_           = dom.comm;
  bc_             = mat.Constants(dom.delta, dom.calibration);
  n_              = dom.n_owned;
  n_local_        = dom.n_owned + dom.n_ghost;
  const auto  &st = dom.stencil.entries;
  PetscCheck(st.size() <= 256, comm_, PETSC_ERR_SUP, "the stencil has %zu entries; the mechanics stores a one-byte stencil index per bond", st.size());
  tab_.resize(4 * st.size());
  for (size_t s = 0; s < st.size(); ++s) {
    for (int a = 0; a < 3; ++a) tab_[4 * s + a] = st[s].d[a] * dom.dx;
    tab_[4 * s + 3] = 1.0 / st[s].length;
  }

  // Points taking part (all local points, ghosts included) and, for a cut body, its own g.
  kept_.clear();
  std::vector<double> gkept;
  if (keep) {
    kept_.assign(n_local_, 0);
    for (PetscInt l = 0; l < n_local_; ++l) kept_[l] = dom.phase[l] != PHASE_SHELL && keep(&dom.x[3 * l]);
    if (dom.geom.surface_corr) PetscCall(KeptSurfaceCorrection(&gkept));
  }

  // Mechanical rows: MECH bonds only (flow-only bonds to shell points drop out). First the row
  // starts and stencil entries (exact sizes: a grown vector keeps up to twice its bytes); the
  // partner, coefficient and class go either into the point groups, built straight from the Domain,
  // or, without groups, into the CSR: never both at once (docs/NOTES_memory.md, session 14).
  start_.assign(n_ + 1, 0);
  partner_.clear(), stencil_.clear(), cls_.clear(), k_.clear(), g_.clear();
  {
    size_t nb = 0;
    for (PetscInt i = 0; i < n_; ++i)
      for (int32_t b = dom.bond_start[i]; b < dom.bond_start[i + 1]; ++b) nb += IsMechBond(i, b);
    stencil_.reserve(nb);
  }
  active_.assign(n_, 0);
  int32_t max_row = 0;
  for (PetscInt i = 0; i < n_; ++i) {
    for (int32_t b = dom.bond_start[i]; b < dom.bond_start[i + 1]; ++b)
      if (IsMechBond(i, b)) stencil_.push_back((uint8_t)dom.StencilOf(i, b));
    start_[i + 1] = (int32_t)stencil_.size();
    max_row       = std::max(max_row, start_[i + 1] - start_[i]);
    active_[i]    = dom.phase[i] != PHASE_SHELL && start_[i + 1] > start_[i];
  }
  // Full rows (every stencil entry present) in stencil order read the table contiguously.
  {
    const int32_t ns = (int32_t)st.size(), np = (ns + kMechLanes - 1) / kMechLanes * kMechLanes;
    bool          ordered = true;
    for (PetscInt i = 0; i < n_ && ordered; ++i)
      if (start_[i + 1] - start_[i] == ns)
        for (int32_t q = 0; q < ns; ++q) ordered = ordered && stencil_[start_[i] + q] == q;
    rowtab_.assign(4 * (size_t)np, 0.0);
    for (int32_t q = 0; q < np; ++q)
      for (int a = 0; a < 4; ++a) rowtab_[(size_t)a * np + q] = tab_[4 * (q < ns ? q : 0) + a];
    rowtab_n_ = ordered ? ns : -1;
    // Surface rows in stencil order sum in the padded order of the point groups (MechStencilOctets).
    bool increasing = ordered;
    for (PetscInt i = 0; i < n_ && increasing; ++i)
      for (int32_t b = start_[i] + 1; b < start_[i + 1] && increasing; ++b) increasing = stencil_[b] > stencil_[b - 1];
    oct_.clear();
    if (increasing) MechStencilOctets((int32_t)n_, ns, start_.data(), stencil_.data(), &oct_);
    scratch_.assign(4 * (size_t)((std::max<int32_t>(max_row, np) + kMechLanes - 1) / kMechLanes * kMechLanes + kMechLanes), 0.0);
  }
  BuildPointGroups(gkept);
  const size_t nb = stencil_.size();
  if (!gkept.empty()) { // a cut body's own g, per bond, for SurfaceFactor
    g_.resize(nb);
    for (PetscInt i = 0; i < n_; ++i) ForEachBond(i, [&](int32_t b, int32_t db) { g_[b] = (float)gkept[db]; });
  }
  if (!compact_) {
    partner_.resize(nb), cls_.resize(nb), k_.resize(nb);
    for (PetscInt i = 0; i < n_; ++i)
      ForEachBond(i, [&](int32_t b, int32_t db) {
        partner_[b] = dom.Partner(i, db);
        cls_[b]     = dom.Flags(i, db) & BOND_CLASS_MASK;
        k_[b]       = MechCoefficient(i, db, gkept);
      });
  }
  if (kernel_ == MECH_KERNEL_PAIR_ONCE) RebuildHalf();
  PetscInt64 zero_k = 0; // intact bonds with k = 0 (would read as broken)
  for (PetscInt i = 0; i < n_; ++i) ForEachBond(i, [&](int32_t b, int32_t) { zero_k += !(K(i, b) > 0.0f); });
  PetscCall(MemoryPhase(comm_, compact_ ? "mechanical bonds (point groups)" : "mechanical bonds (CSR)"));

  u4_.assign(4 * (size_t)n_local_, 0.0);
  f_.assign(3 * (size_t)n_, 0.0);
  if (kernel_ == MECH_KERNEL_PAIR_ONCE) f_local_.assign(3 * (size_t)n_local_, 0.0);
  PetscCall(VecDestroy(&state_));
  PetscCall(VecCreateGhostBlockWithArray(comm_, 4, 4 * n_, PETSC_DECIDE, dom.n_ghost, dom.ghosts.data(), u4_.data(), &state_));

  PetscInt64 loc[2] = {LocalDirectedBonds(), zero_k}, glob[2];
  PetscCallMPI(MPI_Allreduce(loc, glob, 2, MPIU_INT64, MPI_SUM, comm_));
  PetscCheck(glob[1] == 0, comm_, PETSC_ERR_SUP, "%" PetscInt64_FMT " intact mechanical bonds have a zero coefficient c g V beta (a broken bond is one with k = 0)", glob[1]);
  n_pairs_ = glob[0] / 2;
  sweeps_  = 0;
  PetscCall(GhostUpdate());
  PetscFunctionReturn(0);
}

float BondOperator::MechCoefficient(PetscInt i, int32_t db, const std::vector<double> &gkept) const
{
  const uint8_t fl = dom_->Flags(i, db);
  const double  g  = gkept.empty() ? (double)dom_->MechCorrection(i, db) : gkept[db];
  return BondCoefficient(bc_.c[fl & BOND_CLASS_MASK], g, dom_->volume, dom_->stencil.entries[dom_->StencilOf(i, db)].beta, true);
}

PetscErrorCode BondOperator::KeptSurfaceCorrection(std::vector<double> *g) const
{
  PetscFunctionBeginUser;
  // Energy method (Madenci & Oterkus) under u = eps x_a e_a, bond energy ~ beta V xi_a^4/|xi|^3,
  // over the kept bonds (kept_); reference = the same sum of a bulk point.
  const Domain &d       = *dom_;
  const auto   &st      = d.stencil.entries;
  double        bulk[3] = {0, 0, 0};
  for (const auto &e : st)
    for (int a = 0; a < 3; ++a) bulk[a] += e.beta * d.volume * std::pow(e.d[a] * d.dx, 4) / std::pow(e.length, 3);
  Vec gv, lv;
  PetscCall(d.CreateGhostVec(3, &gv));
  PetscScalar *ga;
  PetscCall(VecGetArray(gv, &ga));
  for (PetscInt i = 0; i < n_; ++i) {
    double sm[3] = {0, 0, 0};
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      if (!IsMechBond(i, b)) continue;
      const auto &e = st[d.StencilOf(i, b)];
      for (int a = 0; a < 3; ++a) sm[a] += e.beta * d.volume * std::pow(e.d[a] * d.dx, 4) / std::pow(e.length, 3);
    }
    for (int a = 0; a < 3; ++a) ga[3 * i + a] = sm[a] > 0 ? bulk[a] / sm[a] : 1.0;
  }
  PetscCall(VecRestoreArray(gv, &ga));
  PetscCall(VecGhostUpdateBegin(gv, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(gv, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostGetLocalForm(gv, &lv));
  const PetscScalar *la;
  PetscCall(VecGetArrayRead(lv, &la));
  g->assign(d.NumBonds(), 1.0);
  for (PetscInt i = 0; i < n_; ++i)
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      const int32_t q = d.Partner(i, b);
      const auto   &e = st[d.StencilOf(i, b)];
      double        s = 0;
      for (int a = 0; a < 3; ++a) {
        const double n = e.d[a] * d.dx / e.length, gb = 0.5 * (la[3 * i + a] + la[3 * q + a]);
        s += (n / gb) * (n / gb);
      }
      (*g)[b] = (float)(1.0 / std::sqrt(s)); // rounded like Domain::MechCorrection
    }
  PetscCall(VecRestoreArrayRead(lv, &la));
  PetscCall(VecGhostRestoreLocalForm(gv, &lv));
  PetscCall(VecDestroy(&gv));
  PetscFunctionReturn(0);
}

void BondOperator::RebuildHalf()
{
  hstart_.assign(n_ + 1, 0);
  hpartner_.clear(), hstencil_.clear(), hk_.clear(), hbond_.clear();
  for (PetscInt i = 0; i < n_; ++i) {
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b)
      if (partner_[b] > i) {
        hpartner_.push_back(partner_[b]);
        hstencil_.push_back(stencil_[b]);
        hk_.push_back(k_[b]);
        hbond_.push_back(b);
      }
    hstart_[i + 1] = (int32_t)hpartner_.size();
  }
}

PetscErrorCode BondOperator::GhostUpdate()
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.mech_ghost, 0, 0, 0, 0));
  PetscCall(VecGhostUpdateBegin(state_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(state_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(PetscLogEventEnd(g_log.mech_ghost, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

void BondOperator::BuildPointGroups(const std::vector<double> &gkept)
{
  auto clear = [&] { // releases the buffers too
    Release(lex_pos_), Release(soa_), Release(grp_rows_), Release(grp_self_), Release(grp_base_), Release(rest_rows_), Release(grp_k_), Release(grp_cls_), Release(row_group_),
      Release(slot_local_), Release(grp_act_), Release(grp_act_start_);
    soa_n_ = 0, grp_bonds_ = 0, compact_ = false;
  };
  clear();
  if (!((kMechHaveAvx512 || kMechHaveAvx2) && kernel_ == MECH_KERNEL_BOTH_ENDS && point_groups_ && rowtab_n_ > 0)) return;
  const int32_t ns = rowtab_n_;
  if (oct_.empty()) return; // rows not in stencil order: no groups
  // The state copy in lattice order: one stretch of slots per lattice line (j, k) of the local
  // points, from 7 cells before its first local point to 7 after its last (so the 8 partner slots of
  // any lane block overlapping the line stay in it), holes zero; then 8 zero slots.
  constexpr int        kPad     = kMechLanes - 1;
  const Lattice       &lat      = dom_->lattice;
  auto                 line_key = [](int j, int k) { return (((int64_t)k + (1 << 20)) << 21) | ((int64_t)j + (1 << 20)); };
  std::vector<int64_t> line(n_local_);
  std::vector<int>     ci(n_local_);
  for (PetscInt l = 0; l < n_local_; ++l) {
    int i, j, k;
    lat.CellOf(&dom_->x[3 * l], &i, &j, &k);
    line[l] = line_key(j, k);
    ci[l]   = i;
  }
  std::vector<int32_t> lex_perm(n_local_); // lattice order of the local points (build only)
  for (PetscInt l = 0; l < n_local_; ++l) lex_perm[l] = (int32_t)l;
  std::sort(lex_perm.begin(), lex_perm.end(), [&](int32_t a, int32_t b) { return line[a] != line[b] ? line[a] < line[b] : ci[a] < ci[b]; });
  struct Line {
    int64_t key;
    int     lo, hi; // padded cell range
    int32_t off;    // slot of cell lo
  };
  std::vector<Line> lines;
  int32_t           nslot = 0;
  for (PetscInt p = 0; p < n_local_;) {
    PetscInt q = p;
    while (q < n_local_ && line[lex_perm[q]] == line[lex_perm[p]]) ++q;
    Line L{line[lex_perm[p]], ci[lex_perm[p]] - kPad, ci[lex_perm[q - 1]] + kPad, nslot};
    nslot += L.hi - L.lo + 1;
    lines.push_back(L);
    p = q;
  }
  const int32_t zero_slot = nslot;
  soa_n_                  = (size_t)nslot + kMechLanes;
  lex_pos_.resize(n_local_);
  auto find_line = [&](int64_t key) -> const Line * {
    auto it = std::lower_bound(lines.begin(), lines.end(), key, [](const Line &L, int64_t k) { return L.key < k; });
    return it != lines.end() && it->key == key ? &*it : nullptr;
  };
  for (PetscInt l = 0; l < n_local_; ++l) {
    const Line *L = find_line(line[l]);
    lex_pos_[l]   = L->off + (ci[l] - L->lo);
  }
  // Groups: along each line, blocks of 8 cells starting at an owned point not yet covered. Lane l
  // is the owned point in cell x0 + l (its row padded to all ns stencil entries, k = 0 where the
  // bond is absent) or a dummy (row -1, k = 0) for a hole, a ghost or a non-local cell.
  row_group_.assign(n_, -1);
  const std::vector<StencilEntry> &st = dom_->stencil.entries;
  std::vector<int32_t>             cursor(kMechLanes);
  auto next_mech = [&](int32_t r, int32_t db) { // the first mechanical bond of row r at or after Domain bond db
    while (db < dom_->bond_start[r + 1] && !IsMechBond(r, db)) ++db;
    return db;
  };
  bool                             ok = true;
  // First the groups (their lanes), then the per-(group, entry) arrays at their exact sizes (a
  // grown vector holds up to twice its bytes, and its discarded buffers stay in the heap).
  std::vector<int32_t> grp_line; // line of each group (build only)
  std::vector<int32_t> cell;     // owned local index per cell of a line
  for (size_t li = 0; li < lines.size(); ++li) {
    const Line &L = lines[li];
    cell.assign(L.hi - L.lo + 1, -1);
    auto it = std::lower_bound(lex_perm.begin(), lex_perm.end(), L.key, [&](int32_t a, int64_t key) { return line[a] < key; });
    for (; it != lex_perm.end() && line[*it] == L.key; ++it)
      if (*it < n_ && start_[*it + 1] > start_[*it]) cell[ci[*it] - L.lo] = *it; // owned, with bonds
    for (int x = L.lo; x <= L.hi; ++x) {
      if (cell[x - L.lo] < 0 || row_group_[cell[x - L.lo]] >= 0) continue;
      const int32_t g = (int32_t)grp_self_.size();
      grp_self_.push_back(L.off + (x - L.lo));
      grp_line.push_back((int32_t)li);
      for (int l = 0; l < kMechLanes; ++l) {
        const int32_t r = x + l <= L.hi ? cell[x + l - L.lo] : -1;
        grp_rows_.push_back(r);
        if (r >= 0) row_group_[r] = kMechLanes * g + l;
      }
    }
  }
  const size_t ngrp = grp_self_.size();
  grp_base_.resize(ngrp * ns);
  grp_k_.resize(ngrp * ns * kMechLanes);
  grp_cls_.resize(ngrp * ns * kMechLanes);
  for (size_t g = 0; g < ngrp; ++g) {
    const Line &L = lines[grp_line[g]];
    const int   j = (int)((L.key & ((1 << 21) - 1)) - (1 << 20)), k = (int)((L.key >> 21) - (1 << 20));
    const int   x = L.lo + (grp_self_[g] - L.off);
    for (int l = 0; l < kMechLanes; ++l) { // the Domain bond of each lane's next mechanical bond
      const int32_t r = grp_rows_[kMechLanes * g + l];
      cursor[l]       = r >= 0 ? next_mech(r, dom_->bond_start[r]) : 0;
    }
    for (int32_t q = 0; q < ns; ++q) {
      const Line   *P       = find_line(line_key(j + st[q].d[1], k + st[q].d[2]));
      const int     px      = x + st[q].d[0];
      const int32_t base    = P && px >= P->lo && px + kPad <= P->hi ? P->off + (px - P->lo) : zero_slot;
      grp_base_[g * ns + q] = base;
      for (int l = 0; l < kMechLanes; ++l) {
        const int32_t r = grp_rows_[kMechLanes * g + l];
        int32_t       db = -1;
        if (r >= 0 && cursor[l] < dom_->bond_start[r + 1] && dom_->StencilOf(r, cursor[l]) == q) db = cursor[l], cursor[l] = next_mech(r, cursor[l] + 1);
        if (db >= 0 && lex_pos_[dom_->Partner(r, db)] != base + l) ok = false;
        const size_t slot = (g * ns + q) * kMechLanes + l;
        grp_k_[slot]      = db >= 0 ? MechCoefficient(r, db, gkept) : 0.0f;
        grp_cls_[slot]    = db >= 0 ? dom_->Flags(r, db) & BOND_CLASS_MASK : 0;
        grp_bonds_ += db >= 0;
      }
    }
  }
  for (PetscInt i = 0; i < n_; ++i)
    if (row_group_[i] < 0) {
      rest_rows_.push_back((int32_t)i);
      ok = ok && start_[i + 1] == start_[i]; // every row with bonds starts or joins a group
    }
  if (!ok || grp_self_.empty()) {
    // A partner slot off its lane (not expected on a lattice): keep the row kernel.
    clear();
    return;
  }
  soa_.assign(4 * soa_n_ + kMechPrefetchSlots, 0.0); // the AVX2 sweep's prefetch address stays inside
  // Every bond is in a group (checked above): the groups hold partner, k and class for every
  // reader (PartnerOf, K, ClassOf), and Setup builds no CSR of them.
  slot_local_.assign(soa_n_, -1);
  for (PetscInt l = 0; l < n_local_; ++l) slot_local_[lex_pos_[l]] = (int32_t)l;
  compact_ = true;
  BuildActiveEntries();
}

void BondOperator::BuildActiveEntries()
{
  zeroed_since_act_ = 0;
  const size_t ngrp = grp_self_.size(), ns = (size_t)rowtab_n_;
  if (!kMechHaveAvx2 || !skip_empty_ || ngrp == 0 || ns > 255) return; // the AVX-512 kernel sweeps every entry
  auto live = [&](size_t g, size_t q, int half) {
    const float *kq = &grp_k_[(g * ns + q) * kMechLanes + 4 * half];
    return kq[0] != 0.0f || kq[1] != 0.0f || kq[2] != 0.0f || kq[3] != 0.0f;
  };
  // The runs of a half group (q0, length) into out (when given); returns their count.
  auto runs = [&](size_t g, int half, uint8_t *out) {
    size_t n = 0;
    for (size_t q = 0; q < ns;) {
      while (q < ns && !live(g, q, half)) ++q;
      const size_t q0 = q;
      while (q < ns && live(g, q, half)) ++q;
      if (q > q0) {
        if (out) out[2 * n] = (uint8_t)q0, out[2 * n + 1] = (uint8_t)(q - q0);
        ++n;
      }
    }
    return n;
  };
  // Count, then fill at the exact size (a grown vector would hold up to twice its bytes). Breaking
  // only empties entries, but it can split a run in two, so the count can grow.
  size_t n = 0;
  for (size_t g = 0; g < ngrp; ++g)
    for (int half = 0; half < 2; ++half) n += runs(g, half, nullptr);
  if (2 * n > grp_act_.size()) std::vector<uint8_t>(2 * n).swap(grp_act_);
  grp_act_start_.resize(2 * ngrp + 1);
  size_t w = 0;
  for (size_t g = 0; g < ngrp; ++g)
    for (int half = 0; half < 2; ++half) {
      grp_act_start_[2 * g + half] = (int32_t)w;
      w += runs(g, half, grp_act_.data() + 2 * w);
    }
  grp_act_start_[2 * ngrp] = (int32_t)w;
}

void BondOperator::FillGroupState()
{
  double *ux = soa_.data(), *uy = ux + soa_n_, *uz = uy + soa_n_, *h = uz + soa_n_;
  for (PetscInt l = 0; l < n_local_; ++l) {
    const double *u = &u4_[4 * (size_t)l];
    const int32_t p = lex_pos_[l];
    ux[p] = u[0], uy[p] = u[1], uz[p] = u[2], h[p] = u[3];
  }
}

void BondOperator::ZeroBond(PetscInt i, int32_t b)
{
  if (!k_.empty()) k_[b] = 0.0f;
  if (!row_group_.empty() && row_group_[i] >= 0) grp_k_[GroupSlot(i, b)] = 0.0f, ++zeroed_since_act_;
}

void BondOperator::ForceSweep(const MechBreakSink *sink)
{
  double *sx = scratch_.data(), *sy = sx + scratch_.size() / 4, *sz = sy + scratch_.size() / 4, *ss = sz + scratch_.size() / 4;
  if (kernel_ == MECH_KERNEL_PAIR_ONCE) {
    std::fill(f_local_.begin(), f_local_.end(), 0.0);
    MechForcePairOnce(0, (int32_t)n_, hstart_.data(), hpartner_.data(), hstencil_.data(), hk_.data(), tab_.data(), u4_.data(), f_local_.data(), sx, sy, sz);
    std::copy(f_local_.begin(), f_local_.begin() + 3 * n_, f_.begin());
  } else {
    const size_t np = rowtab_.size() / 4;
    MechRowTable rt;
    rt.x = rowtab_.data(), rt.y = rt.x + np, rt.z = rt.y + np, rt.inv_len = rt.z + np, rt.n = rowtab_n_;
#if defined(__AVX512F__) || (defined(__AVX2__) && defined(__FMA__))
    // The point groups over the state copied into their lattice-ordered layout.
    auto groups = [&] {
      FillGroupState();
      MechPointGroups G;
      G.n = (int32_t)grp_self_.size(), G.ns = rowtab_n_, G.rows = grp_rows_.data(), G.self = grp_self_.data(), G.base = grp_base_.data(), G.k = grp_k_.data(), G.cls = grp_cls_.data();
      G.start = start_.data(), G.stencil = stencil_.data(), G.ux = soa_.data(), G.uy = G.ux + soa_n_, G.uz = G.uy + soa_n_, G.h = G.uz + soa_n_;
      if (!grp_act_start_.empty()) {
        // Dropping the entries that breaking emptied costs two scans of k (about half a sweep, some
        // 30 times in a paper run); when it happens depends on the count of bonds broken only, and
        // it changes no bit of F.
        if (zeroed_since_act_ * kActRefresh > (PetscInt64)grp_k_.size()) BuildActiveEntries();
        G.act = grp_act_.data(), G.act_start = grp_act_start_.data();
      }
      return G;
    };
#endif
#ifdef __AVX512F__
    if (kernel_ == MECH_KERNEL_BOTH_ENDS && rowtab_n_ > 0) {
      if (soa_n_) {
        const MechPointGroups G = groups();
        if (sink) MechForceGroupsAvx512T<true>(G, rt, f_.data(), sink);
        else MechForceGroupsAvx512T<false>(G, rt, f_.data(), nullptr);
        for (const int32_t i : rest_rows_) f_[3 * i] = f_[3 * i + 1] = f_[3 * i + 2] = 0; // rows without bonds (BuildPointGroups)
      } else MechForceBothEndsAvx512(0, (int32_t)n_, start_.data(), partner_.data(), stencil_.data(), k_.data(), rt, u4_.data(), f_.data(), sink, nullptr, oct());
      ++sweeps_;
      return;
    }
#endif
#if !defined(__AVX512F__) && defined(__AVX2__) && defined(__FMA__)
    if (kernel_ == MECH_KERNEL_BOTH_ENDS && soa_n_) {
      const MechPointGroups G = groups();
      if (sink) MechForceGroupsAvx2T<true>(G, rt, f_.data(), sink);
      else MechForceGroupsAvx2T<false>(G, rt, f_.data(), nullptr);
      for (const int32_t i : rest_rows_) f_[3 * i] = f_[3 * i + 1] = f_[3 * i + 2] = 0; // rows without bonds
      ++sweeps_;
      return;
    }
#endif
    MechForceBothEndsRows(0, (int32_t)n_, start_.data(), partner_.data(), stencil_.data(), k_.data(), tab_.data(), rt, u4_.data(), f_.data(), sx, sy, sz, sink, ss);
  }
  ++sweeps_;
}

PetscInt64 BondOperator::LocalSweptEntries() const
{
  if (grp_act_start_.empty()) return LocalHalfEntries();
  PetscInt64 n = 0;
  for (PetscInt64 r = 0; r < (PetscInt64)grp_act_start_.back(); ++r) n += grp_act_[2 * r + 1];
  return n;
}

bool BondOperator::SweepUsesAvx512() const { return kMechHaveAvx512 && kernel_ == MECH_KERNEL_BOTH_ENDS && rowtab_n_ > 0; }

const char *BondOperator::SweepKind() const
{
  if (kernel_ == MECH_KERNEL_PAIR_ONCE) return "pair_once";
  if (SweepUsesAvx512()) return soa_n_ ? "AVX-512 point groups" : "AVX-512 rows";
  if (kernel_ == MECH_KERNEL_BOTH_ENDS && soa_n_) return "AVX2 point groups";
  return "portable";
}

PetscErrorCode BondOperator::Evaluate(const double *body, const MechBreakSink *sink)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.mech_force, 0, 0, 0, 0));
  ForceSweep(sink);
  if (body)
    for (size_t k = 0; k < f_.size(); ++k) f_[k] += body[k];
  PetscCall(PetscLogFlops(kFlopsPerBond * (kernel_ == MECH_KERNEL_PAIR_ONCE ? (PetscInt64)hpartner_.size() : LocalDirectedBonds())));
  PetscCall(PetscLogEventEnd(g_log.mech_force, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

void BondOperator::SyncHalf()
{
  if (kernel_ == MECH_KERNEL_PAIR_ONCE)
    for (size_t h = 0; h < hk_.size(); ++h) hk_[h] = k_[hbond_[h]];
}

int32_t BondOperator::DomainBondOf(PetscInt i, int32_t b) const
{
  int32_t db = -1;
  ForEachBond(i, [&](int32_t c, int32_t e) {
    if (c == b) db = e;
  });
  return db;
}

PetscInt64 BondOperator::LocalBrokenBonds() const
{
  PetscInt64 n = 0;
  for (PetscInt i = 0; i < n_; ++i)
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b) n += Broken(i, b);
  return n;
}

PetscInt BondOperator::RowOf(int32_t b) const { return std::upper_bound(start_.begin(), start_.end(), b) - start_.begin() - 1; }

} // namespace pdshrink
