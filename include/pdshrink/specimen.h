#pragma once
/// Specimen geometry (module "geom", options prefix -geom_). Pure geometry, no PETSc objects.
///
/// Cylinder: axis along z through (0,0), base at z = 0, radius R = diameter/2, height H.
/// Box: [0,lx] x [0,ly] x [0,lz].  All lengths in mm.
#include <array>
#include <cmath>

namespace pdshrink {

enum SpecimenType { SPECIMEN_CYLINDER, SPECIMEN_BOX };

/// Drying faces as bits. For a cylinder the lateral face is FACE_LATERAL.
enum FaceBits : unsigned {
  FACE_ZMIN    = 1u << 0, // bottom
  FACE_ZMAX    = 1u << 1, // top
  FACE_XMIN    = 1u << 2, // box only
  FACE_XMAX    = 1u << 3,
  FACE_YMIN    = 1u << 4,
  FACE_YMAX    = 1u << 5,
  FACE_LATERAL = FACE_XMIN | FACE_XMAX | FACE_YMIN | FACE_YMAX, // cylinder mantle, or all box sides
  FACE_ALL     = 63u,
};

struct Specimen {
  SpecimenType type     = SPECIMEN_CYLINDER;
  double       diameter = 9.0, height = 18.0; // cylinder [mm]
  double       lx = 1.0, ly = 1.0, lz = 1.0;  // box [mm]
  unsigned     drying_faces = FACE_ALL;

  double Radius() const { return 0.5 * diameter; }
  /// Height along z of either kind.
  double ZLength() const { return type == SPECIMEN_CYLINDER ? height : lz; }

  /// Material (specimen) point test: r <= R and 0 < z < H (cylinder), open box otherwise.
  /// tol absorbs round-off of lattice coordinates.
  bool Contains(const double x[3], double tol = 0.0) const
  {
    if (type == SPECIMEN_CYLINDER) {
      const double R = Radius();
      return x[0] * x[0] + x[1] * x[1] <= (R + tol) * (R + tol) && x[2] > -tol && x[2] < height + tol;
    }
    return x[0] > -tol && x[0] < lx + tol && x[1] > -tol && x[1] < ly + tol && x[2] > -tol && x[2] < lz + tol;
  }

  /// Distance from an interior point to the specimen surface (negative outside, approximate there).
  double DistanceToSurface(const double x[3]) const
  {
    if (type == SPECIMEN_CYLINDER) {
      const double r = std::sqrt(x[0] * x[0] + x[1] * x[1]);
      return std::fmin(Radius() - r, std::fmin(x[2], height - x[2]));
    }
    return std::fmin(std::fmin(std::fmin(x[0], lx - x[0]), std::fmin(x[1], ly - x[1])), std::fmin(x[2], lz - x[2]));
  }

  /// Distance from an interior point to the nearest *drying* face (+inf when none dries).
  double DistanceToDryingFace(const double x[3]) const
  {
    double d = INFINITY;
    if (drying_faces & FACE_ZMIN) d = std::fmin(d, x[2]);
    if (drying_faces & FACE_ZMAX) d = std::fmin(d, ZLength() - x[2]);
    if (type == SPECIMEN_CYLINDER) {
      if (drying_faces & FACE_LATERAL) d = std::fmin(d, Radius() - std::sqrt(x[0] * x[0] + x[1] * x[1]));
    } else {
      if (drying_faces & FACE_XMIN) d = std::fmin(d, x[0]);
      if (drying_faces & FACE_XMAX) d = std::fmin(d, lx - x[0]);
      if (drying_faces & FACE_YMIN) d = std::fmin(d, x[1]);
      if (drying_faces & FACE_YMAX) d = std::fmin(d, ly - x[1]);
    }
    return d;
  }

  /// Volume [mm^3].
  double Volume() const { return type == SPECIMEN_CYLINDER ? M_PI * Radius() * Radius() * height : lx * ly * lz; }
};

} // namespace pdshrink
