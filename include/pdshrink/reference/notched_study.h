#pragma once
/// Single-edge-notched tension (SENT) bar under fixed grips: the peak (breaking) load of one
/// lattice spacing dx, shared by tools/bench_notched.cpp (the dx study) and
/// tests/mpi/test_mech_notched.cpp (a cheap version of it).
///
/// Geometry (box, homogeneous paste, surface correction on, no drying shell):
///   gauge length L between the grips, cross-section w x w, grips = n_g = ceil(m) lattice layers
///   (thickness n_g dx >= delta) added at both ends, so the box is (L + 2 n_g dx) x w x w and the
///   free gauge length L does not change with dx. Notch: every bond that crosses the mid-plane
///   x0 = (L + 2 n_g dx)/2 (a plane between lattice layers) at a height y < a is cut
///   (Mechanics::BreakBondsIf, line-crossing test), a fixed physical depth a from the face y = 0.
///   Loading: left grip u = 0, right grip u = (D, 0, 0) (all three components: clamped ends that
///   cannot rotate), force P = x-component of Mechanics::PlaneForce through x0.
///
/// Peak search (event-driven steps). With a fixed set of broken bonds the equilibrium is linear
/// in D (small strains), so after a converged step k (D_k, P_k, largest intact-bond ratio
/// r_k = max (s - s*)/s0 < 1) the next bond breaks at D_k/r_k, where the quasi-static path force is
/// exactly P_k/r_k. The next step goes to D_{k+1} = max(D_k/r_k (1 + eps), D_k (1 + h)) (h = hmin
/// before the peak, hpost once P < 0.9 peak), capped at 2 D_k after the first step. Then
///   peak_lo = max_k P_k/r_k   (a point on the path: a lower bound of the peak),
///   peak_hi = max_k P_k D_{k+1}/D_k (the stiffness only drops as bonds break: an upper bound),
/// so the peak is bracketed to about hmin (0.25 % by default). The run stops once P < stop x peak.
///
/// LEFM with the same boundary conditions (compliance method): elastic stiffnesses K(a - dx),
/// K(a), K(a + dx) (ADR rtol 1e-9, warm-started from the first elastic step) of the same lattice with the notch one layer shorter/longer give
/// C'(a) = -K'/K^2 (central difference) and P_c = sqrt(2 B G0 / C'(a)), B = w; it converges with dx
/// to the 3D clamped-SENT LEFM load of the PD's elastic body (nu = 1/4). G_diss: the energy of the
/// bonds broken by the loading (notch excluded) per ligament area, over G0 (the bulk lattice plane
/// holds 0.967 G0; off-plane breaks near the notch and the faces add to it): with G_c = G_diss G0
/// the LEFM load would be P_compliance sqrt(G_diss) (meaningful only after a full separation).
#include <algorithm>
#include <cmath>
#include <vector>

#include <petscsys.h>

#include "pdshrink/domain.h"
#include "pdshrink/kernels_mech.h"
#include "pdshrink/log.h"
#include "pdshrink/materials.h"
#include "pdshrink/mechanics.h"

namespace notched {

struct Study {
  double                L = 3.6, w = 1.2, a = 0.3; // gauge length, width = thickness, notch depth [mm]
  double                m          = 3.015;        // horizon factor [-]
  double                hmin       = 2.5e-3;       // relative load step before the peak [-]
  double                hpost      = 0.02;         // relative load step once P < 0.9 peak [-]
  double                eps        = 1e-4;         // overshoot of the predicted next break [-]
  double                stop       = 0.5;          // stop once P < stop x peak [-]
  PetscInt              max_steps  = 3000;
  bool                  compliance = true;  // the two extra elastic solves of the LEFM compliance estimate
  bool                  verbose    = false; // print every step
  pdshrink::Materials   mat;
  pdshrink::MechOptions mech; // break_mode set by the caller
};

struct Result {
  double     dx = 0, delta = 0, lx = 0;
  PetscInt64 points = 0, bond_pairs = 0, notch_pairs = 0, broken_pairs = 0;
  double     stiffness = 0;                                       // elastic K = P/D of the notched bar [N/mm]
  double     peak = 0, peak_hi = 0, peak_sampled = 0, D_peak = 0; // [N], [mm]
  double     P_compliance = 0;                                    // LEFM load, same BCs, G_c = G0 (0 when not computed) [N]
  double     P_end        = 0;                                    // force at the last step [N]
  double     G_diss       = 0;                                    // energy of the bonds broken by loading per ligament area w (w - a), / G0 [-]
  double     K_minus = 0, K_plus = 0, K_center = 0;               // elastic stiffnesses at a -/+ dx and a (rtol 1e-9) [N/mm]
  PetscInt   steps   = 0;
  PetscInt64 sweeps  = 0;                   // force sweeps (ADR work)
  double     seconds = 0, seconds_peak = 0; // total, peak search only [s]
  bool       reached_stop = false;
};

/// Standard SENT geometry factor, uniform tension, ends free to rotate (Tada, Paris & Irwin):
///   F(al) = sqrt(2/(pi al) tan(pi al/2)) [0.752 + 2.02 al + 0.37 (1 - sin(pi al/2))^3]/cos(pi al/2).
inline double TadaSENT(double al)
{
  const double t = 0.5 * M_PI * al;
  return std::sqrt(2 / (M_PI * al) * std::tan(t)) * (0.752 + 2.02 * al + 0.37 * std::pow(1 - std::sin(t), 3)) / std::cos(t);
}

/// Observed order from three values at spacings h1 > h2 > h3: solves
/// |F1 - F2|/|F2 - F3| = (h1^p - h2^p)/(h2^p - h3^p) (= r^p for a constant ratio r). NaN when the
/// differences change sign (no monotone convergence) or no root in (0, 20).
inline double ObservedOrder(double h1, double h2, double h3, double F1, double F2, double F3)
{
  const double d12 = F1 - F2, d23 = F2 - F3;
  if (d12 == 0 || d23 == 0 || (d12 > 0) != (d23 > 0)) return NAN;
  const double q  = std::fabs(d12 / d23);
  auto         g  = [&](double p) { return (std::pow(h1, p) - std::pow(h2, p)) / (std::pow(h2, p) - std::pow(h3, p)) - q; };
  double       lo = 1e-6, hi = 20;
  if (g(lo) * g(hi) > 0) return NAN;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (g(lo) * g(mid) <= 0) hi = mid;
    else lo = mid;
  }
  return 0.5 * (lo + hi);
}

/// Largest (s - s*)/s0 over the intact mechanical bonds (global). Collective.
inline PetscErrorCode MaxStretchRatio(const pdshrink::Domain &d, const pdshrink::Mechanics &mech, const pdshrink::BondConstants &bc, pdshrink::BondBits *brk, double *ratio)
{
  PetscFunctionBeginUser;
  brk->Assign(d.NumBonds());
  mech.BrokenDomainBonds(brk);
  const double *u4 = mech.State();
  double        r  = 0;
  for (PetscInt i = 0; i < d.n_owned; ++i)
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      if (!(d.Flags(i, b) & pdshrink::BOND_MECH) || (*brk)[b]) continue;
      const auto  &e      = d.stencil.entries[d.StencilOf(i, b)];
      const double tab[4] = {e.d[0] * d.dx, e.d[1] * d.dx, e.d[2] * d.dx, 1.0 / e.length};
      double       len;
      const double s = pdshrink::BondMechanicalStretch(tab, &u4[4 * i], &u4[4 * (size_t)d.Partner(i, b)], &len);
      r              = std::max(r, s / bc.s0[d.Flags(i, b) & pdshrink::BOND_CLASS_MASK]);
    }
  PetscCallMPI(MPI_Allreduce(&r, ratio, 1, MPI_DOUBLE, MPI_MAX, d.comm));
  PetscFunctionReturn(0);
}

/// Geometry of one dx: box length and grip layers; errors unless L/dx is even and w/dx, a/dx whole.
inline PetscErrorCode Geometry(MPI_Comm comm, const Study &st, double dx, int *ng, double *lx)
{
  PetscFunctionBeginUser;
  auto whole = [](double v) { return std::fabs(v - std::round(v)) < 1e-9 * std::max(1.0, std::fabs(v)); };
  PetscCheck(whole(st.L / dx) && ((long)std::llround(st.L / dx)) % 2 == 0 && whole(st.w / dx) && whole(st.a / dx) && st.a < st.w, comm, PETSC_ERR_USER_INPUT,
             "notched bar: dx %g must give an even L/dx (L %g) and whole w/dx (w %g) and a/dx (a %g < w)", dx, st.L, st.w, st.a);
  *ng = (int)std::ceil(st.m - 1e-12);
  *lx = st.L + 2 * (*ng) * dx;
  PetscFunctionReturn(0);
}

/// Elastic stiffness P/D of the bar with a notch of depth a_cut (fresh Mechanics), relaxed from
/// the owned displacement u0 (3 per owned point; nullptr = zero). Collective.
inline PetscErrorCode ElasticStiffness(const pdshrink::Domain &d, const Study &st, double lx, int ng, double a_cut, double D, const double *u0, double *K)
{
  PetscFunctionBeginUser;
  const double          x0 = 0.5 * lx;
  pdshrink::Mechanics   mech;
  pdshrink::MechOptions opt = st.mech;
  opt.rtol                  = std::min(opt.rtol, 1e-9); // K' is a difference of close stiffnesses
  opt.break_rtol            = std::max(opt.break_rtol, opt.rtol);
  PetscCall(mech.Setup(d, st.mat, opt));
  auto cut = [&](const double *xi, const double *xj) {
    if (!(xi[0] < x0 && xj[0] > x0)) return false;
    const double t = (x0 - xi[0]) / (xj[0] - xi[0]);
    return xi[1] + t * (xj[1] - xi[1]) < a_cut;
  };
  PetscInt64 nn;
  PetscCall(mech.BreakBondsIf(cut, &nn));
  pdshrink::MechRegion left, right;
  left.hi[0]           = ng * d.dx;
  right.lo[0]          = lx - ng * d.dx;
  const double zero[3] = {0, 0, 0}, ud[3] = {D, 0, 0};
  PetscCall(mech.AddDisplacementBC(left, 7u, zero));
  PetscCall(mech.AddDisplacementBC(right, 7u, ud));
  PetscCall(mech.SetDisplacement(u0));
  PetscCall(mech.Relax());
  double F[3];
  PetscCall(mech.PlaneForce(0, x0, F));
  *K = F[0] / D;
  PetscFunctionReturn(0);
}

/// Peak load of the notched bar at spacing dx. Collective.
inline PetscErrorCode Run(MPI_Comm comm, const Study &st, double dx, Result *res)
{
  PetscFunctionBeginUser;
  const double t0 = MPI_Wtime();
  int          ng;
  double       lx;
  PetscCall(Geometry(comm, st, dx, &ng, &lx));
  pdshrink::GeomOptions g;
  g.specimen.type         = pdshrink::SPECIMEN_BOX;
  g.specimen.lx           = lx;
  g.specimen.ly           = st.w;
  g.specimen.lz           = st.w;
  g.dx                    = dx;
  g.m                     = st.m;
  g.shell_layers          = 0;
  g.specimen.drying_faces = 0u;
  g.surface_corr          = PETSC_TRUE;
  pdshrink::PartitionOptions p;
  PetscCall(pdshrink::LogRegister());
  pdshrink::Domain d;
  PetscCall(d.Build(comm, g, p, nullptr));
  const pdshrink::BondConstants bc = st.mat.Constants(d.delta, d.calibration);
  const double                  x0 = 0.5 * lx;

  pdshrink::Mechanics mech;
  PetscCall(mech.Setup(d, st.mat, st.mech));
  auto cut = [&](const double *xi, const double *xj) {
    if (!(xi[0] < x0 && xj[0] > x0)) return false;
    const double t = (x0 - xi[0]) / (xj[0] - xi[0]);
    return xi[1] + t * (xj[1] - xi[1]) < st.a;
  };
  PetscInt64 n_notch;
  PetscCall(mech.BreakBondsIf(cut, &n_notch));
  pdshrink::MechRegion left, right;
  left.hi[0]  = ng * dx;
  right.lo[0] = lx - ng * dx;

  res->dx = dx, res->delta = d.delta, res->lx = lx;
  res->points = d.n_specimen_points, res->bond_pairs = mech.NumBondPairs(), res->notch_pairs = n_notch;

  pdshrink::BondBits   brk;
  std::vector<double>  u1(3 * (size_t)d.n_owned); // elastic solution of step 1 (compliance warm start)
  const double         zero[3] = {0, 0, 0};
  double               D = 1e-6 * st.L, peak_lo = 0, peak_hi = 0, sampled = 0, D_peak = 0;
  PetscInt             k;
  for (k = 1; k <= st.max_steps; ++k) {
    const double ud[3] = {D, 0, 0};
    PetscCall(mech.ClearLoads());
    PetscCall(mech.AddDisplacementBC(left, 7u, zero));
    PetscCall(mech.AddDisplacementBC(right, 7u, ud));
    PetscInt   passes;
    PetscInt64 nb;
    PetscCall(mech.RelaxAndBreak(&passes, &nb));
    double F[3], r;
    PetscCall(mech.PlaneForce(0, x0, F));
    PetscCall(MaxStretchRatio(d, mech, bc, &brk, &r));
    const double P = F[0];
    if (k == 1) {
      res->stiffness = P / D;
      for (PetscInt i = 0; i < d.n_owned; ++i)
        for (int c = 0; c < 3; ++c) u1[3 * i + c] = mech.State()[4 * i + c];
    }
    sampled = std::max(sampled, P);
    if (r > 0 && P / r > peak_lo) peak_lo = P / r, D_peak = D / r;
    if (st.verbose)
      PetscCall(PetscPrintf(comm, "    step %4d D %.6e mm P %.6e N ratio %.6f P/r %.6e broken %lld (+%lld) its %d\n", (int)k, D, P, r, r > 0 ? P / r : 0.0, (long long)mech.NumBrokenPairs(),
                            (long long)nb, (int)mech.Iterations()));
    res->P_end = P;
    if (k > 1 && P < st.stop * peak_lo) {
      res->reached_stop = true;
      break;
    }
    const double h  = (P < 0.9 * peak_lo) ? st.hpost : st.hmin;
    double       Dn = std::max(r > 0 ? D / r * (1 + st.eps) : 2 * D, D * (1 + h));
    if (k > 1) Dn = std::min(Dn, 2 * D);
    peak_hi = std::max(peak_hi, P * Dn / D);
    D       = Dn;
  }
  res->peak = peak_lo, res->peak_hi = std::max(peak_hi, peak_lo), res->peak_sampled = sampled, res->D_peak = D_peak;
  res->steps = std::min(k, st.max_steps), res->broken_pairs = mech.NumBrokenPairs() - n_notch, res->sweeps = mech.ForceSweeps();

  double Eg, E0;
  PetscCall(mech.BrokenBondEnergy(&Eg, &E0));
  res->G_diss       = Eg / (st.w * (st.w - st.a)) / st.mat.paste.G0;
  res->seconds_peak = MPI_Wtime() - t0;
  if (st.compliance) {
    // LEFM with the same boundary conditions: C'(a) from the stiffness with the notch -/+ one layer.
    const double D1 = 1e-6 * st.L; // the displacement of step 1, whose solution starts both solves
    PetscCall(ElasticStiffness(d, st, lx, ng, st.a - dx, D1, u1.data(), &res->K_minus));
    PetscCall(ElasticStiffness(d, st, lx, ng, st.a + dx, D1, u1.data(), &res->K_plus));
    PetscCall(ElasticStiffness(d, st, lx, ng, st.a, D1, u1.data(), &res->K_center));
    const double K = res->K_center, Cp = -(res->K_plus - res->K_minus) / (2 * dx) / (K * K);
    res->P_compliance = Cp > 0 ? std::sqrt(2 * st.w * st.mat.paste.G0 / Cp) : 0;
  }
  res->seconds = MPI_Wtime() - t0;
  PetscFunctionReturn(0);
}

} // namespace notched
