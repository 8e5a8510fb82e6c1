// Lame problem: a spherical aggregate (a = 1.5 mm, E_a = 68 GPa) in a paste sphere (b = 4.5 mm)
// shrinking freely by eps* = -1e-3 (s* = eps* in paste, 0 in aggregate; ITZ bonds eps*/2).
//   p = -eps*/[1/(3K_a) + (f/(3K_m) + 1/(4G_m))/(1 - f)],  f = (a/b)^3      (19.3 MPa)
//   inclusion: u_r = -p r/(3K_a);  matrix: u_r = eps* r + A r + B/r^2,
//   A = p a^3/(3K_m(b^3 - a^3)),  B = p a^3 b^3/(4G_m(b^3 - a^3)).
// The Domain has no sphere specimen: the sphere r <= b is cut from a box with the keep mask of
// Mechanics::Setup (bonds leaving it dropped, surface correction recomputed for the sphere).
// Compared: the elastic part u_r - eps* r in the matrix (r >= a + delta) and u_r in the inclusion
// (r <= a - delta). ctest runs dx 0.3 (-lame_dx 0.2 / 0.15 for the finer runs, see docs/NOTES_mech.md).
#include <gtest/gtest.h>

#include "mech_test_util.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

TEST(MechLame, SphereInSphereShrinkage)
{
  PetscReal dx = 0.3, bound = 0.12; // measured at dx 0.3: rms 10.2 % (matrix), 7.6 % (inclusion)
  PetscOptionsGetReal(nullptr, nullptr, "-lame_dx", &dx, nullptr);
  PetscOptionsGetReal(nullptr, nullptr, "-lame_bound", &bound, nullptr);
  const double          a = 1.5, b = 4.5, eps = -1e-3;
  const double          side = 2 * b + 2 * dx, c = 0.5 * side;
  mechtest::SpherePhase sph;
  sph.c[0] = sph.c[1] = sph.c[2] = c;
  sph.a                          = a;
  Domain d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, side, side, side, dx, 0, true, &sph, &d), 0);
  Materials   mat;
  MechOptions opt;
  opt.rtol = 1e-6;
  PetscOptionsGetReal(nullptr, nullptr, "-lame_rtol", &opt.rtol, nullptr);
  Mechanics mech;
  auto      inside = [&](const double *x) { return (x[0] - c) * (x[0] - c) + (x[1] - c) * (x[1] - c) + (x[2] - c) * (x[2] - c) <= b * b; };
  ASSERT_EQ(mech.Setup(d, mat, opt, inside), 0);
  ASSERT_EQ(mech.SetFreeStretch(eps, [](const double *, int phase) { return phase == PHASE_PASTE; }), 0);
  const double t0 = MPI_Wtime();
  ASSERT_EQ(mech.Relax(), 0);
  const double t1 = MPI_Wtime();

  const double Ka = mat.agg.E / (3 * (1 - 2 * mat.agg.nu)), Km = mat.paste.K(), Gm = mat.paste.E / (2 * (1 + mat.paste.nu));
  const double f = std::pow(a / b, 3);
  const double p = -eps / (1 / (3 * Ka) + (f / (3 * Km) + 1 / (4 * Gm)) / (1 - f));
  const double A = p * a * a * a / (3 * Km * (b * b * b - a * a * a)), B = p * a * a * a * b * b * b / (4 * Gm * (b * b * b - a * a * a));
  auto         exact_elastic = [&](double r) { return r <= a ? -p * r / (3 * Ka) : A * r + B / (r * r); };
  // Max-norm errors in each region, relative to the largest elastic displacement of that region,
  // and the RMS error relative to the RMS exact value.
  double loc[8] = {0}; // max err m, max exact m, max err i, max exact i, sum err^2 m, sum ex^2 m, sum err^2 i, sum ex^2 i
  for (PetscInt i = 0; i < d.n_owned; ++i) {
    const double *x     = &d.x[3 * i];
    const double  r3[3] = {x[0] - c, x[1] - c, x[2] - c};
    const double  r     = std::sqrt(r3[0] * r3[0] + r3[1] * r3[1] + r3[2] * r3[2]);
    if (r > b || r < 1e-12) continue;
    const double *u  = &mech.State()[4 * i];
    const double  ur = (u[0] * r3[0] + u[1] * r3[1] + u[2] * r3[2]) / r;
    const double  ex = exact_elastic(r);
    if (r >= a + d.delta) {
      const double e = std::fabs(ur - eps * r - ex);
      loc[0] = std::max(loc[0], e), loc[1] = std::max(loc[1], std::fabs(ex));
      loc[4] += e * e, loc[5] += ex * ex;
    } else if (r <= a - d.delta) {
      const double e = std::fabs(ur - ex);
      loc[2] = std::max(loc[2], e), loc[3] = std::max(loc[3], std::fabs(ex));
      loc[6] += e * e, loc[7] += ex * ex;
    }
  }
  double mx[4], sm[4];
  MPI_Allreduce(loc, mx, 4, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
  MPI_Allreduce(loc + 4, sm, 4, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
  const double em = mx[0] / mx[1], ei = mx[2] / mx[3], rm = std::sqrt(sm[0] / sm[1]), ri = std::sqrt(sm[2] / sm[3]);
  PetscPrintf(PETSC_COMM_WORLD, "  Lame dx %g (m 3.015): p = %.3f MPa; matrix elastic u_r error max %.2f %% rms %.2f %%; inclusion u_r error max %.2f %% rms %.2f %%; %d ADR iterations, %.1f s\n", dx,
              p, 100 * em, 100 * rm, 100 * ei, 100 * ri, (int)mech.Iterations(), t1 - t0);
  EXPECT_NEAR(p, 19.3, 0.05);
  EXPECT_LE(rm, bound);
  EXPECT_LE(ri, bound);
}
