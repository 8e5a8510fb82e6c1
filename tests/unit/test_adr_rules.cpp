// The adaptive-dynamic-relaxation rules of docs/model.md §3.6 (Kilic & Madenci 2010, Dt = 1) in the
// production kernels of kernels_mech.h, against hand values and on a small system with a known
// answer:
//  - damping c = 2 sqrt(u K u / u u): c = 0 when the quotient is not positive (or no dof moved),
//    c = 1.9 when c > 2;
//  - the local stiffness K_k = -(F_k - F_prev,k)/(lambda_k v_k) summed over free dofs with v != 0;
//  - the velocity update v = [(2 - c) v + 2 F/lambda]/(2 + c), v^{1/2} = F/(2 lambda), u += v;
//  - fictitious mass term c g beta V/|xi|;
//  - a chain of 13 points (x only, point 0 fixed, end load P, links of two parallel springs) relaxed
//    with these kernels and lambda_i = 1/4 SF sum_j |K_ij| (Gershgorin, SF 1.1) reaches the exact
//    equilibrium u_i = sum_{links below i} P/k_link; then one spring of a link breaks (lambda kept:
//    psi is not applied in lambda), the relaxation restarts warm from v = F/(2 lambda), and reaches
//    the new exact equilibrium. The run stops at |F| <= rtol P twice; bound 1e3 rtol on u/u_exact
//    (the chain's condition number ~ N^2 = 169 amplifies the residual).
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <vector>

#include <Eigen/Dense>

#include "pdshrink/kernels_mech.h"
#include "pdshrink/lattice.h"

using namespace pdshrink;

TEST(AdrRules, DampingQuotientAndCap)
{
  EXPECT_DOUBLE_EQ(AdrDamping(1.0, 4.0), 1.0);
  EXPECT_DOUBLE_EQ(AdrDamping(0.81, 1.0), 1.8);
  EXPECT_DOUBLE_EQ(AdrDamping(1.0, 1.0), 2.0);    // c = 2 is kept
  EXPECT_DOUBLE_EQ(AdrDamping(1.1025, 1.0), 1.9); // c = 2.1 > 2 -> 1.9
  EXPECT_DOUBLE_EQ(AdrDamping(-1e-3, 1.0), 0.0);  // quotient <= 0 (e.g. after bonds broke)
  EXPECT_DOUBLE_EQ(AdrDamping(0.0, 1.0), 0.0);
  EXPECT_DOUBLE_EQ(AdrDamping(1.0, 0.0), 0.0); // no dof with v != 0
  EXPECT_DOUBLE_EQ(FictitiousMassTerm(3.0, 1.5, 0.008, 0.5, 0.4), 3.0 * 1.5 * 0.5 * 0.008 / 0.4);
}

TEST(AdrRules, StiffnessSumsAndVelocityStep)
{
  const int            n = 11; // one full lane block and a partial one
  std::vector<double>  f(3 * n), fp(3 * n), v(3 * n), u4(4 * n, 0.0), lam(n), X(3 * n, 0.0);
  std::vector<uint8_t> fixed(3 * n, 0), active(n, 1), fm(3 * (n / kAdrLanes + 1)), am(n / kAdrLanes + 1);
  double               num = 0, den = 0, rmax = 0;
  for (int i = 0; i < n; ++i) {
    lam[i] = 1.0 + 0.1 * i;
    for (int a = 0; a < 3; ++a) {
      const int k = 3 * i + a;
      f[k] = std::sin(1.0 + k), fp[k] = std::cos(2.0 + k), v[k] = (k % 5 == 0) ? 0.0 : 0.01 * (k - 15);
      u4[4 * i + a] = 0.3 + 0.05 * k;
      fixed[k]      = (k % 7 == 3);
      if (fixed[k]) continue;
      rmax = std::max(rmax, std::fabs(f[k]));
      if (v[k] == 0) continue;
      const double K = -(f[k] - fp[k]) / (lam[i] * v[k]), u = u4[4 * i + a];
      num += u * K * u, den += u * u;
    }
  }
  AdrLaneMasks(n, fixed.data(), active.data(), fm.data(), am.data());
  AdrLaneSums<2> S;
  double         r, h, l;
  bool           bad;
  AdrResidualSums(n, f.data(), fp.data(), v.data(), u4.data(), lam.data(), fixed.data(), fm.data(), true, &r, &bad, &S);
  EXPECT_FALSE(bad);
  EXPECT_EQ(r, rmax);
  S.Total(0, &h, &l);
  EXPECT_NEAR(h, num, 1e-14 * std::fabs(num));
  S.Total(1, &h, &l);
  EXPECT_NEAR(h, den, 1e-14 * den);
  // Velocity step with c = 0.7, then the first step of a (warm) start.
  const double        c = 0.7, a = (2 - c) / (2 + c), b = 2 / (2 + c);
  std::vector<double> v1 = v, u1 = u4;
  AdrLaneSums<6>      S6;
  const double        xbar[3] = {0, 0, 0};
  AdrVelocityStep(n, false, a, b, f.data(), lam.data(), fixed.data(), active.data(), fm.data(), am.data(), X.data(), xbar, false, v1.data(), u1.data(), &S6);
  std::vector<double> v2 = v, u2 = u4;
  AdrVelocityStep(n, true, 0, 0, f.data(), lam.data(), fixed.data(), active.data(), fm.data(), am.data(), X.data(), xbar, false, v2.data(), u2.data(), &S6);
  for (int i = 0; i < n; ++i)
    for (int q = 0; q < 3; ++q) {
      const int    k    = 3 * i + q;
      const double want = fixed[k] ? 0.0 : ((2 - c) * v[k] + 2 * f[k] / lam[i]) / (2 + c), first = fixed[k] ? 0.0 : f[k] / (2 * lam[i]);
      EXPECT_NEAR(v1[k], want, 1e-15 * (1 + std::fabs(want))) << k;
      EXPECT_NEAR(u1[4 * i + q], u4[4 * i + q] + want, 1e-15) << k;
      EXPECT_NEAR(v2[k], first, 1e-15 * (1 + std::fabs(first))) << k;
    }
}

// A non-finite free force component is flagged and left out of the max norm, wherever the point
// falls (a full block of the vector pass or the tail); a fixed one is ignored.
TEST(AdrRules, ResidualFlagsNonFiniteFreeForces)
{
  const int n = 11;
  for (const int kbad : {4, 31}) { // point 1 (a block) and point 10 (the tail)
    for (const bool fix : {false, true}) {
      std::vector<double>  f(3 * n), fp(3 * n, 0.0), v(3 * n, 0.1), u4(4 * n, 0.5), lam(n, 1.0);
      std::vector<uint8_t> fixed(3 * n, 0), active(n, 1), fm(3 * (n / kAdrLanes + 1)), am(n / kAdrLanes + 1);
      double               rmax = 0;
      for (int k = 0; k < 3 * n; ++k) f[k] = 0.1 + 0.01 * k;
      f[kbad]     = kbad % 2 ? INFINITY : NAN;
      fixed[kbad] = fix;
      for (int k = 0; k < 3 * n; ++k)
        if (k != kbad) rmax = std::max(rmax, std::fabs(f[k]));
      AdrLaneMasks(n, fixed.data(), active.data(), fm.data(), am.data());
      AdrLaneSums<2> S;
      double         r;
      bool           bad;
      AdrResidualSums(n, f.data(), fp.data(), v.data(), u4.data(), lam.data(), fixed.data(), fm.data(), true, &r, &bad, &S);
      EXPECT_EQ(bad, !fix) << "dof " << kbad;
      EXPECT_EQ(r, rmax) << "dof " << kbad;
    }
  }
}

// The vector passes on every block shape (n = 1 .. 21: full blocks, partial blocks, one point),
// with fixed dofs and inactive points, against per-point scalar formulas: the free-specimen step
// (v, the sums of v and r x v over the active points), the rigid move (v -= t + om x r on active
// points, u += v), and the constrained step (u += v). Nothing past the n points and no h entry
// (u4[4 i + 3]) may change. Tolerances: the kernels evaluate the same expressions, which may differ
// from these by an FMA contraction (1 ulp of a term, < 1e-15 relative for |values| <= 10); the sums
// of at most 63 terms are compared at 1e-14 relative to the sum of magnitudes.
TEST(AdrRules, VectorPassesOnEveryBlockShape)
{
  for (int n = 1; n <= 21; ++n) {
    const int            pad = 9; // sentinels after the last point
    std::vector<double>  f(3 * n + pad), lam(n + pad, 1.0), X(3 * n + pad), v(3 * n + pad), u4(4 * n + pad);
    std::vector<uint8_t> fixed(3 * n, 0), active(n, 1), fm(3 * (n / kAdrLanes + 1)), am(n / kAdrLanes + 1);
    for (int i = 0; i < n; ++i) {
      lam[i]    = 1.5 + 0.37 * std::sin(3.0 * i);
      active[i] = (i % 5 != 2);
      for (int a = 0; a < 3; ++a) {
        const int k = 3 * i + a;
        f[k] = std::sin(0.7 * k + 0.3), X[k] = 2.0 + std::cos(1.3 * k), v[k] = 0.1 * std::cos(0.9 * k);
        fixed[k]      = (k % 7 == 4);
        u4[4 * i + a] = 0.2 * std::sin(1.1 * k);
      }
      u4[4 * i + 3] = 0.05 * i; // the hygral entry h: never written by the passes
    }
    for (int q = 0; q < pad; ++q) f[3 * n + q] = X[3 * n + q] = v[3 * n + q] = u4[4 * n + q] = 1e300, lam[n + q] = 0;
    AdrLaneMasks(n, fixed.data(), active.data(), fm.data(), am.data());
    const double xbar[3] = {1.9, 2.1, 2.05}, a = 0.6, b = 0.8;
    // The rigid sums sum w, sum r x w of an active point's step w (r = x - xbar), and their check
    // against the lane sums S (1e-14 of the sum of magnitudes: a few roundings per term).
    auto add_moments = [](const double *w, const double *r, double *want, double *mag) {
      const double t[6] = {w[0], w[1], w[2], r[1] * w[2] - r[2] * w[1], r[2] * w[0] - r[0] * w[2], r[0] * w[1] - r[1] * w[0]};
      for (int q = 0; q < 6; ++q) want[q] += t[q], mag[q] += std::fabs(t[q]);
    };
    auto check_moments = [n](const AdrLaneSums<6> &S, const double *want, const double *mag, bool first) {
      for (int q = 0; q < 6; ++q) {
        double h, l;
        S.Total(q, &h, &l);
        EXPECT_NEAR(h, want[q], 1e-14 * (mag[q] + 1e-300)) << "n " << n << " sum " << q << " first " << first;
      }
    };
    // The rigid velocity tt + oo x r at point i (0 at inactive points).
    auto rig = [&](const double *tt, const double *oo, int i, double *c) {
      const double r[3] = {X[3 * i] - xbar[0], X[3 * i + 1] - xbar[1], X[3 * i + 2] - xbar[2]};
      c[0] = active[i] ? tt[0] + oo[1] * r[2] - oo[2] * r[1] : 0.0, c[1] = active[i] ? tt[1] + oo[2] * r[0] - oo[0] * r[2] : 0.0, c[2] = active[i] ? tt[2] + oo[0] * r[1] - oo[1] * r[0] : 0.0;
    };
    // Free specimen: the step and its rigid sums.
    std::vector<double> v1 = v, u1 = u4;
    AdrLaneSums<6>      S6;
    AdrVelocityStep(n, false, a, b, f.data(), lam.data(), fixed.data(), active.data(), fm.data(), am.data(), X.data(), xbar, true, v1.data(), u1.data(), &S6);
    double want[6] = {0}, mag[6] = {0};
    for (int i = 0; i < n; ++i) {
      double w[3], r[3];
      for (int q = 0; q < 3; ++q) {
        const int k = 3 * i + q;
        w[q]        = fixed[k] ? 0.0 : a * v[k] + b * f[k] / lam[i];
        r[q]        = X[k] - xbar[q];
        EXPECT_NEAR(v1[k], w[q], 1e-15) << "n " << n << " dof " << k;
        EXPECT_EQ(u1[4 * i + q], u4[4 * i + q]) << "n " << n << " dof " << k; // a free specimen moves u in the rigid pass
      }
      EXPECT_EQ(u1[4 * i + 3], u4[4 * i + 3]);
      if (active[i]) add_moments(w, r, want, mag);
    }
    check_moments(S6, want, mag, false);
    // The rigid move on that v.
    const double        t[3] = {0.01, -0.02, 0.03}, om[3] = {-0.004, 0.006, 0.005};
    std::vector<double> v2 = v1, u2 = u1;
    AdrRigidMove(n, t, om, active.data(), am.data(), X.data(), xbar, v2.data(), u2.data());
    for (int i = 0; i < n; ++i) {
      double c[3];
      rig(t, om, i, c);
      for (int q = 0; q < 3; ++q) {
        const int    k = 3 * i + q;
        const double w = v1[k] - c[q];
        EXPECT_NEAR(v2[k], w, 1e-15) << "n " << n << " dof " << k;
        EXPECT_NEAR(u2[4 * i + q], u1[4 * i + q] + w, 1e-15) << "n " << n << " dof " << k;
      }
      EXPECT_EQ(u2[4 * i + 3], u4[4 * i + 3]);
    }
    // The free-specimen step with the rigid velocity removed one step late (AdrVelocityStepLag:
    // Rv = tv + omv x r from v first, Ru = t + om x r from the new step), and the first step; then
    // AdrRemoveRigid.
    const double tv[3] = {-0.003, 0.002, 0.004}, omv[3] = {0.001, -0.002, 0.0015};
    for (const bool first : {false, true}) {
      std::vector<double> v5 = v, u5 = u4;
      AdrLaneSums<6>      S5;
      AdrVelocityStepLag(n, first, a, b, f.data(), lam.data(), fixed.data(), active.data(), fm.data(), am.data(), X.data(), xbar, tv, omv, t, om, v5.data(), u5.data(), &S5);
      double want5[6] = {0}, mag5[6] = {0};
      for (int i = 0; i < n; ++i) {
        const double r[3] = {X[3 * i] - xbar[0], X[3 * i + 1] - xbar[1], X[3 * i + 2] - xbar[2]};
        double       Rv[3], Ru[3], w[3];
        rig(tv, omv, i, Rv), rig(t, om, i, Ru);
        for (int q = 0; q < 3; ++q) {
          const int k = 3 * i + q;
          w[q]        = fixed[k] ? 0.0 : first ? f[k] / (2 * lam[i]) : a * (v[k] - Rv[q]) + b * f[k] / lam[i];
          EXPECT_NEAR(v5[k], w[q] - Ru[q], 1e-15) << "n " << n << " dof " << k << " first " << first;
          EXPECT_NEAR(u5[4 * i + q], u4[4 * i + q] + w[q] - Ru[q], 1e-15) << "n " << n << " dof " << k << " first " << first;
        }
        EXPECT_EQ(u5[4 * i + 3], u4[4 * i + 3]);
        if (active[i]) add_moments(w, r, want5, mag5);
      }
      check_moments(S5, want5, mag5, first);
      std::vector<double> v6 = v5, u6 = u5;
      AdrRemoveRigid(n, t, om, active.data(), X.data(), xbar, v6.data(), u6.data());
      for (int i = 0; i < n; ++i) {
        double Ru[3];
        rig(t, om, i, Ru);
        for (int q = 0; q < 3; ++q) {
          EXPECT_NEAR(v6[3 * i + q], v5[3 * i + q] - Ru[q], 1e-15) << "n " << n;
          EXPECT_NEAR(u6[4 * i + q], u5[4 * i + q] - Ru[q], 1e-15) << "n " << n;
        }
        EXPECT_EQ(u6[4 * i + 3], u4[4 * i + 3]);
      }
      for (int q = 0; q < pad; ++q) {
        ASSERT_EQ(v5[3 * n + q], 1e300) << "n " << n;
        ASSERT_EQ(u5[4 * n + q], 1e300) << "n " << n;
      }
    }
    // A constrained specimen: u += v in the step itself; then the first step v = F/(2 lambda).
    std::vector<double> v3 = v, u3 = u4, v4 = v, u4b = u4;
    AdrVelocityStep(n, false, a, b, f.data(), lam.data(), fixed.data(), active.data(), fm.data(), am.data(), X.data(), xbar, false, v3.data(), u3.data(), &S6);
    AdrVelocityStep(n, true, a, b, f.data(), lam.data(), fixed.data(), active.data(), fm.data(), am.data(), X.data(), xbar, false, v4.data(), u4b.data(), &S6);
    for (int i = 0; i < n; ++i) {
      for (int q = 0; q < 3; ++q) {
        const int k = 3 * i + q;
        EXPECT_NEAR(u3[4 * i + q], u4[4 * i + q] + v1[k], 1e-15) << "n " << n << " dof " << k;
        EXPECT_EQ(v3[k], v1[k]) << "n " << n << " dof " << k;
        EXPECT_NEAR(v4[k], fixed[k] ? 0.0 : f[k] / (2 * lam[i]), 1e-15) << "n " << n << " dof " << k;
      }
      EXPECT_EQ(u3[4 * i + 3], u4[4 * i + 3]);
    }
    // The residual pass on the same arrays: max free |F| and the stiffness sums.
    std::vector<double> fp(3 * n + pad, 1e300);
    double              num = 0, den = 0, rmax = 0, nmag = 0;
    for (int k = 0; k < 3 * n; ++k) {
      fp[k] = std::cos(0.4 * k);
      if (fixed[k]) continue;
      rmax = std::max(rmax, std::fabs(f[k]));
      if (v[k] == 0) continue;
      const double u = u4[4 * (k / 3) + k % 3], K = -(f[k] - fp[k]) / (lam[k / 3] * v[k]);
      num += u * K * u, den += u * u, nmag += std::fabs(u * K * u);
    }
    AdrLaneSums<2> S;
    double         r, h, l;
    bool           bad;
    AdrResidualSums(n, f.data(), fp.data(), v.data(), u4.data(), lam.data(), fixed.data(), fm.data(), true, &r, &bad, &S);
    EXPECT_FALSE(bad) << "n " << n;
    EXPECT_EQ(r, rmax) << "n " << n;
    S.Total(0, &h, &l);
    EXPECT_NEAR(h, num, 1e-14 * nmag) << "n " << n;
    S.Total(1, &h, &l);
    EXPECT_NEAR(h, den, 1e-14 * den) << "n " << n;
    // Pass 1 with the stiffness-damped drive: the same norm and sums (the same code, so the same
    // bits), and drive = f + beta (f - fp) on every dof, fixed ones too, nothing past n.
    {
      const double        beta = 0.1;
      std::vector<double> drive(3 * n + pad, 1e300);
      AdrLaneSums<2>      S2;
      double              r2, h2, l2;
      bool                bad2;
      AdrResidualSumsDrive(n, f.data(), fp.data(), v.data(), u4.data(), lam.data(), fixed.data(), fm.data(), true, beta, drive.data(), &r2, &bad2, &S2);
      EXPECT_EQ(r2, r) << "n " << n;
      EXPECT_EQ(bad2, bad) << "n " << n;
      for (int q = 0; q < 2; ++q) {
        S.Total(q, &h, &l), S2.Total(q, &h2, &l2);
        EXPECT_EQ(h2, h) << "n " << n << " quantity " << q;
        EXPECT_EQ(l2, l) << "n " << n << " quantity " << q;
      }
      for (int k = 0; k < 3 * n; ++k) EXPECT_NEAR(drive[k], f[k] + beta * (f[k] - fp[k]), 1e-15) << "n " << n << " dof " << k;
      for (int q = 0; q < pad; ++q) ASSERT_EQ(drive[3 * n + q], 1e300) << "n " << n;
    }
    for (int q = 0; q < pad; ++q) {
      for (const std::vector<double> *w : {&v1, &v2, &v3, &v4}) ASSERT_EQ((*w)[3 * n + q], 1e300) << "n " << n;
      for (const std::vector<double> *w : {&u1, &u2, &u3, &u4b}) ASSERT_EQ((*w)[4 * n + q], 1e300) << "n " << n;
    }
  }
}

namespace {
// Chain along x: point i at x = i; link m between m and m+1 of stiffness k_link[m] (two springs).
struct Chain {
  int                  n = 13;
  double               P = 1.0, k = 100.0, rtol = 1e-10;
  std::vector<double>  kl, lam, u4, f, fp, v, X;
  std::vector<uint8_t> fixed, active, fm, am;
  Chain()
  {
    kl.assign(n - 1, k);
    lam.assign(n, 0.0), u4.assign(4 * n, 0.0), f.assign(3 * n, 0.0), fp = f, v = f, X.assign(3 * n, 0.0);
    fixed.assign(3 * n, 1), active.assign(n, 1), fm.resize(3 * (n / kAdrLanes + 1)), am.resize(n / kAdrLanes + 1);
    for (int i = 1; i < n; ++i) fixed[3 * i] = 0; // x of points 1..n-1 free
    for (int m = 0; m < n - 1; ++m) lam[m] += 0.25 * 1.1 * 2 * kl[m], lam[m + 1] += 0.25 * 1.1 * 2 * kl[m];
    AdrLaneMasks(n, fixed.data(), active.data(), fm.data(), am.data());
  }
  void Force()
  {
    for (auto &x : f) x = 0;
    for (int m = 0; m < n - 1; ++m) {
      const double t = kl[m] * (u4[4 * (m + 1)] - u4[4 * m]);
      f[3 * m] += t, f[3 * (m + 1)] -= t;
    }
    f[3 * (n - 1)] += P;
  }
  // ADR from the current u (warm start); returns the iterations.
  int Relax()
  {
    const double   xbar[3] = {0, 0, 0};
    AdrLaneSums<6> S6;
    bool           first = true;
    int            below = 0;
    double         c     = 0;
    for (int it = 0; it < 200000; ++it) {
      Force();
      AdrLaneSums<2> S;
      double         r, num, den, lo;
      bool           bad;
      AdrResidualSums(n, f.data(), fp.data(), v.data(), u4.data(), lam.data(), fixed.data(), fm.data(), !first, &r, &bad, &S);
      S.Total(0, &num, &lo);
      S.Total(1, &den, &lo);
      if (!first) c = AdrDamping(num, den);
      below = r <= rtol * P ? below + 1 : 0;
      if (below >= 2) return it;
      AdrVelocityStep(n, first, (2 - c) / (2 + c), 2 / (2 + c), f.data(), lam.data(), fixed.data(), active.data(), fm.data(), am.data(), X.data(), xbar, false, v.data(), u4.data(), &S6);
      fp    = f;
      first = false;
    }
    return -1;
  }
  double Error() const
  {
    double e = 0, u = 0;
    for (int i = 1; i < n; ++i) {
      u += P / kl[i - 1];
      e = std::max(e, std::fabs(u4[4 * i] / u - 1));
    }
    return e;
  }
};
} // namespace

TEST(AdrRules, ChainReachesExactEquilibriumBeforeAndAfterABreak)
{
  Chain     ch;
  const int it1 = ch.Relax();
  ASSERT_GT(it1, 0);
  const double e1 = ch.Error();
  ch.kl[5] *= 0.5; // one of the two springs of link 5 breaks; lambda is kept
  const int    it2 = ch.Relax();
  const double e2  = ch.Error();
  printf("  chain of %d points: %d ADR iterations, max |u/u_exact - 1| %.2e; after the break %d iterations, %.2e\n", ch.n, it1, e1, it2, e2);
  ASSERT_GT(it2, 0);
  EXPECT_LE(e1, 1e3 * ch.rtol);
  EXPECT_LE(e2, 1e3 * ch.rtol);
}

// The stability bound behind -mech_adr_stiffness_damping and -mech_adr_mass bound (docs/model.md §3.6) on the bulk stencil
// (m = 3.015, linear partial volumes; the bond stiffness s = c g beta V/|xi| with c g V = 1, which
// cancels in every ratio): the spectral radius of Lambda^-1 K is the maximum over wave vectors q of
// the largest eigenvalue of K(q) = sum_xi s (1 - cos q.xi) e e^T, divided by lambda = SF/4 sum s.
//  - D = sum s e e^T is isotropic, lambda_max(D) = sum s / 3 (cubic symmetry), so the mass raise
//    (1 + 2 beta) SF/2 lambda_max(D) reaches the spec's lambda exactly at beta = 1/4;
//  - the bound 2 lambda_max(D)/lambda (= 8/(3 SF) = 2.42) holds, and the true radius is 1.86 at
//    SF 1.1 (the number docs/model.md quotes), so an unraised bulk diverges only above beta 0.57;
//  - a mode x^{n+1} - 2 x^n + x^{n-1} = -w2 [(1 + beta) x^n - beta x^{n-1}] is stable (both roots
//    inside the unit circle) just below w2 = 4/(1 + 2 beta) and unstable just above.
TEST(AdrRules, StiffnessDampingBoundOnTheBulkStencil)
{
  GeomOptions g;
  g.dx = 1.0;
  struct Bond {
    Eigen::Vector3d d;  // integer offset
    double          s;  // stiffness beta/|xi|
    Eigen::Matrix3d ee; // e e^T
  };
  std::vector<Bond> bonds;
  double            sum = 0;
  Eigen::Matrix3d   D   = Eigen::Matrix3d::Zero();
  for (const StencilEntry &e : Stencil::Build(g).entries) {
    const Eigen::Vector3d d(e.d[0], e.d[1], e.d[2]);
    const Eigen::Vector3d dir = d / e.length;
    bonds.push_back({d, e.beta / e.length, dir * dir.transpose()});
    sum += bonds.back().s;
    D += bonds.back().s * bonds.back().ee;
  }
  const double lmaxD = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(D).eigenvalues().maxCoeff();
  EXPECT_NEAR(lmaxD, sum / 3, 1e-12 * sum);
  const double sf = 1.1, lambda = 0.25 * sf * sum;
  EXPECT_NEAR((1 + 2 * 0.25) * 0.5 * sf * lmaxD, lambda, 1e-12 * lambda);
  // Largest eigenvalue of K(q) over q in [0, pi]^3 (the symbol is even in each component and
  // symmetric under permutations), on a grid of 33 per axis refined along the axis where it peaks.
  double rho = 0;
  auto   at  = [&](double qx, double qy, double qz) {
    const Eigen::Vector3d q(qx, qy, qz);
    Eigen::Matrix3d       K = Eigen::Matrix3d::Zero();
    for (const Bond &b : bonds) K += b.s * (1 - std::cos(q.dot(b.d))) * b.ee;
    rho = std::max(rho, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(K).eigenvalues().maxCoeff() / lambda);
  };
  const int N = 32;
  for (int a = 0; a <= N; ++a)
    for (int b = 0; b <= a; ++b)
      for (int c = 0; c <= b; ++c) at(M_PI * a / N, M_PI * b / N, M_PI * c / N);
  for (int a = 0; a <= 400; ++a) at(M_PI * a / 400, 0, 0);
  printf("  bulk stencil: rho(Lambda^-1 K) = %.4f at SF %.1f, bound 2 lambda_max(D)/lambda = %.4f\n", rho, sf, 2 * lmaxD / lambda);
  EXPECT_LE(rho, 2 * lmaxD / lambda);
  EXPECT_NEAR(rho, 1.86, 0.01); // independent: the symbol evaluated in numpy gave 1.8616; 0.01 = the quoted digits
  // -mech_adr_mass bound at beta 0: lambda = SF/2 lambda_max(D) = 2/3 of the spec's in the bulk, so
  // the radius is 3/2 of the spec's (2.79), inside the bound 4/SF = 3.64 and the stability limit 4.
  const double lambda_bound = 0.5 * sf * lmaxD;
  EXPECT_NEAR(lambda_bound / lambda, 2.0 / 3.0, 1e-12); // exact in exact arithmetic (lambda_max(D) = sum/3); 1e-12: the round-off of the stencil sums
  const double rho_bound = rho * lambda / lambda_bound;
  printf("  bulk stencil, -mech_adr_mass bound: rho(Lambda^-1 K) = %.4f, bound 4/SF = %.4f\n", rho_bound, 4 / sf);
  EXPECT_LE(rho_bound, 4 / sf);
  EXPECT_NEAR(rho_bound, 1.5 * 1.8616, 0.015); // 3/2 of the numpy value; 0.015 = 3/2 of the tolerance above
  for (double beta : {0.1, 0.25, 0.57, 1.0}) {
    const double w2c = 4 / (1 + 2 * beta);
    for (double w2 : {0.999 * w2c, 1.001 * w2c}) {
      // Roots of z^2 - (2 - w2 (1 + beta)) z + (1 - w2 beta) = 0.
      const double               p = 2 - w2 * (1 + beta), q = 1 - w2 * beta;
      const std::complex<double> d = std::sqrt(std::complex<double>(p * p - 4 * q, 0));
      const double               r = std::max(std::abs((p + d) / 2.0), std::abs((p - d) / 2.0));
      if (w2 < w2c) EXPECT_LT(r, 1.0) << "beta " << beta;
      else EXPECT_GT(r, 1.0) << "beta " << beta;
    }
  }
}
