#pragma once
/// Meso-structure (module "meso", options prefix -meso_): aggregate particles of equal volume
/// to a sphere of diameter d, placed by random sequential addition at reduced size and then
/// densified by grow-and-shake Monte Carlo with exact convex tests (see shapes.h), until every
/// particle has its full size with the required gaps to its neighbours and to the surface.
/// Generation runs on rank 0 and is broadcast, so the table is bitwise identical on all ranks and
/// independent of the number of ranks. All lengths in mm.
#include <hdf5.h>

#include <memory>
#include <string>
#include <vector>

#include "pdshrink/petsc_compat.h"
#include "pdshrink/shapes.h"
#include "pdshrink/specimen.h"

namespace pdshrink {

struct MesoOptions {
  PetscBool                      none            = PETSC_FALSE;    // no aggregates: homogeneous paste
  std::vector<ShapeKind>         shapes          = {SHAPE_SPHERE}; // one shape, or a mix with shape_fractions
  std::vector<double>            shape_fractions = {1.0};          // share of the aggregate volume per shape [-]
  double                         fraction        = 0.40;           // aggregate volume fraction [-]
  double                         diameter        = 3.0;            // equivalent-sphere diameter [mm]
  std::vector<double>            grading_sizes;                    // equivalent diameters of the size classes [mm]
  std::vector<double>            grading_fractions;                // share of the aggregate volume per class [-]
  std::string                    vertex_file;                      // convex particles as vertex lists (shape "hull")
  std::vector<std::vector<Vec3>> hull_points;                      // the file's particles (read on rank 0, broadcast)
  double                         gap_particles = 0.1;              // minimum particle-particle gap [mm]
  double                         gap_surface   = 0.1;              // minimum particle-surface gap [mm]
  PetscInt                       seed          = 1;                // std::mt19937_64 seed
  double                         max_time      = 60.0;             // wall-time bound on the densification [s]
};

/// Reads -meso_* in one options block and validates them. dx > 0 [mm] sets the default gaps
/// (dx/2); dx <= 0 keeps the gaps already in opt (pdshrink: 0.1 mm, the default scene).
/// Collective.
PetscErrorCode MesoProcessOptions(MPI_Comm comm, MesoOptions *opt, double dx = 0.2);

/// Reads a vertex file ("x y z" per line, '#' comments, a blank line separates particles) on
/// rank 0 and broadcasts it; errors (unreadable file, bad line, fewer than 4 or coplanar
/// vertices) are raised on every rank. Collective.
PetscErrorCode MesoReadVertexFile(MPI_Comm comm, const std::string &path, std::vector<std::vector<Vec3>> *particles);

/// Checks that depend on the specimen: at least one particle, every particle fits with the
/// surface gaps. Collective (same result on every rank).
PetscErrorCode MesoCheckOptions(MPI_Comm comm, const MesoOptions &opt, const Specimen &specimen);

struct MesoParticle {
  int       id   = -1;
  ShapeKind kind = SHAPE_SPHERE;
  int       body = 0;       // index into Mesostructure::bodies
  Particle  geometry;       // centre [mm], rotation (body -> world), scale (size / body size)
  double    volume     = 0; // [mm^3]
  double    sphericity = 1;
};

struct Mesostructure {
  std::vector<std::shared_ptr<const ConvexBody>> bodies; // body-frame shapes at diameter d
  std::vector<MesoParticle>                      particles;
  double                                         generation_time = 0.0; // wall time of the placement on rank 0 [s]
  int                                            sweeps          = 0;   // Monte Carlo sweeps of the densification
  double                                         initial_scale   = 1.0; // size factor at which random sequential addition succeeded
  int                                            starts          = 0;   // random sequential additions (a start jammed after 12000 sweeps is redone)
  /// Orientation order of the body z axis u = R e_z: <P2(u.e_z)> (0 for isotropic, 1 all along z)
  /// and the largest eigenvalue of Q = <(3 u u^T - I)/2> (about 2.2/sqrt(N)-ish for isotropic).
  double order_p2z = 0.0, order_nematic = 0.0;

  /// Id of the particle that contains x (closed set), or -1. O(1) on average (cell grid).
  /// Not collective.
  int Locate(const double x[3]) const;
  /// Sum of the particle volumes / specimen volume.
  double NominalFraction(const Specimen &specimen) const;
  /// Rebuilds the locator grid and the order parameters from the particle table.
  void Finalize();

  struct CellGrid {
    Vec3             lo   = Vec3::Zero();
    double           h    = 1.0;
    int              n[3] = {0, 0, 0};
    std::vector<int> start, items; // CSR: particle ids whose bounding box touches each cell
  } locator;
};

/// Places the particles. Collective; deterministic for a given -meso_seed and independent of the
/// number of ranks. Fails (on all ranks, within -meso_max_time) stating the fraction reached.
PetscErrorCode MesoGenerate(MPI_Comm comm, const MesoOptions &opt, const Specimen &specimen, Mesostructure *meso);

/// Minimum exact (GJK) particle-particle gap and particle-surface gap [mm]; +inf when undefined.
void MesoMinimumGaps(const Mesostructure &meso, const Specimen &specimen, double *gap_particles, double *gap_surface);

/// Prints counts per shape, nominal and lattice fractions, exact minimum gaps, sphericity per
/// shape, the orientation order parameters and the generation time. Collective.
PetscErrorCode MesoPrintSummary(MPI_Comm comm, const Mesostructure &meso, const Specimen &specimen, double lattice_fraction);

/// Writes group /mesostructure (datasets shape, center, rotation, scale, volume, sphericity, and
/// each polyhedron's vertices [mm] in vertices + vertex_offset: see pdshrink/tables.h).
/// Collective over the file's communicator when the file uses the MPI-IO driver: every rank
/// creates the datasets, rank 0 alone selects the data.
PetscErrorCode MesoWriteHDF5(hid_t file, const Mesostructure &meso);

} // namespace pdshrink
