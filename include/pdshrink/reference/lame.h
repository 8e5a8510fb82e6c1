#pragma once
/// Lame problem: a spherical aggregate (a = 1.5 mm, E_a = 68 GPa) in a paste sphere (b = 4.5 mm)
/// shrinking freely by eps* = -1e-3 (s* = eps* in paste, 0 in aggregate; ITZ bonds eps*/2), shared
/// by tests/mpi/test_mech_lame.cpp (the convergence test) and tools/bench_verify_grid.cpp (speed
/// against error of the mechanics' settings).
///   p = -eps*/[1/(3K_a) + (f/(3K_m) + 1/(4G_m))/(1 - f)],  f = (a/b)^3      (19.3 MPa)
///   inclusion: u_r = -p r/(3K_a);  matrix: u_r = eps* r + A r + B/r^2,
///   A = p a^3/(3K_m(b^3 - a^3)),  B = p a^3 b^3/(4G_m(b^3 - a^3)).
/// The Domain has no sphere specimen: the sphere r <= b is cut from a box with the keep mask of
/// Mechanics::Setup (bonds leaving it dropped, surface correction recomputed for the sphere).
/// The monopole of the field is measured by least-squares fits of u_r over the points (why the
/// monopole: test_mech_lame.cpp): u_r = kappa r in the inclusion (r <= a - delta) gives
/// p_i = -3 K_a kappa, and u_r - eps* r = A r + B/r^2 in the matrix (a + delta <= r <= b - delta)
/// gives p_B = 4 G_m B (b^3 - a^3)/(a^3 b^3). Both are compared with p of the analytic solution
/// for the lattice's own radii (spheres of the volume of the aggregate points and of the kept points).
#include <cmath>

#include <petscsys.h>

#include "pdshrink/materials.h"
#include "pdshrink/mechanics.h"
#include "pdshrink/reference/box.h"

namespace pdshrink::reference::lame {

struct Fit {
  double     p_exact = 0, p_incl = 0, p_shear = 0; // analytic and fitted interface pressures [MPa]
  double     rms_m = 0, rms_i = 0;                 // pointwise rms error of u_r over its rms (matrix, inclusion) [-]
  double     a = 0, b = 0;                         // the lattice's radii [mm]
  int        its = 0;                              // iterations of the solve (ADR, or Newton steps)
  PetscInt64 applications = 0;                     // force sweeps + Krylov products with a bond operator
  PetscInt64 points       = 0;                     // points of the kept sphere
  double     seconds      = 0;                     // wall time of the solve alone (set-up excluded)
};

/// Solves the Lame problem at spacing dx with the mechanics options opt. Collective.
inline PetscErrorCode Solve(MPI_Comm comm, double dx, const MechOptions &opt, Fit *res)
{
  PetscFunctionBeginUser;
  const double a0 = 1.5, b0 = 4.5, eps = -1e-3;
  const double side = 2 * b0 + 2 * dx, c = 0.5 * side;
  SpherePhase  sph;
  sph.c[0] = sph.c[1] = sph.c[2] = c;
  sph.a                          = a0;
  Domain d;
  PetscCall(BuildBox(comm, side, side, side, dx, 0, true, &sph, &d));
  Materials mat;
  Mechanics mech;
  auto      r2of   = [&](const double *x) { return (x[0] - c) * (x[0] - c) + (x[1] - c) * (x[1] - c) + (x[2] - c) * (x[2] - c); };
  auto      inside = [&](const double *x) { return r2of(x) <= b0 * b0; };
  PetscCall(mech.Setup(d, mat, opt, inside));
  PetscCall(mech.SetFreeStretch(eps, [](const double *, int phase) { return phase == PHASE_PASTE; }));
  PetscCallMPI(MPI_Barrier(comm));
  const double t0 = MPI_Wtime();
  PetscCall(mech.Relax());
  PetscCallMPI(MPI_Barrier(comm));
  res->seconds = MPI_Wtime() - t0;
  // The lattice's radii: spheres of the volume of the aggregate points and of the kept points.
  double cnt[2] = {0, 0}, gcnt[2];
  for (PetscInt i = 0; i < d.n_owned; ++i) {
    if (!inside(&d.x[3 * i])) continue;
    cnt[1] += 1;
    if (d.phase[i] == PHASE_AGGREGATE) cnt[0] += 1;
  }
  PetscCallMPI(MPI_Allreduce(cnt, gcnt, 2, MPI_DOUBLE, MPI_SUM, d.comm));
  const double a = std::cbrt(3 * gcnt[0] * d.volume / (4 * M_PI)), b = std::cbrt(3 * gcnt[1] * d.volume / (4 * M_PI));
  const double Ka = mat.agg.E / (3 * (1 - 2 * mat.agg.nu)), Km = mat.paste.K(), Gm = mat.paste.E / (2 * (1 + mat.paste.nu));
  const double f = std::pow(a / b, 3);
  const double p = -eps / (1 / (3 * Ka) + (f / (3 * Km) + 1 / (4 * Gm)) / (1 - f));
  const double A = p * a * a * a / (3 * Km * (b * b * b - a * a * a)), B = p * a * a * a * b * b * b / (4 * Gm * (b * b * b - a * a * a));
  auto         exact_elastic = [&](double r) { return r <= a ? -p * r / (3 * Ka) : A * r + B / (r * r); };
  // Least-squares sums: inclusion sum u r, sum r^2; matrix normal equations of (A, B) in
  // y = A r + B r^-2; and the pointwise rms errors.
  double loc[12] = {0};
  for (PetscInt i = 0; i < d.n_owned; ++i) {
    const double *x     = &d.x[3 * i];
    const double  r3[3] = {x[0] - c, x[1] - c, x[2] - c};
    const double  r     = std::sqrt(r3[0] * r3[0] + r3[1] * r3[1] + r3[2] * r3[2]);
    if (r > b0 || r < 1e-12) continue;
    const double *u  = &mech.State()[4 * i];
    const double  ur = (u[0] * r3[0] + u[1] * r3[1] + u[2] * r3[2]) / r;
    const double  ex = exact_elastic(r);
    if (r >= a0 + d.delta && r <= b0 - d.delta) {
      const double y = ur - eps * r, q = 1 / (r * r);
      loc[0] += r * r, loc[1] += r * q, loc[2] += q * q, loc[3] += r * y, loc[4] += q * y;
      loc[5] += (y - ex) * (y - ex), loc[6] += ex * ex;
    } else if (r <= a0 - d.delta) {
      loc[7] += ur * r, loc[8] += r * r;
      loc[9] += (ur - ex) * (ur - ex), loc[10] += ex * ex;
    }
  }
  double g[12];
  PetscCallMPI(MPI_Allreduce(loc, g, 12, MPI_DOUBLE, MPI_SUM, d.comm));
  const double det = g[0] * g[2] - g[1] * g[1], Bfit = (g[0] * g[4] - g[1] * g[3]) / det;
  res->p_exact      = p;
  res->p_incl       = -3 * Ka * g[7] / g[8];
  res->p_shear      = 4 * Gm * Bfit * (b * b * b - a * a * a) / (a * a * a * b * b * b);
  res->rms_m        = std::sqrt(g[5] / g[6]);
  res->rms_i        = std::sqrt(g[9] / g[10]);
  res->a            = a;
  res->b            = b;
  res->its          = (int)mech.Iterations();
  res->applications = mech.OperatorApplications();
  res->points       = (PetscInt64)gcnt[1];
  PetscFunctionReturn(0);
}

} // namespace pdshrink::reference::lame
