#pragma once
/// Analytic solutions of linear diffusion dP/dt = D lap P (D = k/(mu C) with constant C) for
/// verifying the flow solver. Header-only, no PETSc. Units: lengths [mm], D [mm^2/s], t [s].
///
/// All fields are the normalised u = (P - P_b)/(P0 - P_b): u = 1 initially, u = 0 on drying faces.
/// Mass fractions are M(t)/M0 = mean of u over the body ("pressure integral" remaining).
///
///   slab z in [0,H], both faces drying:  U_slab = sum_k 4/((2k+1)pi) sin((2k+1)pi z/H) e^(-(2k+1)^2 pi^2 Dt/H^2)
///                                        M/M0   = sum_k 8/((2k+1)^2 pi^2) e^(-(2k+1)^2 pi^2 Dt/H^2)
///   infinite cylinder r <= R (lateral):  U_cyl  = sum_n 2/(a_n J1(a_n)) J0(a_n r/R) e^(-a_n^2 Dt/R^2), J0(a_n) = 0
///                                        M/M0   = sum_n 4/a_n^2 e^(-a_n^2 Dt/R^2)
///   finite cylinder, all faces drying:   u = U_cyl(r) U_slab(z), M/M0 = product (Crank 1975, Sec 5.3.3)
///   semi-infinite x > 0:                 u = erf(x/(2 sqrt(Dt))), uptake 2 sqrt(Dt/pi) per unit area
///
/// Truncation: the Fourier series keep every term with exponent lambda tau <= kCutoff = 40, so the
/// tail is <= 1.6 e^-40 / (1 - e^-g) with g = 2 pi sqrt(40 tau) the exponent's growth per term:
/// < 1e-16 for tau = Dt/L^2 >= 1e-3 and < 2e-14 for tau >= 1e-10 (cost ~ tau^-1/2 terms).
/// For short times the slab uses the image (erfc) series, exact to e^-40 (tau < 0.05), and the
/// cylinder mass fraction the Laplace short-time series through tau^3 (error < 2e-15 for tau <= 1e-4).
#include <cmath>
#include <vector>

namespace pdshrink {
namespace analytic {

constexpr double kCutoff = 40.0;
constexpr double kPi     = 3.14159265358979323846;

/// The first `count` positive roots of J0 (cached; grows on demand). Not thread safe.
inline const std::vector<double> &BesselJ0Roots(std::size_t count)
{
  static std::vector<double> roots;
  while (roots.size() < count) {
    const double b = (roots.size() + 0.75) * kPi; // McMahon: a_n ~ b + 1/(8b) - 31/(384 b^3)
    double       a = b + 1.0 / (8.0 * b) - 31.0 / (384.0 * b * b * b);
    for (int it = 0; it < 8; ++it) {
      const double da = std::cyl_bessel_j(0.0, a) / std::cyl_bessel_j(1.0, a); // Newton, J0' = -J1
      a += da;
      if (std::fabs(da) < 1e-16 * a) break;
    }
    roots.push_back(a);
  }
  return roots;
}

/// Number of J0 roots with a_n^2 tau <= kCutoff.
inline std::size_t CylinderTerms(double tau)
{
  const double amax = std::sqrt(kCutoff / tau);
  return (std::size_t)(amax / kPi + 2.0);
}

/// Slab z in [0,H], both faces at u = 0 (use H = 2L, z = x for a slab x in [0,L] drying at
/// x = 0 and sealed at x = L). u(z, t); u = 1 for t <= 0 inside.
inline double SlabField(double z, double H, double D, double t)
{
  if (z <= 0 || z >= H) return 0.0;
  if (t <= 0) return 1.0;
  const double tau = D * t / (H * H);
  if (tau < 0.05) { // images: 1 - sum_n (-1)^n [erfc((nH+z)/2s) + erfc(((n+1)H-z)/2s)], s = sqrt(Dt)
    const double s2 = 2.0 * std::sqrt(D * t);
    double       u  = 1.0;
    for (int n = 0;; ++n) {
      const double a = (n * H + z) / s2, b = ((n + 1) * H - z) / s2;
      const double sg = (n % 2) ? -1.0 : 1.0;
      u -= sg * (std::erfc(a) + std::erfc(b));
      if (std::fmin(a, b) * std::fmin(a, b) > kCutoff) break;
    }
    return u;
  }
  double u = 0.0;
  for (int k = 0;; ++k) {
    const double w = (2 * k + 1) * kPi, e = w * w * tau;
    if (e > kCutoff) break;
    u += 4.0 / w * std::sin(w * z / H) * std::exp(-e);
  }
  return u;
}

/// Slab: remaining M/M0 and lost 1 - M/M0, each without cancellation (short-time series gives
/// the lost part, the Fourier series the remaining part).
inline void SlabMass(double H, double D, double t, double *remaining, double *lost)
{
  if (t <= 0) {
    *remaining = 1.0, *lost = 0.0;
    return;
  }
  const double tau = D * t / (H * H);
  if (tau < 0.05) { // Crank Eq 4.18 with l = H/2: 4 sqrt(tau) [1/sqrt(pi) + 2 sum (-1)^n ierfc(n/(2 sqrt(tau)))]
    const double st = std::sqrt(tau);
    double       s  = 1.0 / std::sqrt(kPi);
    for (int n = 1;; ++n) {
      const double x = n / (2.0 * st);
      if (x * x > kCutoff) break;
      const double ierfc = std::exp(-x * x) / std::sqrt(kPi) - x * std::erfc(x);
      s += 2.0 * ((n % 2) ? -1.0 : 1.0) * ierfc;
    }
    *lost      = 4.0 * st * s;
    *remaining = 1.0 - *lost;
    return;
  }
  double m = 0.0;
  for (int k = 0;; ++k) {
    const double w = (2 * k + 1) * kPi, e = w * w * tau;
    if (e > kCutoff) break;
    m += 8.0 / (w * w) * std::exp(-e);
  }
  *remaining = m, *lost = 1.0 - m;
}

/// Slab: fraction of the initial mass remaining, M(t)/M0.
inline double SlabMassFraction(double H, double D, double t)
{
  double m, l;
  SlabMass(H, D, t, &m, &l);
  return m;
}

/// Slab: fraction lost, 1 - M/M0.
inline double SlabMassLost(double H, double D, double t)
{
  double m, l;
  SlabMass(H, D, t, &m, &l);
  return l;
}

/// Infinite cylinder radius R, lateral face at u = 0 (sealed ends): u(r, t).
inline double CylinderField(double r, double R, double D, double t)
{
  if (r >= R) return 0.0;
  if (t <= 0) return 1.0;
  const double               tau = D * t / (R * R);
  const std::size_t          N   = CylinderTerms(tau);
  const std::vector<double> &a   = BesselJ0Roots(N);
  double                     u   = 0.0;
  for (std::size_t n = 0; n < N; ++n) {
    const double e = a[n] * a[n] * tau;
    if (e > kCutoff) break;
    u += 2.0 / (a[n] * std::cyl_bessel_j(1.0, a[n])) * std::cyl_bessel_j(0.0, a[n] * r / R) * std::exp(-e);
  }
  return u;
}

/// Infinite cylinder: remaining M/M0 and lost 1 - M/M0, each without cancellation.
inline void CylinderMass(double R, double D, double t, double *remaining, double *lost)
{
  if (t <= 0) {
    *remaining = 1.0, *lost = 0.0;
    return;
  }
  const double tau = D * t / (R * R);
  if (tau <= 1e-4) {
    // Laplace short-time series: 1 - M/M0 = 2 sum_k c_k tau^((k+1)/2) / Gamma((k+3)/2), from
    // I1(z)/I0(z) ~ 1 - 1/(2z) - 1/(8z^2) - 1/(8z^3) - 25/(128z^4) - 13/(32z^5); next term ~0.2 tau^3.5.
    const double c[6] = {1.0, -0.5, -0.125, -0.125, -25.0 / 128.0, -13.0 / 32.0};
    double       s = 0.0, p = std::sqrt(tau);
    for (int k = 0; k < 6; ++k, p *= std::sqrt(tau)) s += c[k] * p / std::tgamma(0.5 * (k + 3));
    *lost = 2.0 * s, *remaining = 1.0 - *lost;
    return;
  }
  const std::size_t          N = CylinderTerms(tau);
  const std::vector<double> &a = BesselJ0Roots(N);
  double                     m = 0.0;
  for (std::size_t n = 0; n < N; ++n) {
    const double e = a[n] * a[n] * tau;
    if (e > kCutoff) break;
    m += 4.0 / (a[n] * a[n]) * std::exp(-e);
  }
  *remaining = m, *lost = 1.0 - m;
}

/// Infinite cylinder: M(t)/M0.
inline double CylinderMassFraction(double R, double D, double t)
{
  double m, l;
  CylinderMass(R, D, t, &m, &l);
  return m;
}

/// Infinite cylinder: 1 - M/M0.
inline double CylinderMassLost(double R, double D, double t)
{
  double m, l;
  CylinderMass(R, D, t, &m, &l);
  return l;
}

/// Finite cylinder r <= R, z in [0,H], every face at u = 0: u = U_cyl U_slab.
inline double FiniteCylinderField(double r, double z, double R, double H, double D, double t) { return CylinderField(r, R, D, t) * SlabField(z, H, D, t); }

/// Finite cylinder: M/M0 = (M/M0)_cyl (M/M0)_slab.
inline double FiniteCylinderMassFraction(double R, double H, double D, double t) { return CylinderMassFraction(R, D, t) * SlabMassFraction(H, D, t); }

/// Finite cylinder: 1 - M/M0 = a + b - ab with a, b the lost fractions of the factors.
inline double FiniteCylinderMassLost(double R, double H, double D, double t)
{
  const double a = CylinderMassLost(R, D, t), b = SlabMassLost(H, D, t);
  return a + b - a * b;
}

/// Semi-infinite body x > 0, face x = 0 at u = 0: u = erf(x/(2 sqrt(Dt))).
inline double SemiInfiniteField(double x, double D, double t)
{
  if (t <= 0) return x > 0 ? 1.0 : 0.0;
  return std::erf(x / (2.0 * std::sqrt(D * t)));
}

/// Semi-infinite body: cumulative outflow per unit area per unit (P0 - P_b), 2 sqrt(Dt/pi) [mm].
inline double SemiInfiniteOutflow(double D, double t) { return t > 0 ? 2.0 * std::sqrt(D * t / kPi) : 0.0; }

} // namespace analytic
} // namespace pdshrink
