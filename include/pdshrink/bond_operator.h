#pragma once
/// The bond force operator of the mechanics: the mechanical bonds of the owned points (a CSR in the
/// Domain's stencil order, with the point groups and the half CSR of the sweep kernels), the local
/// state {u, h} (owned and ghost points) and the force sweep F(u, h) (kernels_bond.h).
///
///   F_i = sum_j k_ij (s_ij - s*_ij) y_ij/|y_ij|,  k = c g psi V beta,  s*_ij = h_i + h_j.
///
/// The state layout (4 doubles per local point: u_x, u_y, u_z, h) is private to the mechanics; other
/// code reads u and h through Mechanics::LocalDisplacement / LocalHalfFreeStretch.
/// Bond storage is changed only through ZeroBond (breaking) so that every copy (CSR, point groups,
/// half CSR) stays consistent.
#include <functional>
#include <vector>

#include <petscvec.h>

#include "pdshrink/domain.h"
#include "pdshrink/kernels_bond.h"
#include "pdshrink/materials.h"
#include "pdshrink/mech_options.h"

namespace pdshrink {

class BondOperator {
public:
  BondOperator()                                = default;
  BondOperator(const BondOperator &)            = delete;
  BondOperator &operator=(const BondOperator &) = delete;
  ~BondOperator();

  /// Build the mechanical bonds, tables and point groups from the Domain (see Mechanics::Setup for
  /// keep). The state starts at u = 0, h = 0. Collective.
  PetscErrorCode Setup(const Domain &dom, const Materials &mat, const MechOptions &opt, const std::function<bool(const double *x)> &keep);

  // --- State (4 per local point: u_x, u_y, u_z, h; owned, then ghosts).
  double       *State() { return u4_.data(); }
  const double *State() const { return u4_.data(); }
  /// Copy the owned state to the ghosts. Collective.
  PetscErrorCode GhostUpdate();

  // --- Force.
  /// One force sweep at the current state into Force() (no ghost update, no body force, no
  /// reduction); with sink, the fused breaking test (kernels_break.h). Not collective.
  void ForceSweep(const MechBreakSink *sink = nullptr);
  /// ForceSweep plus the body force density body (3 per owned point, may be null), counted and
  /// logged (mech_force event). Not collective.
  PetscErrorCode Evaluate(const double *body, const MechBreakSink *sink = nullptr);
  /// Force density [N/mm^3] of the owned points (3 per point) from the last sweep.
  std::vector<double>       &Force() { return f_; }
  const std::vector<double> &Force() const { return f_; }
  PetscInt64                 Sweeps() const { return sweeps_; }

  // --- Bonds (read-only views; breaking goes through ZeroBond).
  PetscInt       NumOwned() const { return n_; }
  PetscInt       NumLocal() const { return n_local_; }
  const int32_t *Start() const { return start_.data(); }
  const uint8_t *StencilIndex() const { return stencil_.data(); }
  /// Partner (local point), coefficient k = c g psi V beta (0 = broken) and class of CSR bond b of
  /// owned row i. With point groups the groups hold them (the CSR keeps only the row starts and
  /// stencil indices): a lookup through the row's group and lane; otherwise the CSR arrays. Not
  /// collective.
  int32_t PartnerOf(PetscInt i, int32_t b) const { return compact_ ? slot_local_[grp_base_[GroupEntry(i, b)] + row_group_[i] % kMechLanes] : partner_[b]; }
  float   K(PetscInt i, int32_t b) const { return compact_ ? grp_k_[GroupSlot(i, b)] : k_[b]; }
  uint8_t ClassOf(PetscInt i, int32_t b) const { return compact_ ? grp_cls_[GroupSlot(i, b)] : cls_[b]; }
  /// Bond classes per CSR bond for the row kernels' fused breaking (nullptr with point groups: the
  /// group kernels read the groups' own).
  const uint8_t *ClassArray() const { return compact_ ? nullptr : cls_.data(); }
  /// g of CSR bond b of row i, whose bond in the Domain's CSR is db (ForEachBond, DomainBondOf): the
  /// Domain's MechCorrection, or for a cut body (Setup's keep) its own.
  float SurfaceFactor(PetscInt i, int32_t b, int32_t db) const { return g_.empty() ? dom_->MechCorrection(i, db) : g_[b]; }
  /// f(b, db) for the CSR bonds b of owned row i in order, with their bonds db in the Domain's CSR
  /// (the mechanical bonds are the Domain's MECH bonds of the row between kept points, in order).
  template <class F> void ForEachBond(PetscInt i, F &&f) const
  {
    const Domain &d = *dom_;
    int32_t       b = start_[i];
    for (int32_t db = d.bond_start[i]; b < start_[i + 1]; ++db)
      if (IsMechBond(i, db)) f(b++, db);
  }
  /// The Domain's CSR bond of CSR bond b of row i (a walk of the row). Not collective.
  int32_t DomainBondOf(PetscInt i, int32_t b) const;
  /// {xi_x, xi_y, xi_z, 1/|xi|} of stencil entry s.
  const double *Table(int s) const { return &tab_[4 * (size_t)s]; }
  /// CSR bond b of row i is broken: its k is 0 (Setup checks that every intact bond has k > 0). Not collective.
  bool Broken(PetscInt i, int32_t b) const { return K(i, b) == 0.0f; }
  /// Broken CSR bonds of this rank. Not collective.
  PetscInt64 LocalBrokenBonds() const;
  /// Owned point i is a specimen point with mechanical bonds.
  const std::vector<uint8_t> &Active() const { return active_; }
  /// Break CSR bond b of row i: its k becomes 0 in every copy of the bonds (CSR, point groups; the
  /// half CSR at SyncHalf). Not collective.
  void ZeroBond(PetscInt i, int32_t b);
  /// Copy k to the half CSR of the pair_once kernel (after a batch of ZeroBond). Not collective.
  void SyncHalf();
  /// Row of CSR bond b.
  PetscInt             RowOf(int32_t b) const;
  const Domain        &Dom() const { return *dom_; }
  const BondConstants &Constants() const { return bc_; }
  MPI_Comm             Comm() const { return comm_; }
  PetscInt64           NumPairs() const { return n_pairs_; }

  // --- Sweep layout (benchmarks).
  PetscInt64 LocalDirectedBonds() const { return start_.empty() ? 0 : (PetscInt64)start_[n_]; }
  bool       SweepUsesAvx512() const;
  /// The force sweep this operator runs: "AVX-512 point groups", "AVX-512 rows", "AVX2 point
  /// groups", "portable" or "pair_once".
  const char *SweepKind() const;
  PetscInt64  LocalGroupedBonds() const { return grp_bonds_; }
  bool        FullRow(PetscInt i) const { return start_[i + 1] - start_[i] == rowtab_n_; }
  PetscInt64  LocalGroupSlots() const { return (PetscInt64)grp_k_.size(); }
  /// Half-group entries the AVX2 sweep visits (4 lane slots each) and all of them (2 per group and entry).
  PetscInt64 LocalSweptEntries() const;
  PetscInt64 LocalHalfEntries() const { return 2 * (PetscInt64)grp_base_.size(); }

private:
  bool           IsMechBond(PetscInt i, int32_t db) const
  {
    const int32_t q = dom_->Partner(i, db);
    return (dom_->FlagsOf(i, q) & BOND_MECH) && (kept_.empty() || (kept_[i] && kept_[q]));
  }
  PetscErrorCode KeptSurfaceCorrection(std::vector<double> *g) const;
  /// The coefficient c g V beta of Domain bond db of row i (0 if broken); g from gkept when given.
  float MechCoefficient(PetscInt i, int32_t db, const std::vector<double> &gkept) const;
  void           RebuildHalf();
  /// Find the point groups (MechPointGroups) and the remaining rows. Not collective.
  void BuildPointGroups(const std::vector<double> &gkept); // gkept: a cut body's own g per Domain bond, else empty
  /// Copy u4 into the structure-of-arrays state in lattice order (before a grouped sweep).
  void           FillGroupState();
  /// The runs of entries with some k != 0 of every half group (MechPointGroups::act), from grp_k_.
  /// Not collective.
  void BuildActiveEntries();
  const uint8_t *oct() const { return oct_.empty() ? nullptr : oct_.data(); }
  /// (group, stencil entry) of CSR bond b of a grouped row i, and its lane slot.
  size_t GroupEntry(PetscInt i, int32_t b) const { return (size_t)(row_group_[i] / kMechLanes) * rowtab_n_ + stencil_[b]; }
  size_t GroupSlot(PetscInt i, int32_t b) const { return GroupEntry(i, b) * kMechLanes + row_group_[i] % kMechLanes; }

  const Domain *dom_ = nullptr;
  BondConstants bc_;
  MechKernel    kernel_       = MECH_KERNEL_BOTH_ENDS;
  bool          point_groups_ = true;
  MPI_Comm      comm_         = MPI_COMM_NULL;
  PetscInt      n_ = 0, n_local_ = 0; // owned, owned + ghosts

  // Mechanical CSR over owned points (MECH bonds only), rows in the Domain's stencil order.
  std::vector<int32_t> start_, partner_;
  std::vector<uint8_t> stencil_, cls_;
  std::vector<float>   k_;    // 0 = broken
  std::vector<float>   g_;    // per CSR bond for a cut body with its own surface correction, else empty (the Domain's MechCorrection)
  std::vector<uint8_t> kept_; // per local point for a cut body (Setup's keep), else empty (all kept)
  // Half CSR (partner > i) for the once-per-pair kernel.
  std::vector<int32_t> hstart_, hpartner_, hbond_;
  std::vector<uint8_t> hstencil_;
  std::vector<float>   hk_;

  std::vector<double>  tab_;    // 4 per stencil entry: xi, 1/|xi|
  std::vector<double>  rowtab_; // the same, structure of arrays padded to kMechLanes (MechRowTable)
  int32_t              rowtab_n_ = -1;
  std::vector<double>  u4_; // 4 per local point: u, h (storage of state_)
  std::vector<double>  f_, f_local_, scratch_;
  std::vector<uint8_t> active_;
  // Point groups (AVX-512 both_ends): lattice order of the local points, the groups and the rows
  // swept by the row kernel (all others).
  std::vector<int32_t> lex_pos_; // local point -> slot of the lattice-ordered state copy
  std::vector<double>  soa_;     // 4 arrays of n_local + 8: u_x, u_y, u_z, h
  std::vector<int32_t> grp_rows_, grp_self_, grp_base_, rest_rows_;
  std::vector<float>   grp_k_;
  std::vector<uint8_t> grp_cls_;
  std::vector<uint8_t> grp_act_;       // AVX2: runs of active entries per half group (MechPointGroups::act), empty when ns > 255
  std::vector<int32_t> grp_act_start_; // first run per half group: 2 per group + 1
  PetscInt64           zeroed_since_act_ = 0; // group slots zeroed by ZeroBond since the last BuildActiveEntries
  static constexpr int kActRefresh = 200;     // rebuild the lists once 1/200 of the group slots were zeroed
  bool                 skip_empty_ = true;    // -mech_skip_empty_entries
  std::vector<uint8_t> oct_;       // stencil octets per row (MechStencilOctets), empty when rows are not in stencil order
  std::vector<int32_t> row_group_;  // per owned row: 8 g + lane, or -1
  std::vector<int32_t> slot_local_; // state slot -> local point (-1 for holes), when compact_
  bool                 compact_ = false; // the groups hold partner, k and class (9 B per directed bond less in the CSR)
  size_t               soa_n_     = 0;
  PetscInt64           grp_bonds_ = 0; // directed bonds held by the groups
  PetscInt64           n_pairs_ = 0, sweeps_ = 0;
  Vec                  state_ = nullptr;
};

} // namespace pdshrink
