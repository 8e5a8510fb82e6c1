#pragma once
/// Fine 1D finite-volume reference for nonlinear drying of homogeneous paste (no PETSc, serial).
///
///   dW(P)/dt = (1/r^j) d/dr( r^j (k k_r(P)/mu) dP/dr ),  j = 1 cylinder (sealed ends), j = 0 slab,
///   P(R, t) = P_env (drying face), dP/dr = 0 at r = 0 (axis) or at the sealed end of the slab,
///   P(r, 0) = P0 (default 0, saturated),
/// with W, C, k_r from include/pdshrink/kernels_flow.h. Units: mm, s, MPa.
///
/// Method: cell-centred finite volumes on cells graded geometrically toward the drying face
/// (ratio `grading` between the largest and the smallest cell), face k_r by the bond average of
/// the two cell values (arithmetic by default, the PD default; the boundary face uses the cell and
/// k_r(P_env)), backward Euler in the mixed form V (W(P^{n+1}) - W(P^n))/dt = sum_f T_f k_r,f dP
/// (mass conservative: the water lost equals the time-integrated outflow up to the Newton
/// residual), Newton with the exact tridiagonal Jacobian (capped k_r slope), backtracking, and
/// step rejection. Step size: dt <= dt_rel * t, max |dS| per step <= dS_max, dt <= dt_max.
/// Geometry for the slab: y in [0, L] with the sealed end at y = 0; the depth from the drying
/// face is x = L - y.
#include <algorithm>
#include <cmath>
#include <vector>

#include "pdshrink/kernels_flow.h"

namespace pdshrink {
namespace fdref {

enum Geometry { FD_CYLINDER, FD_SLAB };

struct FdOptions {
  Geometry        geometry     = FD_CYLINDER;
  double          length       = 4.5;                         // cylinder radius R or slab thickness L [mm]
  int             cells        = 2000;                        // finite-volume cells
  double          grading      = 1000.0;                      // largest / smallest cell (smallest at the drying face)
  double          k            = 1e-14;                       // intrinsic permeability [mm^2]
  double          mu           = 1e-9;                        // viscosity [MPa s]
  double          P0           = 0.0;                         // initial pressure [MPa]
  double          P_env        = KelvinPressure(0.5, 293.15); // face pressure [MPa]
  RetentionParams retention    = {};
  StorageParams   storage      = {};
  KrAverage       kr_average   = KR_ARITHMETIC;
  double          kr_slope_cap = 1e3;   // cap of dk_r/dP in the Jacobian [1/MPa]
  double          dt_initial   = 1e-8;  // first step [s]
  double          dt_rel       = 0.02;  // dt <= dt_rel * t
  double          dS_max       = 0.02;  // max |dS| per step
  double          dt_max       = 200;   // [s]
  double          newton_rtol  = 1e-12; // max |residual| / max sum of |terms| of a cell, above round-off
  int             newton_max   = 40;
};

/// Neumaier compensated sum.
struct CompensatedSum {
  double s = 0, c = 0;
  void   Add(double x)
  {
    const double t = s + x;
    c += std::fabs(s) >= std::fabs(x) ? (s - t) + x : (x - t) + s;
    s = t;
  }
  double Value() const { return s + c; }
};

class FdReference {
public:
  explicit FdReference(const FdOptions &o) : o_(o), wc_(o.retention, o.storage)
  {
    const int    N = o_.cells;
    const double q = N > 1 ? std::pow(o_.grading, 1.0 / (N - 1)) : 1.0;
    // widths h_i = h_min q^(N-1-i), sum = L
    const double h_min = q == 1.0 ? o_.length / N : o_.length * (q - 1.0) / (std::pow(q, N) - 1.0);
    face_.assign(N + 1, 0.0);
    for (int i = N - 1; i >= 0; --i) face_[i] = face_[i + 1] + h_min * std::pow(q, N - 1 - i);
    for (int i = 0; i <= N; ++i) face_[i] = o_.length - face_[i];
    face_[0] = 0.0, face_[N] = o_.length;
    centre_.resize(N);
    vol_.resize(N);
    for (int i = 0; i < N; ++i) {
      centre_[i] = 0.5 * (face_[i] + face_[i + 1]);
      vol_[i]    = Cylinder() ? 0.5 * (face_[i + 1] * face_[i + 1] - face_[i] * face_[i]) : face_[i + 1] - face_[i];
      volume_ += vol_[i];
    }
    // transmissibility k A / (mu d) of interior faces f = i+1/2 (index i) and of the drying face (index N-1)
    trans_.resize(N);
    for (int i = 0; i < N - 1; ++i) trans_[i] = o_.k / o_.mu * Area(face_[i + 1]) / (centre_[i + 1] - centre_[i]);
    trans_[N - 1] = o_.k / o_.mu * Area(face_[N]) / (face_[N] - centre_[N - 1]);
    P_.assign(N, o_.P0);
    W0_ = wc_(o_.P0);
    Wn_.assign(N, W0_);
    Sn_.assign(N, Saturation(o_.retention, -o_.P0));
    kr_env_ = EvaluateFlowPoint(o_.retention, o_.storage, o_.P_env).kr;
    dt_     = o_.dt_initial;
  }

  /// Integrate to t_end (hit exactly). Returns false if a step could not be solved.
  bool AdvanceTo(double t_end)
  {
    while (t_ < t_end * (1 - 1e-15)) {
      double     dt      = std::min({dt_, o_.dt_max, std::max(o_.dt_initial, o_.dt_rel * t_)});
      const bool clipped = dt >= t_end - t_;
      if (clipped) dt = t_end - t_;
      Pold_   = P_;
      int its = 0;
      if (!Solve(dt, &its)) {
        P_.swap(Pold_);
        dt_ = 0.25 * dt;
        ++rejected_;
        if (dt_ < 1e-14) return false;
        continue;
      }
      double dS = 0;
      for (int i = 0; i < o_.cells; ++i) dS = std::max(dS, std::fabs(st_[i].S - Sn_[i]));
      if (dS > 2.0 * o_.dS_max && dt > 1e3 * o_.dt_initial) { // too big a change: redo smaller
        P_.swap(Pold_);
        dt_ = dt * o_.dS_max / dS;
        ++rejected_;
        continue;
      }
      // accept
      outflow_.Add(dt * BoundaryOutflow());
      t_ += dt;
      Wn_.swap(wcur_);
      for (int i = 0; i < o_.cells; ++i) Sn_[i] = st_[i].S;
      ++steps_;
      newton_its_ += its;
      const double next = dt * std::min(2.0, std::max(0.2, dS > 0 ? 0.9 * o_.dS_max / dS : 2.0));
      dt_               = clipped ? std::max(dt_, next) : next;
    }
    return true;
  }

  /// Water lost per unit volume, W0 - mean W (compensated sum of the per-cell differences).
  double MassLoss() const
  {
    CompensatedSum s;
    for (int i = 0; i < o_.cells; ++i) s.Add(vol_[i] * (W0_ - Wn_[i]));
    return s.Value() / volume_;
  }

  /// Time-integrated outflow through the drying face per unit volume (equals MassLoss() up to
  /// the Newton residual).
  double Outflow() const { return outflow_.Value() / volume_; }

  /// Depth from the drying face where the local loss (W0 - W)/(W0 - W(P_env)) falls to `level`
  /// (linear interpolation between cell centres); 0 if even the face cell is below it.
  double FrontDepth(double level) const
  {
    const double Wenv = wc_(o_.P_env);
    auto         frac = [&](int i) { return (W0_ - Wn_[i]) / (W0_ - Wenv); };
    for (int i = o_.cells - 1; i > 0; --i) {
      if (frac(i - 1) < level && frac(i) >= level) {
        const double th = (frac(i) - level) / (frac(i) - frac(i - 1));
        return o_.length - (centre_[i] + th * (centre_[i - 1] - centre_[i]));
      }
    }
    return frac(0) >= level ? o_.length : 0.0;
  }

  /// Cell centres as r (cylinder) or as depth x = L - y from the drying face (slab) [mm].
  std::vector<double> Coordinates() const
  {
    std::vector<double> c = centre_;
    if (!Cylinder())
      for (double &v : c) v = o_.length - v;
    return c;
  }
  const std::vector<double> &Pressure() const { return P_; }
  double                     Time() const { return t_; }
  int                        Steps() const { return steps_; }
  int                        Rejected() const { return rejected_; }
  long                       NewtonIterations() const { return newton_its_; }
  double                     SmallestCell() const { return face_[o_.cells] - face_[o_.cells - 1]; }
  double                     LargestCell() const { return face_[1] - face_[0]; }

private:
  bool   Cylinder() const { return o_.geometry == FD_CYLINDER; }
  double Area(double r) const { return Cylinder() ? r : 1.0; }

  double BoundaryOutflow() const
  {
    const int    N  = o_.cells;
    const double kr = EvaluateFlowPoint(o_.retention, o_.storage, P_[N - 1]).kr;
    return trans_[N - 1] * BondRelativePermeability(o_.kr_average, kr, kr_env_, P_[N - 1], o_.P_env) * (P_[N - 1] - o_.P_env);
  }

  /// Residual F (positive = storage gain exceeding inflow) and tridiagonal Jacobian (a sub, b diag,
  /// c super). Returns rho = max_i |F_i| / (rtol max_j s_j + e_i), converged at rho <= 1, with s_j
  /// the sum of |terms| of F_j and e_i the round-off of cell i's terms (a purely per-cell relative
  /// measure would stall in the nearly saturated cells, where k_r(P) is not smooth).
  double Residual(double dt, const std::vector<double> &P, std::vector<double> &F, std::vector<double> *a, std::vector<double> *b, std::vector<double> *c)
  {
    const int N = o_.cells;
    st_.resize(N);
    for (int i = 0; i < N; ++i) st_[i] = EvaluateFlowPoint(o_.retention, o_.storage, P[i], o_.kr_slope_cap);
    scale_.assign(N, 0.0);
    floor_.assign(N, 0.0);
    wcur_.resize(N);
    for (int i = 0; i < N; ++i) {
      wcur_[i]           = wc_(P[i]);
      const double store = vol_[i] * (wcur_[i] - Wn_[i]) / dt;
      F[i]               = store;
      scale_[i]          = std::fabs(store);
      floor_[i]          = 8e-16 * vol_[i] * (std::fabs(wcur_[i]) + std::fabs(Wn_[i])) / dt; // round-off of store
      if (a) (*b)[i] = vol_[i] * st_[i].C / dt, (*a)[i] = 0.0, (*c)[i] = 0.0;
    }
    for (int f = 0; f < N; ++f) { // face f between cell f and f+1 (f = N-1: drying face)
      const bool   bnd = f == N - 1;
      const double Pi = P[f], Pj = bnd ? o_.P_env : P[f + 1];
      const double kri = st_[f].kr, krj = bnd ? kr_env_ : st_[f + 1].kr;
      const double kr = BondRelativePermeability(o_.kr_average, kri, krj, Pi, Pj);
      const double q  = trans_[f] * kr * (Pj - Pi);                               // flow into cell f
      const double eq = 8e-16 * trans_[f] * kr * (std::fabs(Pi) + std::fabs(Pj)); // round-off of q
      F[f] -= q;
      scale_[f] += std::fabs(q), floor_[f] += eq;
      if (!bnd) F[f + 1] += q, scale_[f + 1] += std::fabs(q), floor_[f + 1] += eq;
      if (a) {
        double wi, wj;
        BondRelativePermeabilityWeights(o_.kr_average, kri, krj, Pi, Pj, &wi, &wj);
        const double dq_dPi = trans_[f] * (wi * st_[f].dkr_dP * (Pj - Pi) - kr);
        (*b)[f] -= dq_dPi;
        if (!bnd) {
          const double dq_dPj = trans_[f] * (wj * st_[f + 1].dkr_dP * (Pj - Pi) + kr);
          (*c)[f] -= dq_dPj;
          (*a)[f + 1] += dq_dPi;
          (*b)[f + 1] += dq_dPj;
        }
      }
    }
    double smax = 0, rho = 0;
    for (int i = 0; i < N; ++i) smax = std::max(smax, scale_[i]);
    for (int i = 0; i < N; ++i) {
      const double ri = std::fabs(F[i]) / (o_.newton_rtol * smax + floor_[i]);
      if (!(ri <= rho)) rho = ri; // NaN propagates
    }
    return rho;
  }

  /// Newton on the step dt from Wn_; on success P_ holds the solution, wcur_ and st_ its W and state.
  bool Solve(double dt, int *its)
  {
    const int N = o_.cells;
    F_.resize(N), a_.resize(N), b_.resize(N), c_.resize(N), d_.resize(N), cp_.resize(N), Pt_.resize(N);
    double r = Residual(dt, P_, F_, &a_, &b_, &c_);
    for (*its = 0; *its < o_.newton_max; ++*its) {
      if (r <= 1.0) return true;
      // Thomas algorithm for J d = -F (J is an M-matrix up to the k_r-slope terms)
      double den = b_[0];
      if (den == 0) return false;
      cp_[0] = c_[0] / den, d_[0] = -F_[0] / den;
      for (int i = 1; i < N; ++i) {
        den = b_[i] - a_[i] * cp_[i - 1];
        if (den == 0) return false;
        cp_[i] = c_[i] / den;
        d_[i]  = (-F_[i] - a_[i] * d_[i - 1]) / den;
      }
      for (int i = N - 2; i >= 0; --i) d_[i] -= cp_[i] * d_[i + 1];
      // backtracking on the residual; the last evaluation is the accepted point
      double lambda = 1.0, rt = 0;
      for (int ls = 0; ls < 12; ++ls, lambda *= 0.5) {
        for (int i = 0; i < N; ++i) Pt_[i] = P_[i] + lambda * d_[i];
        rt = Residual(dt, Pt_, F_, &a_, &b_, &c_);
        if (std::isfinite(rt) && rt < r) break;
      }
      if (!std::isfinite(rt)) return false;
      P_.swap(Pt_);
      r = rt;
    }
    return r <= 1.0;
  }

  FdOptions                   o_;
  WaterContent                wc_;
  std::vector<double>         face_, centre_, vol_, trans_, P_, Wn_, Sn_, wcur_, scale_, floor_;
  std::vector<double>         F_, a_, b_, c_, d_, cp_, Pt_, Pold_; // Newton work arrays
  std::vector<FlowPointState> st_;
  double                      volume_ = 0, W0_ = 0, kr_env_ = 1, dt_ = 0, t_ = 0;
  CompensatedSum              outflow_;
  int                         steps_ = 0, rejected_ = 0;
  long                        newton_its_ = 0;
};

} // namespace fdref
} // namespace pdshrink
