// Linear diffusion (k_r = 1, S = 1, constant storage C(0)) of the PD flow against analytic
// solutions (Crank 1975): a finite cylinder drying on every face (Bessel x Fourier product) with
// dx refinement at fixed m and m refinement at fixed dx, and a slab drying on one face against
// erf at early times. Diffusivity D = k/(mu C(0)) = 0.0590 mm^2/s at the docs/model.md §4.3 defaults.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "analytic_diffusion.h"
#include "pdshrink/flow.h"
#include "pdshrink/log.h"

using namespace pdshrink;

namespace {

struct LinearResult {
  double   field_l2[3]; // RMS of u_PD - u_exact over paste points, u = (P - P_env)/(0 - P_env)
  double   mass_err[3]; // |lost fraction PD - exact|
  double   mass_signed[3];
  double   lost[3]; // exact lost fraction
  double   max_closure;
  PetscInt steps;
};

// Cylinder of diameter Dm and height H, all faces drying, linear mode; errors at three times.
LinearResult RunCylinder(double dx, double m, double Dm, double H, const double times[3], double dS_max)
{
  LinearResult res{};
  GeomOptions  g;
  g.specimen.type         = SPECIMEN_CYLINDER;
  g.specimen.diameter     = Dm;
  g.specimen.height       = H;
  g.specimen.drying_faces = FACE_ALL;
  g.dx                    = dx;
  g.m                     = m;
  g.shell_layers          = (PetscInt)std::floor(m + 1e-9);
  PartitionOptions p;
  Domain           d;
  Materials        mat;
  FlowOptions      fo;
  fo.linear     = PETSC_TRUE;
  fo.dS_max     = dS_max;
  fo.dt_initial = 1e-3;
  fo.dt_max     = 1.0;
  Flow f;
  EXPECT_EQ(LogRegister(), 0);
  EXPECT_EQ(d.Build(PETSC_COMM_WORLD, g, p, nullptr), 0);
  EXPECT_EQ(f.Setup(d, mat, fo), 0);
  const double D = f.LinearDiffusivity(), Pb = f.EnvironmentPressure(), R = 0.5 * Dm;
  const double C = D > 0 ? 1e-5 / D : 0; // k/mu = 1e-5 mm^2/(MPa s)
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(f.Advance(times[k]), 0);
    double loc[2] = {0, 0}, glob[2];
    for (PetscInt l = 0; l < d.n_owned; ++l) {
      if (d.phase[l] != PHASE_PASTE) continue;
      const double *x = &d.x[3 * l];
      const double  u = (f.Pressure()[l] - Pb) / (0 - Pb);
      const double  e = u - analytic::FiniteCylinderField(std::hypot(x[0], x[1]), x[2], R, H, D, times[k]);
      loc[0] += e * e;
      loc[1] += 1;
    }
    MPI_Allreduce(loc, glob, 2, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
    res.field_l2[k]    = std::sqrt(glob[0] / glob[1]);
    const double lost  = f.WaterLoss() / (C * (0 - Pb) * glob[1] * d.volume);
    res.lost[k]        = analytic::FiniteCylinderMassLost(R, H, D, times[k]);
    res.mass_err[k]    = std::fabs(lost - res.lost[k]);
    res.mass_signed[k] = lost - res.lost[k];
  }
  res.max_closure = f.Totals().max_closure_rel;
  res.steps       = f.Totals().steps;
  return res;
}

double Order(double e1, double e2, double h1, double h2) { return std::log(e1 / e2) / std::log(h1 / h2); }

void PrintRun(const char *label, const LinearResult &r, const double times[3])
{
  PetscPrintf(PETSC_COMM_WORLD, "%s: %d steps, max closure %.2e\n", label, (int)r.steps, r.max_closure);
  for (int k = 0; k < 3; ++k) PetscPrintf(PETSC_COMM_WORLD, "  t %5.1f s: exact lost %.5f, mass err %+.3e, field RMS err %.3e\n", times[k], r.lost[k], r.mass_signed[k], r.field_l2[k]);
}

const double kTimes[3] = {2.0, 6.0, 15.0}; // s; D t/R^2 = 0.03, 0.09, 0.22 for R = 2 mm

} // namespace

// dx = 0.4, 0.3, 0.2 mm at m = 3.015 in a 4 x 4 mm cylinder drying on every face. The error is
// dominated by the nonlocal boundary layer (the shell imposes P_env over a horizon, not the smooth
// extension of the local solution), so it is first order in delta = m dx.
TEST(FlowLinear, CylinderConvergenceInDx)
{
  const double dxs[3] = {0.4, 0.3, 0.2};
  LinearResult r[3];
  for (int i = 0; i < 3; ++i) {
    r[i] = RunCylinder(dxs[i], 3.015, 4.0, 4.0, kTimes, 0.02);
    char label[64];
    snprintf(label, sizeof label, "cylinder 4x4 mm, m 3.015, dx %.2f mm", dxs[i]);
    PrintRun(label, r[i], kTimes);
    EXPECT_LE(r[i].max_closure, 1e-10);
  }
  for (int k = 0; k < 3; ++k) {
    const double of[2] = {Order(r[0].field_l2[k], r[1].field_l2[k], dxs[0], dxs[1]), Order(r[1].field_l2[k], r[2].field_l2[k], dxs[1], dxs[2])};
    const double om[2] = {Order(r[0].mass_err[k], r[1].mass_err[k], dxs[0], dxs[1]), Order(r[1].mass_err[k], r[2].mass_err[k], dxs[1], dxs[2])};
    PetscPrintf(PETSC_COMM_WORLD, "observed order at t %4.1f s (dx 0.4->0.3, 0.3->0.2): field %.2f %.2f, mass %.2f %.2f\n", kTimes[k], of[0], of[1], om[0], om[1]);
    // Errors decrease monotonically; the order of the mass-loss error is about one.
    EXPECT_LT(r[1].field_l2[k], r[0].field_l2[k]);
    EXPECT_LT(r[2].field_l2[k], r[1].field_l2[k]);
    EXPECT_GT(om[1], 0.7);
  }
  // No fixed bound at dx = 0.2: the mass-loss error is first order in delta (the boundary layer),
  // so the first-order extrapolation from dx 0.3 and 0.2, L_ext = L_0.2 + 2 (L_0.2 - L_0.3), must
  // meet the analytic loss within half its own correction (the next-order remainder). The field
  // error is O(1) inside a layer of width delta at the faces, so its RMS over the volume falls at
  // least as delta^(1/2): required from dx 0.3 to 0.2.
  for (int k = 0; k < 3; ++k) {
    const double corr = 2 * (r[2].mass_signed[k] - r[1].mass_signed[k]), ext = r[2].mass_signed[k] + corr;
    PetscPrintf(PETSC_COMM_WORLD, "  t %4.1f s: lost-fraction error %+.4f (dx 0.3), %+.4f (dx 0.2), extrapolated to delta = 0 %+.4f (bound %.4f)\n", kTimes[k], r[1].mass_signed[k],
                r[2].mass_signed[k], ext, 0.5 * std::fabs(corr));
    EXPECT_LE(std::fabs(ext), 0.5 * std::fabs(corr)) << "t " << kTimes[k];
    EXPECT_LE(r[2].field_l2[k], r[1].field_l2[k] * std::sqrt(0.2 / 0.3)) << "t " << kTimes[k];
  }
}

// m = 3 and 4 at dx = 0.3 mm: a larger horizon widens the boundary layer, so the error grows with m.
TEST(FlowLinear, CylinderHorizonDependence)
{
  const double ms[2] = {3.0, 4.0};
  LinearResult r[2];
  for (int i = 0; i < 2; ++i) {
    r[i] = RunCylinder(0.3, ms[i], 4.0, 4.0, kTimes, 0.02);
    char label[64];
    snprintf(label, sizeof label, "cylinder 4x4 mm, dx 0.30 mm, m %.1f", ms[i]);
    PrintRun(label, r[i], kTimes);
    EXPECT_LE(r[i].max_closure, 1e-10);
  }
  for (int k = 0; k < 3; ++k) {
    PetscPrintf(PETSC_COMM_WORLD, "error ratio m 4 / m 3 at t %4.1f s: field %.3f, mass %.3f (delta ratio 1.333)\n", kTimes[k], r[1].field_l2[k] / r[0].field_l2[k],
                r[1].mass_err[k] / r[0].mass_err[k]);
    EXPECT_GT(r[1].mass_err[k], r[0].mass_err[k]);
  }
}

// Same answer on 1, 2 and 3 ranks: each rank solves the problem alone on PETSC_COMM_SELF and
// compares with its owned points of the parallel run (natural ids), to KSP tolerance.
TEST(FlowLinear, RankIndependence)
{
  auto run = [](MPI_Comm comm, std::vector<double> *P_by_natural, double *loss, std::vector<int64_t> *ids, std::vector<double> *P_owned) {
    GeomOptions g;
    g.specimen.diameter = 3.0, g.specimen.height = 3.0, g.dx = 0.3;
    PartitionOptions p;
    Domain           d;
    Materials        mat;
    FlowOptions      fo;
    fo.linear = PETSC_TRUE, fo.dS_max = 0.02, fo.dt_initial = 1e-3, fo.dt_max = 1.0;
    Flow f;
    EXPECT_EQ(LogRegister(), 0);
    EXPECT_EQ(d.Build(comm, g, p, nullptr), 0);
    EXPECT_EQ(f.Setup(d, mat, fo), 0);
    EXPECT_EQ(f.Advance(3.0), 0);
    *loss = f.WaterLoss();
    if (P_by_natural) {
      P_by_natural->assign(d.n_global, 0.0);
      for (PetscInt l = 0; l < d.n_owned; ++l) (*P_by_natural)[d.natural[l]] = f.Pressure()[l];
    }
    if (ids) {
      for (PetscInt l = 0; l < d.n_owned; ++l)
        if (d.phase[l] == PHASE_PASTE) ids->push_back(d.natural[l]), P_owned->push_back(f.Pressure()[l]);
    }
    return f.EnvironmentPressure();
  };
  std::vector<double>  serial, par;
  std::vector<int64_t> ids;
  double               loss_s, loss_p;
  run(PETSC_COMM_SELF, &serial, &loss_s, nullptr, nullptr);
  const double Pb   = run(PETSC_COMM_WORLD, nullptr, &loss_p, &ids, &par);
  double       diff = 0;
  for (size_t k = 0; k < ids.size(); ++k) diff = std::max(diff, std::fabs(par[k] - serial[ids[k]]) / std::fabs(Pb));
  MPI_Allreduce(MPI_IN_PLACE, &diff, 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
  PetscMPIInt size;
  MPI_Comm_size(PETSC_COMM_WORLD, &size);
  PetscPrintf(PETSC_COMM_WORLD, "ranks %d vs 1: max |P - P_serial|/|P_env| %.2e, water loss rel diff %.2e\n", size, diff, std::fabs(loss_p / loss_s - 1));
  EXPECT_LE(diff, 1e-7);
  EXPECT_LE(std::fabs(loss_p / loss_s - 1), 1e-7);
}

// Box 1.4 x 1.4 x 4 mm drying through z = 0 only (sealed sides: the flow surface correction
// keeps the field one-dimensional): early times against the semi-infinite erf solution
// u = erf(z/(2 sqrt(Dt))) and the outflow 2 sqrt(Dt/pi) per unit area, at dx = 0.2 and 0.1 mm.
// The PD outflow lags the local one while the front depth sqrt(Dt) is comparable to delta.
TEST(FlowLinear, SlabAgainstErf)
{
  const double ts[3] = {2.0, 5.0, 10.0}; // sqrt(D t) = 0.34, 0.54, 0.77 mm < lz/4
  double       rel[2][3], maxe[2][3], D_lin = 0;
  for (int c = 0; c < 2; ++c) {
    GeomOptions g;
    g.specimen.type         = SPECIMEN_BOX;
    g.specimen.lx           = 1.4;
    g.specimen.ly           = 1.4;
    g.specimen.lz           = 4.0;
    g.specimen.drying_faces = FACE_ZMIN;
    g.dx                    = c == 0 ? 0.2 : 0.1;
    PartitionOptions p;
    Domain           d;
    Materials        mat;
    FlowOptions      fo;
    fo.linear = PETSC_TRUE, fo.dS_max = 0.02, fo.dt_initial = 1e-4, fo.dt_max = 0.5;
    Flow f;
    ASSERT_EQ(LogRegister(), 0);
    ASSERT_EQ(d.Build(PETSC_COMM_WORLD, g, p, nullptr), 0);
    ASSERT_EQ(f.Setup(d, mat, fo), 0);
    const double D = f.LinearDiffusivity(), Pb = f.EnvironmentPressure(), C = 1e-5 / D, A = 1.4 * 1.4;
    D_lin = D;
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(f.Advance(ts[k]), 0);
      double loc[3] = {0, 0, 0}, glob[3];
      for (PetscInt l = 0; l < d.n_owned; ++l) {
        if (d.phase[l] != PHASE_PASTE) continue;
        const double u = (f.Pressure()[l] - Pb) / (0 - Pb);
        const double e = u - analytic::SemiInfiniteField(d.x[3 * l + 2], D, ts[k]);
        loc[0] += e * e, loc[1] += 1, loc[2] = std::max(loc[2], std::fabs(e));
      }
      MPI_Allreduce(loc, glob, 2, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
      MPI_Allreduce(&loc[2], &glob[2], 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
      const double out_pd = f.WaterLoss() / (C * (0 - Pb) * A), out_ex = analytic::SemiInfiniteOutflow(D, ts[k]);
      rel[c][k] = out_pd / out_ex - 1, maxe[c][k] = glob[2];
      PetscPrintf(PETSC_COMM_WORLD, "slab dx %.1f mm, t %4.1f s: outflow PD %.5f mm, erf %.5f mm (rel %+.4f), field RMS err %.3e, max %.3e\n", g.dx, ts[k], out_pd, out_ex, rel[c][k],
                  std::sqrt(glob[0] / glob[1]), glob[2]);
    }
    EXPECT_LE(f.Totals().max_closure_rel, 1e-10);
  }
  for (int k = 0; k < 3; ++k) {
    PetscPrintf(PETSC_COMM_WORLD, "slab outflow error order at t %4.1f s: %.2f\n", ts[k], std::log(rel[0][k] / rel[1][k]) / std::log(2.0));
    EXPECT_LT(std::fabs(rel[1][k]), std::fabs(rel[0][k])); // converges with dx
    EXPECT_LT(maxe[1][k], maxe[0][k]);
    if (k > 0) { // and shrinks as the front moves away from the face
      EXPECT_LT(std::fabs(rel[1][k]), std::fabs(rel[1][k - 1]));
    }
  }
  // The deficit is a constant water depth proportional to delta (first order: as if the drying
  // face sat a fixed fraction of a horizon outside the specimen, inside the shell that imposes
  // P_env over a horizon): the same fraction at dx 0.2 and 0.1 within 10 %, between 0 and delta/2
  // (measured 0.245-0.262 delta).
  double frac[2][3];
  for (int c = 0; c < 2; ++c)
    for (int k = 0; k < 3; ++k) {
      frac[c][k] = -rel[c][k] * analytic::SemiInfiniteOutflow(D_lin, ts[k]) / (3.015 * (c == 0 ? 0.2 : 0.1));
      PetscPrintf(PETSC_COMM_WORLD, "slab dx %.1f mm, t %4.1f s: outflow deficit %.4f delta\n", c == 0 ? 0.2 : 0.1, ts[k], frac[c][k]);
      EXPECT_GT(frac[c][k], 0.0);
      EXPECT_LT(frac[c][k], 0.5);
    }
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(frac[1][k] / frac[0][k], 1.0, 0.1) << "t " << ts[k];
}
