#pragma once
/// The partitioned point cloud with its bonds: what every physics module reads.
///
/// Local numbering: owned points 0..n_owned-1 in the partition's numbering order (global PETSc
/// index rstart + l), then ghosts n_owned..n_owned+n_ghost-1 sorted by global index. Ghosts are
/// exactly the off-rank partners of owned points. Bonds are stored once per owned point in CSR
/// form (directed: a pair of owned points appears in both rows): per bond the partner's local
/// index, the stencil entry (which gives xi, |xi| and beta), the flags (class, MECH, FLOW) and
/// the two surface-correction factors, each computed from per-point data where it can be.
///
/// Stored bonds: MECH = both ends non-shell; FLOW = no aggregate end and at least one paste end.
#include <cstdint>
#include <vector>

#include <petscvec.h>

#include "pdshrink/lattice.h"
#include "pdshrink/partition.h"

namespace pdshrink {

enum BondClass : uint8_t { BOND_PASTE = 0, BOND_AGGREGATE = 1, BOND_ITZ = 2 };
enum BondFlag : uint8_t { BOND_CLASS_MASK = 3, BOND_MECH = 4, BOND_FLOW = 8 };

/// One bit per Domain CSR bond (e.g. "broken"): an eighth of a byte array (2 MB instead of 17 MB
/// at paper scale, the crack measures' largest transient).
class BondBits {
public:
  BondBits() = default;
  explicit BondBits(size_t n, bool value = false) { Assign(n, value); }
  void Assign(size_t n, bool value = false)
  {
    std::vector<uint64_t>((n + 63) / 64, value ? ~uint64_t(0) : 0).swap(w_);
    n_ = n;
  }
  void   Set(size_t b) { w_[b >> 6] |= uint64_t(1) << (b & 63); }
  bool   operator[](size_t b) const { return (w_[b >> 6] >> (b & 63)) & 1; }
  size_t size() const { return n_; }
  void   Release()
  {
    std::vector<uint64_t>().swap(w_);
    n_ = 0;
  }

private:
  std::vector<uint64_t> w_;
  size_t                n_ = 0;
};

/// Resident memory of this rank now and at its peak [MB] (/proc/self/statm, getrusage). Not collective.
void ResidentMemory(double *current_mb, double *peak_mb);
/// When set (-run_memory_phases), MemoryPhase prints one line per set-up phase. Not collective.
extern bool g_memory_phases;
/// With g_memory_phases: "memory after <phase>: now .. MB, peak .. MB (sums over ranks)". Collective.
PetscErrorCode MemoryPhase(MPI_Comm comm, const char *phase);

class Domain {
public:
  /// Build lattice, partition, phases, bonds, ghosts and surface corrections. Collective.
  /// phases may be null (homogeneous paste).
  PetscErrorCode Build(MPI_Comm comm, const GeomOptions &geom, const PartitionOptions &part, const PhaseFunction *phases);
  ~Domain();

  /// A ghosted Vec of block size bs (1 or 3) over all points. Collective. Caller destroys it.
  PetscErrorCode CreateGhostVec(PetscInt bs, Vec *v) const;

  /// Print counts, partition quality and memory. Collective.
  PetscErrorCode PrintSummary() const;

  MPI_Comm    comm = MPI_COMM_NULL;
  PetscMPIInt rank = 0, size = 1;
  GeomOptions geom;
  Lattice     lattice;
  Stencil     stencil;
  Partition   partition;

  PetscInt n_owned = 0, n_ghost = 0, n_global = 0, rstart = 0;
  double   dx = 0, delta = 0, volume = 0; // point volume dx^3 [mm^3]
  double   calibration = 1;               // pi delta^4 / sum_j beta_j |xi_j| V_j (1 when off)

  // Per local point (owned, then ghosts).
  std::vector<double>   x;        // reference coordinates, interleaved xyz [mm]
  std::vector<int64_t>  natural;  // natural lattice id
  std::vector<uint8_t>  phase;    // PointPhase
  std::vector<int32_t>  particle; // aggregate particle id or -1
  std::vector<PetscInt> ghosts;   // global index of ghost l - n_owned

  // CSR bonds of owned points: bond b of point l, bond_start[l] <= b < bond_start[l + 1], in
  // stencil order. A full row (every stencil entry a stored bond: the bulk, 71 % of the points
  // of the paper lattice) stores nothing per bond: its partner is the local cell grid at the
  // entry's offset and its entry is b - bond_start[l]. The other rows store partner and entry.
  // The flags come from the two points' phases and particles. A bond's index b (for BondBits and
  // per-bond factors) is the same either way.
  std::vector<int32_t> bond_start; // n_owned + 1

  /// Number of CSR bonds (the size of a per-bond array). Not collective.
  size_t NumBonds() const { return bond_start.empty() ? 0 : (size_t)bond_start.back(); }
  /// The bonds of one row: bond bond_start[l] + q has partner base[idx[q]] and stencil entry
  /// entry[q] (a full row: base is the point's cell in the grid, idx the entries' offsets, entry
  /// the identity; another row: its stored partners and entries, idx the identity).
  struct BondRow {
    const int32_t *base, *idx;
    const uint8_t *entry;
    int32_t        b0, n;
    int32_t        Partner(int32_t q) const { return base[idx[q]]; }
    int            Stencil(int32_t q) const { return entry[q]; }
  };
  BondRow Row(PetscInt l) const
  {
    const int32_t x = row_x_[l], b0 = bond_start[l], n = bond_start[l + 1] - b0;
    if (x < 0) return {grid_.data() + cell_[l], grid_off_.data(), iota8_.data(), b0, n};
    return {x_partner_.data() + x, iota32_.data(), x_stencil_.data() + x, b0, n};
  }
  /// Local index of the partner of bond b of owned point l. Not collective.
  int32_t Partner(PetscInt l, int32_t b) const { return Row(l).Partner(b - bond_start[l]); }
  /// Stencil entry of bond b of owned point l. Not collective.
  int StencilOf(PetscInt l, int32_t b) const { return Row(l).Stencil(b - bond_start[l]); }
  /// For a paste point, the bond to local point q is a flow bond exactly when q is not aggregate
  /// (BondFlags). Not collective.
  bool FlowFromPaste(PetscInt q) const { return phase[q] != PHASE_AGGREGATE; }
  /// Flags (class, BOND_MECH, BOND_FLOW) of the bond between local points l and q. Not collective.
  uint8_t FlagsOf(PetscInt l, PetscInt q) const { return BondFlags(phase[l], phase[q], particle[l], particle[q]); }
  /// Flags of bond b of owned point l. Not collective.
  uint8_t Flags(PetscInt l, int32_t b) const { return FlagsOf(l, Partner(l, b)); }
  /// Class and kind of a bond from its ends' phases and particle ids; 0 when it is no bond
  /// (shell-shell, shell-aggregate). Not collective.
  static uint8_t BondFlags(uint8_t pi, uint8_t pq, int32_t ai, int32_t aq)
  {
    uint8_t flag = 0;
    if (pi != PHASE_SHELL && pq != PHASE_SHELL) flag |= BOND_MECH;
    if (pi != PHASE_AGGREGATE && pq != PHASE_AGGREGATE && (pi == PHASE_PASTE || pq == PHASE_PASTE)) flag |= BOND_FLOW;
    if (!flag) return 0;
    if (pi == PHASE_AGGREGATE && pq == PHASE_AGGREGATE && ai == aq) return flag | BOND_AGGREGATE;
    if (pi == PHASE_AGGREGATE || pq == PHASE_AGGREGATE) return flag | BOND_ITZ;
    return flag | BOND_PASTE;
  }
  /// Owned points with a full row (global, for reports and tests).
  int64_t n_full_rows = 0;

  /// Mechanical surface correction of bond b of owned point l (1 without correction or on a bond
  /// that is not MECH): computed from two per-point factors like FlowCorrection, so the Domain
  /// stores no per-bond array for it. Not collective.
  float MechCorrection(PetscInt l, int32_t b) const
  {
    if (gm_point_.empty()) return 1.0f;
    const int32_t q = Partner(l, b);
    if (!(FlagsOf(l, q) & BOND_MECH)) return 1.0f;
    return CorrectionOf(&gm_point_[3 * (size_t)l], &gm_point_[3 * (size_t)q], &unit_[3 * (size_t)StencilOf(l, b)]);
  }

  /// Flow surface correction of bond b of owned point l (1 without correction or on a bond that
  /// is not FLOW): computed from two per-point factors, so the Domain stores no per-bond array for
  /// it (the flow reads it once, in its set-up). Not collective.
  float FlowCorrection(PetscInt l, int32_t b) const
  {
    if (gf_point_.empty()) return 1.0f;
    const int32_t q = Partner(l, b);
    if (!(FlagsOf(l, q) & BOND_FLOW)) return 1.0f;
    return CorrectionOf(&gf_point_[3 * (size_t)l], &gf_point_[3 * (size_t)q], &unit_[3 * (size_t)StencilOf(l, b)]);
  }

  // Counts (global, for reports and tests).
  int64_t n_specimen_points = 0, n_shell_points = 0, n_shell_without_bond = 0;
  int64_t n_bonds_mech = 0, n_bonds_flow = 0; // pairs, each counted once
  int64_t cut_pairs = 0;                      // bond pairs with ends on different ranks

private:
  PetscErrorCode BuildBonds(const PhaseFunction *phases);
  PetscErrorCode SurfaceCorrection();
  /// g = 1/sqrt(sum_a (n_a/gbar_a)^2), gbar_a the mean of the two points' factors, n the unit xi.
  static float CorrectionOf(const double *fi, const double *fj, const double *n);

  std::vector<double> gm_point_; // mechanical correction factors, 3 per local point (empty without correction)
  std::vector<double> gf_point_; // flow correction factors, 3 per local point (empty without correction)
  std::vector<double> unit_;     // xi/|xi|, 3 per stencil entry

  std::vector<int32_t> row_x_;     // per owned point: start of its row in x_partner_/x_stencil_, -1 for a full row
  std::vector<int32_t> x_partner_; // partners of the rows that are not full
  std::vector<uint8_t> x_stencil_; // their stencil entries
  std::vector<int32_t> cell_;      // per owned point: its cell in grid_
  std::vector<int32_t> grid_;      // cells of the owned points' box widened by the reach: the local index of the cell's point, or -1
  std::vector<int32_t> grid_off_;  // per stencil entry: its offset in grid_
  std::vector<int32_t> iota32_;    // 0, 1, ..., ns - 1
  std::vector<uint8_t> iota8_;     // the same as bytes
};

} // namespace pdshrink
