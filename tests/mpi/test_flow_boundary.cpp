// Drying-boundary treatments of the flow (-flow_boundary, include/pdshrink/flow_boundary.h):
// the surface-crossing fraction against hand values, the Kirchhoff potential against an
// independent quadrature and against k_r (its derivative), the linear slab against erf (the
// shell's delta/4 water deficit must vanish with the surface treatment) and the nonlinear sealed
// cylinder against the independent axisymmetric FD reference (include/pdshrink/reference/fd_reference.h): the
// surface treatment is within a tolerance of the reference and converges at a higher order in dx
// than the shell.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "analytic_diffusion.h"
#include "pdshrink/reference/fd_reference.h"
#include "pdshrink/flow.h"
#include "pdshrink/log.h"

using namespace pdshrink;

TEST(FlowBoundary, CrossingFractionHandValues)
{
  Specimen c; // cylinder R 1, H 2
  c.diameter = 2, c.height = 2;
  {
    const double a[3] = {0.5, 0, 1}, b[3] = {1.5, 0, 1}; // radial, crossing at r = 1
    EXPECT_NEAR(SurfaceCrossingFraction(c, a, b), 0.5, 1e-15);
  }
  {
    const double a[3] = {0.6, 0, 1}, b[3] = {0.6, 1.0, 1}; // chord: y = 0.8 at x = 0.6
    EXPECT_NEAR(SurfaceCrossingFraction(c, a, b), 0.8, 1e-15);
  }
  {
    const double a[3] = {0, 0, 1.9}, b[3] = {0, 0, 2.3}; // through the top plane z = 2
    EXPECT_NEAR(SurfaceCrossingFraction(c, a, b), 0.25, 1e-15);
  }
  {
    const double a[3] = {0.9, 0, 1.9}, b[3] = {1.3, 0, 2.3}; // lateral face first (t 0.25 for both: equal)
    EXPECT_NEAR(SurfaceCrossingFraction(c, a, b), 0.25, 1e-15);
  }
  {
    const double a[3] = {1, 0, 1}, b[3] = {1.2, 0, 1}; // point on the surface
    EXPECT_EQ(SurfaceCrossingFraction(c, a, b), 0.0);
  }
  Specimen box;
  box.type = SPECIMEN_BOX, box.lx = 1, box.ly = 2, box.lz = 3;
  {
    const double a[3] = {0.5, 1.5, 1}, b[3] = {0.5, 2.5, 1}; // through y = 2
    EXPECT_NEAR(SurfaceCrossingFraction(box, a, b), 0.5, 1e-15);
  }
  {
    const double a[3] = {0.1, 1, 1}, b[3] = {-0.3, 1, 1.2}; // through x = 0 at t = 1/4
    EXPECT_NEAR(SurfaceCrossingFraction(box, a, b), 0.25, 1e-15);
  }
}

// Phi(q) = int_0^q k_r: against composite Gauss-Legendre in s, q' = q s^8 (removes the
// p_c^(nm-1) slope singularity at 0), 400 panels (converged to < 1e-13 relative: doubling moves it
// by less), and dPhi/dq = k_r by 4th-order central differences (truncation ~h^4 Phi''''', round-off
// ~ eps Phi/h: 1e-8 relative at h = 1e-3 q).
TEST(FlowBoundary, KirchhoffPotential)
{
  const RetentionParams    rp;
  const KirchhoffPotential phi(rp);
  auto                     reference = [&](double q, int panels) {
    static const double xg[4] = {0.960289856497536231684, 0.796666477413626739592, 0.525532409916328985818, 0.183434642495649804939};
    static const double wg[4] = {0.101228536290376259153, 0.222381034453374470544, 0.313706645877887287338, 0.362683783378361982965};
    double              s     = 0;
    for (int p = 0; p < panels; ++p) {
      const double c = (p + 0.5) / panels, h = 0.5 / panels;
      for (int k = 0; k < 4; ++k)
        for (int sg = -1; sg <= 1; sg += 2) {
          const double u = c + sg * h * xg[k];
          s += h * wg[k] * 8 * std::pow(u, 7) * q * RelativePermeability(rp, q * std::pow(u, 8));
        }
    }
    return s;
  };
  for (double q : {1e-6, 1e-2, 1.0, 10.0, 47.85, 93.61, 311.0, 2000.0}) {
    const double r1 = reference(q, 400), r2 = reference(q, 800);
    EXPECT_LT(std::fabs(r1 - r2), 1e-13 * r2);
    EXPECT_NEAR(phi(q), r2, 1e-12 * r2) << "q " << q;
    const double h = 1e-3 * q, d = (phi(q - 2 * h) - 8 * phi(q - h) + 8 * phi(q + h) - phi(q + 2 * h)) / (12 * h);
    EXPECT_NEAR(d, RelativePermeability(rp, q), 1e-7) << "q " << q;
  }
  EXPECT_EQ(phi(-2.0), -2.0); // saturated: k_r = 1
  EXPECT_EQ(phi(1e-15), 1e-15);
}

namespace {
struct SlabOut {
  double deficit[2]; // water-depth deficit of the outflow / delta at the two times
  double closure;
};

// Box lx x ly x 2 mm drying through z = 0, linear mode, outflow against 2 sqrt(Dt/pi) per area.
SlabOut RunSlab(double dx, FlowBoundary bnd, const double ts[2])
{
  SlabOut     out{};
  GeomOptions g;
  g.specimen.type         = SPECIMEN_BOX;
  g.specimen.lx           = 1.4;
  g.specimen.ly           = 1.4;
  g.specimen.lz           = 2.0;
  g.specimen.drying_faces = FACE_ZMIN;
  g.dx                    = dx;
  PartitionOptions p;
  Domain           d;
  Materials        mat;
  FlowOptions      fo;
  fo.linear = PETSC_TRUE, fo.dS_max = 0.005, fo.dt_initial = 1e-4, fo.dt_max = 0.5, fo.boundary = bnd;
  Flow f;
  EXPECT_EQ(LogRegister(), 0);
  EXPECT_EQ(d.Build(PETSC_COMM_WORLD, g, p, nullptr), 0);
  EXPECT_EQ(f.Setup(d, mat, fo), 0);
  const double D = f.LinearDiffusivity(), Pb = f.EnvironmentPressure(), C = 1e-5 / D, A = 1.4 * 1.4;
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(f.Advance(ts[k]), 0);
    const double out_pd = f.WaterLoss() / (C * (0 - Pb) * A), out_ex = analytic::SemiInfiniteOutflow(D, ts[k]);
    out.deficit[k] = (out_ex - out_pd) / d.delta;
    PetscPrintf(PETSC_COMM_WORLD, "slab %-12s dx %.2f mm, t %3.0f s: outflow PD %.5f mm, erf %.5f mm, deficit %+.4f delta\n", FlowBoundaries[bnd], dx, ts[k], out_pd, out_ex, out.deficit[k]);
  }
  out.closure = f.Totals().max_closure_rel;
  return out;
}

struct CylOut {
  std::vector<double> loss; // per unit paste volume
  double              closure;
};

// Homogeneous cylinder radius R, lateral drying, sealed ends (H = 7 layers: 1D radial problem).
CylOut RunCylinder(double R, double dx, FlowBoundary bnd, const std::vector<double> &times)
{
  CylOut      out{};
  GeomOptions g;
  g.specimen.type         = SPECIMEN_CYLINDER;
  g.specimen.diameter     = 2 * R;
  g.specimen.height       = 7 * dx;
  g.specimen.drying_faces = FACE_LATERAL;
  g.dx                    = dx;
  PartitionOptions p;
  Domain           d;
  Materials        mat;
  FlowOptions      fo;
  fo.dS_max = 0.005, fo.boundary = bnd;
  Flow f;
  EXPECT_EQ(LogRegister(), 0);
  EXPECT_EQ(d.Build(PETSC_COMM_WORLD, g, p, nullptr), 0);
  EXPECT_EQ(f.Setup(d, mat, fo), 0);
  const double vol = (double)f.NumPasteGlobal() * d.volume;
  for (double t : times) {
    EXPECT_EQ(f.Advance(t), 0);
    out.loss.push_back(f.WaterLoss() / vol);
  }
  out.closure = f.Totals().max_closure_rel;
  return out;
}
} // namespace

// Linear diffusion, slab drying through z = 0: the shell loses a water depth of ~delta/4 (measured
// 0.245-0.262 delta in test_flow_linear): a first-order error, deficit/delta constant in dx. With
// P_env at the surface crossing the operator is exact for linear fields at the face, so what is
// left is the O(delta^2) bulk error of the nonlocal operator on the erf profile (sqrt(Dt) is only
// 0.6-0.9 delta at dx 0.2) and the time error at dS_max 0.005: deficit/delta must be small and
// shrink with dx. Measured: 0.043, 0.026 delta (dx 0.2), 0.016, 0.002 delta (dx 0.1), i.e. an
// outflow error of 6.7 % -> 1.2 % at 2 s (order 2.5) where the shell goes 38 % -> 19 %.
TEST(FlowBoundary, LinearSlabHasNoBoundaryLayer)
{
  const double ts[2] = {2.0, 5.0}; // sqrt(Dt) = 0.34, 0.54 mm; the sealed end at 2 mm is > 3.7 sqrt(Dt) away
  double       surf[2][2];
  for (int c = 0; c < 2; ++c) {
    const double  dx = c == 0 ? 0.2 : 0.1;
    const SlabOut s = RunSlab(dx, FLOW_BOUNDARY_SHELL, ts), n = RunSlab(dx, FLOW_BOUNDARY_SURFACE, ts);
    for (int k = 0; k < 2; ++k) {
      EXPECT_NEAR(s.deficit[k], 0.25, 0.03);
      EXPECT_LT(std::fabs(n.deficit[k]), 0.06); // under a quarter of the shell's
      surf[c][k] = n.deficit[k];
    }
    EXPECT_LE(n.closure, 1e-10);
  }
  // Higher than first order: the deficit per horizon at least halves when dx halves.
  for (int k = 0; k < 2; ++k) EXPECT_LT(std::fabs(surf[1][k]), 0.5 * std::fabs(surf[0][k]));
}

// Nonlinear drying (docs/model.md §4 defaults, RH 50 %) of a sealed cylinder R 1.5 mm against the FD
// reference (1000 graded cells, dt_rel = dS_max = 0.0025: time error ~2.5e-4 relative,
// docs/NOTES_flowref.md). Both PD runs use dS_max 0.005 (time error ~ -2.6e-3 relative, bench_flow).
TEST(FlowBoundary, SealedCylinderSurfaceBeatsShell)
{
  const double              R     = 1.5;
  const std::vector<double> times = {150, 600};
  std::vector<double>       fd;
  {
    fdref::FdOptions o;
    o.geometry = fdref::FD_CYLINDER, o.length = R, o.cells = 1000, o.dt_rel = 0.0025, o.dS_max = 0.0025;
    fdref::FdReference ref(o);
    for (double t : times) {
      EXPECT_TRUE(ref.AdvanceTo(t));
      fd.push_back(ref.MassLoss());
    }
  }
  const double dxs[2] = {0.3, 0.15};
  double       e[2][2][2]; // [boundary][dx][time]
  for (int b = 0; b < 2; ++b)
    for (int i = 0; i < 2; ++i) {
      const FlowBoundary bnd = b == 0 ? FLOW_BOUNDARY_SHELL : FLOW_BOUNDARY_SURFACE;
      const CylOut       c   = RunCylinder(R, dxs[i], bnd, times);
      EXPECT_LE(c.closure, 1e-10);
      for (size_t k = 0; k < times.size(); ++k) {
        e[b][i][k] = c.loss[k] / fd[k] - 1;
        PetscPrintf(PETSC_COMM_WORLD, "cylinder R %.1f %-8s dx %.2f mm, t %4.0f s: loss PD %.6f FD %.6f rel %+.4f\n", R, FlowBoundaries[bnd], dxs[i], times[k], c.loss[k], fd[k], e[b][i][k]);
      }
    }
  // Errors may change sign between spacings (the surface error does at 600 s: -1.0 % -> +0.7 %),
  // so the order is taken from the sum over the output times of |error|.
  double sum[2][2] = {{0, 0}, {0, 0}};
  for (int b = 0; b < 2; ++b)
    for (int i = 0; i < 2; ++i)
      for (size_t k = 0; k < times.size(); ++k) sum[b][i] += std::fabs(e[b][i][k]);
  const double p_shell = std::log(sum[0][0] / sum[0][1]) / std::log(2.0), p_surf = std::log(sum[1][0] / sum[1][1]) / std::log(2.0);
  PetscPrintf(PETSC_COMM_WORLD, "observed order in dx of sum_t |error|: shell %.2f, surface %.2f\n", p_shell, p_surf);
  // Measured: shell 0.94 (first order), surface 2.06; at dx 0.15 the surface is within 0.6 / 0.7 %
  // of the reference where the shell is 9.3 / 7.2 % low. Tolerances: 1.5 % (twice the measured
  // error, which includes the PD time error ~0.3 %), and a shell error at least 4x as large.
  EXPECT_GT(p_surf, p_shell + 0.6);
  EXPECT_GT(p_surf, 1.5);
  for (size_t k = 0; k < times.size(); ++k) {
    EXPECT_LT(std::fabs(e[1][1][k]), 0.015);
    EXPECT_LT(4 * std::fabs(e[1][1][k]), std::fabs(e[0][1][k]));
  }
}
