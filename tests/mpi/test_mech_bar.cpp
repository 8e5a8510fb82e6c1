// Uniaxial tension of a free bar along the lattice axis x: end tractions (body-force densities on
// the end slabs, self-equilibrated, rigid modes removed) against sigma_x / E[100], E[100] = 0.924 E
// for bond-based PD on a simple cubic lattice with the linear partial-volume factor and the lattice
// calibration (docs/model.md §2.4). Two sections, with and without the surface correction.
#include <gtest/gtest.h>

#include "mech_test_util.h"
#include "pdshrink/kernels_mech.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

namespace {

struct BarResult {
  double   E_eff = 0, plane_force = 0, applied = 0;
  PetscInt iterations = 0;
};

PetscErrorCode PullBar(double length, double side, double dx, bool surface, double sigma, BarResult *res, double beta = 0)
{
  PetscFunctionBeginUser;
  Domain d;
  PetscCall(mechtest::BuildBox(PETSC_COMM_WORLD, length, side, side, dx, 0, surface, nullptr, &d));
  Materials   mat;
  MechOptions opt;
  opt.rtol                  = 1e-7;
  opt.adr_stiffness_damping = beta;
  Mechanics mech;
  PetscCall(mech.Setup(d, mat, opt));
  // End slabs of thickness delta carry the traction sigma as a body-force density.
  const double slab = d.delta;
  MechRegion   left, right;
  left.hi[0]  = slab;
  right.lo[0] = length - slab;
  PetscInt64 nl, nr;
  PetscCall(mech.CountPoints(left, &nl));
  PetscCall(mech.CountPoints(right, &nr));
  const double area = side * side, total = sigma * area;
  const double bl[3] = {-total / (nl * d.volume), 0, 0}, br[3] = {total / (nr * d.volume), 0, 0};
  PetscCall(mech.AddBodyForce(left, bl));
  PetscCall(mech.AddBodyForce(right, br));
  PetscCall(mech.Relax());
  // Axial strain: least-squares slope of u_x(x) over the middle half.
  double s[10] = {0};
  for (PetscInt i = 0; i < d.n_owned; ++i) {
    const double x = d.x[3 * i];
    if (std::fabs(x - 0.5 * length) > 0.25 * length) continue;
    const double u = mech.State()[4 * i];
    DDAdd(&s[0], &s[1], 1.0);
    DDAdd(&s[2], &s[3], x);
    DDAdd(&s[4], &s[5], u);
    DDAdd(&s[6], &s[7], x * x);
    DDAdd(&s[8], &s[9], x * u);
  }
  double g[5] = {0};
  for (int k = 0; k < 5; ++k) s[2 * k] += s[2 * k + 1];
  for (int k = 0; k < 5; ++k) PetscCallMPI(MPI_Allreduce(&s[2 * k], &g[k], 1, MPI_DOUBLE, MPI_SUM, d.comm));
  const double eps = (g[0] * g[4] - g[1] * g[2]) / (g[0] * g[3] - g[1] * g[1]);
  double       F[3];
  PetscCall(mech.PlaneForce(0, 0.5 * length, F));
  res->E_eff       = sigma / eps;
  res->plane_force = F[0]; // force on the lower side from the upper side: +x in tension
  res->applied     = total;
  res->iterations  = mech.Iterations();
  PetscFunctionReturn(0);
}

} // namespace

TEST(MechBar, UniaxialTensionAgainstE100)
{
  const double E = 15000, E100 = 0.924 * E, dx = 0.2, L = 8.0, sigma = 1.0;
  const double sides[2] = {1.2, 2.4};
  double       err[2][2];
  for (int is = 0; is < 2; ++is)
    for (int sc = 0; sc < 2; ++sc) {
      BarResult r;
      ASSERT_EQ(PullBar(L, sides[is], dx, sc == 1, sigma, &r), 0);
      err[is][sc] = r.E_eff / E100 - 1;
      PetscPrintf(PETSC_COMM_WORLD,
                  "  bar %g x %g x %g mm, dx %g, surface correction %s: E_eff %.1f MPa = %.4f E, error vs E[100] %+.2f %%, mid-plane force %.5f N (applied %.5f N), %d ADR iterations\n", L, sides[is],
                  sides[is], dx, sc ? "on " : "off", r.E_eff, r.E_eff / E, 100 * err[is][sc], r.plane_force, r.applied, (int)r.iterations);
      // The mid-plane bond forces carry the applied load (equilibrium through the bonds).
      EXPECT_NEAR(r.plane_force, r.applied, 1e-3 * r.applied);
    }
  // The bulk is exact (calibration: E[100] at every complete-stencil point, test_mech_classes), so
  // the error is the surface layer's: its share of the section falls like delta/side. Extrapolated
  // to an infinite section at that order, err_inf = 2 err(2.4) - err(1.2) must vanish within half
  // the first-order correction err(1.2) - err(2.4) (the next-order remainder), with and without the
  // surface correction; and the correction must at least halve the error (measured: corrected
  // +8.8 % / +4.2 %, uncorrected -21.0 % / -10.8 %).
  for (int sc = 0; sc < 2; ++sc) {
    const double corr = err[0][sc] - err[1][sc], inf = err[1][sc] - corr;
    PetscPrintf(PETSC_COMM_WORLD, "  surface correction %s: error extrapolated to an infinite section %+.2f %% (bound %.2f %%)\n", sc ? "on " : "off", 100 * inf, 50 * std::fabs(corr));
    EXPECT_LE(std::fabs(inf), 0.5 * std::fabs(corr));
  }
  for (int is = 0; is < 2; ++is) EXPECT_LT(2 * std::fabs(err[is][1]), std::fabs(err[is][0]));
}

// The stiffness-damped ADR (-mech_adr_stiffness_damping) has the same fixed point: the same E_eff
// as the spec's ADR within 1e-5 (both stop at 1e-7 of the load, a displacement error of ~1e-6 of
// the bar's extension, so the fitted slope agrees to that order; 1e-5 leaves a factor 10), and the
// mid-plane force carries the load as above. beta 0.1 (recommended) and 1 (every mass raised).
TEST(MechBar, StiffnessDampedAdrGivesTheSameBar)
{
  const double E = 15000, dx = 0.2, L = 8.0, side = 1.2, sigma = 1.0;
  BarResult    r0;
  ASSERT_EQ(PullBar(L, side, dx, true, sigma, &r0), 0);
  for (double beta : {0.1, 1.0}) {
    BarResult r;
    ASSERT_EQ(PullBar(L, side, dx, true, sigma, &r, beta), 0);
    PetscPrintf(PETSC_COMM_WORLD, "  beta %g: E_eff %.4f E against %.4f E (relative %.2e), %d against %d ADR iterations\n", beta, r.E_eff / E, r0.E_eff / E, r.E_eff / r0.E_eff - 1, (int)r.iterations,
                (int)r0.iterations);
    EXPECT_NEAR(r.E_eff / r0.E_eff, 1.0, 1e-5);
    EXPECT_NEAR(r.plane_force, r.applied, 1e-3 * r.applied);
  }
}
