#include "pdshrink/shapes.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <utility>

namespace pdshrink {

const char *const ShapeKinds[] = {"sphere", "cube", "octahedron", "dodecahedron", "icosahedron", "hull", "ShapeKind", "SHAPE_", nullptr};

Vec3 ConvexBody::Support(const Vec3 &d) const
{
  if (IsSphere()) {
    const double nd = d.norm();
    return nd > 0.0 ? Vec3(radius * d / nd) : Vec3(radius, 0.0, 0.0);
  }
  std::size_t best   = 0;
  double      best_p = vertices[0].dot(d);
  for (std::size_t i = 1; i < vertices.size(); i++) {
    const double p = vertices[i].dot(d);
    if (p > best_p) {
      best_p = p;
      best   = i;
    }
  }
  return vertices[best];
}

bool ConvexBody::Contains(const Vec3 &x, double tol) const
{
  if (IsSphere()) return x.squaredNorm() <= (radius + tol) * (radius + tol);
  for (const Plane &f : faces)
    if (f.n.dot(x) > f.h + tol) return false;
  return true;
}

double ConvexBody::Sphericity() const { return 4.0 / 3.0 * M_PI * inradius * inradius * inradius / volume; }

std::vector<Vec3> RegularSolidVertices(ShapeKind kind)
{
  const double      phi = 0.5 * (1.0 + std::sqrt(5.0));
  std::vector<Vec3> v;
  auto              cyclic = [&v](double a, double b, double c) {
    v.emplace_back(a, b, c);
    v.emplace_back(c, a, b);
    v.emplace_back(b, c, a);
  };
  switch (kind) {
  case SHAPE_CUBE:
    for (int i = 0; i < 8; i++) v.emplace_back(i & 1 ? 1.0 : -1.0, i & 2 ? 1.0 : -1.0, i & 4 ? 1.0 : -1.0);
    break;
  case SHAPE_OCTAHEDRON:
    for (int s = -1; s <= 1; s += 2) cyclic(s, 0.0, 0.0);
    break;
  case SHAPE_DODECAHEDRON:
    for (int i = 0; i < 8; i++) v.emplace_back(i & 1 ? 1.0 : -1.0, i & 2 ? 1.0 : -1.0, i & 4 ? 1.0 : -1.0);
    for (int i = 0; i < 4; i++) cyclic(0.0, (i & 1 ? 1.0 : -1.0) / phi, (i & 2 ? 1.0 : -1.0) * phi);
    break;
  case SHAPE_ICOSAHEDRON:
    for (int i = 0; i < 4; i++) cyclic(0.0, i & 1 ? 1.0 : -1.0, (i & 2 ? 1.0 : -1.0) * phi);
    break;
  default: break;
  }
  return v;
}

double ChebyshevCenter(const std::vector<Plane> &planes, Vec3 *center)
{
  // Dense simplex with Bland's rule on max r s.t. n.(c+ - c-) + r + slack = h, all >= 0.
  // The origin is interior (h > 0), so the slack basis is feasible and non-degenerate.
  const int           m = (int)planes.size(), nv = 7, ncol = nv + m + 1;
  std::vector<double> T((std::size_t)(m + 1) * ncol, 0.0);
  std::vector<int>    basis(m);
  auto                at = [&](int i, int j) -> double                &{ return T[(std::size_t)i * ncol + j]; };
  for (int i = 0; i < m; i++) {
    for (int k = 0; k < 3; k++) {
      at(i, k)     = planes[i].n[k];
      at(i, 3 + k) = -planes[i].n[k];
    }
    at(i, 6)        = 1.0;
    at(i, nv + i)   = 1.0;
    at(i, ncol - 1) = planes[i].h;
    basis[i]        = nv + i;
  }
  at(m, 6) = -1.0;
  for (int iter = 0; iter < 50 * (m + nv); iter++) {
    int e = -1;
    for (int j = 0; j < ncol - 1; j++)
      if (at(m, j) < -1e-12) {
        e = j;
        break;
      }
    if (e < 0) break;
    int    l    = -1;
    double best = INFINITY;
    for (int i = 0; i < m; i++) {
      if (at(i, e) <= 1e-12) continue;
      const double ratio = at(i, ncol - 1) / at(i, e);
      if (ratio < best - 1e-15 || (std::fabs(ratio - best) <= 1e-15 && l >= 0 && basis[i] < basis[l])) {
        best = ratio;
        l    = i;
      }
    }
    if (l < 0) break; // unbounded: cannot happen for a bounded polytope
    const double piv = at(l, e);
    for (int j = 0; j < ncol; j++) at(l, j) /= piv;
    for (int i = 0; i <= m; i++) {
      if (i == l) continue;
      const double f = at(i, e);
      if (f == 0.0) continue;
      for (int j = 0; j < ncol; j++) at(i, j) -= f * at(l, j);
    }
    basis[l] = e;
  }
  double x[7] = {0, 0, 0, 0, 0, 0, 0};
  for (int i = 0; i < m; i++)
    if (basis[i] < nv) x[basis[i]] = at(i, ncol - 1);
  *center = Vec3(x[0] - x[3], x[1] - x[4], x[2] - x[5]);
  // Report the radius from the planes themselves, which is exact for the returned centre.
  double r = INFINITY;
  for (const Plane &p : planes) r = std::fmin(r, p.h - p.n.dot(*center));
  return r;
}

namespace {

struct HullTri {
  int    v[3];
  Vec3   n;
  double h;
  bool   alive;
};

double LineDistance(const Vec3 &p, const Vec3 &a, const Vec3 &b) { return (p - a).cross(b - a).norm() / (b - a).norm(); }

void ScaleBody(ConvexBody *body, double s)
{
  body->radius *= s;
  for (Vec3 &v : body->vertices) v *= s;
  for (Plane &f : body->faces) f.h *= s;
  body->volume *= s * s * s;
  body->inradius *= s;
  body->incenter *= s;
  body->circumradius *= s;
}

} // namespace

bool MakeHullBody(const std::vector<Vec3> &points, ShapeKind kind, ConvexBody *body, std::string *err)
{
  const int n = (int)points.size();
  if (n < 4) {
    *err = "a convex particle needs at least 4 vertices, got " + std::to_string(n);
    return false;
  }
  Vec3 lo = points[0], hi = points[0];
  for (const Vec3 &p : points) {
    if (!p.allFinite()) {
      *err = "vertex coordinates must be finite";
      return false;
    }
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double ext = (hi - lo).maxCoeff();
  const double eps = 1e-9 * ext, eps_visible = 1e-10 * ext;
  if (!(ext > 0.0)) {
    *err = "all vertices coincide";
    return false;
  }
  int i0 = 0, i1 = -1, i2 = -1, i3 = -1;
  for (int i = 1; i < n; i++)
    if (points[i][0] < points[i0][0]) i0 = i;
  double best = 0.0;
  for (int i = 0; i < n; i++)
    if ((points[i] - points[i0]).norm() > best) best = (points[i] - points[i0]).norm(), i1 = i;
  best = 0.0;
  for (int i = 0; i < n && i1 >= 0; i++) {
    const double d = LineDistance(points[i], points[i0], points[i1]);
    if (d > best) best = d, i2 = i;
  }
  if (i2 < 0 || best <= eps) {
    *err = "the vertices are collinear";
    return false;
  }
  const Vec3 n012 = (points[i1] - points[i0]).cross(points[i2] - points[i0]).normalized();
  best            = 0.0;
  for (int i = 0; i < n; i++) {
    const double d = std::fabs(n012.dot(points[i] - points[i0]));
    if (d > best) best = d, i3 = i;
  }
  if (i3 < 0 || best <= eps) {
    *err = "the vertices are coplanar (zero volume)";
    return false;
  }
  const Vec3           interior = 0.25 * (points[i0] + points[i1] + points[i2] + points[i3]);
  std::vector<HullTri> tris;
  auto                 make = [&](int a, int b, int c) {
    HullTri t;
    Vec3    nn = (points[b] - points[a]).cross(points[c] - points[a]);
    nn.normalize();
    double h = nn.dot(points[a]);
    if (nn.dot(interior) > h) {
      std::swap(b, c);
      nn = -nn;
      h  = -h;
    }
    t.v[0] = a, t.v[1] = b, t.v[2] = c;
    t.n = nn, t.h = h, t.alive = true;
    tris.push_back(t);
  };
  make(i0, i1, i2);
  make(i0, i1, i3);
  make(i0, i2, i3);
  make(i1, i2, i3);
  for (int k = 0; k < n; k++) {
    if (k == i0 || k == i1 || k == i2 || k == i3) continue;
    std::set<std::pair<int, int>> edges;
    std::vector<int>              visible;
    for (int t = 0; t < (int)tris.size(); t++) {
      if (!tris[t].alive || tris[t].n.dot(points[k]) - tris[t].h <= eps_visible) continue;
      visible.push_back(t);
      for (int e = 0; e < 3; e++) edges.insert({tris[t].v[e], tris[t].v[(e + 1) % 3]});
    }
    if (visible.empty()) continue;
    for (int t : visible) tris[t].alive = false;
    for (const auto &e : edges)
      if (!edges.count({e.second, e.first})) make(e.first, e.second, k);
  }
  // Keep live triangles and the vertices they use.
  std::vector<int> remap(n, -1);
  body->vertices.clear();
  body->triangles.clear();
  for (const HullTri &t : tris) {
    if (!t.alive) continue;
    std::array<int, 3> tri;
    for (int e = 0; e < 3; e++) {
      if (remap[t.v[e]] < 0) {
        remap[t.v[e]] = (int)body->vertices.size();
        body->vertices.push_back(points[t.v[e]]);
      }
      tri[e] = remap[t.v[e]];
    }
    body->triangles.push_back(tri);
  }
  // Volume and centroid from the tetrahedra on an interior point.
  double volume = 0.0;
  Vec3   moment = Vec3::Zero();
  for (const auto &t : body->triangles) {
    const Vec3  &a = body->vertices[t[0]], &b = body->vertices[t[1]], &c = body->vertices[t[2]];
    const double v = (a - interior).dot((b - interior).cross(c - interior)) / 6.0;
    volume += v;
    moment += v * 0.25 * (interior + a + b + c);
  }
  if (!(volume > eps * ext * ext)) {
    *err = "the convex hull has zero volume";
    return false;
  }
  const Vec3 centroid = moment / volume;
  for (Vec3 &v : body->vertices) v -= centroid;
  body->kind   = kind;
  body->radius = 0.0;
  body->volume = volume;
  // Merge coplanar triangles into face planes; an edge is a true edge when its triangles lie on
  // different faces.
  body->faces.clear();
  std::vector<int> tri_face(body->triangles.size());
  for (std::size_t t = 0; t < body->triangles.size(); t++) {
    const auto  &tr = body->triangles[t];
    const Vec3  &a = body->vertices[tr[0]], &b = body->vertices[tr[1]], &c = body->vertices[tr[2]];
    const Vec3   nn = (b - a).cross(c - a).normalized();
    const double h  = nn.dot(a);
    int          f  = -1;
    for (std::size_t q = 0; q < body->faces.size() && f < 0; q++)
      if (body->faces[q].n.dot(nn) > 1.0 - 1e-10 && std::fabs(body->faces[q].h - h) <= eps) f = (int)q;
    if (f < 0) {
      f = (int)body->faces.size();
      body->faces.push_back({nn, h});
    }
    tri_face[t] = f;
  }
  std::map<std::pair<int, int>, std::vector<int>> edge_faces;
  for (std::size_t t = 0; t < body->triangles.size(); t++)
    for (int e = 0; e < 3; e++) {
      const int a = body->triangles[t][e], b = body->triangles[t][(e + 1) % 3];
      edge_faces[{std::min(a, b), std::max(a, b)}].push_back(tri_face[t]);
    }
  body->edge_dirs.clear();
  for (const auto &ef : edge_faces) {
    if (ef.second.size() == 2 && ef.second[0] == ef.second[1]) continue;
    Vec3 d   = (body->vertices[ef.first.second] - body->vertices[ef.first.first]).normalized();
    bool dup = false;
    for (const Vec3 &q : body->edge_dirs)
      if (std::fabs(q.dot(d)) > 1.0 - 1e-10) dup = true;
    if (!dup) body->edge_dirs.push_back(d);
  }
  body->circumradius = 0.0;
  for (const Vec3 &v : body->vertices) body->circumradius = std::fmax(body->circumradius, v.norm());
  body->inradius = ChebyshevCenter(body->faces, &body->incenter);
  return true;
}

bool MakeHullBodyEquivalent(const std::vector<Vec3> &points, double equivalent_diameter, ConvexBody *body, std::string *err)
{
  if (!MakeHullBody(points, SHAPE_HULL, body, err)) return false;
  ScaleBody(body, std::cbrt(M_PI * std::pow(equivalent_diameter, 3) / 6.0 / body->volume));
  return true;
}

ConvexBody MakeShape(ShapeKind kind, double equivalent_diameter)
{
  ConvexBody body;
  if (kind == SHAPE_SPHERE || kind == SHAPE_HULL) {
    body.kind         = SHAPE_SPHERE;
    body.radius       = 0.5 * equivalent_diameter;
    body.volume       = M_PI * std::pow(equivalent_diameter, 3) / 6.0;
    body.inradius     = body.radius;
    body.circumradius = body.radius;
    return body;
  }
  std::string err;
  MakeHullBody(RegularSolidVertices(kind), kind, &body, &err);
  ScaleBody(&body, std::cbrt(M_PI * std::pow(equivalent_diameter, 3) / 6.0 / body.volume));
  return body;
}

Vec3 Particle::CoreSupport(const Vec3 &d) const
{
  if (body->IsSphere()) return center;
  return center + scale * (rotation * body->Support(rotation.transpose() * d));
}

Vec3 Particle::Support(const Vec3 &d) const
{
  if (body->IsSphere()) {
    const double nd = d.norm();
    return nd > 0.0 ? Vec3(center + Margin() * d / nd) : Vec3(center + Vec3(Margin(), 0, 0));
  }
  return CoreSupport(d);
}

bool Particle::Contains(const Vec3 &x, double tol) const
{
  const Vec3 y = rotation.transpose() * (x - center) / scale;
  return body->Contains(y, tol / scale);
}

std::vector<Vec3> Particle::WorldVertices() const
{
  std::vector<Vec3> w;
  w.reserve(body->vertices.size());
  for (const Vec3 &v : body->vertices) w.push_back(center + scale * (rotation * v));
  return w;
}

void Particle::BoundingBox(Vec3 *lo, Vec3 *hi) const
{
  if (body->IsSphere()) {
    *lo = center - Vec3::Constant(Margin());
    *hi = center + Vec3::Constant(Margin());
    return;
  }
  *lo = Vec3::Constant(INFINITY);
  *hi = Vec3::Constant(-INFINITY);
  for (const Vec3 &v : body->vertices) {
    const Vec3 w = center + scale * (rotation * v);
    *lo          = lo->cwiseMin(w);
    *hi          = hi->cwiseMax(w);
  }
}

namespace {

// Closest point to the origin of the simplex w[0..k): enumerate all sub-simplices, keep the
// smallest-norm affine projection with non-negative barycentric weights (Johnson's algorithm in
// its brute-force form; robust because every subset is tried).
void ClosestOnSimplex(const Vec3 *w, int k, double lambda[4], unsigned *used)
{
  double best = INFINITY;
  for (unsigned mask = 1; mask < (1u << k); mask++) {
    int idx[4], m = 0;
    for (int i = 0; i < k; i++)
      if (mask & (1u << i)) idx[m++] = i;
    double lam[4] = {0, 0, 0, 0};
    if (m == 1) {
      lam[0] = 1.0;
    } else {
      // Normal equations of the affine projection, solved by Gaussian elimination (q <= 3).
      const int q = m - 1;
      double    G[3][4], diag = 1.0;
      for (int a = 0; a < q; a++) {
        const Vec3 da = w[idx[a + 1]] - w[idx[0]];
        for (int b = 0; b < q; b++) G[a][b] = da.dot(w[idx[b + 1]] - w[idx[0]]);
        G[a][q] = -da.dot(w[idx[0]]);
        diag *= G[a][a];
      }
      double det = 1.0;
      for (int c = 0; c < q; c++) {
        int p = c;
        for (int r = c + 1; r < q; r++)
          if (std::fabs(G[r][c]) > std::fabs(G[p][c])) p = r;
        if (p != c)
          for (int j = 0; j <= q; j++) std::swap(G[c][j], G[p][j]);
        det *= G[c][c];
        if (G[c][c] == 0.0) break;
        for (int r = c + 1; r < q; r++) {
          const double f = G[r][c] / G[c][c];
          for (int j = c; j <= q; j++) G[r][j] -= f * G[c][j];
        }
      }
      if (!(std::fabs(det) > 1e-12 * diag)) continue;
      double mu[3];
      for (int r = q - 1; r >= 0; r--) {
        double t = G[r][q];
        for (int j = r + 1; j < q; j++) t -= G[r][j] * mu[j];
        mu[r] = t / G[r][r];
      }
      double s  = 0.0;
      bool   ok = true;
      for (int a = 1; a < m; a++) {
        lam[a] = mu[a - 1];
        s += mu[a - 1];
        if (lam[a] < 0.0) ok = false;
      }
      lam[0] = 1.0 - s;
      if (lam[0] < 0.0 || !ok) continue;
    }
    Vec3 v = Vec3::Zero();
    for (int a = 0; a < m; a++) v += lam[a] * w[idx[a]];
    const double vv = v.squaredNorm();
    if (vv < best) {
      best  = vv;
      *used = mask;
      for (int i = 0; i < 4; i++) lambda[i] = 0.0;
      for (int a = 0; a < m; a++) lambda[idx[a]] = lam[a];
    }
  }
}

} // namespace

DistanceResult GJKDistance(const Particle &a, const Particle &b, double stop_above, double stop_below, Vec3 *warm)
{
  DistanceResult res;
  const double   margin = a.Margin() + b.Margin();
  const double   size   = a.BoundingRadius() + b.BoundingRadius() + (a.center - b.center).norm();
  Vec3           W[4], A[4], B[4];
  int            k = 0;
  Vec3           v = warm && warm->squaredNorm() > 0.0 ? *warm : Vec3(a.center - b.center);
  if (v.squaredNorm() == 0.0) v = Vec3(1.0, 0.0, 0.0);
  A[0]             = a.CoreSupport(-v);
  B[0]             = b.CoreSupport(v);
  W[0]             = A[0] - B[0];
  k                = 1;
  v                = W[0];
  double lambda[4] = {1, 0, 0, 0};
  double lower     = 0.0;
  for (int it = 0; it < 200; it++) {
    res.iterations  = it + 1;
    const double vv = v.squaredNorm();
    if (vv <= 1e-28 * size * size) {
      res.intersect = true;
      break;
    }
    const double vn = std::sqrt(vv);
    const Vec3   sa = a.CoreSupport(-v), sb = b.CoreSupport(v), w = sa - sb;
    const double vw = v.dot(w);
    lower           = std::fmax(lower, vw / vn);
    if (lower - margin >= stop_above || vn - margin < stop_below) break;
    if (vv - vw <= 1e-13 * vv) break;
    bool dup = false;
    for (int i = 0; i < k; i++)
      if ((W[i] - w).squaredNorm() <= 1e-26 * size * size) dup = true;
    if (dup) break;
    W[k] = w, A[k] = sa, B[k] = sb;
    k++;
    unsigned used = 0;
    double   lam[4];
    ClosestOnSimplex(W, k, lam, &used);
    int  m  = 0;
    Vec3 nv = Vec3::Zero();
    for (int i = 0; i < k; i++) {
      if (!(used & (1u << i))) continue;
      W[m] = W[i], A[m] = A[i], B[m] = B[i], lambda[m] = lam[i];
      nv += lam[i] * W[i];
      m++;
    }
    k = m;
    if (k == 4) {
      res.intersect = true;
      v             = Vec3::Zero();
      break;
    }
    if (nv.squaredNorm() >= vv) break; // no progress: converged to round-off
    v = nv;
  }
  if (warm) *warm = v;
  if (res.intersect) {
    res.distance = 0.0;
    res.lower    = 0.0;
    return res;
  }
  Vec3 pa = Vec3::Zero(), pb = Vec3::Zero();
  for (int i = 0; i < k; i++) {
    pa += lambda[i] * A[i];
    pb += lambda[i] * B[i];
  }
  const double vn = v.norm();
  if (vn <= margin) {
    res.intersect = true;
    res.distance  = 0.0;
    res.lower     = 0.0;
    return res;
  }
  const Vec3 dir = v / vn; // from b towards a
  res.point_a    = pa - a.Margin() * dir;
  res.point_b    = pb + b.Margin() * dir;
  res.distance   = vn - margin;
  res.lower      = std::fmax(0.0, std::fmin(lower, vn) - margin);
  return res;
}

bool OverlapSAT(const Particle &a, const Particle &b)
{
  const std::vector<Vec3> va = a.WorldVertices(), vb = b.WorldVertices();
  auto                    separated = [&](const Vec3 &axis) {
    double amin = INFINITY, amax = -INFINITY, bmin = INFINITY, bmax = -INFINITY;
    for (const Vec3 &p : va) {
      const double s = axis.dot(p);
      amin = std::fmin(amin, s), amax = std::fmax(amax, s);
    }
    for (const Vec3 &p : vb) {
      const double s = axis.dot(p);
      bmin = std::fmin(bmin, s), bmax = std::fmax(bmax, s);
    }
    return amax < bmin || bmax < amin;
  };
  for (const Plane &f : a.body->faces)
    if (separated(a.rotation * f.n)) return false;
  for (const Plane &f : b.body->faces)
    if (separated(b.rotation * f.n)) return false;
  for (const Vec3 &ea : a.body->edge_dirs)
    for (const Vec3 &eb : b.body->edge_dirs) {
      const Vec3   axis = (a.rotation * ea).cross(b.rotation * eb);
      const double len  = axis.norm();
      if (len > 1e-9 && separated(axis / len)) return false;
    }
  return true;
}

bool Overlap(const Particle &a, const Particle &b)
{
  if ((a.center - b.center).norm() > a.BoundingRadius() + b.BoundingRadius()) return false;
  if (!a.body->IsSphere() && !b.body->IsSphere()) return OverlapSAT(a, b);
  return GJKDistance(a, b).intersect;
}

double SurfaceGap(const Particle &p, const Specimen &s)
{
  if (p.body->IsSphere()) {
    const Vec3  &c = p.center;
    const double r = p.Margin();
    if (s.type == SPECIMEN_CYLINDER) return std::fmin(s.Radius() - std::hypot(c[0], c[1]), std::fmin(c[2], s.height - c[2])) - r;
    return std::fmin(std::fmin(std::fmin(c[0], s.lx - c[0]), std::fmin(c[1], s.ly - c[1])), std::fmin(c[2], s.lz - c[2])) - r;
  }
  double gap = INFINITY;
  for (const Vec3 &v : p.WorldVertices()) {
    if (s.type == SPECIMEN_CYLINDER) gap = std::fmin(gap, std::fmin(s.Radius() - std::hypot(v[0], v[1]), std::fmin(v[2], s.height - v[2])));
    else gap = std::fmin(gap, std::fmin(std::fmin(std::fmin(v[0], s.lx - v[0]), std::fmin(v[1], s.ly - v[1])), std::fmin(v[2], s.lz - v[2])));
  }
  return gap;
}

Mat3 RandomRotation(std::mt19937_64 &rng)
{
  const double             u1 = Uniform01(rng), u2 = Uniform01(rng), u3 = Uniform01(rng);
  const double             a = std::sqrt(1.0 - u1), b = std::sqrt(u1);
  const Eigen::Quaterniond q(b * std::cos(2 * M_PI * u3), a * std::sin(2 * M_PI * u2), a * std::cos(2 * M_PI * u2), b * std::sin(2 * M_PI * u3));
  return q.normalized().toRotationMatrix();
}

Vec3 RandomUnitVector(std::mt19937_64 &rng)
{
  const double z = 2.0 * Uniform01(rng) - 1.0, phi = 2.0 * M_PI * Uniform01(rng), s = std::sqrt(std::fmax(0.0, 1.0 - z * z));
  return Vec3(s * std::cos(phi), s * std::sin(phi), z);
}

Mat3 RandomSmallRotation(std::mt19937_64 &rng, double max_angle)
{
  const Vec3   axis  = RandomUnitVector(rng);
  const double angle = max_angle * Uniform01(rng);
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

} // namespace pdshrink
