#include "pdshrink/mesostructure.h"

#include <petsctime.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <sstream>

#include "pdshrink/config.h"

namespace pdshrink {

namespace {

constexpr double PACKING_BOUND = 0.74; // Kepler bound for equal spheres: no convex mix needs more here
constexpr int    MAX_LIST      = 32;

/// One particle to place: its body and size relative to the body (scale at full size).
struct PlacementItem {
  ShapeKind kind;
  int       body;
  double    sigma;
};

// Bodies: one per regular shape in opt.shapes (at diameter d), one per vertex-file particle.
// Both lists are pure functions of the options, so every rank builds the same ones.
void BuildBodies(const MesoOptions &opt, std::vector<std::shared_ptr<const ConvexBody>> *bodies, std::vector<int> *first_body)
{
  bodies->clear();
  first_body->assign(opt.shapes.size(), 0);
  for (std::size_t s = 0; s < opt.shapes.size(); s++) {
    (*first_body)[s] = (int)bodies->size();
    if (opt.shapes[s] == SHAPE_HULL) {
      for (const auto &pts : opt.hull_points) {
        ConvexBody  b;
        std::string err;
        MakeHullBodyEquivalent(pts, opt.diameter, &b, &err); // validated in MesoProcessOptions
        bodies->push_back(std::make_shared<const ConvexBody>(b));
      }
    } else {
      bodies->push_back(std::make_shared<const ConvexBody>(MakeShape(opt.shapes[s], opt.diameter)));
    }
  }
}

// Counts per size class: N_k = round(f V phi_k / V(d_k)); split among shapes by largest remainder.
std::vector<PlacementItem> PlacementList(const MesoOptions &opt, const Specimen &specimen, const std::vector<int> &first_body)
{
  std::vector<double> sizes = opt.grading_sizes, shares = opt.grading_fractions;
  if (sizes.empty()) sizes = {opt.diameter}, shares = {1.0};
  std::vector<PlacementItem> items;
  for (std::size_t k = 0; k < sizes.size(); k++) {
    const double        vk = M_PI * std::pow(sizes[k], 3) / 6.0;
    const long          nk = std::lround(opt.fraction * specimen.Volume() * shares[k] / vk);
    const int           ns = (int)opt.shapes.size();
    std::vector<long>   count(ns);
    std::vector<double> rem(ns);
    long                assigned = 0;
    for (int s = 0; s < ns; s++) {
      const double exact = opt.shape_fractions[s] * (double)nk;
      count[s]           = (long)std::floor(exact);
      rem[s]             = exact - (double)count[s];
      assigned += count[s];
    }
    std::vector<int> order(ns);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&rem](int a, int b) { return rem[a] > rem[b]; });
    for (int i = 0; assigned < nk; i = (i + 1) % ns, assigned++) count[order[i]]++;
    for (int s = 0; s < ns; s++)
      for (long c = 0; c < count[s]; c++) {
        int body = first_body[s];
        if (opt.shapes[s] == SHAPE_HULL) body += (int)(c % (long)opt.hull_points.size());
        items.push_back({opt.shapes[s], body, sizes[k] / opt.diameter});
      }
  }
  // Largest first for the sequential addition.
  std::stable_sort(items.begin(), items.end(), [](const PlacementItem &a, const PlacementItem &b) { return a.sigma > b.sigma; });
  return items;
}

/// Grow-and-shake Monte Carlo on rank 0. Particle i has scale g * sigma_i with the common growth
/// factor g in (0, 1]. Each sweep grows g by the largest factor that provably keeps every gap,
/// then tries one random translation + rotation per particle. Invariant: the configuration is
/// always feasible (gaps >= required, checked with certified GJK lower bounds), so g = 1 needs
/// no repair. (Growing each particle by its own local limit instead jams near 30 %.)
class Packer {
public:
  Packer(const Specimen &specimen, double gap_particles, double gap_surface, std::uint64_t seed) : spec_(specimen), gp_(gap_particles), gs_(gap_surface), rng_(seed) {}

  /// Random sequential addition at growth factor g0 (half size makes it easy); false if stuck.
  bool Seed(const std::vector<PlacementItem> &items, const std::vector<std::shared_ptr<const ConvexBody>> &bodies, double g0)
  {
    g_ = g0;
    sigma_.clear();
    p_.clear();
    for (const PlacementItem &it : items) {
      Particle q;
      q.body  = bodies[it.body];
      q.scale = g0 * it.sigma;
      bool ok = false;
      for (int attempt = 0; attempt < 5000 && !ok; attempt++) {
        q.center   = RandomCentre();
        q.rotation = RandomRotation(rng_);
        ok         = Feasible(q, -1);
      }
      if (!ok) return false;
      sigma_.push_back(it.sigma);
      p_.push_back(q);
    }
    return true;
  }

  enum Outcome { DONE, TIMEOUT, STALLED };
  /// Sweeps of growth and random moves until full size, the wall-time bound, or max_sweeps
  /// (a jammed start: the caller restarts from a new random sequential addition).
  Outcome Densify(double t_start, double max_time, int max_sweeps, int *sweeps)
  {
    double tau = 0.2; // translation step [mm], adapted to 25..45 % acceptance
    warm_.assign(p_.size() * p_.size(), Vec3::Zero());
    for (int sweep = 0;; ++sweep, ++*sweeps) {
      if (sweep % 16 == 0) {
        PetscLogDouble now;
        PetscTime(&now);
        if (now - t_start > max_time) return TIMEOUT;
      }
      Grow();
      if (g_ == 1.0) return DONE;
      if (sweep == max_sweeps) return STALLED;
      int accepted = 0;
      for (std::size_t i = 0; i < p_.size(); i++) {
        Particle q = p_[i];
        for (int k = 0; k < 3; k++) q.center[k] += tau * (2.0 * Uniform01(rng_) - 1.0);
        const Mat3 r = RandomSmallRotation(rng_, std::fmin(M_PI, tau / q.BoundingRadius())) * q.rotation;
        q.rotation   = Eigen::Quaterniond(r).normalized().toRotationMatrix(); // no drift from SO(3)
        if (Feasible(q, (int)i)) {
          p_[i] = q;
          accepted++;
        }
      }
      const double rate = (double)accepted / (double)p_.size();
      if (rate < 0.25) tau = std::fmax(1e-7, 0.8 * tau);
      if (rate > 0.45) tau = std::fmin(1.0, 1.25 * tau);
    }
  }

  const std::vector<Particle> &Particles() const { return p_; }
  double                       PlacedVolume() const
  {
    double v = 0.0;
    for (const Particle &q : p_) v += q.Volume();
    return v;
  }

private:
  Vec3 RandomCentre()
  {
    if (spec_.type == SPECIMEN_CYLINDER) {
      const double r = spec_.Radius() * std::sqrt(Uniform01(rng_)), t = 2.0 * M_PI * Uniform01(rng_);
      return Vec3(r * std::cos(t), r * std::sin(t), spec_.height * Uniform01(rng_));
    }
    return Vec3(spec_.lx * Uniform01(rng_), spec_.ly * Uniform01(rng_), spec_.lz * Uniform01(rng_));
  }

  // warm: the pair's GJK start direction (oriented from b towards a), or nullptr.
  bool PairFeasible(const Particle &a, const Particle &b, Vec3 *warm = nullptr) const
  {
    if ((a.center - b.center).norm() - a.BoundingRadius() - b.BoundingRadius() >= gp_) return true;
    const DistanceResult r = GJKDistance(a, b, gp_, gp_, warm);
    return !r.intersect && r.lower >= gp_;
  }

  // q against the surface and every placed particle except index skip.
  bool Feasible(const Particle &q, int skip)
  {
    if (SurfaceGap(q, spec_) < gs_) return false;
    const std::size_t n = p_.size();
    for (std::size_t j = 0; j < n; j++) {
      if ((int)j == skip) continue;
      if (skip < 0 || warm_.size() != n * n) {
        if (!PairFeasible(q, p_[j])) return false;
      } else if ((std::size_t)skip < j) {
        if (!PairFeasible(q, p_[j], &warm_[skip * n + j])) return false;
      } else {
        // Cached direction is for (j, skip): flip it for (skip, j) and back.
        Vec3      &w   = warm_[j * n + skip];
        Vec3       dir = -w;
        const bool ok  = PairFeasible(q, p_[j], &dir);
        w              = -dir;
        if (!ok) return false;
      }
    }
    return true;
  }

  // Growth of particle q by scale factor (1 + e) about its centre. Surfaces: vertex by vertex the
  // gap to a plane shrinks linearly, to the mantle at most by e |w_xy| (1-Lipschitz).
  double SurfaceLimit(const Particle &q) const
  {
    if (q.body->IsSphere()) return (SurfaceGap(q, spec_) - gs_) / q.Margin();
    double e = INFINITY;
    for (const Vec3 &v : q.WorldVertices()) {
      const Vec3 w = v - q.center;
      if (spec_.type == SPECIMEN_CYLINDER) {
        const double rxy = std::hypot(w[0], w[1]);
        if (rxy > 0.0) e = std::fmin(e, (spec_.Radius() - std::hypot(v[0], v[1]) - gs_) / rxy);
        if (w[2] < 0.0) e = std::fmin(e, (v[2] - gs_) / -w[2]);
        if (w[2] > 0.0) e = std::fmin(e, (spec_.height - v[2] - gs_) / w[2]);
      } else {
        const double len[3] = {spec_.lx, spec_.ly, spec_.lz};
        for (int k = 0; k < 3; k++) {
          if (w[k] < 0.0) e = std::fmin(e, (v[k] - gs_) / -w[k]);
          if (w[k] > 0.0) e = std::fmin(e, (len[k] - v[k] - gs_) / w[k]);
        }
      }
    }
    return e;
  }

  // Neighbours: for any unit n (from b towards a) the separation n.(c_a - c_b) - h_a - h_b, with
  // h the support of each body about its centre, bounds the distance from below; growth by
  // (1 + e) makes it n.(c_a - c_b) - (1 + e)(h_a + h_b), linear in e. With n from the GJK
  // witness points this is a certified limit; the bounding spheres (h <= R) cull far pairs.
  void Grow()
  {
    const double cap = 1.0 / g_ - 1.0;
    double       e   = cap;
    for (const Particle &q : p_) e = std::fmin(e, SurfaceLimit(q));
    for (std::size_t i = 0; i < p_.size() && e > 0.0; i++)
      for (std::size_t j = i + 1; j < p_.size() && e > 0.0; j++) {
        const Particle &a = p_[i], &b = p_[j];
        const double    rr = a.BoundingRadius() + b.BoundingRadius();
        if (((a.center - b.center).norm() - rr - gp_) / rr >= e) continue;
        const DistanceResult d = GJKDistance(a, b, gp_ + e * rr, -1.0, &warm_[i * p_.size() + j]);
        if ((d.lower - gp_) / rr >= e) continue;
        if (d.intersect || !(d.distance > 0.0)) {
          e = 0.0;
          break;
        }
        const Vec3   n  = (d.point_a - d.point_b) / (d.point_a - d.point_b).norm();
        const double ha = a.Support(-n).dot(-n) - a.center.dot(-n), hb = b.Support(n).dot(n) - b.center.dot(n);
        const double f = n.dot(a.center - b.center) - ha - hb;
        e              = std::fmin(e, std::fmax((d.lower - gp_) / rr, (f - gp_) / (ha + hb)));
      }
    if (!(e > 0.0)) return;
    if (e >= cap) {
      // Full size: accept only after an exact check of every constraint.
      const std::vector<Particle> saved = p_;
      SetScale(1.0);
      bool ok = true;
      for (std::size_t i = 0; i < p_.size() && ok; i++) ok = Feasible(p_[i], (int)i);
      if (ok) return;
      p_ = saved;
      e  = 0.5 * cap;
    }
    SetScale(g_ * (1.0 + e * (1.0 - 1e-6)));
  }

  void SetScale(double g)
  {
    g_ = g;
    for (std::size_t i = 0; i < p_.size(); i++) p_[i].scale = g * sigma_[i];
  }

  const Specimen       &spec_;
  double                gp_, gs_;
  std::mt19937_64       rng_;
  double                g_ = 1.0;
  std::vector<double>   sigma_;
  std::vector<Particle> p_;
  std::vector<Vec3>     warm_; // last GJK direction of pair (i < j), from j towards i: warm start
};

} // namespace

PetscErrorCode MesoReadVertexFile(MPI_Comm comm, const std::string &path, std::vector<std::vector<Vec3>> *particles)
{
  PetscMPIInt         rank;
  int                 status[2] = {0, 0}; // {0 ok | 1 cannot open | 2 bad line, line number}
  std::vector<double> flat;
  std::vector<int>    counts;

  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  if (rank == 0) {
    std::ifstream in(path);
    if (!in) status[0] = 1;
    std::string line;
    int         lineno = 0, current = 0;
    while (status[0] == 0 && std::getline(in, line)) {
      lineno++;
      const std::size_t hash = line.find('#');
      if (hash != std::string::npos) line.erase(hash);
      if (line.find_first_not_of(" \t\r") == std::string::npos) {
        if (current > 0) counts.push_back(current);
        current = 0;
        continue;
      }
      std::istringstream ss(line);
      double             x, y, z;
      std::string        rest;
      if (!(ss >> x >> y >> z) || (ss >> rest)) {
        status[0] = 2, status[1] = lineno;
        break;
      }
      flat.insert(flat.end(), {x, y, z});
      current++;
    }
    if (current > 0) counts.push_back(current);
  }
  PetscCallMPI(MPI_Bcast(status, 2, MPI_INT, 0, comm));
  PetscCheck(status[0] != 1, comm, PETSC_ERR_FILE_OPEN, "-meso_vertex_file: cannot read '%s'", path.c_str());
  PetscCheck(status[0] != 2, comm, PETSC_ERR_USER_INPUT, "-meso_vertex_file '%s', line %d: expected three numbers \"x y z\"", path.c_str(), status[1]);
  int sizes[2] = {(int)counts.size(), (int)flat.size()};
  PetscCallMPI(MPI_Bcast(sizes, 2, MPI_INT, 0, comm));
  PetscCheck(sizes[0] > 0, comm, PETSC_ERR_USER_INPUT, "-meso_vertex_file '%s' holds no vertices", path.c_str());
  counts.resize(sizes[0]);
  flat.resize(sizes[1]);
  PetscCallMPI(MPI_Bcast(counts.data(), sizes[0], MPI_INT, 0, comm));
  PetscCallMPI(MPI_Bcast(flat.data(), sizes[1], MPI_DOUBLE, 0, comm));
  particles->assign(counts.size(), {});
  for (std::size_t p = 0, o = 0; p < counts.size(); p++)
    for (int v = 0; v < counts[p]; v++, o += 3) (*particles)[p].emplace_back(flat[o], flat[o + 1], flat[o + 2]);
  // Every rank holds the same data, so this check is collective.
  for (std::size_t p = 0; p < particles->size(); p++) {
    ConvexBody  b;
    std::string err;
    const bool  ok = MakeHullBody((*particles)[p], SHAPE_HULL, &b, &err);
    PetscCheck(ok, comm, PETSC_ERR_USER_INPUT, "-meso_vertex_file '%s': particle %d is degenerate: %s", path.c_str(), (int)p + 1, err.c_str());
  }
  PetscFunctionReturn(0);
}

PetscErrorCode MesoProcessOptions(MPI_Comm comm, MesoOptions *opt, double dx)
{
  PetscEnum shape_list[MAX_LIST];
  PetscReal shape_fr[MAX_LIST], sizes[MAX_LIST], size_fr[MAX_LIST];
  PetscInt  n_shapes = MAX_LIST, n_shape_fr = MAX_LIST, n_sizes = MAX_LIST, n_size_fr = MAX_LIST;
  PetscBool set_shape = PETSC_FALSE, set_shapes = PETSC_FALSE, set_shape_fr = PETSC_FALSE, set_sizes = PETSC_FALSE, set_size_fr = PETSC_FALSE, set_file = PETSC_FALSE;
  char      file[PETSC_MAX_PATH_LEN] = "";
  ShapeKind shape                    = opt->shapes.empty() ? SHAPE_SPHERE : opt->shapes[0];

  PetscFunctionBeginUser;
  if (dx > 0) { // dx <= 0: keep the gaps the caller set (pdshrink: the default scene's 0.1 mm)
    opt->gap_particles = 0.5 * dx;
    opt->gap_surface   = 0.5 * dx;
  }
  // The array options print their first *n entries as defaults under -help (so those must be
  // set) and read at most *n values: pass the current values with -help, the capacity otherwise.
  PetscBool help = PETSC_FALSE;
  PetscCall(PetscOptionsHasHelp(nullptr, &help));
  for (int i = 0; i < MAX_LIST; i++) {
    shape_list[i] = (PetscEnum)(i < (int)opt->shapes.size() ? opt->shapes[i] : SHAPE_SPHERE);
    shape_fr[i]   = i < (int)opt->shape_fractions.size() ? opt->shape_fractions[i] : 0.0;
    sizes[i]      = i < (int)opt->grading_sizes.size() ? opt->grading_sizes[i] : 0.0;
    size_fr[i]    = i < (int)opt->grading_fractions.size() ? opt->grading_fractions[i] : 0.0;
  }
  if (help) {
    n_shapes   = (PetscInt)opt->shapes.size();
    n_shape_fr = (PetscInt)opt->shape_fractions.size();
    n_sizes    = (PetscInt)opt->grading_sizes.size();
    n_size_fr  = (PetscInt)opt->grading_fractions.size();
  }
  PetscOptionsBegin(comm, "meso_", "Meso-structure", "");
  PetscCall(PetscOptionsBool("-none", "No aggregates: homogeneous paste", "", opt->none, &opt->none, nullptr));
  PetscCall(PetscOptionsEnum("-shape", "Aggregate shape, all particles", "", ShapeKinds, (PetscEnum)shape, (PetscEnum *)&shape, &set_shape));
  PetscCall(PetscOptionsEnumArray("-shapes", "Mix of shapes (with -meso_shape_fractions)", "", ShapeKinds, shape_list, &n_shapes, &set_shapes));
  PetscCall(PetscOptionsRealArray("-shape_fractions", "Share of the aggregate volume per shape of -meso_shapes [-], each in [0,1], sum 1", "", shape_fr, &n_shape_fr, &set_shape_fr));
  PetscCall(PetscOptionsReal("-fraction", "Aggregate volume fraction [-], (0, 0.74)", "", opt->fraction, &opt->fraction, nullptr));
  PetscCall(PetscOptionsReal("-diameter", "Equivalent-sphere diameter of the aggregates [mm], > 0", "", opt->diameter, &opt->diameter, nullptr));
  PetscCall(PetscOptionsRealArray("-grading_sizes", "Size classes as equivalent diameters [mm], each > 0", "", sizes, &n_sizes, &set_sizes));
  PetscCall(PetscOptionsRealArray("-grading_fractions", "Share of the aggregate volume per size class [-], sum 1", "", size_fr, &n_size_fr, &set_size_fr));
  PetscCall(PetscOptionsString("-vertex_file", "Convex particle(s): \"x y z\" per line, blank line between particles (shape hull)", "", file, file, sizeof(file), &set_file));
  PetscCall(PetscOptionsReal("-gap_particles", "Minimum gap between particles [mm], >= 0", "", opt->gap_particles, &opt->gap_particles, nullptr));
  PetscCall(PetscOptionsReal("-gap_surface", "Minimum gap from particles to the specimen surface [mm], >= 0", "", opt->gap_surface, &opt->gap_surface, nullptr));
  PetscCall(PetscOptionsInt("-seed", "Seed of the placement random numbers [-], >= 0", "", opt->seed, &opt->seed, nullptr));
  PetscCall(PetscOptionsReal("-max_time", "Wall-time bound on the densification [s], > 0", "", opt->max_time, &opt->max_time, nullptr));
  PetscOptionsEnd();

  if (set_shapes) {
    opt->shapes.assign(n_shapes, SHAPE_SPHERE);
    for (PetscInt i = 0; i < n_shapes; i++) opt->shapes[i] = (ShapeKind)shape_list[i];
  } else if (set_shape || set_file) {
    opt->shapes = {set_shape ? shape : SHAPE_HULL};
  }
  if (set_shape_fr) {
    PetscCheck(n_shape_fr == (PetscInt)opt->shapes.size(), comm, PETSC_ERR_USER_INPUT, "-meso_shape_fractions needs one value per shape of -meso_shapes (%d), got %d", (int)opt->shapes.size(),
               (int)n_shape_fr);
    opt->shape_fractions.assign(shape_fr, shape_fr + n_shape_fr);
  } else {
    opt->shape_fractions.assign(opt->shapes.size(), 1.0 / (double)opt->shapes.size());
  }
  double sum = 0.0;
  for (double f : opt->shape_fractions) {
    PetscCall(CheckRange(comm, "-meso_shape_fractions", f, "[0, 1]"));
    sum += f;
  }
  PetscCheck(std::fabs(sum - 1.0) <= 1e-6, comm, PETSC_ERR_USER_INPUT, "-meso_shape_fractions must sum to 1, got %g", sum);
  if (set_sizes) {
    opt->grading_sizes.assign(sizes, sizes + n_sizes);
    PetscCheck(set_size_fr && n_size_fr == n_sizes, comm, PETSC_ERR_USER_INPUT, "-meso_grading_fractions needs one value per size of -meso_grading_sizes (%d)", (int)n_sizes);
    opt->grading_fractions.assign(size_fr, size_fr + n_size_fr);
  } else {
    PetscCheck(!set_size_fr, comm, PETSC_ERR_USER_INPUT, "-meso_grading_fractions given without -meso_grading_sizes");
  }
  sum = 0.0;
  for (std::size_t k = 0; k < opt->grading_sizes.size(); k++) {
    PetscCall(CheckRange(comm, "-meso_grading_sizes", opt->grading_sizes[k], "(0, inf)", "mm"));
    PetscCall(CheckRange(comm, "-meso_grading_fractions", opt->grading_fractions[k], "[0, 1]"));
    sum += opt->grading_fractions[k];
  }
  PetscCheck(opt->grading_sizes.empty() || std::fabs(sum - 1.0) <= 1e-6, comm, PETSC_ERR_USER_INPUT, "-meso_grading_fractions must sum to 1, got %g", sum);
  {
    char iv[64];
    std::snprintf(iv, sizeof iv, "(0, %g)", PACKING_BOUND);
    PetscCall(CheckRange(comm, "-meso_fraction", opt->fraction, iv));
  }
  PetscCall(CheckRange(comm, "-meso_diameter", opt->diameter, "(0, inf)", "mm"));
  PetscCall(CheckRange(comm, "-meso_gap_particles", opt->gap_particles, "[0, inf)", "mm"));
  PetscCall(CheckRange(comm, "-meso_gap_surface", opt->gap_surface, "[0, inf)", "mm"));
  PetscCall(CheckRange(comm, "-meso_seed", (double)opt->seed, "[0, inf)"));
  PetscCall(CheckRange(comm, "-meso_max_time", opt->max_time, "(0, inf)", "s"));
  const bool want_hull = std::find(opt->shapes.begin(), opt->shapes.end(), SHAPE_HULL) != opt->shapes.end();
  PetscCheck(!want_hull || set_file || !opt->vertex_file.empty(), comm, PETSC_ERR_USER_INPUT, "-meso_shape hull needs -meso_vertex_file FILE");
  PetscCheck(want_hull || !set_file, comm, PETSC_ERR_USER_INPUT, "-meso_vertex_file is given but no shape is hull");
  if (set_file) opt->vertex_file = file;
  { // the resolved lists (the array options record only what was given)
    std::vector<int> kinds(opt->shapes.begin(), opt->shapes.end());
    RecordOption("meso_", "shapes", OptionListText(ShapeKinds, kinds.data(), kinds.size()));
    if (kinds.size() == 1) RecordOption("meso_", "shape", ShapeKinds[kinds[0]]);
    RecordOption("meso_", "shape_fractions", OptionListText(opt->shape_fractions.data(), opt->shape_fractions.size()));
    RecordOption("meso_", "grading_sizes", OptionListText(opt->grading_sizes.data(), opt->grading_sizes.size()));
    RecordOption("meso_", "grading_fractions", OptionListText(opt->grading_fractions.data(), opt->grading_fractions.size()));
    RecordOption("meso_", "vertex_file", opt->vertex_file);
  }
  if (want_hull) PetscCall(MesoReadVertexFile(comm, opt->vertex_file, &opt->hull_points));
  PetscFunctionReturn(0);
}

PetscErrorCode MesoCheckOptions(MPI_Comm comm, const MesoOptions &opt, const Specimen &specimen)
{
  std::vector<std::shared_ptr<const ConvexBody>> bodies;
  std::vector<int>                               first_body;

  PetscFunctionBeginUser;
  if (opt.none) PetscFunctionReturn(0);
  BuildBodies(opt, &bodies, &first_body);
  const std::vector<PlacementItem> items = PlacementList(opt, specimen, first_body);
  PetscCheck(!items.empty(), comm, PETSC_ERR_USER_INPUT, "-meso_fraction %g gives no particle of diameter %g mm in a specimen of %g mm^3", opt.fraction, opt.diameter, specimen.Volume());
  // The inscribed sphere must fit between the surface gaps: necessary in every orientation.
  const double free_extent = (specimen.type == SPECIMEN_CYLINDER ? std::fmin(specimen.diameter, specimen.height) : std::fmin(std::fmin(specimen.lx, specimen.ly), specimen.lz)) - 2.0 * opt.gap_surface;
  for (const PlacementItem &it : items) {
    const double inscribed = 2.0 * it.sigma * bodies[it.body]->inradius;
    PetscCheck(inscribed <= free_extent, comm, PETSC_ERR_USER_INPUT,
               "a %s particle of equivalent diameter %g mm (inscribed diameter %g mm) cannot fit in the specimen: free extent %g mm "
               "after -meso_gap_surface %g",
               ShapeKinds[it.kind], it.sigma * opt.diameter, inscribed, free_extent, opt.gap_surface);
  }
  PetscFunctionReturn(0);
}

double Mesostructure::NominalFraction(const Specimen &specimen) const
{
  double v = 0.0;
  for (const MesoParticle &p : particles) v += p.volume;
  return v / specimen.Volume();
}

void Mesostructure::Finalize()
{
  const std::size_t n = particles.size();
  locator             = CellGrid();
  if (n == 0) return;
  std::vector<Vec3> lo(n), hi(n);
  Vec3              glo = Vec3::Constant(INFINITY), ghi = Vec3::Constant(-INFINITY);
  double            mean_extent = 0.0;
  for (std::size_t i = 0; i < n; i++) {
    particles[i].geometry.BoundingBox(&lo[i], &hi[i]);
    glo = glo.cwiseMin(lo[i]);
    ghi = ghi.cwiseMax(hi[i]);
    mean_extent += (hi[i] - lo[i]).minCoeff() / (double)n;
  }
  // Cells of half the mean box width: a box touches ~3^3 cells and a cell few boxes; at most
  // ~2e6 cells whatever the grading.
  const Vec3 span = ghi - glo;
  locator.h       = std::fmax(0.5 * mean_extent, std::cbrt(span.prod() / 2e6));
  locator.lo      = glo;
  for (int k = 0; k < 3; k++) locator.n[k] = std::max(1, (int)std::ceil(span[k] / locator.h));
  const std::size_t ncell = (std::size_t)locator.n[0] * locator.n[1] * locator.n[2];
  auto              range = [&](const Vec3 &a, const Vec3 &b, int r[6]) {
    for (int k = 0; k < 3; k++) {
      r[k]     = std::clamp((int)std::floor((a[k] - locator.lo[k]) / locator.h), 0, locator.n[k] - 1);
      r[k + 3] = std::clamp((int)std::floor((b[k] - locator.lo[k]) / locator.h), 0, locator.n[k] - 1);
    }
  };
  std::vector<int> count(ncell + 1, 0);
  for (int pass = 0; pass < 2; pass++) {
    if (pass == 1) {
      locator.start.assign(ncell + 1, 0);
      for (std::size_t c = 0; c < ncell; c++) locator.start[c + 1] = locator.start[c] + count[c];
      locator.items.assign(locator.start[ncell], -1);
      std::fill(count.begin(), count.end(), 0);
    }
    for (std::size_t i = 0; i < n; i++) {
      int r[6];
      range(lo[i], hi[i], r);
      for (int a = r[0]; a <= r[3]; a++)
        for (int b = r[1]; b <= r[4]; b++)
          for (int c = r[2]; c <= r[5]; c++) {
            const std::size_t cell = ((std::size_t)c * locator.n[1] + b) * locator.n[0] + a;
            if (pass == 1) locator.items[locator.start[cell] + count[cell]] = (int)i;
            count[cell]++;
          }
    }
  }
  // Orientation order of the body z axis.
  Mat3 q    = Mat3::Zero();
  order_p2z = 0.0;
  for (const MesoParticle &p : particles) {
    const Vec3 u = p.geometry.rotation.col(2);
    order_p2z += 0.5 * (3.0 * u[2] * u[2] - 1.0) / (double)n;
    q += (1.5 * u * u.transpose() - 0.5 * Mat3::Identity()) / (double)n;
  }
  order_nematic = Eigen::SelfAdjointEigenSolver<Mat3>(q).eigenvalues().maxCoeff();
}

int Mesostructure::Locate(const double x[3]) const
{
  if (locator.start.empty()) return -1;
  int ijk[3];
  for (int k = 0; k < 3; k++) {
    const double t = (x[k] - locator.lo[k]) / locator.h;
    if (!(t >= 0.0)) return -1;
    ijk[k] = (int)t;
    if (ijk[k] >= locator.n[k]) {
      if (t > locator.n[k]) return -1;
      ijk[k] = locator.n[k] - 1; // on the far face of the grid
    }
  }
  const std::size_t cell = ((std::size_t)ijk[2] * locator.n[1] + ijk[1]) * locator.n[0] + ijk[0];
  const Vec3        p(x[0], x[1], x[2]);
  for (int k = locator.start[cell]; k < locator.start[cell + 1]; k++) {
    const MesoParticle &mp = particles[locator.items[k]];
    if (mp.geometry.Contains(p)) return mp.id;
  }
  return -1;
}

PetscErrorCode MesoGenerate(MPI_Comm comm, const MesoOptions &opt, const Specimen &specimen, Mesostructure *meso)
{
  PetscMPIInt                rank;
  std::vector<int>           first_body;
  std::vector<PlacementItem> items;
  // {status (0 ok, 1 RSA stuck, 2 time bound), reached fraction, time, sweeps, initial scale, starts}
  double info[6] = {0, 0, 0, 0, 0, 0};

  PetscFunctionBeginUser;
  *meso = Mesostructure();
  if (opt.none) PetscFunctionReturn(0);
  PetscCall(MesoCheckOptions(comm, opt, specimen));
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  BuildBodies(opt, &meso->bodies, &first_body);
  items                 = PlacementList(opt, specimen, first_body);
  const std::size_t   n = items.size();
  std::vector<double> table(13 * n, 0.0); // centre (3), rotation (9, row-major), scale
  if (rank == 0) {
    PetscLogDouble t0, t1;
    PetscCall(PetscTime(&t0));
    Packer packer(specimen, opt.gap_particles, opt.gap_surface, (std::uint64_t)opt.seed);
    double s0     = 0.5;
    int    sweeps = 0, starts = 0;
    for (Packer::Outcome out = Packer::STALLED; out == Packer::STALLED; starts++) {
      while (!packer.Seed(items, meso->bodies, s0) && s0 > 0.05) s0 *= 0.8;
      if (packer.Particles().size() != n) {
        info[0] = 1;
        break;
      }
      // The restart bound counts sweeps, not seconds, so the result does not depend on the machine.
      out = packer.Densify(t0, opt.max_time, 12000, &sweeps);
      if (out == Packer::TIMEOUT) info[0] = 2;
    }
    info[5] = starts;
    PetscCall(PetscTime(&t1));
    info[1] = packer.PlacedVolume() / specimen.Volume();
    info[2] = t1 - t0;
    info[3] = sweeps;
    info[4] = s0;
    for (std::size_t i = 0; i < packer.Particles().size(); i++) {
      const Particle &q = packer.Particles()[i];
      for (int k = 0; k < 3; k++) table[13 * i + k] = q.center[k];
      for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) table[13 * i + 3 + 3 * a + b] = q.rotation(a, b);
      table[13 * i + 12] = q.scale;
    }
  }
  PetscCallMPI(MPI_Bcast(info, 6, MPI_DOUBLE, 0, comm));
  double full_fraction = 0.0; // nominal fraction of the list at full size
  for (const PlacementItem &it : items) full_fraction += std::pow(it.sigma, 3) * meso->bodies[it.body]->volume / specimen.Volume();
  PetscCheck(info[0] != 1, comm, PETSC_ERR_NOT_CONVERGED, "meso: random sequential addition could not place %d particles even at 5%% of their size", (int)n);
  PetscCheck(info[0] != 2, comm, PETSC_ERR_NOT_CONVERGED,
             "meso: target fraction %g (%d particles) not reached within -meso_max_time %g s: reached %g after %d sweeps "
             "(particles at %.1f%% of full size); lower -meso_fraction or the gaps",
             full_fraction, (int)n, opt.max_time, info[1], (int)info[3], 100.0 * std::cbrt(info[1] / full_fraction));
  PetscCallMPI(MPI_Bcast(table.data(), (int)table.size(), MPI_DOUBLE, 0, comm));
  meso->particles.resize(n);
  for (std::size_t i = 0; i < n; i++) {
    MesoParticle &mp   = meso->particles[i];
    mp.id              = (int)i;
    mp.kind            = items[i].kind;
    mp.body            = items[i].body;
    mp.geometry.body   = meso->bodies[items[i].body];
    mp.geometry.center = Vec3(table[13 * i], table[13 * i + 1], table[13 * i + 2]);
    for (int a = 0; a < 3; a++)
      for (int b = 0; b < 3; b++) mp.geometry.rotation(a, b) = table[13 * i + 3 + 3 * a + b];
    mp.geometry.scale = table[13 * i + 12];
    mp.volume         = mp.geometry.Volume();
    mp.sphericity     = mp.geometry.body->Sphericity();
  }
  meso->generation_time = info[2];
  meso->sweeps          = (int)info[3];
  meso->initial_scale   = info[4];
  meso->starts          = (int)info[5];
  meso->Finalize();
  PetscFunctionReturn(0);
}

void MesoMinimumGaps(const Mesostructure &meso, const Specimen &specimen, double *gap_particles, double *gap_surface)
{
  *gap_particles = INFINITY;
  *gap_surface   = INFINITY;
  const auto &p  = meso.particles;
  for (std::size_t i = 0; i < p.size(); i++) {
    *gap_surface = std::fmin(*gap_surface, SurfaceGap(p[i].geometry, specimen));
    for (std::size_t j = i + 1; j < p.size(); j++) {
      const Particle &a = p[i].geometry, &b = p[j].geometry;
      if ((a.center - b.center).norm() - a.BoundingRadius() - b.BoundingRadius() >= *gap_particles) continue;
      *gap_particles = std::fmin(*gap_particles, GJKDistance(a, b).distance);
    }
  }
}

PetscErrorCode MesoPrintSummary(MPI_Comm comm, const Mesostructure &meso, const Specimen &specimen, double lattice_fraction)
{
  PetscFunctionBeginUser;
  if (meso.particles.empty()) {
    PetscCall(PetscPrintf(comm, "Meso-structure: no aggregates (homogeneous paste)\n"));
    PetscFunctionReturn(0);
  }
  double gp, gs;
  MesoMinimumGaps(meso, specimen, &gp, &gs);
  PetscCall(PetscPrintf(comm, "Meso-structure: %d particles, placed in %.3f s (%d Monte Carlo sweeps from %.0f%% size, %d start%s)\n", (int)meso.particles.size(), meso.generation_time, meso.sweeps,
                        100.0 * meso.initial_scale, meso.starts, meso.starts == 1 ? "" : "s"));
  for (int k = 0; k < NUM_SHAPE_KINDS; k++) {
    int    count   = 0;
    double psi_min = INFINITY, psi_max = -INFINITY, vol = 0.0;
    for (const MesoParticle &p : meso.particles)
      if (p.kind == k) {
        count++;
        vol += p.volume;
        psi_min = std::fmin(psi_min, p.sphericity);
        psi_max = std::fmax(psi_max, p.sphericity);
      }
    if (!count) continue;
    if (psi_max - psi_min < 1e-12) PetscCall(PetscPrintf(comm, "  %-13s %4d particles, %9.3f mm^3, sphericity %.4f\n", ShapeKinds[k], count, vol, psi_min));
    else PetscCall(PetscPrintf(comm, "  %-13s %4d particles, %9.3f mm^3, sphericity %.4f..%.4f\n", ShapeKinds[k], count, vol, psi_min, psi_max));
  }
  PetscCall(PetscPrintf(comm, "  volume fraction: nominal %.4f, lattice %.4f\n", meso.NominalFraction(specimen), lattice_fraction));
  PetscCall(PetscPrintf(comm, "  smallest gaps (exact, GJK): particle-particle %.4f mm, particle-surface %.4f mm\n", gp, gs));
  PetscCall(PetscPrintf(comm, "  orientation order of the body z axis: <P2(cos theta_z)> = %.3f, largest eigenvalue of Q = %.3f\n", meso.order_p2z, meso.order_nematic));
  PetscFunctionReturn(0);
}

// MesoWriteHDF5 (the particle table) is in tables.cpp, with the other tables written next to the output.

} // namespace pdshrink
