// The hygral law (materials.h: HygralPressureOf, HalfFreeStretch), the one place the free stretch
// is computed, against hand values: h = alpha gamma pi/2, gamma = factor (1 - 2 nu)/E, with
// pi = S P (Bishop) or pi = -int_0^{p_c} S dp_c (Coussy) at RH 50 % (p_c = 93.6 MPa, the Kelvin
// pressure 135.05 MPa x ln 2 at 20 C rounded to 0.1 MPa).
// References: S(p_c) and int_0^{p_c} S by mpmath at 40 digits (van Genuchten, the default
// eps = 2.09e-2 1/MPa, n = 1.9, m = 0.47); the products below are the hand formulas with literals.
#include <gtest/gtest.h>

#include <cmath>

#include "pdshrink/materials.h"

using namespace pdshrink;

namespace {
// mpmath (40 digits): S(p_c) and I_1(p_c) = int_0^{p_c} S dp_c'.
struct Point {
  double pc, S, I1;
};
const Point kPoints[] = {
  {93.6, 0.489169879037590035362442, 69.46268501510169410732981}, // RH 50 %
  {10.0, 0.9768560464411455979066395, 9.919033329372087037327285},
  {300.0, 0.1913793650882446250006466, 130.2550680538562074939193},
};

PasteParams Paste(double factor, double E, double nu, HygralPressure law)
{
  PasteParams p;
  p.gamma_factor = factor, p.E = E, p.nu = nu, p.hygral = law;
  return p;
}
} // namespace

TEST(HygralLaw, GammaFromFactorNuAndE)
{
  // gamma = factor (1 - 2 nu)/E by hand: 3 x 0.5/15000 = 1e-4, 1 x 0.6/20000 = 3e-5 [1/MPa].
  EXPECT_NEAR(Paste(3, 15000, 0.25, HYGRAL_BISHOP).Gamma(), 1e-4, 1e-19);
  EXPECT_NEAR(Paste(1, 20000, 0.2, HYGRAL_BISHOP).Gamma(), 3e-5, 1e-20);
}

TEST(HygralLaw, BishopAtRH50)
{
  const WaterContent wc; // the default retention curve (unused by Bishop)
  const Point       &p = kPoints[0];
  const double       P = -p.pc;
  // The paper's parameters with gamma factor 3 and 1: h = 0.63 gamma (S P)/2.
  for (double factor : {3.0, 1.0}) {
    const PasteParams paste = Paste(factor, 15000, 0.25, HYGRAL_BISHOP);
    const double      pi    = HygralPressureOf(paste, wc, P, p.S);
    const double      h     = HalfFreeStretch(paste, pi);
    const double      gamma = factor * (1 - 2 * 0.25) / 15000;
    const double      hand  = 0.5 * 0.63 * gamma * (p.S * P);
    // The kernel and the hand formula differ only in the order of the products: a few ulp.
    EXPECT_NEAR(pi, -45.786300677918426, 1e-13) << "S P = 0.489169879 x -93.6";
    EXPECT_NEAR(h, hand, 4e-16 * std::fabs(hand)) << "factor " << factor;
  }
  // factor 3: h = 0.63 x 1e-4 x (-45.7863)/2 = -1.44227e-3.
  EXPECT_NEAR(HalfFreeStretch(Paste(3, 15000, 0.25, HYGRAL_BISHOP), -45.786300677918426), -1.4422684713544304e-3, 1e-18);
  // Saturated (P > 0, S = 1): pi = P for both laws.
  EXPECT_EQ(HygralPressureOf(Paste(3, 15000, 0.25, HYGRAL_BISHOP), wc, 2.5, 1.0), 2.5);
  EXPECT_EQ(HygralPressureOf(Paste(3, 15000, 0.25, HYGRAL_COUSSY), wc, 2.5, 1.0), 2.5);
}

TEST(HygralLaw, CoussyAgainstQuadrature)
{
  // pi = -I_1(p_c) (the saturation argument is not used). The kernel's I_1 is the water-content
  // quadrature (kernels_flow.h, ~1e-15 relative); the tolerance 1e-13 relative leaves room for it.
  const WaterContent wc;
  for (const Point &p : kPoints) {
    const PasteParams paste = Paste(3, 15000, 0.25, HYGRAL_COUSSY);
    const double      pi    = HygralPressureOf(paste, wc, -p.pc, p.S);
    EXPECT_NEAR(pi, -p.I1, 1e-13 * p.I1) << "p_c " << p.pc;
    const double hand = 0.5 * 0.63 * 1e-4 * -p.I1;
    EXPECT_NEAR(HalfFreeStretch(paste, pi), hand, 1e-13 * std::fabs(hand)) << "p_c " << p.pc;
  }
  // At RH 50 % Coussy's pressure is 1.52 x Bishop's (69.46 vs 45.79 MPa): the laws differ.
  const double bishop = HygralPressureOf(Paste(3, 15000, 0.25, HYGRAL_BISHOP), wc, -93.6, kPoints[0].S);
  const double coussy = HygralPressureOf(Paste(3, 15000, 0.25, HYGRAL_COUSSY), wc, -93.6, kPoints[0].S);
  EXPECT_NEAR(coussy / bishop, 69.46268501510169 / 45.786300677918426, 1e-12);
}
