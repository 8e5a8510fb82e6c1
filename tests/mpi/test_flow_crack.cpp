// Crack flow by the cubic law (docs/model.md §4.7, -flow_crack_flow cubic): a sealed box in the
// linear mode with one planar crack z = z0 of prescribed opening w (u_z jumps by w across the
// plane, all flow bonds crossing it broken) and a linear pressure P = G (z - z0). The flux through
// the plane must equal the hand formula from the stencil alone,
//   q = -G kappa V^2 sum_s N_s beta_s xi_z,s/|xi_s| f_s,   N_s = (n - |d_x|)(n - |d_y|) d_z,
//   f_s = 1 + w_s^3/(12 dx k),  w_s = |xi_s + w e_z| - (1 + s*)|xi_s|,
// without (f = 1) and with the crack, and so must their ratio (1e-10); one backward-Euler step
// must move exactly that flux across the plane (the residual and the Jacobian use the factors).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "pdshrink/flow.h"
#include "pdshrink/log.h"

using namespace pdshrink;

namespace {
/// The test builds u and h packed as {u_x, u_y, u_z, h} per local point; the library takes them apart.
void CubicLawFactorsPacked(const Domain &d, const BondBits &broken, const std::vector<double> &u4, double k, std::vector<double> *f)
{
  const size_t        nloc = u4.size() / 4;
  std::vector<double> u(3 * nloc), h(nloc);
  for (size_t l = 0; l < nloc; ++l) {
    for (int a = 0; a < 3; ++a) u[3 * l + a] = u4[4 * l + a];
    h[l] = u4[4 * l + 3];
  }
  CubicLawFactors(d, broken, u.data(), h.data(), k, f);
}
} // namespace

namespace {

struct CrackBox {
  const int    n  = 10;  // points per axis
  const double dx = 0.2; // [mm]
  const double z0 = 1.0; // crack plane [mm], between layers 4 and 5
  const double G  = -10; // pressure gradient [MPa/mm]
  Domain       d;
  Materials    mat;

  void Build()
  {
    ASSERT_EQ(0, LogRegister());
    GeomOptions g;
    g.specimen.type = SPECIMEN_BOX;
    g.specimen.lx = g.specimen.ly = g.specimen.lz = n * dx;
    g.specimen.drying_faces                       = 0;           // sealed: no shell, the plane flux is the only exchange
    g.surface_corr                                = PETSC_FALSE; // g^f = 1: the hand formula needs no surface factors
    g.dx                                          = dx;
    PartitionOptions p;
    ASSERT_EQ(0, d.Build(PETSC_COMM_WORLD, g, p, nullptr));
  }
  /// Opening of stencil offset xi under the jump w e_z, free stretch sstar, without cancellation.
  static double Opening(const double xi[3], double len, double w, double sstar)
  {
    const double y = std::sqrt(xi[0] * xi[0] + xi[1] * xi[1] + (xi[2] + w) * (xi[2] + w));
    return std::fmax(0.0, (2 * xi[2] * w + w * w) / (y + len) - sstar * len);
  }
  /// Hand formula of the plane flux [mm^3/s]; w < 0: intact (f = 1).
  double HandFlux(double w, double sstar) const
  {
    const double kappa = mat.Constants(d.delta, d.calibration).kappa, V = d.volume;
    double       s = 0;
    for (const StencilEntry &e : d.stencil.entries) {
      if (e.d[2] <= 0) continue;
      const double xi[3] = {e.d[0] * dx, e.d[1] * dx, e.d[2] * dx};
      const double Ns    = (double)(n - std::abs(e.d[0])) * (n - std::abs(e.d[1])) * e.d[2];
      const double f     = w < 0 ? 1.0 : 1.0 + std::pow(Opening(xi, e.length, w, sstar), 3) / (12 * dx * mat.paste.k);
      s += Ns * e.beta * xi[2] / e.length * f;
    }
    return -G * kappa * V * V * s;
  }
};

} // namespace

TEST(CrackFlow, CubicLawPlaneConductance)
{
  CrackBox b;
  b.Build();
  const Domain &d = b.d;
  FlowOptions   fo;
  fo.linear     = PETSC_TRUE;
  fo.dt_initial = 1e-3;
  fo.crack_flow = CRACK_FLOW_CUBIC;
  Flow f;
  ASSERT_EQ(0, f.Setup(d, b.mat, fo));
  const PetscInt      nloc = d.n_owned + d.n_ghost;
  std::vector<double> P(d.n_owned);
  for (PetscInt l = 0; l < d.n_owned; ++l) P[l] = b.G * (d.x[3 * l + 2] - b.z0);
  ASSERT_EQ(0, f.SetPressure(P.data()));

  double q0;
  ASSERT_EQ(0, f.PlaneFlux(2, b.z0, &q0));
  const double h0 = b.HandFlux(-1, 0);
  EXPECT_NEAR(q0, h0, 1e-12 * std::fabs(h0)) << "intact plane flux";

  // The crack: every flow bond across z0 broken, u_z = w above, uniform free stretch s*.
  const double         w = 1e-4, sstar = -2e-4; // [mm], [-] (shrinkage, as in drying)
  BondBits             broken(d.NumBonds());
  for (PetscInt l = 0; l < d.n_owned; ++l)
    for (int32_t k = d.bond_start[l]; k < d.bond_start[l + 1]; ++k) {
      const double zi = d.x[3 * l + 2], zj = d.x[3 * d.Partner(l, k) + 2];
      if ((zi - b.z0) * (zj - b.z0) < 0) broken.Set(k);
    }
  std::vector<double> u4(4 * nloc, 0.0);
  for (PetscInt l = 0; l < nloc; ++l) {
    u4[4 * l + 2] = d.x[3 * l + 2] > b.z0 ? w : 0.0;
    u4[4 * l + 3] = 0.5 * sstar; // h = s*_i/2, s*_ij = h_i + h_j
  }
  std::vector<double> fac;
  CubicLawFactorsPacked(d, broken, u4, b.mat.paste.k, &fac);
  double fmax = 0;
  for (double x : fac) fmax = std::max(fmax, x);
  MPI_Allreduce(MPI_IN_PLACE, &fmax, 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
  ASSERT_EQ(0, f.SetBondPermeabilityFactor(fac.data()));
  double q1;
  ASSERT_EQ(0, f.PlaneFlux(2, b.z0, &q1));
  const double h1 = b.HandFlux(w, sstar);
  EXPECT_NEAR(q1, h1, 1e-10 * std::fabs(h1)) << "cracked plane flux";
  const double ratio = q1 / q0, ratio_hand = h1 / h0;
  EXPECT_NEAR(ratio, ratio_hand, 1e-10 * ratio_hand);
  EXPECT_GT(ratio, 2.0); // the crack matters at this opening
  PetscPrintf(PETSC_COMM_WORLD,
              "cubic law, plane crack w = %g mm, s* = %g, dx = %g mm, k = %g mm^2: largest bond factor %.6g; plane flux intact %.12e (hand %.12e), cracked %.12e (hand %.12e) mm^3/s; "
              "conductance ratio %.12f, hand %.12f, rel diff %.2e\n",
              w, sstar, b.dx, b.mat.paste.k, fmax, q0, h0, q1, h1, ratio, ratio_hand, std::fabs(ratio - ratio_hand) / ratio_hand);

  // One backward-Euler step: the water gained above the plane is dt times the plane flux at the
  // new state (the box is sealed), in the linear mode W = C P.
  std::vector<double> P_old(f.Pressure(), f.Pressure() + d.n_owned);
  ASSERT_EQ(0, f.Advance(fo.dt_initial));
  ASSERT_EQ(f.Totals().steps, 1);
  const double C    = b.mat.paste.k / b.mat.paste.mu / f.LinearDiffusivity();
  double       gain = 0;
  for (PetscInt l = 0; l < d.n_owned; ++l)
    if (d.x[3 * l + 2] > b.z0) gain += C * (f.Pressure()[l] - P_old[l]) * d.volume;
  MPI_Allreduce(MPI_IN_PLACE, &gain, 1, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
  double q_new;
  ASSERT_EQ(0, f.PlaneFlux(2, b.z0, &q_new));
  EXPECT_NEAR(gain / fo.dt_initial, q_new, 1e-9 * std::fabs(q_new)) << "step flux";
  EXPECT_LE(f.LastStep().nonlinear_its, 2) << "a linear problem: Newton with the exact Jacobian";
  PetscPrintf(PETSC_COMM_WORLD, "backward-Euler step dt %g s: water gained above the plane / dt = %.12e mm^3/s, plane flux %.12e mm^3/s (rel diff %.2e), %d Newton iterations\n", fo.dt_initial,
              gain / fo.dt_initial, q_new, std::fabs(gain / fo.dt_initial - q_new) / std::fabs(q_new), (int)f.LastStep().nonlinear_its);
}

TEST(CrackFlow, FactorsAreSymmetricAndOneOnIntactBonds)
{
  CrackBox b;
  b.Build();
  const Domain        &d    = b.d;
  const PetscInt       nloc = d.n_owned + d.n_ghost;
  BondBits             broken(d.NumBonds(), true); // all broken
  std::vector<double>  u4(4 * nloc);
  for (PetscInt l = 0; l < nloc; ++l) // a smooth expansion with a random-looking part
    for (int a = 0; a < 3; ++a) u4[4 * l + a] = 1e-3 * d.x[3 * l + a] + 1e-4 * std::sin(7.0 * d.x[3 * l] + 3.0 * d.x[3 * l + 1] + a * d.x[3 * l + 2]);
  for (PetscInt l = 0; l < nloc; ++l) u4[4 * l + 3] = 1e-4 * std::cos(d.x[3 * l + 2]);
  std::vector<double> fac;
  CubicLawFactorsPacked(d, broken, u4, b.mat.paste.k, &fac);
  // f_ij == f_ji bitwise for owned pairs.
  PetscInt pairs = 0, above = 0;
  for (PetscInt l = 0; l < d.n_owned; ++l)
    for (int32_t k = d.bond_start[l]; k < d.bond_start[l + 1]; ++k) {
      const int32_t q = d.Partner(l, k);
      if (fac[k] > 1) ++above;
      if (q >= d.n_owned) continue;
      for (int32_t m = d.bond_start[q]; m < d.bond_start[q + 1]; ++m)
        if (d.Partner(q, m) == l) {
          EXPECT_EQ(fac[k], fac[m]);
          ++pairs;
        }
    }
  EXPECT_GT(pairs, 0);
  EXPECT_GT(above, 0);
  BondBits none(d.NumBonds());
  CubicLawFactorsPacked(d, none, u4, b.mat.paste.k, &fac);
  for (double x : fac) EXPECT_EQ(x, 1.0);
  EXPECT_DOUBLE_EQ(CubicLawFactor(0.0, 0.2, 1e-14), 1.0);
  EXPECT_NEAR(CubicLawFactor(1e-3, 0.2, 1e-14), 1.0 + 1e-9 / (12 * 0.2 * 1e-14), 1e-9);
}
