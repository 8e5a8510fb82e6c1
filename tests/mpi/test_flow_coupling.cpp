// The coupling term -alpha S thetadot of the flow (docs/model.md §5.2; Flow::SetDilatationRate)
// against hand values, and the water balance with it computed from the state, not from the
// quantity the nonlinear loop stops on:
//  - sealed box, uniform contraction thetadot = -r: the pores are squeezed, P rises above 0, where
//    S = 1 and C = C(0) = (alpha - phi)/K_s + phi/K_f are constant, so backward Euler is exact:
//    P(t) = alpha r t / C(0) at every point (sign and size of the term);
//  - sealed box, expansion in the lower third and a weaker contraction above (net expansion):
//    water flows between them; the stored water change equals -sum alpha S thetadot V dt step by
//    step (no boundary flux);
//  - linear mode (S = 1, W = C P), the same box drying through z = 0: for the upper half z > zm
//    the stored change plus the source equals dt x the flux through the interior plane z = zm
//    (Flow::PlaneFlux), a balance that does not involve the drying boundary.
// One backward-Euler step per Advance (dt_initial = dt_max = the interval, dS_max = 1).
// Tolerances: the nonlinear solves stop at 1e-10 of the step's flux scale; 1e-8 relative.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "pdshrink/flow.h"
#include "pdshrink/log.h"

using namespace pdshrink;

namespace {
struct Box {
  Domain    d;
  Materials mat;
  Flow      f;
  void      Build(unsigned faces, FlowOptions fo, double dt)
  {
    GeomOptions g;
    g.specimen.type         = SPECIMEN_BOX;
    g.specimen.lx           = 1.2;
    g.specimen.ly           = 1.2;
    g.specimen.lz           = 2.4;
    g.specimen.drying_faces = faces;
    g.dx                    = 0.2;
    PartitionOptions p;
    fo.dt_initial = fo.dt_max = dt;
    fo.dS_max                 = 1.0;
    ASSERT_EQ(LogRegister(), 0);
    ASSERT_EQ(d.Build(PETSC_COMM_WORLD, g, p, nullptr), 0);
    ASSERT_EQ(f.Setup(d, mat, fo), 0);
  }
  double Sum(double v) const
  {
    MPI_Allreduce(MPI_IN_PLACE, &v, 1, MPI_DOUBLE, MPI_SUM, d.comm);
    return v;
  }
};
} // namespace

TEST(FlowCoupling, ContractionRaisesPressureByHand)
{
  Box          b;
  const double dt = 0.5, r = 1e-5; // [s], [1/s]
  b.Build(0u, FlowOptions(), dt);
  std::vector<double> td(b.d.n_owned, -r);
  ASSERT_EQ(b.f.SetDilatationRate(td.data()), 0);
  const PasteParams &pp = b.mat.paste;
  const double       C0 = (pp.alpha - pp.phi) / pp.Ks + pp.phi / pp.Kf;
  double             W0;
  ASSERT_EQ(b.f.WaterVolume(&W0), 0);
  for (int k = 1; k <= 4; ++k) {
    ASSERT_EQ(b.f.Advance(k * dt), 0);
    const double P   = pp.alpha * r * k * dt / C0; // 0.0186 MPa per step
    double       err = 0;
    for (PetscInt l = 0; l < b.d.n_owned; ++l)
      if (b.d.phase[l] == PHASE_PASTE) err = std::max(err, std::fabs(b.f.Pressure()[l] / P - 1));
    MPI_Allreduce(MPI_IN_PLACE, &err, 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
    EXPECT_LE(err, 1e-8) << "step " << k << ": P = alpha r t / C(0) = " << P << " MPa";
  }
  double W1;
  ASSERT_EQ(b.f.WaterVolume(&W1), 0);
  const double V = (double)b.f.NumPasteGlobal() * b.d.volume;
  EXPECT_NEAR((W1 - W0) / (pp.alpha * r * 4 * dt * V), 1.0, 1e-8); // stored water = squeezed pore volume
  EXPECT_EQ(b.f.WaterLoss(), 0.0);
}

TEST(FlowCoupling, SealedWaterBalanceWithDilatationRate)
{
  Box          b;
  const double dt = 1.0, r = 2e-5;
  b.Build(0u, FlowOptions(), dt);
  std::vector<double> td(b.d.n_owned);
  for (PetscInt l = 0; l < b.d.n_owned; ++l) td[l] = b.d.x[3 * l + 2] < 0.8 ? r : -0.25 * r; // net expansion: the water content falls
  ASSERT_EQ(b.f.SetDilatationRate(td.data()), 0);
  double W_prev, src = 0, Pmin = 0, Pmax = 0;
  ASSERT_EQ(b.f.WaterVolume(&W_prev), 0);
  for (int k = 1; k <= 6; ++k) {
    ASSERT_EQ(b.f.Advance(k * dt), 0);
    ASSERT_EQ(b.f.Totals().steps, k);
    double s = 0; // alpha S thetadot V dt at the end-of-step saturation (backward Euler)
    for (PetscInt l = 0; l < b.d.n_owned; ++l)
      if (b.d.phase[l] == PHASE_PASTE) {
        s += b.mat.paste.alpha * b.f.Saturation()[l] * td[l] * b.d.volume * dt;
        Pmin = std::min(Pmin, b.f.Pressure()[l]), Pmax = std::max(Pmax, b.f.Pressure()[l]);
      }
    s = b.Sum(s);
    src += s;
    double W;
    ASSERT_EQ(b.f.WaterVolume(&W), 0);
    EXPECT_NEAR((W - W_prev) + s, 0.0, 1e-8 * b.mat.paste.alpha * r * dt * b.f.NumPasteGlobal() * b.d.volume) << "step " << k;
    W_prev = W;
  }
  MPI_Allreduce(MPI_IN_PLACE, &Pmin, 1, MPI_DOUBLE, MPI_MIN, PETSC_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, &Pmax, 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
  PetscPrintf(PETSC_COMM_WORLD, "  sealed, thetadot %g / %g 1/s: P in [%.4f, %.4f] MPa after 6 s; source sum alpha S thetadot V dt %.4e mm^3\n", r, -0.25 * r, Pmin, Pmax, src);
  EXPECT_GT(src, 0.1 * b.mat.paste.alpha * r * 6 * dt * b.f.NumPasteGlobal() * b.d.volume / 6); // not a cancelling pattern
  EXPECT_LT(Pmin, 0.0);                                                                         // the expanding half sucks water (P < 0, S < 1: the nonlinear branch)
  EXPECT_GT(Pmax, 0.0);
}

TEST(FlowCoupling, LinearSubdomainBalanceThroughInteriorPlane)
{
  Box         b;
  FlowOptions fo;
  fo.linear       = PETSC_TRUE;
  const double dt = 0.2, r = 1e-4, zm = 1.2;
  b.Build(FACE_ZMIN, fo, dt);
  std::vector<double> td(b.d.n_owned);
  for (PetscInt l = 0; l < b.d.n_owned; ++l) td[l] = -r * b.d.x[3 * l + 2]; // contraction growing with z
  ASSERT_EQ(b.f.SetDilatationRate(td.data()), 0);
  const double C     = 1e-5 / b.f.LinearDiffusivity(); // k/mu = 1e-5 mm^2/(MPa s)
  auto         upper = [&](double *stored, double *source) {
    double w = 0, s = 0;
    for (PetscInt l = 0; l < b.d.n_owned; ++l)
      if (b.d.phase[l] == PHASE_PASTE && b.d.x[3 * l + 2] > zm) {
        w += C * b.f.Pressure()[l] * b.d.volume;
        s += b.mat.paste.alpha * td[l] * b.d.volume * dt; // S = 1 in the linear mode
      }
    *stored = b.Sum(w), *source = b.Sum(s);
  };
  double W_prev, s;
  upper(&W_prev, &s);
  double worst = 0, scale = 0;
  for (int k = 1; k <= 8; ++k) {
    ASSERT_EQ(b.f.Advance(k * dt), 0);
    ASSERT_EQ(b.f.Totals().steps, k);
    double W, q;
    upper(&W, &s);
    ASSERT_EQ(b.f.PlaneFlux(2, zm, &q), 0); // from z < zm into z > zm
    worst  = std::max(worst, std::fabs((W - W_prev) + s - dt * q));
    scale  = std::max({scale, std::fabs(dt * q), std::fabs(s)});
    W_prev = W;
  }
  PetscPrintf(PETSC_COMM_WORLD, "  linear, upper half: max |dW + alpha thetadot V dt - dt q| = %.3e of %.3e mm^3\n", worst, scale);
  EXPECT_GT(scale, 0.0);
  EXPECT_LE(worst, 1e-8 * scale);
}
