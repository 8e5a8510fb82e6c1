// Lame problem (include/pdshrink/reference/lame.h: a stiff sphere in a shrinking paste sphere, the
// closed form and the fits).
//
// What is compared, and why: bond-based PD on a cubic lattice at fixed m is cubic-anisotropic
// (docs/model.md §2.4: E[100] = 0.924 E, C44 = 1.060 mu, Voigt averages exact), and that does not
// vanish as dx -> 0 at fixed m, so the pointwise field keeps a ~6 % cubic (l = 4) part at every
// dx (rms 10.2 / 7.5 / 6.8 % at dx 0.3 / 0.2 / 0.15, docs/NOTES_mech.md). The spherically
// symmetric part of the field does converge: the first-order change of a radial field by a
// stiffness perturbation whose isotropic projection is zero has no l = 0 part (its angular
// average is that projection), so the anisotropy enters the monopole only at second order,
// (7.6 %)^2 ~ 0.6 %. The monopole is measured by least-squares fits of u_r over the points:
// u_r = kappa r in the inclusion (r <= a - delta) gives p_i = -3 K_a kappa, and
// u_r - eps* r = A r + B/r^2 in the matrix (a + delta <= r <= b - delta) gives
// p_B = 4 G_m B (b^3 - a^3)/(a^3 b^3). They are compared with p of the analytic solution for the
// lattice's own radii (a, b of spheres of the aggregate and of the kept volume: the lattice
// count of points inside r <= a jitters by O(dx/a), which is geometry, not the method).
// Three resolutions at fixed m, dx 0.25 / 0.1875 / 0.15 (a/dx = 6, 8, 10; about 25 s at 2 ranks):
// the nonlocal interface and surface layers are delta thick, so the error of p is first order in
// dx. Each refinement must lower the error; the value extrapolated to dx -> 0 at first order from
// the two finest runs must be within 0.6 % (the second-order anisotropy) plus the distance
// between that extrapolation and the one from the two coarser runs (how far the runs are from
// the asymptotic range: the count of points in the interface layer jitters with dx, and the
// observed orders, printed, are 0.6 (inclusion) and 2.8 (matrix), not yet 1); and the finest run's
// error below its first-order correction plus that bound. Measured: inclusion +9.11 / +7.21 /
// +5.94 %, extrapolated +0.88 % (bound 1.23 %); matrix +3.22 / +2.45 / +2.16 %, extrapolated
// +1.00 % (bound 1.44 %). The pointwise rms errors (cubic part included) are printed.
#include <gtest/gtest.h>

#include "pdshrink/reference/lame.h"

using namespace pdshrink;

namespace {

using LameFit = reference::lame::Fit;

PetscErrorCode SolveLame(double dx, LameFit *res)
{
  MechOptions opt;
  opt.rtol = 1e-6; // rtol 1e-9 changes the dx 0.3 errors by < 0.01 % (docs/NOTES_mech.md)
  return reference::lame::Solve(PETSC_COMM_WORLD, dx, opt, res);
}

} // namespace

TEST(MechLame, SphereInSphereShrinkage)
{
  PetscReal dxs[3] = {0.25, 0.1875, 0.15}; // a/dx = 6, 8, 10 and b/dx = 18, 24, 30
  PetscInt  ndx    = 3;
  PetscOptionsGetRealArray(nullptr, nullptr, "-lame_dxs", dxs, &ndx, nullptr);
  LameFit F[3];
  double  e[2][3];
  for (int k = 0; k < 3; ++k) {
    const double t0 = MPI_Wtime();
    ASSERT_EQ(SolveLame(dxs[k], &F[k]), 0);
    e[0][k] = F[k].p_incl / F[k].p_exact - 1, e[1][k] = F[k].p_shear / F[k].p_exact - 1;
    PetscPrintf(
      PETSC_COMM_WORLD,
      "  Lame dx %g (m 3.015): lattice radii a %.4f b %.4f mm, p = %.4f MPa; inclusion fit p %.4f (%+.2f %%), matrix fit p %.4f (%+.2f %%); pointwise rms: matrix %.2f %%, inclusion %.2f %%; %d "
      "ADR iterations, %.1f s\n",
      dxs[k], F[k].a, F[k].b, F[k].p_exact, F[k].p_incl, 100 * e[0][k], F[k].p_shear, 100 * e[1][k], 100 * F[k].rms_m, 100 * F[k].rms_i, F[k].its, MPI_Wtime() - t0);
    EXPECT_NEAR(F[k].p_exact, 19.3, 0.2); // the closed form at the nominal radii gives 19.266 MPa
  }
  // First order in dx (delta-thick layers): the extrapolation from the two finest runs, and the
  // same from the two coarser ones; their difference measures how far the runs are from the
  // asymptotic range (the count of points in the interface layer jitters with dx).
  const char *name[2] = {"inclusion", "matrix"};
  for (int q = 0; q < 2; ++q) {
    const double c_fine = (e[q][1] - e[q][2]) * dxs[2] / (dxs[1] - dxs[2]), c_coarse = (e[q][0] - e[q][1]) * dxs[1] / (dxs[0] - dxs[1]);
    const double ext = e[q][2] - c_fine, ext_coarse = e[q][1] - c_coarse;
    // Observed order from the three runs (bisection on e = e0 + C dx^p): printed, for the record.
    auto         g     = [&](double pw) { return (std::pow(dxs[0], pw) - std::pow(dxs[1], pw)) / (std::pow(dxs[1], pw) - std::pow(dxs[2], pw)); };
    const double ratio = (e[q][0] - e[q][1]) / (e[q][1] - e[q][2]);
    double       lo = 0.05, hi = 6, order = -1;
    if (ratio > g(lo) && ratio < g(hi)) {
      for (int it = 0; it < 60; ++it) (g(0.5 * (lo + hi)) < ratio ? lo : hi) = 0.5 * (lo + hi);
      order = 0.5 * (lo + hi);
    }
    const double bound = 6e-3 + std::fabs(ext - ext_coarse);
    PetscPrintf(PETSC_COMM_WORLD,
                "  %s fit of p: errors %+.3f / %+.3f / %+.3f %% at dx %g / %g / %g; observed order %.2f (-1: none); first-order extrapolation %+.3f %% (coarser pair %+.3f %%), bound %.3f %%\n",
                name[q], 100 * e[q][0], 100 * e[q][1], 100 * e[q][2], dxs[0], dxs[1], dxs[2], order, 100 * ext, 100 * ext_coarse, 100 * bound);
    // Converging: each refinement lowers the error.
    EXPECT_LT(std::fabs(e[q][2]), std::fabs(e[q][1]));
    EXPECT_LT(std::fabs(e[q][1]), std::fabs(e[q][0]));
    // Extrapolated to dx -> 0: within the second-order anisotropy (0.6 %) plus the spread of the
    // two extrapolations.
    EXPECT_LE(std::fabs(ext), bound);
    // The finest run: within its first-order correction plus that bound.
    EXPECT_LE(std::fabs(e[q][2]), std::fabs(c_fine) + bound);
  }
}
