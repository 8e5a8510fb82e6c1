#pragma once
/// Crack measures (docs/model.md §7): from the broken mechanical bonds, each pair counted
/// once with weight w_ij = g_ij V_i V_j beta_ij:
///   area A = sum w / beta_A,  volume V = sum w max(0, |y_j - y_i| - (1 + s*_ij)|xi|) / beta_V,
///   average width V/A, length A/dx,
/// with beta_A = sum_{xi_z>0} xi_z V beta and beta_V = sum_{xi_z>0} xi_z^2/|xi| V beta of a bulk
/// point (lattice plane z = const). Every measure is split by the bond midpoint: 'surface' within
/// delta of a drying face, else 'near aggregate' when the midpoint is within delta of an aggregate
/// point, else 'internal': a property of the pair, independent of the partition.
#include <cstdint>

#include "pdshrink/domain.h"

namespace pdshrink {

enum CrackRegion { CRACK_SURFACE = 0, CRACK_NEAR_AGGREGATE = 1, CRACK_INTERNAL = 2, CRACK_TOTAL = 3 };
extern const char *const CrackRegionNames[];

struct CrackMeasure {
  double  area   = 0; // [mm^2]
  double  volume = 0; // [mm^3]
  double  length = 0; // A / dx [mm] (the paper's "crack length")
  double  width  = 0; // V / A [mm]
  int64_t bonds  = 0; // broken bond pairs
};

struct CrackReport {
  CrackMeasure region[4];
  int64_t      damaged_points   = 0; // specimen points with D >= damage_threshold
  double       damage_threshold = 0.3;
};

/// The normalising constants beta_A, beta_V [mm^4] of the Domain's stencil. Not collective.
void CrackConstants(const Domain &d, double *beta_A, double *beta_V);

/// Measure the cracks. broken: a bit per CSR bond, set when broken (null: none broken
/// flags). u_local: displacements of owned and ghost points (xyz, ghosts up to date).
/// h_local: half free stretch h_i per local point, s*_ij = h_i + h_j (Mechanics::LocalHalfFreeStretch;
/// null: s* = 0). The opening of a bond is BondOpening (kernels_bond.h). Collective.
PetscErrorCode MeasureCracks(const Domain &d, const BondBits *broken, const double *u_local, const double *h_local, CrackReport *rep);

/// One line per region on stdout (rank 0). Collective.
PetscErrorCode PrintCracks(MPI_Comm comm, double time, const CrackReport &rep);

} // namespace pdshrink
