// Flow kernels (include/pdshrink/kernels_flow.h): retention, relative permeability, storage,
// water content, Kelvin law and bond averages, against 40-digit references (mpmath) and closed forms.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "pdshrink/kernels_flow.h"

using namespace pdshrink;

namespace {

struct Reference {
  double pc, S, dS, kr, dkr, C, W;
};

// mpmath, 40 digits, default parameters: S, |dS/dpc|, kr, |dkr/dpc|, C, and W by tanh-sinh quadrature.
const Reference kReference[] = {
  {1e-8, 0.99999999999999999981, 3.6235094851865123487e-11, 0.99999999546141337787, 0.40529578490610864228, 0.0001694612921435626594, 0.34999999999830538714},
  {1e-5, 0.99999999999990441807, 1.8160566949022667825e-8, 0.99999783269315100258, 0.19354040156243780848, 0.00016946763565969443056, 0.34999999830535375171},
  {1e-3, 0.99999999939691878497, 1.1458543074800053961e-6, 0.99986759412936266068, 0.11823483179568089764, 0.00016986232836044437329, 0.34999983032764215086},
  {0.01, 0.99999995209555985038, 9.1018429465680968499e-6, 0.99896529090070650118, 0.092378007507871977031, 0.00017264691587784381261, 0.34999828862068104082},
  {0.1, 0.99999619483742020704, 0.000072297658797750817852, 0.991925022918829485, 0.071981737122259174742, 0.00019476477575197780102, 0.34998172208874715782},
  {0.5, 0.99991902260338089009, 0.00030767514100431948278, 0.96620469224293368579, 0.05990692916011594938, 0.00027713301658196022547, 0.34988692978231262633},
  {1, 0.99969788618830815774, 0.00057374507641002852885, 0.93764669672315897053, 0.054888660005201713357, 0.00037021772752612825031, 0.34972481762410707028},
  {1.2, 0.99957289955417800607, 0.0006757907743967278521, 0.92680712767925071325, 0.053544678282199609999, 0.00040591124621402714902, 0.34964719309840711321},
  {1.3, 0.99950280083333443435, 0.00072611079502321581647, 0.92148285894846336968, 0.052947860098931489929, 0.00042351064813659687261, 0.34960572072131957212},
  {3, 0.9975719659485639063, 0.0015319213232744960035, 0.83781546266893211186, 0.046218464657991799689, 0.00070519716637499215824, 0.34864225657906263607},
  {10, 0.97685604644114559791, 0.0042395804835385980651, 0.56878899394872935632, 0.031988080772775840089, 0.0016491579881596793442, 0.34021955201551150213},
  {20, 0.92125870890286261576, 0.0065864923052046214248, 0.31982055190206100744, 0.018710701310484812783, 0.0024606377082712697418, 0.31915369465127505091},
  {47.8, 0.72228058463690199818, 0.0067405415901866669409, 0.065847644399419255281, 0.0034995293384681290064, 0.0024795079420614929184, 0.24568166264514314111},
  {93.6, 0.48916987903759003536, 0.003647651564111328443, 0.0083654236816519075988, 0.00031510591220381962024, 0.0013569820247785060076, 0.15959754556147790399},
  {150, 0.34261952043226781757, 0.0018308895893873274628, 0.00143420834194623525, 0.00003740505538863976624, 0.00069653636570856415712, 0.10455042910140682769},
  {300, 0.191379365088244625, 0.00055277818471134191901, 0.00008635384226677047848, 1.1946213822517193501e-6, 0.00022429890764383439818, 0.04549953182337048142},
  {1000, 0.066141959124288622605, 0.000058882083515449195694, 5.4437782848998849805e-7, 2.3062446596038032786e-9, 0.000031176681505133072178, -0.010262889740284465152},
  {1e4, 0.008474252379494884045, 7.5672118065258098936e-7, 3.102169976012264331e-11, 1.3172972293828193275e-14, 1.6137736550721026904e-6, -0.058001450557893744988},
  {1e6, 0.00013871050895394893142, 1.2386848372907502983e-10, 9.9699850552741991467e-20, 4.2337541337284254054e-25, 2.211113447145464879e-8, -0.14116693043737268103},
};

double Rel(double a, double b) { return std::fabs(a - b) / std::fabs(b); }

// Direct textbook formulas (cancellation near S = 1).
double DirectS(double pc) { return std::pow(1.0 + std::pow(2.09e-2 * pc, 1.9), -0.47); }
double DirectKr(double pc)
{
  const double S = DirectS(pc);
  const double b = 1.0 - std::pow(1.0 - std::pow(S, 1.0 / 0.47), 0.47);
  return std::sqrt(S) * b * b;
}

} // namespace

TEST(KernelsFlow, AgainstHighPrecisionReference)
{
  RetentionParams rp;
  StorageParams   sp;
  WaterContent    W(rp, sp);
  for (const auto &r : kReference) {
    SCOPED_TRACE(r.pc);
    EXPECT_LT(Rel(Saturation(rp, r.pc), r.S), 2e-15);
    EXPECT_LT(Rel(SaturationSlope(rp, r.pc), r.dS), 1e-14);
    EXPECT_LT(Rel(RelativePermeability(rp, r.pc), r.kr), 1e-14);
    EXPECT_LT(Rel(RelativePermeabilitySlope(rp, r.pc), r.dkr), 1e-13);
    EXPECT_LT(Rel(Storage(rp, sp, -r.pc), r.C), 1e-14);
    // W crosses 0 near p_c = 800 MPa: its error is measured against phi.
    EXPECT_LT(std::fabs(W(-r.pc) - r.W) / sp.phi, 1e-15);
    const FlowPointState st = EvaluateFlowPoint(rp, sp, -r.pc);
    EXPECT_LT(Rel(st.S, r.S), 2e-15);
    EXPECT_LT(Rel(st.dS, r.dS), 1e-14);
    EXPECT_LT(Rel(st.kr, r.kr), 1e-14);
    EXPECT_LT(Rel(st.dkr_dP, r.dkr), 1e-13);
    EXPECT_LT(Rel(st.C, r.C), 1e-14);
  }
}

TEST(KernelsFlow, DirectFormulasWithoutCancellation)
{
  RetentionParams rp;
  // S in [0.07, 0.93]: the textbook form of k_r is well conditioned there.
  for (double pc = 20; pc < 1000; pc *= 1.07) {
    EXPECT_LT(Rel(Saturation(rp, pc), DirectS(pc)), 1e-14) << pc;
    EXPECT_LT(Rel(RelativePermeability(rp, pc), DirectKr(pc)), 1e-13) << pc;
  }
}

TEST(KernelsFlow, CancellationFreeNearSaturation)
{
  RetentionParams rp;
  // Long-double evaluation of sqrt(S)[1 - (1 - S^(1/m))^m]^2 with 1 - S^(1/m) = x/(1+x) exact
  // (S^(1/m) = 1/(1+x)), and the leading series k_r ~ 1 - (1/2) m x - 2 x^m for x -> 0.
  for (double pc = 1e-6; pc < 20; pc *= 1.3) {
    const long double x  = std::pow(2.09e-2L * pc, 1.9L);
    const long double S  = std::pow(1.0L + x, -0.47L);
    const long double b  = 1.0L - std::pow(x / (1.0L + x), 0.47L);
    const long double kr = std::sqrt(S) * b * b;
    EXPECT_LT(Rel(RelativePermeability(rp, pc), (double)kr), 1e-14) << pc;
    if (x < 1e-12L) {
      const long double series = 1.0L - 2.0L * std::pow(x, 0.47L) + std::pow(x, 0.94L) - 0.235L * x;
      EXPECT_LT(Rel(RelativePermeability(rp, pc), (double)series), 1e-14) << pc;
    }
  }
  EXPECT_EQ(Saturation(rp, 0.0), 1.0);
  EXPECT_EQ(Saturation(rp, -5.0), 1.0);
  EXPECT_EQ(RelativePermeability(rp, -5.0), 1.0);
  EXPECT_EQ(SaturationSlope(rp, 0.0), 0.0);
}

TEST(KernelsFlow, RelativePermeabilityMonotone)
{
  RetentionParams rp;
  double          prev = 1.0;
  for (double pc = 1e-10; pc < 1e7; pc *= 1.01) {
    const double kr = RelativePermeability(rp, pc);
    EXPECT_GE(kr, 0.0);
    EXPECT_LE(kr, 1.0);
    EXPECT_LE(kr, prev) << pc;
    prev = kr;
  }
  EXPECT_EQ(RelativePermeabilitySlope(rp, 1e-200, 5.0), 5.0); // the cap (slope ~ p_c^-0.107)
  EXPECT_LT(RelativePermeabilitySlope(rp, 1.0, 5.0), 5.0);
}

TEST(KernelsFlow, SlopesMatchFiniteDifferences)
{
  RetentionParams rp;
  // from p_c = 0.1 MPa: below, 1 - S is too small for a difference quotient in double
  for (double pc = 0.1; pc < 1e5; pc *= 1.5) {
    const double h  = 1e-4 * pc;
    const double dS = -(Saturation(rp, pc + h) - Saturation(rp, pc - h)) / (2 * h);
    const double dk = -(RelativePermeability(rp, pc + h) - RelativePermeability(rp, pc - h)) / (2 * h);
    EXPECT_LT(Rel(SaturationSlope(rp, pc), dS), 1e-6) << pc;
    EXPECT_LT(Rel(RelativePermeabilitySlope(rp, pc), dk), 1e-6) << pc;
  }
}

TEST(KernelsFlow, WaterContentDerivativeIsStorage)
{
  WaterContent W;
  for (double q = 1e-2; q < 1e5; q *= 1.37) {
    const double P = -q, h = 1e-3 * q;
    // fourth-order central difference
    const double d = (8.0 * (W(P + h) - W(P - h)) - (W(P + 2 * h) - W(P - 2 * h))) / (12.0 * h);
    EXPECT_LT(Rel(d, W.Derivative(P)), 1e-7) << P;
  }
  // continuity and slope across P = 0
  const double C0 = W.Derivative(0.0);
  EXPECT_NEAR(W(0.0), 0.35, 1e-16);
  EXPECT_LT(Rel((W(1e-5) - W(-1e-5)) / 2e-5, C0), 1e-5);
  EXPECT_DOUBLE_EQ(W(2.0), 0.35 + 2.0 * C0);
}

TEST(KernelsFlow, WaterContentClosedForms)
{
  StorageParams sp;
  const double  a = (sp.alpha - sp.phi) / sp.Ks, b = sp.phi / sp.Kf;
  {
    // n = 1, m = 1: S = 1/(1+eq), int S = ln(1+eq)/e, int S^2 = q/(1+eq)
    RetentionParams rp{0.05, 1.0, 1.0};
    WaterContent    W(rp, sp);
    for (double q = 1e-6; q < 1e8; q *= 1.9) {
      const double S = 1 / (1 + rp.eps * q);
      const double w = sp.phi * S - a * q / (1 + rp.eps * q) - b * std::log1p(rp.eps * q) / rp.eps;
      EXPECT_LT(std::fabs(W(-q) - w), 1e-15 * sp.phi) << q;
    }
  }
  {
    // n = 2, m = 1/2: S = 1/sqrt(1+(eq)^2), int S = asinh(eq)/e, int S^2 = atan(eq)/e
    RetentionParams rp{0.02, 2.0, 0.5};
    WaterContent    W(rp, sp);
    for (double q = 1e-6; q < 1e8; q *= 1.9) {
      const double e = rp.eps * q, S = 1 / std::sqrt(1 + e * e);
      const double w = sp.phi * S - a * std::atan(e) / rp.eps - b * std::asinh(e) / rp.eps;
      EXPECT_LT(std::fabs(W(-q) - w), 1e-15 * sp.phi) << q;
    }
  }
  {
    // Constant-C limit: eps so small that S = 1 in double: W = phi + C P exactly.
    RetentionParams rp{1e-30, 1.9, 0.47};
    WaterContent    W(rp, sp);
    for (double P = -1e4; P < 1e3; P += 37.7) EXPECT_LT(std::fabs(W(P) - (sp.phi + (a + b) * P)), 1e-15) << P;
    EXPECT_DOUBLE_EQ(W.Derivative(-50.0), a + b);
  }
}

TEST(KernelsFlow, Kelvin)
{
  EXPECT_NEAR(KelvinPressure(std::exp(-1.0), 293.15), -135.05, 0.005);
  const double P = KelvinPressure(0.5, 293.15);
  EXPECT_NEAR(P, -93.61, 0.005);
  EXPECT_NEAR(Saturation(RetentionParams{}, -P), 0.4891, 5e-5); // MODEL: S = 0.489
  EXPECT_EQ(KelvinPressure(1.0, 293.15), 0.0);
}

TEST(KernelsFlow, BondAverages)
{
  EXPECT_DOUBLE_EQ(BondRelativePermeability(KR_ARITHMETIC, 0.2, 0.6, -1, -2), 0.4);
  EXPECT_DOUBLE_EQ(BondRelativePermeability(KR_HARMONIC, 0.2, 0.6, -1, -2), 0.3);
  EXPECT_DOUBLE_EQ(BondRelativePermeability(KR_HARMONIC, 0.0, 0.0, -1, -2), 0.0);
  EXPECT_DOUBLE_EQ(BondRelativePermeability(KR_UPWIND, 0.2, 0.6, -1, -2), 0.2);
  EXPECT_DOUBLE_EQ(BondRelativePermeability(KR_UPWIND, 0.2, 0.6, -3, -2), 0.6);
  EXPECT_DOUBLE_EQ(BondRelativePermeability(KR_UPWIND, 0.2, 0.6, -2, -2), 0.4);
  double wi, wj;
  BondRelativePermeabilityWeights(KR_HARMONIC, 0.2, 0.6, -1, -2, &wi, &wj);
  const double h = 1e-6;
  EXPECT_NEAR(wi, (BondRelativePermeability(KR_HARMONIC, 0.2 + h, 0.6, -1, -2) - BondRelativePermeability(KR_HARMONIC, 0.2 - h, 0.6, -1, -2)) / (2 * h), 1e-8);
  EXPECT_STREQ(KrAverages[KR_UPWIND], "upwind");
  EXPECT_EQ(KrAverages[5], nullptr);
}
