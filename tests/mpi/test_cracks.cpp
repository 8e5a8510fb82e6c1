// Crack measures recover the known area, volume and width of synthetic cracks imposed on the
// lattice: planes of several orientations, a penny crack and two crossing planes, at 1-3 ranks;
// the opening is measured against the free stretch; the region split (surface / near aggregate /
// internal) is decided per pair from its midpoint, so it equals a brute-force classification of
// the same pairs at every rank count.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>

#include "mech_test_util.h"
#include "pdshrink/cracks.h"
#include "pdshrink/log.h"

using namespace pdshrink;

namespace {
struct Synthetic {
  Domain              d;
  BondBits            broken;
  std::vector<double> u;

  void Build(unsigned faces, const PhaseFunction *phases = nullptr)
  {
    ASSERT_EQ(0, LogRegister());
    GeomOptions g;
    g.specimen.type         = SPECIMEN_BOX;
    g.specimen.lx           = 4;
    g.specimen.ly           = 4;
    g.specimen.lz           = 4;
    g.specimen.drying_faces = faces;
    g.dx                    = 0.2;
    PartitionOptions p;
    ASSERT_EQ(0, d.Build(PETSC_COMM_WORLD, g, p, phases));
  }
  /// Break every mechanical bond that `cuts` and set u from `disp` at every local point.
  void Impose(const std::function<bool(const double *, const double *)> &cuts, const std::function<void(const double *, double *)> &disp)
  {
    broken.Assign(d.NumBonds());
    for (PetscInt l = 0; l < d.n_owned; ++l)
      for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b)
        if ((d.Flags(l, b) & BOND_MECH) && cuts(&d.x[3 * l], &d.x[3 * d.Partner(l, b)])) broken.Set(b);
    const PetscInt nloc = d.n_owned + d.n_ghost;
    u.assign(3 * nloc, 0.0);
    for (PetscInt l = 0; l < nloc; ++l) disp(&d.x[3 * l], &u[3 * l]);
  }
  CrackReport Measure(const double *h = nullptr)
  {
    CrackReport r;
    EXPECT_EQ(0, MeasureCracks(d, &broken, u.data(), h, &r));
    return r;
  }
};

const double w = 1e-4; // opening [mm]: small enough that the opening of a bond is linear in w
} // namespace

TEST(Cracks, LatticeConstants)
{
  Synthetic s;
  s.Build(0);
  double bA, bV;
  CrackConstants(s.d, &bA, &bV);
  EXPECT_NEAR(bA / std::pow(0.2, 4), 56.34, 0.01);
  EXPECT_NEAR(bV / std::pow(0.2, 4), 38.49, 0.01);
}

TEST(Cracks, AxisPlanes)
{
  Synthetic s;
  s.Build(0);
  for (int a = 0; a < 3; ++a) {
    s.Impose([a](const double *x, const double *y) { return (x[a] - 2.0) * (y[a] - 2.0) < 0; }, [a](const double *x, double *u) { u[a] = x[a] > 2.0 ? 0.5 * w : -0.5 * w; });
    const CrackReport  r = s.Measure();
    const CrackMeasure t = r.region[CRACK_TOTAL];
    EXPECT_NEAR(t.area, 16.0, 0.01 * 16.0) << "axis " << a;
    EXPECT_NEAR(t.volume, 16.0 * w, 0.01 * 16.0 * w) << "axis " << a;
    // g corrects the free edges for the area moment; the volume moment differs there by ~1 %.
    EXPECT_NEAR(t.width, w, 0.015 * w) << "axis " << a;
    EXPECT_NEAR(t.length, 16.0 / 0.2, 0.01 * 80);
    EXPECT_EQ(r.region[CRACK_SURFACE].bonds, 0); // no drying face
    // Both points next to the plane lose about half their bonds: damage ~ 0.5 > 0.3, one layer each side.
    EXPECT_EQ(r.damaged_points, 2 * 20 * 20) << "axis " << a;
  }
}

TEST(Cracks, TiltedPlane)
{
  Synthetic s;
  s.Build(0);
  const double n[3] = {M_SQRT1_2, M_SQRT1_2, 0};
  // Offset by 0.03 mm so that no lattice point lies on the plane.
  auto side = [&](const double *x) { return n[0] * (x[0] - 2) + n[1] * (x[1] - 2) + n[2] * (x[2] - 2) - 0.03; };
  s.Impose([&](const double *x, const double *y) { return side(x) * side(y) < 0; },
           [&](const double *x, double *u) {
             const double sg = side(x) > 0 ? 0.5 : -0.5;
             for (int a = 0; a < 3; ++a) u[a] = sg * w * n[a];
           });
  const CrackMeasure t     = s.Measure().region[CRACK_TOTAL];
  const double       exact = 4.0 * std::sqrt(2.0) * 4.0;
  EXPECT_NEAR(t.area, exact, 0.03 * exact);
  EXPECT_NEAR(t.volume, exact * w, 0.03 * exact * w);
}

TEST(Cracks, PennyAndCrossingPlanes)
{
  Synthetic s;
  s.Build(0);
  const double a = 1.2; // penny radius [mm] in the plane z = 2
  s.Impose(
    [&](const double *x, const double *y) {
      if ((x[2] - 2) * (y[2] - 2) >= 0) return false;
      const double t = (2 - x[2]) / (y[2] - x[2]), px = x[0] + t * (y[0] - x[0]) - 2, py = x[1] + t * (y[1] - x[1]) - 2;
      return px * px + py * py <= a * a;
    },
    [&](const double *x, double *u) { u[2] = x[2] > 2.0 ? 0.5 * w : -0.5 * w; });
  CrackMeasure t = s.Measure().region[CRACK_TOTAL];
  EXPECT_NEAR(t.area, M_PI * a * a, 0.03 * M_PI * a * a);
  EXPECT_NEAR(t.volume, M_PI * a * a * w, 0.03 * M_PI * a * a * w);

  s.Impose([](const double *x, const double *y) { return (x[2] - 2) * (y[2] - 2) < 0 || (x[0] - 2) * (y[0] - 2) < 0; },
           [](const double *x, double *u) {
             u[0] = x[0] > 2.0 ? 0.5 * w : -0.5 * w;
             u[2] = x[2] > 2.0 ? 0.5 * w : -0.5 * w;
           });
  // A bond that crosses both planes breaks once, so the band of width ~delta along the line where
  // the planes cross is counted once: a lattice error of a few per cent.
  t = s.Measure().region[CRACK_TOTAL];
  EXPECT_NEAR(t.area, 32.0, 0.05 * 32.0);
  EXPECT_NEAR(t.volume, 32.0 * w, 0.05 * 32.0 * w);
}

TEST(Cracks, SurfaceSplit)
{
  Synthetic s;
  s.Build(FACE_ALL);
  s.Impose([](const double *x, const double *y) { return (x[2] - 2) * (y[2] - 2) < 0; }, [](const double *x, double *u) { u[2] = x[2] > 2.0 ? 0.5 * w : -0.5 * w; });
  const CrackReport r     = s.Measure();
  const double      delta = s.d.delta, inner = (4 - 2 * delta) * (4 - 2 * delta);
  EXPECT_NEAR(r.region[CRACK_TOTAL].area, 16.0, 0.01 * 16);
  EXPECT_NEAR(r.region[CRACK_INTERNAL].area, inner, 0.08 * inner);
  EXPECT_NEAR(r.region[CRACK_SURFACE].area, 16 - inner, 0.08 * (16 - inner));
}

// A crack opening w in a body that also shrinks freely by s* (u = s*(x - c) + the jump): the
// opening of a broken bond is measured against its free length (1 + s*)|xi|, so the volume is that
// of the jump alone, A w to first order in w (the 1 % of AxisPlanes). Without s* the shrinkage
// (s*|xi| = -1.7e-3 mm, 17 w) would close every bond and the volume would be 0.
TEST(Cracks, OpeningAgainstFreeStretch)
{
  Synthetic    s;
  const double ss = -2.9e-3; // the free stretch of the default scene at RH 50 %
  s.Build(0);
  s.Impose([](const double *x, const double *y) { return (x[2] - 2) * (y[2] - 2) < 0; },
           [ss](const double *x, double *u) {
             for (int a = 0; a < 3; ++a) u[a] = ss * (x[a] - 2.0);
             u[2] += x[2] > 2.0 ? 0.5 * w : -0.5 * w;
           });
  std::vector<double> half(s.d.n_owned + s.d.n_ghost, 0.5 * ss); // h = s*/2 per point, so s*_ij = h_i + h_j = ss
  const CrackMeasure  t = s.Measure(half.data()).region[CRACK_TOTAL];
  EXPECT_NEAR(t.area, 16.0, 0.01 * 16.0);
  EXPECT_NEAR(t.volume, 16.0 * w, 0.01 * 16.0 * w);
  EXPECT_NEAR(t.width, w, 0.015 * w);
  EXPECT_EQ(s.Measure().region[CRACK_TOTAL].volume, 0.0);
}

// A plane crack z = 3.0 next to a spherical particle (radius 0.8 at the box centre: aggregate points
// up to z = 2.7) and one through it (z = 2.0): each broken pair is 'near aggregate' when its
// midpoint lies within delta of an aggregate point. The reference classifies the same pairs by brute
// force over the whole lattice with the phase function itself (not the Domain's phases), so equal
// counts at 1, 2 and 3 ranks show the split is a property of the pair, not of the partition. With
// midpoints on z = 3.0 the near-aggregate part is a disk around the particle's top, so the plane
// holds both classes.
TEST(Cracks, NearAggregateSplitIsMidpointRule)
{
  mechtest::SpherePhase ph;
  ph.c[0] = ph.c[1] = ph.c[2] = 2.0;
  ph.a                        = 0.8;
  Synthetic s;
  s.Build(0, &ph);
  const Domain &d  = s.d;
  const double  dx = d.dx;
  // Aggregate points of the box lattice (cell centres), from the phase function.
  std::vector<std::array<double, 3>> agg;
  const int                          n = (int)std::lround(4.0 / dx);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double x[3] = {(i + 0.5) * dx, (j + 0.5) * dx, (k + 0.5) * dx};
        if (ph.ParticleAt(x) >= 0) agg.push_back({x[0], x[1], x[2]});
      }
  for (const double zc : {3.0, 2.0}) {
    auto cuts = [zc](const double *x, const double *y) { return (x[2] - zc) * (y[2] - zc) < 0; };
    s.Impose(cuts, [zc](const double *x, double *u) { u[2] = x[2] > zc ? 0.5 * w : -0.5 * w; });
    const CrackReport r = s.Measure();
    // Brute force: every lattice pair (p, p + d) with d in the stencil, once (d_z > 0 crosses upwards).
    int64_t near = 0, internal = 0;
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i)
          for (const auto &e : d.stencil.entries) {
            const int ii = i + e.d[0], jj = j + e.d[1], kk = k + e.d[2];
            if (e.d[2] <= 0 || ii < 0 || jj < 0 || kk < 0 || ii >= n || jj >= n || kk >= n) continue;
            const double x[3] = {(i + 0.5) * dx, (j + 0.5) * dx, (k + 0.5) * dx}, y[3] = {(ii + 0.5) * dx, (jj + 0.5) * dx, (kk + 0.5) * dx};
            if (!cuts(x, y)) continue;
            const double m[3]    = {0.5 * (x[0] + y[0]), 0.5 * (x[1] + y[1]), 0.5 * (x[2] + y[2])};
            bool         is_near = false;
            for (const auto &a : agg) {
              const double q = (a[0] - m[0]) * (a[0] - m[0]) + (a[1] - m[1]) * (a[1] - m[1]) + (a[2] - m[2]) * (a[2] - m[2]);
              if (q <= std::pow(d.delta + 1e-9 * dx, 2)) {
                is_near = true;
                break;
              }
            }
            ++(is_near ? near : internal);
          }
    PetscPrintf(PETSC_COMM_WORLD, "  plane z = %g: near aggregate %lld pairs (reference %lld), internal %lld (reference %lld)\n", zc, (long long)r.region[CRACK_NEAR_AGGREGATE].bonds, (long long)near,
                (long long)r.region[CRACK_INTERNAL].bonds, (long long)internal);
    EXPECT_GT(near, 0);
    EXPECT_GT(internal, 0);
    EXPECT_EQ(r.region[CRACK_SURFACE].bonds, 0);
    EXPECT_EQ(r.region[CRACK_NEAR_AGGREGATE].bonds, near) << "z = " << zc;
    EXPECT_EQ(r.region[CRACK_INTERNAL].bonds, internal) << "z = " << zc;
    EXPECT_NEAR(r.region[CRACK_TOTAL].area, 16.0, 0.01 * 16.0);
  }
}
