// Meso-structure generation: 40 % for all five shapes (gaps checked independently by sampling),
// determinism, the locator against brute force, option validation, and the HDF5 group.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <utility>

#include <petsctime.h>

#include "pdshrink/mesostructure.h"

using namespace pdshrink;

namespace {

const ShapeKind kFive[] = {SHAPE_SPHERE, SHAPE_CUBE, SHAPE_OCTAHEDRON, SHAPE_DODECAHEDRON, SHAPE_ICOSAHEDRON};

MesoOptions Options(ShapeKind kind, PetscInt seed)
{
  MesoOptions opt;
  opt.shapes        = {kind};
  opt.seed          = seed;
  opt.gap_particles = 0.1;
  opt.gap_surface   = 0.1;
  return opt;
}

std::vector<Vec3> SurfaceSamples(const Particle &p, int n, std::mt19937_64 &rng)
{
  std::vector<Vec3> s;
  if (p.body->IsSphere()) {
    for (int i = 0; i < n; i++) s.push_back(p.center + p.Margin() * RandomUnitVector(rng));
    return s;
  }
  const std::vector<Vec3> w = p.WorldVertices();
  s                         = w;
  for (int i = 0; i < n; i++) {
    const auto &t = p.body->triangles[rng() % p.body->triangles.size()];
    double      a = Uniform01(rng), b = Uniform01(rng);
    if (a + b > 1.0) a = 1.0 - a, b = 1.0 - b;
    s.push_back(w[t[0]] + a * (w[t[1]] - w[t[0]]) + b * (w[t[2]] - w[t[0]]));
  }
  return s;
}

// Sets options for one scope; clears them afterwards so tests do not leak into each other.
struct ScopedOptions {
  std::vector<std::string> names;
  ScopedOptions(std::initializer_list<std::pair<const char *, const char *>> list)
  {
    for (const auto &kv : list) {
      PetscOptionsSetValue(nullptr, kv.first, kv.second);
      names.push_back(kv.first);
    }
  }
  ~ScopedOptions()
  {
    for (const auto &n : names) PetscOptionsClearValue(nullptr, n.c_str());
  }
};

PetscErrorCode ProcessQuietly(MesoOptions *opt)
{
  PetscPushErrorHandler(PetscReturnErrorHandler, nullptr);
  const PetscErrorCode ierr = MesoProcessOptions(PETSC_COMM_WORLD, opt, 0.2);
  PetscPopErrorHandler();
  return ierr;
}

} // namespace

// 40 % (N = 32) for each shape and seeds 1..5 on the default cylinder (9 x 18 mm, gaps 0.1 mm).
// Gaps: exact (GJK) >= 0.1 mm, and independently: no sampled surface point of a particle lies
// inside another particle or closer than 0.1 mm to a sampled point of another particle or to
// the specimen surface (400 samples per particle plus vertices).
TEST(Mesostructure, FortyPercentAllShapesFiveSeeds)
{
  Specimen                           specimen;
  std::map<int, std::vector<double>> times;
  std::mt19937_64                    rng(11);
  for (ShapeKind kind : kFive)
    for (PetscInt seed = 1; seed <= 5; seed++) {
      Mesostructure meso;
      ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, Options(kind, seed), specimen, &meso), 0);
      ASSERT_EQ(meso.particles.size(), 32u);
      times[kind].push_back(meso.generation_time);
      EXPECT_NEAR(meso.NominalFraction(specimen), 32 * M_PI * 27 / 6.0 / specimen.Volume(), 1e-9); // 0.3951
      double gp, gs;
      MesoMinimumGaps(meso, specimen, &gp, &gs);
      EXPECT_GE(gp, 0.1);
      EXPECT_GE(gs, 0.1);
      std::vector<std::vector<Vec3>> samples;
      for (const MesoParticle &p : meso.particles) {
        samples.push_back(SurfaceSamples(p.geometry, 400, rng));
        EXPECT_EQ(p.kind, kind);
        EXPECT_NEAR(p.volume, M_PI * 4.5, 1e-9 * M_PI * 4.5);
        for (const Vec3 &x : samples.back()) ASSERT_GE(specimen.DistanceToSurface(x.data()), 0.1 - 1e-12);
      }
      for (std::size_t i = 0; i < samples.size(); i++)
        for (std::size_t j = i + 1; j < samples.size(); j++) {
          const Particle &a = meso.particles[i].geometry, &b = meso.particles[j].geometry;
          if ((a.center - b.center).norm() > a.BoundingRadius() + b.BoundingRadius() + 0.1) continue;
          double dmin = INFINITY;
          for (const Vec3 &x : samples[i]) {
            ASSERT_FALSE(b.Contains(x));
            for (const Vec3 &y : samples[j]) dmin = std::fmin(dmin, (x - y).squaredNorm());
          }
          ASSERT_GE(std::sqrt(dmin), 0.1 - 1e-12);
        }
    }
  std::printf("  time to 40 %% [s], seeds 1..5 (median):\n");
  for (auto &kv : times) {
    std::vector<double> t = kv.second;
    std::sort(t.begin(), t.end());
    std::printf("  %-13s %6.2f %6.2f %6.2f %6.2f %6.2f  (median %.2f)\n", ShapeKinds[kv.first], kv.second[0], kv.second[1], kv.second[2], kv.second[3], kv.second[4], t[2]);
    EXPECT_LT(t.back(), 60.0);
  }
}

TEST(Mesostructure, DeterministicForSeed)
{
  Specimen      specimen;
  Mesostructure a, b, c;
  ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, Options(SHAPE_DODECAHEDRON, 3), specimen, &a), 0);
  ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, Options(SHAPE_DODECAHEDRON, 3), specimen, &b), 0);
  ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, Options(SHAPE_DODECAHEDRON, 4), specimen, &c), 0);
  ASSERT_EQ(a.particles.size(), b.particles.size());
  bool any_difference = false;
  for (std::size_t i = 0; i < a.particles.size(); i++) {
    const Particle &p = a.particles[i].geometry, &q = b.particles[i].geometry, &r = c.particles[i].geometry;
    EXPECT_EQ(std::memcmp(p.center.data(), q.center.data(), 3 * sizeof(double)), 0);
    EXPECT_EQ(std::memcmp(p.rotation.data(), q.rotation.data(), 9 * sizeof(double)), 0);
    EXPECT_EQ(std::memcmp(&p.scale, &q.scale, sizeof(double)), 0);
    any_difference |= std::memcmp(p.center.data(), r.center.data(), 3 * sizeof(double)) != 0;
  }
  EXPECT_TRUE(any_difference);
  EXPECT_EQ(a.sweeps, b.sweeps);
}

// Locate() against brute force over all particles on the default lattice (143,730 points).
TEST(Mesostructure, LocatorMatchesBruteForce)
{
  Specimen      specimen;
  Mesostructure meso;
  ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, Options(SHAPE_CUBE, 2), specimen, &meso), 0);
  const double dx     = 0.2;
  long         points = 0, inside = 0, mismatches = 0;
  double       t_locate = 0.0;
  for (int k = 0; k < 90; k++)
    for (int j = -22; j <= 22; j++)
      for (int i = -22; i <= 22; i++) {
        const double x[3] = {i * dx, j * dx, (k + 0.5) * dx};
        if (!specimen.Contains(x)) continue;
        points++;
        PetscLogDouble t0, t1;
        PetscTime(&t0);
        const int id = meso.Locate(x);
        PetscTime(&t1);
        t_locate += t1 - t0;
        int brute = -1;
        for (const MesoParticle &p : meso.particles)
          if (p.geometry.Contains(Vec3(x[0], x[1], x[2]))) brute = p.id;
        mismatches += id != brute;
        inside += id >= 0;
      }
  EXPECT_EQ(points, 143730);
  EXPECT_EQ(mismatches, 0);
  const double lattice_fraction = inside * dx * dx * dx / specimen.Volume();
  EXPECT_NEAR(lattice_fraction, meso.NominalFraction(specimen), 0.01);
  std::printf("  lattice fraction %.4f (nominal %.4f), %.3f us per Locate\n", lattice_fraction, meso.NominalFraction(specimen), 1e6 * t_locate / points);
  EXPECT_EQ(MesoPrintSummary(PETSC_COMM_WORLD, meso, specimen, lattice_fraction), 0);
  const double outside[3] = {100, 0, 0};
  EXPECT_EQ(meso.Locate(outside), -1);
}

TEST(Mesostructure, UnreachableFractionStopsWithinTimeBound)
{
  Specimen    specimen;
  MesoOptions opt = Options(SHAPE_CUBE, 1);
  opt.fraction    = 0.70;
  opt.max_time    = 2.0;
  Mesostructure  meso;
  PetscLogDouble t0, t1;
  PetscTime(&t0);
  PetscPushErrorHandler(PetscReturnErrorHandler, nullptr);
  const PetscErrorCode ierr = MesoGenerate(PETSC_COMM_WORLD, opt, specimen, &meso);
  PetscPopErrorHandler();
  PetscTime(&t1);
  EXPECT_EQ(ierr, PETSC_ERR_NOT_CONVERGED);
  EXPECT_LT(t1 - t0, 4.0);
}

TEST(Mesostructure, NoneGivesHomogeneousPaste)
{
  Specimen    specimen;
  MesoOptions opt;
  opt.none = PETSC_TRUE;
  Mesostructure meso;
  ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, opt, specimen, &meso), 0);
  EXPECT_TRUE(meso.particles.empty());
  const double x[3] = {0, 0, 9};
  EXPECT_EQ(meso.Locate(x), -1);
  EXPECT_EQ(meso.NominalFraction(specimen), 0.0);
}

TEST(Mesostructure, OptionsDefaultsAndMix)
{
  {
    MesoOptions opt;
    ASSERT_EQ(ProcessQuietly(&opt), 0);
    EXPECT_EQ(opt.fraction, 0.40);
    EXPECT_EQ(opt.diameter, 3.0);
    EXPECT_DOUBLE_EQ(opt.gap_particles, 0.1);
    EXPECT_DOUBLE_EQ(opt.gap_surface, 0.1);
    EXPECT_EQ(opt.shapes.size(), 1u);
  }
  {
    ScopedOptions so{{"-meso_shape", "icosahedron"}, {"-meso_fraction", "0.3"}, {"-meso_seed", "7"}};
    MesoOptions   opt;
    ASSERT_EQ(ProcessQuietly(&opt), 0);
    EXPECT_EQ(opt.shapes[0], SHAPE_ICOSAHEDRON);
    EXPECT_EQ(opt.fraction, 0.3);
    EXPECT_EQ(opt.seed, 7);
  }
  {
    ScopedOptions so{{"-meso_shapes", "cube,sphere"}, {"-meso_shape_fractions", "0.25,0.75"}, {"-meso_fraction", "0.3"}};
    MesoOptions   opt;
    ASSERT_EQ(ProcessQuietly(&opt), 0);
    ASSERT_EQ(opt.shapes.size(), 2u);
    Specimen      specimen;
    Mesostructure meso;
    ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, opt, specimen, &meso), 0);
    int cubes = 0;
    for (const MesoParticle &p : meso.particles) cubes += p.kind == SHAPE_CUBE;
    EXPECT_EQ(meso.particles.size(), 24u); // round(0.3 * 1145.1 / 14.137)
    EXPECT_EQ(cubes, 6);
  }
  {
    // Two size classes: 4 mm and 2 mm, half the aggregate volume each.
    ScopedOptions so{{"-meso_grading_sizes", "4,2"}, {"-meso_grading_fractions", "0.5,0.5"}, {"-meso_fraction", "0.25"}};
    MesoOptions   opt;
    ASSERT_EQ(ProcessQuietly(&opt), 0);
    Specimen      specimen;
    Mesostructure meso;
    ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, opt, specimen, &meso), 0);
    EXPECT_EQ(meso.particles.size(), (std::size_t)(std::lround(0.125 * specimen.Volume() / (M_PI * 64 / 6)) + std::lround(0.125 * specimen.Volume() / (M_PI * 8 / 6))));
    EXPECT_DOUBLE_EQ(meso.particles.front().geometry.scale, 4.0 / 3.0);
  }
}

TEST(Mesostructure, VertexFileHull)
{
  const char *path = "test_meso_vertices.txt";
  {
    std::ofstream f(path);
    f << "# a tetrahedron\n1 1 1\n1 -1 -1\n-1 1 -1\n-1 -1 1\n\n# a box with an interior point\n";
    for (int i = 0; i < 8; i++) f << (i & 1 ? 2 : 0) << " " << (i & 2 ? 1 : 0) << " " << (i & 4 ? 1.5 : 0) << "\n";
    f << "1 0.5 0.7\n";
  }
  ScopedOptions so{{"-meso_vertex_file", path}, {"-meso_fraction", "0.2"}};
  MesoOptions   opt;
  ASSERT_EQ(ProcessQuietly(&opt), 0);
  ASSERT_EQ(opt.hull_points.size(), 2u);
  EXPECT_EQ(opt.shapes[0], SHAPE_HULL);
  Specimen      specimen;
  Mesostructure meso;
  ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, opt, specimen, &meso), 0);
  ASSERT_EQ(meso.bodies.size(), 2u);
  // Regular tetrahedron: Psi = pi sqrt(3) / 18 = 0.3023; box 2 x 1 x 1.5: Psi = (4/3) pi 0.5^3 / 3.
  EXPECT_NEAR(meso.bodies[0]->Sphericity(), M_PI * std::sqrt(3.0) / 18.0, 1e-9);
  EXPECT_NEAR(meso.bodies[1]->Sphericity(), 4.0 / 3.0 * M_PI * 0.125 / 3.0, 1e-9);
  for (const auto &b : meso.bodies) EXPECT_NEAR(b->volume, M_PI * 4.5, 1e-9);
  double gp, gs;
  MesoMinimumGaps(meso, specimen, &gp, &gs);
  EXPECT_GE(gp, 0.1);
  EXPECT_GE(gs, 0.1);
  std::remove(path);
}

// Each bad input is rejected with a nonzero error code (message printed by PETSc otherwise).
TEST(Mesostructure, BadInputsRejected)
{
  const char *flat = "test_meso_flat.txt", *bad = "test_meso_bad.txt";
  {
    std::ofstream f(flat);
    f << "0 0 0\n1 0 0\n0 1 0\n1 1 0\n";
    std::ofstream g(bad);
    g << "0 0 0\n1 0 zero\n";
  }
  const std::vector<std::vector<std::pair<const char *, const char *>>> cases = {
    {{"-meso_fraction", "0.9"}},
    {{"-meso_fraction", "0"}},
    {{"-meso_fraction", "-0.1"}},
    {{"-meso_shape", "banana"}},
    {{"-meso_diameter", "-3"}},
    {{"-meso_gap_particles", "-0.1"}},
    {{"-meso_max_time", "0"}},
    {{"-meso_shapes", "cube,sphere"}, {"-meso_shape_fractions", "0.5,0.6"}},
    {{"-meso_shapes", "cube,sphere"}, {"-meso_shape_fractions", "1"}},
    {{"-meso_grading_sizes", "2,4"}, {"-meso_grading_fractions", "0.5,0.4"}},
    {{"-meso_grading_sizes", "2,4"}},
    {{"-meso_shape", "hull"}},
    {{"-meso_vertex_file", "/nonexistent/particles.txt"}},
    {{"-meso_vertex_file", flat}},
    {{"-meso_vertex_file", bad}},
  };
  for (const auto &c : cases) {
    std::vector<std::string> names;
    for (const auto &kv : c) {
      PetscOptionsSetValue(nullptr, kv.first, kv.second);
      names.push_back(kv.first);
    }
    MesoOptions opt;
    EXPECT_NE(ProcessQuietly(&opt), 0) << c[0].first << " " << c[0].second;
    for (const auto &n : names) PetscOptionsClearValue(nullptr, n.c_str());
  }
  // Checks that need the specimen: a particle larger than the specimen, and no particle at all.
  Specimen    specimen;
  MesoOptions big;
  big.diameter = 12.0;
  big.fraction = 0.5;
  PetscPushErrorHandler(PetscReturnErrorHandler, nullptr);
  EXPECT_NE(MesoCheckOptions(PETSC_COMM_WORLD, big, specimen), 0);
  MesoOptions none;
  none.fraction = 1e-4;
  EXPECT_NE(MesoCheckOptions(PETSC_COMM_WORLD, none, specimen), 0);
  Mesostructure meso;
  EXPECT_NE(MesoGenerate(PETSC_COMM_WORLD, big, specimen, &meso), 0);
  PetscPopErrorHandler();
  std::remove(flat);
  std::remove(bad);
}

TEST(Mesostructure, HDF5WriteReadBack)
{
  Specimen      specimen;
  Mesostructure meso;
  MesoOptions   opt = Options(SHAPE_OCTAHEDRON, 2);
  opt.fraction      = 0.2;
  ASSERT_EQ(MesoGenerate(PETSC_COMM_WORLD, opt, specimen, &meso), 0);
  const char *path = "test_meso.h5";
  hid_t       fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_mpio(fapl, PETSC_COMM_WORLD, MPI_INFO_NULL);
  hid_t file = H5Fcreate(path, H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
  ASSERT_GE(file, 0);
  EXPECT_EQ(MesoWriteHDF5(file, meso), 0);
  H5Fclose(file);
  file = H5Fopen(path, H5F_ACC_RDONLY, fapl);
  H5Pclose(fapl);
  ASSERT_GE(file, 0);
  const std::size_t   n = meso.particles.size();
  std::vector<int>    shape(n);
  std::vector<double> center(3 * n), rotation(9 * n), scale(n), volume(n), sphericity(n);
  auto                read = [&](const char *name, hid_t type, void *buf) {
    const hid_t d = H5Dopen2(file, name, H5P_DEFAULT);
    ASSERT_GE(d, 0) << name;
    const hid_t space = H5Dget_space(d);
    EXPECT_EQ((std::size_t)H5Sget_simple_extent_npoints(space), std::strcmp(name, "/mesostructure/center") == 0 ? 3 * n : std::strcmp(name, "/mesostructure/rotation") == 0 ? 9 * n : n);
    H5Sclose(space);
    EXPECT_GE(H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf), 0);
    H5Dclose(d);
  };
  read("/mesostructure/shape", H5T_NATIVE_INT32, shape.data());
  read("/mesostructure/center", H5T_NATIVE_DOUBLE, center.data());
  read("/mesostructure/rotation", H5T_NATIVE_DOUBLE, rotation.data());
  read("/mesostructure/scale", H5T_NATIVE_DOUBLE, scale.data());
  read("/mesostructure/volume", H5T_NATIVE_DOUBLE, volume.data());
  read("/mesostructure/sphericity", H5T_NATIVE_DOUBLE, sphericity.data());
  H5Fclose(file);
  for (std::size_t i = 0; i < n; i++) {
    const MesoParticle &p = meso.particles[i];
    EXPECT_EQ(shape[i], (int)SHAPE_OCTAHEDRON);
    for (int a = 0; a < 3; a++) {
      EXPECT_EQ(center[3 * i + a], p.geometry.center[a]);
      for (int b = 0; b < 3; b++) EXPECT_EQ(rotation[9 * i + 3 * a + b], p.geometry.rotation(a, b));
    }
    EXPECT_EQ(scale[i], p.geometry.scale);
    EXPECT_EQ(volume[i], p.volume);
    EXPECT_EQ(sphericity[i], p.sphericity);
  }
  PetscMPIInt rank;
  MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
  if (rank == 0) std::remove(path);
}
