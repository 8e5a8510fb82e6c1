// Analytic linear-diffusion solutions (tests/common/analytic_diffusion.h): Bessel roots, t -> 0
// limits, sum rules (mean of the field = mass fraction), agreement of the short- and long-time
// representations, and the semi-infinite (erf) limit.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "analytic_diffusion.h"

using namespace pdshrink::analytic;

namespace {

// Composite 8-point Gauss-Legendre on [a,b] with `panels` equal panels.
double Integrate(const std::function<double(double)> &f, double a, double b, int panels)
{
  static const double xi[4] = {0.960289856497536231684, 0.796666477413626739592, 0.525532409916328985818, 0.183434642495649804939};
  static const double wi[4] = {0.101228536290376259153, 0.222381034453374470544, 0.313706645877887287338, 0.362683783378361982965};
  const double        h     = (b - a) / panels;
  double              s     = 0;
  for (int p = 0; p < panels; ++p) {
    const double c = a + (p + 0.5) * h;
    for (int k = 0; k < 4; ++k) s += wi[k] * (f(c - 0.5 * h * xi[k]) + f(c + 0.5 * h * xi[k]));
  }
  return 0.5 * h * s;
}

double Rel(double a, double b) { return std::fabs(a - b) / std::fabs(b); }

const double kR = 4.5, kH = 18.0, kD = 0.059; // paper specimen [mm], saturated paste D [mm^2/s]

} // namespace

TEST(AnalyticDiffusion, BesselRoots)
{
  const auto &a = BesselJ0Roots(1000);
  EXPECT_NEAR(a[0], 2.404825557695773, 1e-14);
  EXPECT_NEAR(a[1], 5.520078110286311, 1e-14);
  EXPECT_NEAR(a[9], 30.634606468431976, 1e-13);
  for (std::size_t n = 0; n < a.size(); n += 37) EXPECT_LT(std::fabs(std::cyl_bessel_j(0.0, a[n])), 1e-15 * a[n]);
  for (std::size_t n = 1; n < a.size(); ++n) EXPECT_NEAR(a[n] - a[n - 1], M_PI, 0.03); // no root skipped
}

TEST(AnalyticDiffusion, ShortTimeLimits)
{
  // interior stays at u = 1 while the front is far
  for (double t : {1e-6, 1e-3, 1e-1}) {
    // the Fourier-Bessel sum of ~sqrt(40/tau)/pi terms carries ~1e-13 of round-off
    EXPECT_NEAR(CylinderField(0.0, kR, kD, t), 1.0, 1e-12) << t;
    EXPECT_NEAR(CylinderField(2.0, kR, kD, t), 1.0, 1e-12) << t;
    EXPECT_NEAR(SlabField(9.0, kH, kD, t), 1.0, 1e-14) << t;
    EXPECT_NEAR(FiniteCylinderField(1.0, 6.0, kR, kH, kD, t), 1.0, 1e-12) << t;
  }
  EXPECT_EQ(CylinderField(kR, kR, kD, 1.0), 0.0);
  EXPECT_EQ(CylinderField(1.0, kR, kD, 0.0), 1.0);
  EXPECT_EQ(CylinderMassFraction(kR, kD, 0.0), 1.0);
  EXPECT_NEAR(CylinderMassFraction(kR, kD, 1e-9), 1.0, 1e-5);
  EXPECT_NEAR(SlabMassFraction(kH, kD, 1e-9), 1.0, 1e-5);
}

TEST(AnalyticDiffusion, RepresentationsAgree)
{
  // slab: images vs Fourier on both sides of the switch tau = 0.05 (H = 1, D = 1)
  for (double tau : {0.01, 0.049, 0.051, 0.2}) {
    for (double z = 0.05; z < 1; z += 0.1) {
      double f = 0, im = 0;
      for (int k = 0; k < 200; ++k) {
        const double w = (2 * k + 1) * M_PI;
        f += 4.0 / w * std::sin(w * z) * std::exp(-w * w * tau);
      }
      for (int n = 0; n < 20; ++n) im += ((n % 2) ? -1.0 : 1.0) * (std::erfc((n + z) / (2 * std::sqrt(tau))) + std::erfc((n + 1 - z) / (2 * std::sqrt(tau))));
      EXPECT_NEAR(SlabField(z, 1.0, 1.0, tau), f, 1e-14) << tau << " " << z;
      EXPECT_NEAR(f, 1.0 - im, 1e-14) << tau << " " << z;
    }
    double m = 0;
    for (int k = 0; k < 200; ++k) {
      const double w = (2 * k + 1) * M_PI;
      m += 8.0 / (w * w) * std::exp(-w * w * tau);
    }
    EXPECT_NEAR(SlabMassFraction(1.0, 1.0, tau), m, 1e-15) << tau;
  }
  // cylinder mass: short-time series vs Fourier-Bessel at and below the switch tau = 1e-4
  for (double tau : {1e-6, 1e-5, 1e-4}) {
    const auto &a = BesselJ0Roots(CylinderTerms(tau) + 10);
    double      m = 0;
    for (double an : a) m += 4.0 / (an * an) * std::exp(-an * an * tau);
    // 1 - m loses digits to cancellation: ~3e-15 absolute
    EXPECT_LT(Rel(CylinderMassLost(1.0, 1.0, tau), 1.0 - m), 3e-12) << tau;
  }
  EXPECT_LT(Rel(CylinderMassLost(1.0, 1.0, 1e-4), CylinderMassLost(1.0, 1.0, 1.0000001e-4)), 1e-7);
}

TEST(AnalyticDiffusion, SumRules)
{
  // mean of the field over the body = mass fraction, by Gauss-Legendre quadrature of the field
  for (double tau : {1e-3, 1e-2, 0.1, 0.5}) {
    const double t  = tau * kR * kR / kD;
    const double mc = Integrate([&](double r) { return CylinderField(r, kR, kD, t) * r; }, 0, kR, 64) * 2 / (kR * kR);
    EXPECT_LT(Rel(mc, CylinderMassFraction(kR, kD, t)), 1e-8) << tau;
    const double ms = Integrate([&](double z) { return SlabField(z, kH, kD, t); }, 0, kH, 64) / kH;
    EXPECT_LT(Rel(ms, SlabMassFraction(kH, kD, t)), 1e-8) << tau;
  }
  // full 2D field of the finite cylinder
  for (double t : {5.0, 60.0, 600.0}) {
    const double m2 = Integrate([&](double r) { return r * Integrate([&](double z) { return FiniteCylinderField(r, z, kR, kH, kD, t); }, 0, kH, 24); }, 0, kR, 24) * 2 / (kR * kR * kH);
    EXPECT_LT(Rel(m2, FiniteCylinderMassFraction(kR, kH, kD, t)), 1e-8) << t;
    EXPECT_LT(Rel(1.0 - m2, FiniteCylinderMassLost(kR, kH, kD, t)), 1e-8) << t;
  }
}

TEST(AnalyticDiffusion, EarlyMassLossIsSemiInfinite)
{
  // 1 - M/M0 ~ (2/sqrt(pi)) (S/V) sqrt(Dt), S/V = 2/R + 2/H for the finite cylinder
  for (double t : {1e-4, 1e-3, 1e-2}) {
    const double asym = 2.0 / std::sqrt(M_PI) * (2.0 / kR + 2.0 / kH) * std::sqrt(kD * t);
    const double lost = FiniteCylinderMassLost(kR, kH, kD, t);
    EXPECT_LT(Rel(lost, asym), 2.0 * std::sqrt(kD * t) / kR) << t; // first correction ~ sqrt(pi tau)/4
  }
  // slab: exact up to e^(-H^2/(4Dt)); cylinder: Crank's 4/sqrt(pi) tau^1/2 - tau - tau^3/2 /(3 sqrt(pi))
  const double tau = 1e-3;
  EXPECT_LT(Rel(SlabMassLost(1.0, 1.0, tau), 4.0 * std::sqrt(tau / M_PI)), 1e-14);
  EXPECT_LT(Rel(CylinderMassLost(1.0, 1.0, tau), 4.0 / std::sqrt(M_PI) * std::sqrt(tau) - tau - std::pow(tau, 1.5) / (3 * std::sqrt(M_PI))), 1e-5);
}

TEST(AnalyticDiffusion, SemiInfiniteSlab)
{
  // a slab x in [0, L] drying at x = 0, sealed at L, is half of a slab of thickness 2L
  const double L = 10.0, D = 0.05;
  for (double t : {1.0, 10.0, 50.0}) {
    for (double x = 0.01; x < 3; x *= 1.7) EXPECT_NEAR(SlabField(x, 2 * L, D, t), SemiInfiniteField(x, D, t), 1e-14);
    EXPECT_LT(Rel(L * SlabMassLost(2 * L, D, t), SemiInfiniteOutflow(D, t)), 1e-13) << t;
    // outflow = integral of (1 - u)
    const double out = Integrate([&](double x) { return 1.0 - SemiInfiniteField(x, D, t); }, 0, 40 * std::sqrt(D * t), 200);
    EXPECT_LT(Rel(out, SemiInfiniteOutflow(D, t)), 1e-12);
  }
  EXPECT_DOUBLE_EQ(SemiInfiniteField(1.0, D, 0.0), 1.0);
}
