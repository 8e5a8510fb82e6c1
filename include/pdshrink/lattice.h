#pragma once
/// Specimen options (-geom_) and the simple cubic lattice of material and drying-shell points.
///
/// Lattice convention (docs/model.md §2.1): cylinder points at x = i dx, y = j dx, z = (k + 1/2) dx, so the
/// axis passes through a point; box points at cell centres ((i,j,k) + 1/2) dx. Natural order is
/// lexicographic in (k, j, i) over active points (specimen and shell). Each (j,k) row of active
/// points is one contiguous i interval, so a row table of O(n_j n_k) entries maps (i,j,k) to its
/// natural id in O(1) without any per-point global array.
#include <cmath>
#include <cstdint>
#include <vector>

#include "pdshrink/petsc_compat.h"
#include "pdshrink/specimen.h"

namespace pdshrink {

enum PartialVolume { PV_LINEAR, PV_FULL, PV_LINEAR_EXTENDED };
extern const char *const PartialVolumes[];
extern const char *const SpecimenTypeNames[];

enum PointPhase : uint8_t { PHASE_PASTE = 0, PHASE_AGGREGATE = 1, PHASE_SHELL = 2 };

/// Geometry and lattice parameters (options prefix -geom_).
struct GeomOptions {
  Specimen      specimen;
  double        dx           = 0.2;   // lattice spacing [mm]
  double        m            = 3.015; // horizon factor, delta = m dx [-]
  PetscInt      shell_layers = 3;     // drying-shell layers n_s [-]
  PartialVolume volume       = PV_LINEAR;
  PetscBool     calibrate    = PETSC_TRUE; // lattice calibration of micromoduli
  PetscBool     surface_corr = PETSC_TRUE; // energy surface correction

  double Delta() const { return m * dx; }
  /// Largest bond length stored: delta, or delta + dx/2 for PV_LINEAR_EXTENDED.
  double BondReach() const { return volume == PV_LINEAR_EXTENDED ? Delta() + 0.5 * dx : Delta(); }
};

/// Read -geom_* options and check them against each other. Collective.
PetscErrorCode GeomProcessOptions(MPI_Comm comm, GeomOptions *opt);

/// One bond offset of the lattice stencil.
struct StencilEntry {
  int    d[3];   // integer offset
  double length; // |xi| [mm]
  double beta;   // partial-volume factor
};

/// The bond stencil: all integer offsets with |xi| <= reach (1e-9 dx tolerance), sorted so that
/// entry s and entry Opposite(s) are mirror images. At m = 3.015: 122 entries (178 extended).
struct Stencil {
  std::vector<StencilEntry> entries;
  std::vector<int>          opposite;
  int                       reach_cells = 0; // max |d_a|
  double                    bulk_sum_xi = 0; // sum_j beta_j |xi_j| V_j of a bulk point [mm^4]
  static Stencil            Build(const GeomOptions &opt);
};

/// Lattice point set of specimen + shell with O(1) natural-id lookup. Not collective; identical
/// on every rank.
class Lattice {
public:
  PetscErrorCode Build(const GeomOptions &opt);

  /// Natural id of lattice cell (i,j,k) or -1 when the cell holds no active point.
  int64_t NaturalId(int i, int j, int k) const
  {
    if (j < j0_ || j >= j0_ + nj_ || k < k0_ || k >= k0_ + nk_) return -1;
    const Row &r = rows_[(size_t)(k - k0_) * nj_ + (j - j0_)];
    if (i < r.lo || i > r.hi) return -1;
    return r.offset + (i - r.lo);
  }
  void Coordinates(int i, int j, int k, double x[3]) const
  {
    x[0] = (i + off_[0]) * dx_;
    x[1] = (j + off_[1]) * dx_;
    x[2] = (k + off_[2]) * dx_;
  }
  /// Lattice cell of a lattice point's coordinates (rounded). Not collective.
  void CellOf(const double x[3], int *i, int *j, int *k) const
  {
    *i = (int)std::lround(x[0] / dx_ - off_[0]);
    *j = (int)std::lround(x[1] / dx_ - off_[1]);
    *k = (int)std::lround(x[2] / dx_ - off_[2]);
  }
  /// True when (i,j,k) is a specimen (material) point, false for shell or inactive cells.
  bool IsSpecimen(int i, int j, int k) const;
  /// True when the position is a shell location: outside the specimen, beyond drying faces only,
  /// ignoring the shell thickness (used to detect a shell that is too thin).
  bool BeyondDryingFacesOnly(int i, int j, int k) const;

  int64_t         NumPoints() const { return n_points_; }
  int64_t         NumSpecimenPoints() const { return n_specimen_; }
  int             I0() const { return i0_; }
  int             J0() const { return j0_; }
  int             K0() const { return k0_; }
  int             NI() const { return ni_; }
  int             NJ() const { return nj_; }
  int             NK() const { return nk_; }
  double          Dx() const { return dx_; }
  const Specimen &GetSpecimen() const { return spec_; }

  /// Visit the active points in natural order: f(i, j, k, natural_id).
  template <class F> void ForEach(F &&f) const
  {
    for (int k = k0_; k < k0_ + nk_; ++k)
      for (int j = j0_; j < j0_ + nj_; ++j) {
        const Row &r = rows_[(size_t)(k - k0_) * nj_ + (j - j0_)];
        for (int i = r.lo; i <= r.hi; ++i) f(i, j, k, r.offset + (i - r.lo));
      }
  }
  /// Inverse of NaturalId by binary search over rows: O(log rows).
  void Cell(int64_t id, int *i, int *j, int *k) const;

private:
  struct Row {
    int     lo = 0, hi = -1;
    int64_t offset = 0;
  };
  bool             InShell(const double x[3]) const;
  Specimen         spec_;
  double           dx_ = 0, off_[3] = {0, 0, 0};
  double           shell_ = 0; // shell thickness n_s dx [mm]
  int              i0_ = 0, j0_ = 0, k0_ = 0, ni_ = 0, nj_ = 0, nk_ = 0;
  std::vector<Row> rows_;
  int64_t          n_points_ = 0, n_specimen_ = 0;
};

} // namespace pdshrink
