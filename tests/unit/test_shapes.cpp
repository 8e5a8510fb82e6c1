// Exact convex-geometry tests of the aggregate shapes: volumes, numerical sphericity, hull,
// Chebyshev centre, GJK against closed forms, and GJK/SAT/point tests against brute-force sampling.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pdshrink/shapes.h"

using namespace pdshrink;

namespace {

const ShapeKind kFive[] = {SHAPE_SPHERE, SHAPE_CUBE, SHAPE_OCTAHEDRON, SHAPE_DODECAHEDRON, SHAPE_ICOSAHEDRON};
const double    kD      = 3.0;                       // equivalent diameter [mm]
const double    kV      = M_PI * kD * kD * kD / 6.0; // 14.137 mm^3

Particle Place(ShapeKind kind, const Vec3 &c, const Mat3 &R, double scale = 1.0)
{
  Particle p;
  p.body     = std::make_shared<const ConvexBody>(MakeShape(kind, kD));
  p.center   = c;
  p.rotation = R;
  p.scale    = scale;
  return p;
}

// Independent point test: inside iff every outward hull triangle sees x on its inner side
// (signed tetrahedron volume), not using the merged face planes.
bool InsideByTriangles(const Particle &p, const Vec3 &x)
{
  if (p.body->IsSphere()) return (x - p.center).norm() <= p.Margin();
  const std::vector<Vec3> w = p.WorldVertices();
  for (const auto &t : p.body->triangles)
    if ((w[t[1]] - w[t[0]]).cross(w[t[2]] - w[t[0]]).dot(x - w[t[0]]) > 0.0) return false;
  return true;
}

Vec3 SampleInside(const Particle &p, std::mt19937_64 &rng)
{
  for (;;) {
    const Vec3 x = p.center + p.BoundingRadius() * Vec3(2 * Uniform01(rng) - 1, 2 * Uniform01(rng) - 1, 2 * Uniform01(rng) - 1);
    if (p.Contains(x)) return x;
  }
}

std::vector<Vec3> SampleSurface(const Particle &p, int n, std::mt19937_64 &rng)
{
  std::vector<Vec3> s;
  if (p.body->IsSphere()) {
    for (int i = 0; i < n; i++) s.push_back(p.center + p.Margin() * RandomUnitVector(rng));
    return s;
  }
  const std::vector<Vec3> w = p.WorldVertices();
  std::vector<double>     cum;
  double                  total = 0.0;
  for (const auto &t : p.body->triangles) {
    total += 0.5 * (w[t[1]] - w[t[0]]).cross(w[t[2]] - w[t[0]]).norm();
    cum.push_back(total);
  }
  s = w; // vertices, then area-weighted points on the triangles
  for (int i = 0; i < n; i++) {
    const std::size_t t = std::lower_bound(cum.begin(), cum.end(), Uniform01(rng) * total) - cum.begin();
    double            a = Uniform01(rng), b = Uniform01(rng);
    if (a + b > 1.0) a = 1.0 - a, b = 1.0 - b;
    const auto &tr = p.body->triangles[std::min(t, cum.size() - 1)];
    s.push_back(w[tr[0]] + a * (w[tr[1]] - w[tr[0]]) + b * (w[tr[2]] - w[tr[0]]));
  }
  return s;
}

} // namespace

TEST(Shapes, VolumesEqualEquivalentSphere)
{
  EXPECT_NEAR(kV, 14.137, 5e-4);
  for (ShapeKind k : kFive) {
    const ConvexBody b = MakeShape(k, kD);
    EXPECT_NEAR(b.volume / kV - 1.0, 0.0, 1e-9) << ShapeKinds[k];
    if (!b.IsSphere()) {
      // Volume again from the triangles (divergence theorem about the origin): also checks the
      // centroid is the origin to round-off.
      double v = 0.0;
      Vec3   m = Vec3::Zero();
      for (const auto &t : b.triangles) {
        const double tv = b.vertices[t[0]].dot(b.vertices[t[1]].cross(b.vertices[t[2]])) / 6.0;
        v += tv;
        m += tv * 0.25 * (b.vertices[t[0]] + b.vertices[t[1]] + b.vertices[t[2]]);
      }
      EXPECT_NEAR(v / kV - 1.0, 0.0, 1e-9) << ShapeKinds[k];
      EXPECT_LT(m.norm() / v, 1e-12) << ShapeKinds[k];
    }
  }
  EXPECT_EQ(MakeShape(SHAPE_CUBE, kD).faces.size(), 6u);
  EXPECT_EQ(MakeShape(SHAPE_OCTAHEDRON, kD).faces.size(), 8u);
  EXPECT_EQ(MakeShape(SHAPE_DODECAHEDRON, kD).faces.size(), 12u);
  EXPECT_EQ(MakeShape(SHAPE_ICOSAHEDRON, kD).faces.size(), 20u);
  EXPECT_EQ(MakeShape(SHAPE_CUBE, kD).edge_dirs.size(), 3u);
  EXPECT_EQ(MakeShape(SHAPE_DODECAHEDRON, kD).vertices.size(), 20u);
}

TEST(Shapes, NumericalSphericityMatchesClosedForms)
{
  const double s5 = std::sqrt(5.0), phi = 0.5 * (1 + s5);
  // Closed forms for edge a = 1: Psi = (4/3) pi r_in^3 / V.
  auto         psi     = [](double r, double v) { return 4.0 / 3.0 * M_PI * r * r * r / v; };
  const double exact[] = {1.0, psi(0.5, 1.0), psi(1.0 / std::sqrt(6.0), std::sqrt(2.0) / 3.0), psi(0.5 * std::sqrt((25 + 11 * s5) / 10), (15 + 7 * s5) / 4),
                          psi(phi * phi / (2 * std::sqrt(3.0)), 5 * (3 + s5) / 12)};
  const double paper[] = {1.0, 0.5236, 0.6046, 0.7547, 0.8288};
  for (int i = 0; i < 5; i++) {
    const ConvexBody b = MakeShape(kFive[i], kD);
    EXPECT_NEAR(b.Sphericity(), paper[i], 1e-3) << ShapeKinds[kFive[i]];
    EXPECT_NEAR(b.Sphericity(), exact[i], 1e-9) << ShapeKinds[kFive[i]];
    // The inscribed sphere of a regular solid is centred at its centroid (LP result).
    EXPECT_LT(b.incenter.norm(), 1e-9) << ShapeKinds[kFive[i]];
  }
}

TEST(Shapes, ChebyshevCentreOfGeneralHull)
{
  // Box [0,1]x[0,2]x[0,4] plus an apex far out along +z above a corner: the centroid moves but
  // the largest inscribed sphere (radius 0.5) still fits in the box part.
  std::vector<Vec3> pts;
  for (int i = 0; i < 8; i++) pts.emplace_back(i & 1 ? 1.0 : 0.0, i & 2 ? 2.0 : 0.0, i & 4 ? 4.0 : 0.0);
  std::mt19937_64 rng(7);
  for (int i = 0; i < 200; i++) pts.emplace_back(Uniform01(rng), 2 * Uniform01(rng), 4 * Uniform01(rng)); // interior
  ConvexBody  b;
  std::string err;
  ASSERT_TRUE(MakeHullBody(pts, SHAPE_HULL, &b, &err)) << err;
  EXPECT_EQ(b.vertices.size(), 8u);
  EXPECT_EQ(b.faces.size(), 6u);
  EXPECT_NEAR(b.volume, 8.0, 1e-12);
  EXPECT_NEAR(b.inradius, 0.5, 1e-12);
  EXPECT_NEAR(b.incenter[0], 0.0, 1e-12); // centroid is the box centre; x is pinned by the two x faces
  // Regular tetrahedron: inradius a/(2 sqrt 6) for edge a.
  std::vector<Vec3> tet = {Vec3(1, 1, 1), Vec3(1, -1, -1), Vec3(-1, 1, -1), Vec3(-1, -1, 1)};
  ASSERT_TRUE(MakeHullBody(tet, SHAPE_HULL, &b, &err)) << err;
  EXPECT_NEAR(b.inradius, 2 * std::sqrt(2.0) / (2 * std::sqrt(6.0)), 1e-12);
  EXPECT_NEAR(b.volume, 8.0 / 3.0, 1e-12);
  // An irregular hull of random points: every input point is inside, vertices are input points,
  // and the inscribed sphere is inside the body.
  pts.clear();
  for (int i = 0; i < 300; i++) pts.push_back(RandomUnitVector(rng).cwiseProduct(Vec3(1.0, 2.0, 0.5)) * (0.5 + Uniform01(rng)));
  ASSERT_TRUE(MakeHullBody(pts, SHAPE_HULL, &b, &err)) << err;
  ConvexBody b2;
  ASSERT_TRUE(MakeHullBody(b.vertices, SHAPE_HULL, &b2, &err));
  EXPECT_NEAR(b2.volume, b.volume, 1e-12 * b.volume);
  for (const Plane &f : b.faces) EXPECT_GE(f.h - f.n.dot(b.incenter), b.inradius - 1e-12);
  for (int i = 0; i < 200; i++) {
    const Vec3 x = b.incenter + b.inradius * RandomUnitVector(rng) * 0.999999;
    EXPECT_TRUE(b.Contains(x));
  }
  EXPECT_GT(b.inradius, 0.2);
}

TEST(Shapes, HullRejectsDegenerateInput)
{
  ConvexBody        b;
  std::string       err;
  std::vector<Vec3> three = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  EXPECT_FALSE(MakeHullBody(three, SHAPE_HULL, &b, &err));
  std::vector<Vec3> flat = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0), Vec3(0.3, 0.2, 0)};
  EXPECT_FALSE(MakeHullBody(flat, SHAPE_HULL, &b, &err));
  EXPECT_NE(err.find("coplanar"), std::string::npos);
  std::vector<Vec3> line = {Vec3(0, 0, 0), Vec3(1, 1, 1), Vec3(2, 2, 2), Vec3(3, 3, 3)};
  EXPECT_FALSE(MakeHullBody(line, SHAPE_HULL, &b, &err));
  std::vector<Vec3> same(5, Vec3(1, 2, 3));
  EXPECT_FALSE(MakeHullBody(same, SHAPE_HULL, &b, &err));
  // Duplicates of a valid set are fine.
  std::vector<Vec3> dup = RegularSolidVertices(SHAPE_CUBE);
  dup.insert(dup.end(), dup.begin(), dup.end());
  EXPECT_TRUE(MakeHullBody(dup, SHAPE_HULL, &b, &err));
  EXPECT_NEAR(b.volume, 8.0, 1e-12);
}

TEST(Shapes, RandomRotationIsUniformOnSO3)
{
  std::mt19937_64 rng(42);
  const int       n    = 20000;
  Mat3            mean = Mat3::Zero();
  double          zz   = 0.0;
  for (int i = 0; i < n; i++) {
    const Mat3 R = RandomRotation(rng);
    ASSERT_LT((R.transpose() * R - Mat3::Identity()).norm(), 1e-12);
    ASSERT_NEAR(R.determinant(), 1.0, 1e-12);
    mean += R / n;
    zz += R(2, 2) * R(2, 2) / n;
  }
  // Haar measure: E[R] = 0 and E[R_zz^2] = 1/3; 5-sigma bounds for n = 20000 (sd 0.0041, 0.0021).
  EXPECT_LT(mean.cwiseAbs().maxCoeff(), 0.02);
  EXPECT_NEAR(zz, 1.0 / 3.0, 0.011);
}

TEST(Shapes, GJKTwoSpheresClosedForm)
{
  std::mt19937_64 rng(1);
  for (int i = 0; i < 200; i++) {
    const double   s1 = 0.3 + Uniform01(rng), s2 = 0.3 + Uniform01(rng);
    const Particle a     = Place(SHAPE_SPHERE, Vec3(0, 0, 0), RandomRotation(rng), s1);
    const Vec3     c     = RandomUnitVector(rng) * (4.0 * Uniform01(rng));
    const Particle b     = Place(SHAPE_SPHERE, c, RandomRotation(rng), s2);
    const double   exact = c.norm() - 1.5 * (s1 + s2);
    const auto     r     = GJKDistance(a, b);
    if (exact > 1e-12) {
      EXPECT_NEAR(r.distance, exact, 1e-12);
      EXPECT_FALSE(Overlap(a, b));
    } else if (exact < -1e-12) {
      EXPECT_TRUE(r.intersect);
      EXPECT_TRUE(Overlap(a, b));
    }
  }
}

TEST(Shapes, GJKAlignedCubesAndSphereCubeClosedForm)
{
  std::mt19937_64 rng(2);
  const double    a = std::cbrt(kV); // cube edge 2.418 mm
  for (int i = 0; i < 300; i++) {
    const Vec3     d(6 * Uniform01(rng) - 3, 6 * Uniform01(rng) - 3, 6 * Uniform01(rng) - 3);
    const Particle p = Place(SHAPE_CUBE, Vec3(0.1, -0.2, 0.3), Mat3::Identity());
    const Particle q = Place(SHAPE_CUBE, Vec3(0.1, -0.2, 0.3) + d, Mat3::Identity());
    // Axis-aligned boxes: distance = |(max(0,|d_i| - a))_i|.
    const double exact = d.cwiseAbs().unaryExpr([a](double t) { return std::fmax(0.0, t - a); }).norm();
    const auto   r     = GJKDistance(p, q);
    if (exact > 1e-9) {
      EXPECT_NEAR(r.distance, exact, 1e-9);
      EXPECT_FALSE(OverlapSAT(p, q));
    } else if (d.cwiseAbs().maxCoeff() < a - 1e-9) {
      EXPECT_TRUE(r.intersect);
      EXPECT_TRUE(OverlapSAT(p, q));
    }
    // Sphere of radius 1.5 s against the cube: distance of the centre to the box minus radius.
    const Particle sph    = Place(SHAPE_SPHERE, Vec3(0.1, -0.2, 0.3) + d, Mat3::Identity(), 0.5);
    const double   exact2 = d.cwiseAbs().unaryExpr([a](double t) { return std::fmax(0.0, t - 0.5 * a); }).norm() - 0.75;
    const auto     r2     = GJKDistance(p, sph);
    if (exact2 > 1e-9) {
      EXPECT_NEAR(r2.distance, exact2, 1e-9);
    } else if (exact2 < -1e-9) {
      EXPECT_TRUE(r2.intersect);
    }
  }
  // Faces aligned along x at a gap of 0.1 mm, rotated cube about x still has faces at +-a/2 in x.
  const Particle p = Place(SHAPE_CUBE, Vec3::Zero(), Mat3::Identity());
  const Particle q = Place(SHAPE_CUBE, Vec3(a + 0.1, 0.5, 0.0), Mat3(Eigen::AngleAxisd(0.3, Vec3::UnitX())));
  EXPECT_NEAR(GJKDistance(p, q).distance, 0.1, 1e-12);
}

// Every pair of the five shapes at random orientations and separations around contact:
//  - the overlap verdicts of GJK and SAT agree with each other;
//  - a common point found by sampling implies the exact overlap verdict;
//  - for GJK distance d > 0: no sampled common point, the witness points lie on the two bodies
//    at distance d (upper bound), the witness direction separates the bodies by d (lower bound,
//    checked by projecting all vertices), and the smallest distance between sampled surface
//    points lies in [d, d + 0.12 mm] (tolerance of 1500 samples per surface).
TEST(Shapes, ExactTestsAgreeWithSampling)
{
  std::mt19937_64 rng(3);
  int             n_overlap_sampled = 0, n_separated = 0, n_shallow = 0;
  double          worst_gap_err = 0.0;
  for (int ia = 0; ia < 5; ia++)
    for (int ib = ia; ib < 5; ib++)
      for (int rep = 0; rep < 24; rep++) {
        const Particle a   = Place(kFive[ia], Vec3(0.2, -0.1, 0.05), RandomRotation(rng));
        const double   sep = (0.45 + 0.6 * Uniform01(rng)) * (a.BoundingRadius() + MakeShape(kFive[ib], kD).circumradius);
        const Particle b   = Place(kFive[ib], a.center + sep * RandomUnitVector(rng), RandomRotation(rng));
        const auto     r   = GJKDistance(a, b);
        const bool     ov  = Overlap(a, b);
        ASSERT_EQ(ov, r.intersect) << ShapeKinds[kFive[ia]] << "-" << ShapeKinds[kFive[ib]];
        if (!a.body->IsSphere() && !b.body->IsSphere()) {
          ASSERT_EQ(OverlapSAT(a, b), r.intersect);
        }
        bool common = false;
        for (int s = 0; s < 3000 && !common; s++) {
          const Vec3 x = SampleInside(a, rng);
          ASSERT_EQ(a.Contains(x), InsideByTriangles(a, x));
          if (b.Contains(x)) {
            ASSERT_TRUE(InsideByTriangles(b, x));
            common = true;
          }
        }
        if (common) {
          n_overlap_sampled++;
          EXPECT_TRUE(ov);
          continue;
        }
        if (r.intersect) {
          n_shallow++;
          continue;
        }
        n_separated++;
        EXPECT_GT(r.distance, 0.0);
        EXPECT_TRUE(a.Contains(r.point_a, 1e-9));
        EXPECT_TRUE(b.Contains(r.point_b, 1e-9));
        EXPECT_NEAR((r.point_a - r.point_b).norm(), r.distance, 1e-9);
        const Vec3 n = (r.point_a - r.point_b) / r.distance;
        EXPECT_GE(a.Support(-n).dot(-n) * -1.0 - b.Support(n).dot(n), r.distance - 1e-9);
        double                  sampled = INFINITY;
        const std::vector<Vec3> sa = SampleSurface(a, 1500, rng), sb = SampleSurface(b, 1500, rng);
        for (const Vec3 &p : sa)
          for (const Vec3 &q : sb) sampled = std::fmin(sampled, (p - q).squaredNorm());
        sampled = std::sqrt(sampled);
        EXPECT_GE(sampled, r.distance - 1e-9);
        EXPECT_LE(sampled, r.distance + 0.12);
        worst_gap_err = std::fmax(worst_gap_err, sampled - r.distance);
      }
  // The separations were chosen so both verdicts occur often.
  EXPECT_GT(n_overlap_sampled, 60);
  EXPECT_GT(n_separated, 60);
  RecordProperty("overlap_by_sampling", n_overlap_sampled);
  RecordProperty("separated", n_separated);
  RecordProperty("shallow_overlaps_missed_by_sampling", n_shallow);
  std::printf("  sampled overlaps %d, separated %d, overlaps too shallow for sampling %d, worst sampled-minus-exact distance %.4f mm\n", n_overlap_sampled, n_separated, n_shallow, worst_gap_err);
}

TEST(Shapes, SurfaceGapMatchesSampling)
{
  Specimen cyl;
  Specimen box;
  box.type = SPECIMEN_BOX;
  box.lx = 8, box.ly = 6, box.lz = 10;
  std::mt19937_64 rng(4);
  for (ShapeKind k : kFive)
    for (const Specimen *s : {&cyl, &box})
      for (int rep = 0; rep < 20; rep++) {
        const Vec3     c       = s->type == SPECIMEN_CYLINDER ? Vec3(3 * Uniform01(rng) - 1.5, 3 * Uniform01(rng) - 1.5, 2 + 14 * Uniform01(rng))
                                                              : Vec3(2 + 4 * Uniform01(rng), 2 + 2 * Uniform01(rng), 2 + 6 * Uniform01(rng));
        const Particle p       = Place(k, c, RandomRotation(rng));
        const double   gap     = SurfaceGap(p, *s);
        double         sampled = INFINITY;
        for (const Vec3 &x : SampleSurface(p, 4000, rng)) sampled = std::fmin(sampled, s->DistanceToSurface(x.data()));
        EXPECT_GE(sampled, gap - 1e-12) << ShapeKinds[k];
        EXPECT_LE(sampled, gap + 0.05) << ShapeKinds[k];
      }
}
