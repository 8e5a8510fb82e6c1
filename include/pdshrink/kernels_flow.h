#pragma once
/// Pointwise flow kernels (pure math: no PETSc, no MPI). Units: MPa, 1/MPa, K.
///
/// Liquid pressure P [MPa] is the unknown; capillary pressure p_c = -P. Drying keeps P <= 0;
/// for P > 0 the medium is saturated: S = 1, k_r = 1, C = C(0) (docs/model.md §4.2).
///
///   van Genuchten retention (paper Eq 19):  x = (eps p_c)^n,  S = (1 + x)^(-m),  S = 1 for p_c <= 0
///   Mualem relative permeability (Eq 10):   k_r = sqrt(S) [1 - (1 - S^(1/m))^m]^2
///                                               = sqrt(S) [1 - (x/(1+x))^m]^2   (no cancellation)
///   storage (Eq 8):                         C = S^2 (alpha - phi)/K_s + S phi/K_f + phi |dS/dp_c|
///   water content (mixed form):             W(P) = phi S + (alpha-phi)/K_s int_0^P S^2 + phi/K_f int_0^P S,
///                                           dW/dP = C exactly (P <= 0), W = phi + C(0) P for P > 0.
#include <cmath>
#include <vector>

namespace pdshrink {

/// van Genuchten parameters: eps [1/MPa], n, m [-] (paper Eq 19).
struct RetentionParams {
  double eps = 2.09e-2, n = 1.9, m = 0.47;
};

/// Storage parameters: porosity phi, Biot coefficient alpha, solid and fluid bulk moduli [MPa].
struct StorageParams {
  double phi = 0.35, alpha = 0.63, Ks = 27000, Kf = 2200;
};

/// Below this capillary pressure [MPa] the medium is saturated to double precision (x < 1e-190);
/// slopes there are evaluated at this value, which keeps them finite (k_r slope ~ p_c^(nm-1)).
constexpr double kPcTiny = 1e-100;

/// x = (eps p_c)^n, 0 for p_c <= 0. Not collective.
inline double VanGenuchtenX(const RetentionParams &rp, double pc) { return pc > 0 ? std::pow(rp.eps * pc, rp.n) : 0.0; }

/// Saturation S(p_c) in (0, 1]; S = 1 for p_c <= 0.
inline double Saturation(const RetentionParams &rp, double pc) { return pc > 0 ? std::exp(-rp.m * std::log1p(VanGenuchtenX(rp, pc))) : 1.0; }

/// |dS/dp_c| = m n S y / p_c with y = x/(1+x) [1/MPa]; 0 for p_c <= 0 (n > 1: continuous at 0).
inline double SaturationSlope(const RetentionParams &rp, double pc)
{
  if (!(pc > 0)) return 0.0;
  pc             = std::fmax(pc, kPcTiny);
  const double x = VanGenuchtenX(rp, pc), S = std::exp(-rp.m * std::log1p(x));
  return rp.m * rp.n * S * (x / (1.0 + x)) / pc;
}

/// log y = log(x/(1+x)) from l = log x without cancellation or underflow: for x < 1 the two terms
/// have the same sign; for x >= 1, log y = -log1p(1/x).
inline double LogY(double l, double x) { return x < 1.0 ? l - std::log1p(x) : -std::log1p(1.0 / x); }

/// Mualem relative permeability k_r(p_c) in [0, 1]; 1 for p_c <= 0.
inline double RelativePermeability(const RetentionParams &rp, double pc)
{
  if (!(pc > 0)) return 1.0;
  const double l = rp.n * std::log(rp.eps * pc), x = std::exp(l);
  const double S = std::exp(-rp.m * std::log1p(x)), B = -std::expm1(rp.m * LogY(l, x)); // B = 1 - y^m
  return std::sqrt(S) * B * B;
}

/// |dk_r/dp_c| = (m n sqrt(S)/p_c) [B^2 y/2 + 2 B y^m/(1+x)], B = 1 - y^m, y = x/(1+x).
/// Weakly singular at p_c -> 0+ (~ p_c^(nm-1)); the result is min(slope, cap) [1/MPa],
/// evaluated at max(p_c, kPcTiny),
/// cap <= 0 means no cap. The true k_r is decreasing in p_c, i.e. increasing in P.
inline double RelativePermeabilitySlope(const RetentionParams &rp, double pc, double cap = 0.0)
{
  if (!(pc > 0)) return 0.0;
  pc             = std::fmax(pc, kPcTiny);
  const double l = rp.n * std::log(rp.eps * pc), x = std::exp(l), S = std::exp(-rp.m * std::log1p(x));
  const double my = rp.m * LogY(l, x), ym = std::exp(my), B = -std::expm1(my), y = x / (1.0 + x);
  const double s = rp.m * rp.n * std::sqrt(S) / pc * (0.5 * B * B * y + 2.0 * B * ym / (1.0 + x));
  return (cap > 0 && s > cap) ? cap : s;
}

/// Storage C(P) [1/MPa] at liquid pressure P (p_c = -P); C(P > 0) = C(0).
inline double Storage(const RetentionParams &rp, const StorageParams &sp, double P)
{
  const double pc = -P, S = Saturation(rp, pc);
  return S * S * (sp.alpha - sp.phi) / sp.Ks + S * sp.phi / sp.Kf + sp.phi * SaturationSlope(rp, pc);
}

/// Everything a flow point needs at liquid pressure P, sharing the transcendental calls.
struct FlowPointState {
  double S;      // saturation [-]
  double dS;     // |dS/dp_c| = dS/dP [1/MPa]
  double kr;     // relative permeability [-]
  double dkr_dP; // dk_r/dP >= 0 [1/MPa], capped at the cap passed in (<= 0: uncapped)
  double C;      // storage [1/MPa]
};

inline FlowPointState EvaluateFlowPoint(const RetentionParams &rp, const StorageParams &sp, double P, double kr_slope_cap = 0.0)
{
  FlowPointState st{1.0, 0.0, 1.0, 0.0, 0.0};
  const double   pc = P < -kPcTiny ? -P : (P < 0 ? kPcTiny : 0.0);
  if (pc > 0) {
    const double l = rp.n * std::log(rp.eps * pc), x = std::exp(l), l1x = std::log1p(x);
    const double S = std::exp(-rp.m * l1x), y = x / (1.0 + x);
    const double my = rp.m * (x < 1.0 ? l - l1x : -std::log1p(1.0 / x)), ym = std::exp(my), B = -std::expm1(my);
    const double sq = std::sqrt(S);
    st.S            = S;
    st.dS           = rp.m * rp.n * S * y / pc;
    st.kr           = sq * B * B;
    double dkr      = rp.m * rp.n * sq / pc * (0.5 * B * B * y + 2.0 * B * ym / (1.0 + x));
    st.dkr_dP       = (kr_slope_cap > 0 && dkr > kr_slope_cap) ? kr_slope_cap : dkr;
  }
  st.C = st.S * st.S * (sp.alpha - sp.phi) / sp.Ks + st.S * sp.phi / sp.Kf + sp.phi * st.dS;
  return st;
}

/// Kelvin law: P_env = (rho_w R T / M_w) ln(RH) [MPa], rho_w = 998.2 kg/m^3, M_w = 0.018015 kg/mol,
/// R = 8.314462 J/(mol K). 135.05 MPa x ln(RH) at 293.15 K; RH 0.5 -> -93.61 MPa.
inline double KelvinPressure(double rh, double T_kelvin)
{
  const double rho_w = 998.2, M_w = 0.018015, R_gas = 8.314462;
  return 1e-6 * rho_w * R_gas * T_kelvin / M_w * std::log(rh);
}

/// Bond average of the endpoint relative permeabilities (option -flow_kr_average).
enum KrAverage { KR_ARITHMETIC, KR_HARMONIC, KR_UPWIND };
inline const char *const KrAverages[] = {"arithmetic", "harmonic", "upwind", "KrAverage", "KR_", nullptr};

/// k_r of the bond i-j. Upwind takes the endpoint of higher liquid pressure (the one water
/// flows from); equal pressures give the arithmetic mean.
inline double BondRelativePermeability(KrAverage avg, double kr_i, double kr_j, double P_i, double P_j)
{
  switch (avg) {
  case KR_HARMONIC: return (kr_i + kr_j > 0) ? 2.0 * kr_i * kr_j / (kr_i + kr_j) : 0.0;
  case KR_UPWIND: return P_i > P_j ? kr_i : (P_j > P_i ? kr_j : 0.5 * (kr_i + kr_j));
  case KR_ARITHMETIC:
  default: return 0.5 * (kr_i + kr_j);
  }
}

/// Partial derivatives of the bond k_r with respect to the endpoint k_r values (for Newton).
inline void BondRelativePermeabilityWeights(KrAverage avg, double kr_i, double kr_j, double P_i, double P_j, double *w_i, double *w_j)
{
  switch (avg) {
  case KR_HARMONIC: {
    const double s = kr_i + kr_j;
    *w_i           = s > 0 ? 2.0 * kr_j * kr_j / (s * s) : 0.0;
    *w_j           = s > 0 ? 2.0 * kr_i * kr_i / (s * s) : 0.0;
    return;
  }
  case KR_UPWIND:
    *w_i = P_i > P_j ? 1.0 : (P_j > P_i ? 0.0 : 0.5);
    *w_j = 1.0 - *w_i;
    return;
  case KR_ARITHMETIC:
  default: *w_i = *w_j = 0.5; return;
  }
}

/// Cubic-law conductance factor of a broken bond (docs/model.md §4.7): the bond uses
/// k + w^3/(12 dx) instead of k, i.e. a_ij times (k + w^3/(12 dx))/k. w: opening [mm] (>= 0),
/// dx: lattice spacing [mm], k: intrinsic permeability [mm^2].
inline double CubicLawFactor(double w, double dx, double k) { return 1.0 + w * w * w / (12.0 * dx * k); }

/// The opening w of a bond is BondOpening (kernels_bond.h), the one formula of the code.

/// Water content W(P) [-] with dW/dP = C(P), for the mass-conservative mixed form.
///
/// W(P) = phi S(q) - (alpha-phi)/K_s I_2(q) - phi/K_f I_1(q), q = -P >= 0, I_k(q) = int_0^q S^k dq';
/// W(P > 0) = phi + C(0) P. The integrals: a power series in x for x(q) <= x0 = 1e-3 (6 terms,
/// truncation < x0^6 = 1e-18 relative), then panels [q0 r^i, q0 r^(i+1)], r = sqrt(2), graded
/// geometrically toward 0, with the cumulative sums tabulated at construction and the last,
/// partial panel done by 8-point Gauss-Legendre on each call. The only real-axis singularity
/// (the branch point of q^n at 0) lies (r+1)/(r-1) = 5.83 half-widths from each panel centre
/// (Bernstein rho = 11.6), so the quadrature error is ~rho^-16 = 1e-17 relative per panel.
/// Measured: |W - closed form| <= 3.2e-16 phi for (n, m) = (1, 1) and (2, 1/2), and
/// <= 1e-15 phi against 40-digit quadrature at the defaults (tests/unit/test_kernels_flow.cpp).
/// Cost: 8 pow/log1p/exp triples per call, ~2e6 calls/s on one core. Construct once; not collective.
class WaterContent {
public:
  explicit WaterContent(const RetentionParams &rp = {}, const StorageParams &sp = {}) : rp_(rp), sp_(sp)
  {
    q0_       = std::pow(kX0, 1.0 / rp_.n) / rp_.eps;
    double c1 = 1.0, c2 = 1.0;
    for (int j = 0; j < kSeriesTerms; ++j) {
      c1_[j] = c1 / (rp_.n * j + 1.0);
      c2_[j] = c2 / (rp_.n * j + 1.0);
      c1 *= -(rp_.m + j) / (j + 1.0);
      c2 *= -(2.0 * rp_.m + j) / (j + 1.0);
    }
    edge_.resize(kPanels + 1);
    cum1_.resize(kPanels + 1);
    cum2_.resize(kPanels + 1);
    for (int i = 0; i <= kPanels; ++i) edge_[i] = std::ldexp(q0_, i / 2) * (i % 2 ? kSqrt2 : 1.0);
    Series(q0_, &cum1_[0], &cum2_[0]);
    for (int i = 0; i < kPanels; ++i) {
      double p1, p2;
      Panel(edge_[i], edge_[i + 1], &p1, &p2);
      cum1_[i + 1] = cum1_[i] + p1;
      cum2_[i + 1] = cum2_[i] + p2;
    }
    C0_ = (sp_.alpha - sp_.phi) / sp_.Ks + sp_.phi / sp_.Kf;
  }

  /// I_1(q) = int_0^q S, I_2(q) = int_0^q S^2 [MPa], q >= 0.
  void Integrals(double q, double *I1, double *I2) const
  {
    if (!std::isfinite(q)) { // NaN stays NaN, +inf gives +inf (I_1 diverges like q^(1 - nm))
      *I1 = *I2 = q;
      return;
    }
    if (q <= q0_) {
      Series(q, I1, I2);
      return;
    }
    double a, s1, s2;
    if (q >= edge_[kPanels]) { // beyond the table (q > 1e18 MPa at the defaults): whole panels
      a = edge_[kPanels], s1 = cum1_[kPanels], s2 = cum2_[kPanels];
      while (kSqrt2 * a <= q) {
        double p1, p2;
        Panel(a, kSqrt2 * a, &p1, &p2);
        s1 += p1, s2 += p2, a *= kSqrt2;
      }
    } else {
      int i = (int)(2.0 * std::log2(q / q0_));
      while (i > 0 && edge_[i] > q) --i; // guard the rounding of log2
      while (edge_[i + 1] <= q) ++i;
      a = edge_[i], s1 = cum1_[i], s2 = cum2_[i];
    }
    double p1, p2;
    Panel(a, q, &p1, &p2);
    *I1 = s1 + p1;
    *I2 = s2 + p2;
  }

  /// W(P) [-].
  double operator()(double P) const
  {
    if (P >= 0) return sp_.phi + C0_ * P;
    double I1, I2;
    Integrals(-P, &I1, &I2);
    return sp_.phi * Saturation(rp_, -P) - (sp_.alpha - sp_.phi) / sp_.Ks * I2 - sp_.phi / sp_.Kf * I1;
  }

  /// dW/dP = C(P) [1/MPa].
  double Derivative(double P) const { return Storage(rp_, sp_, P); }

  const RetentionParams &Retention() const { return rp_; }
  const StorageParams   &Storativity() const { return sp_; }

private:
  static constexpr double kX0          = 1e-3;
  static constexpr int    kSeriesTerms = 6;
  static constexpr int    kPanels      = 120;
  static constexpr double kSqrt2       = 1.41421356237309504880;

  void Series(double q, double *I1, double *I2) const
  {
    const double x  = VanGenuchtenX(rp_, q);
    double       s1 = 0, s2 = 0;
    for (int j = kSeriesTerms - 1; j >= 0; --j) {
      s1 = s1 * x + c1_[j];
      s2 = s2 * x + c2_[j];
    }
    *I1 = q * s1;
    *I2 = q * s2;
  }

  void Panel(double a, double b, double *p1, double *p2) const
  {
    // 8-point Gauss-Legendre, nodes +-xi_k, weights w_k
    static constexpr double xi[4] = {0.960289856497536231684, 0.796666477413626739592, 0.525532409916328985818, 0.183434642495649804939};
    static constexpr double wi[4] = {0.101228536290376259153, 0.222381034453374470544, 0.313706645877887287338, 0.362683783378361982965};
    const double            c = 0.5 * (a + b), h = 0.5 * (b - a);
    double                  s1 = 0, s2 = 0;
    for (int k = 0; k < 4; ++k) {
      const double Sl = Saturation(rp_, c - h * xi[k]), Sr = Saturation(rp_, c + h * xi[k]);
      s1 += wi[k] * (Sl + Sr);
      s2 += wi[k] * (Sl * Sl + Sr * Sr);
    }
    *p1 = h * s1;
    *p2 = h * s2;
  }

  RetentionParams     rp_;
  StorageParams       sp_;
  double              q0_, C0_;
  double              c1_[kSeriesTerms], c2_[kSeriesTerms];
  std::vector<double> edge_, cum1_, cum2_;
};

} // namespace pdshrink
