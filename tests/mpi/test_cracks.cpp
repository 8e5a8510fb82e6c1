// Crack measures recover the known area, volume and width of synthetic cracks imposed on the
// lattice: planes of several orientations, a penny crack and two crossing planes, at 1-3 ranks.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "pdshrink/cracks.h"
#include "pdshrink/log.h"

using namespace pdshrink;

namespace {
struct Synthetic {
  Domain               d;
  std::vector<uint8_t> broken;
  std::vector<double>  u;

  void Build(unsigned faces)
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
    ASSERT_EQ(0, d.Build(PETSC_COMM_WORLD, g, p, nullptr));
  }
  /// Break every mechanical bond that `cuts` and set u from `disp` at every local point.
  void Impose(const std::function<bool(const double *, const double *)> &cuts, const std::function<void(const double *, double *)> &disp)
  {
    broken.assign(d.bond_partner.size(), 0);
    for (PetscInt l = 0; l < d.n_owned; ++l)
      for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b)
        if ((d.bond_flags[b] & BOND_MECH) && cuts(&d.x[3 * l], &d.x[3 * d.bond_partner[b]])) broken[b] = 1;
    const PetscInt nloc = d.n_owned + d.n_ghost;
    u.assign(3 * nloc, 0.0);
    for (PetscInt l = 0; l < nloc; ++l) disp(&d.x[3 * l], &u[3 * l]);
  }
  CrackReport Measure()
  {
    CrackReport r;
    EXPECT_EQ(0, MeasureCracks(d, broken.data(), u.data(), nullptr, &r));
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
    s.Impose([a](const double *x, const double *y) { return (x[a] - 2.0) * (y[a] - 2.0) < 0; },
             [a](const double *x, double *u) { u[a] = x[a] > 2.0 ? 0.5 * w : -0.5 * w; });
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
  s.Impose([](const double *x, const double *y) { return (x[2] - 2) * (y[2] - 2) < 0; },
           [](const double *x, double *u) { u[2] = x[2] > 2.0 ? 0.5 * w : -0.5 * w; });
  const CrackReport r     = s.Measure();
  const double      delta = s.d.delta, inner = (4 - 2 * delta) * (4 - 2 * delta);
  EXPECT_NEAR(r.region[CRACK_TOTAL].area, 16.0, 0.01 * 16);
  EXPECT_NEAR(r.region[CRACK_INTERNAL].area, inner, 0.08 * inner);
  EXPECT_NEAR(r.region[CRACK_SURFACE].area, 16 - inner, 0.08 * (16 - inner));
}
