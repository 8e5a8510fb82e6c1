#pragma once
/// Convex aggregate shapes (part of module "meso"). Pure geometry: no PETSc, no MPI.
///
/// A ConvexBody lives in its body frame with the centroid at the origin; all lengths in mm.
/// A Particle places a body in the specimen: x_world = center + scale * rotation * x_body.
/// Exact tests: point-in-particle (half-spaces), GJK distance (Gilbert, Johnson & Keerthi 1988,
/// spheres as a point core plus a margin), SAT overlap for polyhedron pairs, and the gap from a
/// particle to the specimen surface.
#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "pdshrink/specimen.h"

namespace pdshrink {

enum ShapeKind { SHAPE_SPHERE, SHAPE_CUBE, SHAPE_OCTAHEDRON, SHAPE_DODECAHEDRON, SHAPE_ICOSAHEDRON, SHAPE_HULL };
/// PETSc enum-list format: names, enum name, prefix, nullptr.
extern const char *const ShapeKinds[];
constexpr int            NUM_SHAPE_KINDS = 6;

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

/// Face plane n.x <= h in the body frame, |n| = 1.
struct Plane {
  Vec3   n;
  double h;
};

/// A convex body in its body frame (centroid at the origin).
struct ConvexBody {
  ShapeKind                       kind   = SHAPE_SPHERE;
  double                          radius = 0.0;       // sphere radius [mm] (sphere only)
  std::vector<Vec3>               vertices;           // hull vertices [mm] (polyhedra)
  std::vector<std::array<int, 3>> triangles;          // outward-oriented hull triangles (vertex indices)
  std::vector<Plane>              faces;              // merged coplanar face planes
  std::vector<Vec3>               edge_dirs;          // unique unit edge directions (SAT axes)
  double                          volume       = 0.0; // [mm^3]
  double                          inradius     = 0.0; // largest inscribed sphere [mm]
  Vec3                            incenter     = Vec3::Zero();
  double                          circumradius = 0.0; // max |x| over the body: bounding sphere [mm]

  bool IsSphere() const { return kind == SHAPE_SPHERE; }
  /// Body-frame support point: argmax_{x in body} d.x.
  Vec3 Support(const Vec3 &d) const;
  /// Half-space test in the body frame; tol > 0 enlarges the body.
  bool Contains(const Vec3 &x, double tol = 0.0) const;
  /// Psi = inscribed-sphere volume / volume.
  double Sphericity() const;
};

/// Canonical (unscaled) vertex set of a regular solid, the same lists tools/render_meso.py uses.
std::vector<Vec3> RegularSolidVertices(ShapeKind kind);

/// Convex hull of a point set (incremental, O(n^2)). Returns false with a reason in *err when the
/// points are fewer than 4, collinear or coplanar (relative tolerance 1e-9 of the extent).
/// On success the body is translated so its centroid is at the origin; volume, faces, edges,
/// circumradius and inradius (Chebyshev centre by a small simplex LP) are filled.
bool MakeHullBody(const std::vector<Vec3> &points, ShapeKind kind, ConvexBody *body, std::string *err);

/// Shape scaled to the volume of a sphere of diameter d (pi d^3 / 6). For SHAPE_HULL use
/// MakeHullBodyEquivalent instead.
ConvexBody MakeShape(ShapeKind kind, double equivalent_diameter);
bool       MakeHullBodyEquivalent(const std::vector<Vec3> &points, double equivalent_diameter, ConvexBody *body, std::string *err);

/// Chebyshev centre of {x : n_i.x <= h_i}: maximise r subject to n_i.c + r <= h_i.
/// Requires the origin to be strictly interior (h_i > 0). Returns r and the centre.
double ChebyshevCenter(const std::vector<Plane> &planes, Vec3 *center);

/// A body placed in the specimen.
struct Particle {
  std::shared_ptr<const ConvexBody> body;
  Vec3                              center   = Vec3::Zero();
  Mat3                              rotation = Mat3::Identity(); // body -> world
  double                            scale    = 1.0;

  /// World support point of the *core* (sphere: its centre; polyhedron: itself).
  Vec3 CoreSupport(const Vec3 &d) const;
  /// Margin around the core: scale * radius for a sphere, 0 for a polyhedron.
  double Margin() const { return body->IsSphere() ? scale * body->radius : 0.0; }
  Vec3   Support(const Vec3 &d) const;
  bool   Contains(const Vec3 &x, double tol = 0.0) const;
  double BoundingRadius() const { return scale * body->circumradius; }
  double Volume() const { return scale * scale * scale * body->volume; }
  /// World coordinates of the vertices (polyhedra).
  std::vector<Vec3> WorldVertices() const;
  /// Axis-aligned bounding box: lo, hi.
  void BoundingBox(Vec3 *lo, Vec3 *hi) const;
};

/// Result of a GJK distance query.
struct DistanceResult {
  double distance = 0.0;   // Euclidean distance between the particles (0 if they intersect)
  double lower    = 0.0;   // certified lower bound (distance - lower <= tolerance)
  Vec3   point_a, point_b; // witness points (meaningful when distance > 0)
  bool   intersect  = false;
  int    iterations = 0;
};

/// GJK distance between two convex particles. Stops early (with a certified bound) when the
/// lower bound exceeds stop_above, or the upper bound drops below stop_below. warm, if given,
/// holds a start direction (zero: none) and receives the final one (warm start for the same pair).
DistanceResult GJKDistance(const Particle &a, const Particle &b, double stop_above = INFINITY, double stop_below = -1.0, Vec3 *warm = nullptr);

/// Exact overlap (closed sets intersect): SAT for two polyhedra, GJK otherwise.
bool Overlap(const Particle &a, const Particle &b);
/// Separating-axis test for two polyhedra (face normals of both and edge cross products).
bool OverlapSAT(const Particle &a, const Particle &b);

/// Smallest distance from the particle to the specimen surface; negative when it sticks out.
/// Exact: the distance to the surface is concave over the particle, so vertices suffice.
double SurfaceGap(const Particle &p, const Specimen &specimen);

/// Deterministic uniform double in [0,1) from a 64-bit engine (53 random bits).
inline double Uniform01(std::mt19937_64 &rng) { return (double)(rng() >> 11) * 0x1.0p-53; }
/// Uniform random rotation on SO(3), Shoemake (1992) "Uniform random rotations".
Mat3 RandomRotation(std::mt19937_64 &rng);
/// Rotation by angle uniform in [0, max_angle] about a uniformly random axis (symmetric proposal).
Mat3 RandomSmallRotation(std::mt19937_64 &rng, double max_angle);
/// Uniform random unit vector.
Vec3 RandomUnitVector(std::mt19937_64 &rng);

} // namespace pdshrink
