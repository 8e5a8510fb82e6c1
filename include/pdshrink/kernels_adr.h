#pragma once
/// Kernels of adaptive dynamic relaxation (Kilic & Madenci 2010; pure math over raw arrays: no
/// PETSc, no MPI): the fictitious mass, the damping, and the ADR's vector passes over the
/// owned points, 8 points per block with double-double lane sums (ddsum.h), so the global sums and
/// hence the iteration are the same bits for any partition.
#include <cmath>
#include <cstdint>
#ifdef __AVX512F__
#include <immintrin.h>
#endif

#include "pdshrink/ddsum.h"

namespace pdshrink {

/// ADR fictitious mass contribution of one bond (Kilic & Madenci 2010 with the docs/model.md §3.6
/// Gershgorin bound): lambda_i = 1/4 SF sum_j c g beta V / |xi|, psi not applied.
inline double FictitiousMassTerm(double c, double g, double volume, double beta, double length) { return c * g * beta * volume / length; }
/// ADR damping (Kilic & Madenci 2010): c = 2 sqrt(num/den), num = sum u K u, den = sum u^2;
/// c = 0 when the Rayleigh quotient is not positive, 1.9 when c > 2.
inline double AdrDamping(double num, double den)
{
  if (!(den > 0) || !(num > 0)) return 0.0;
  const double c = 2.0 * std::sqrt(num / den);
  return c > 2.0 ? 1.9 : c;
}
/// Lanes of the ADR's vector passes: point i goes to lane i mod kAdrLanes of every accumulator.
constexpr int kAdrLanes = 8;

/// Double-double accumulators of the ADR passes: nq quantities of kAdrLanes lanes each.
template <int NQ> struct AdrLaneSums {
  alignas(64) double hi[NQ][kAdrLanes] = {};
  alignas(64) double lo[NQ][kAdrLanes] = {};
  alignas(64) double t[NQ][kAdrLanes]  = {}; // this block's terms
  void Add()
  {
    for (int q = 0; q < NQ; ++q) DDAddLanes<kAdrLanes>(hi[q], lo[q], t[q]);
  }
  /// Combine the lanes of quantity q into one double-double (hi, lo).
  void Total(int q, double *h, double *l) const
  {
    *h = 0, *l = 0;
    for (int a = 0; a < kAdrLanes; ++a) DDCombine(h, l, hi[q][a], lo[q][a]);
  }
};

/// The portable passes' loop: point(i, l) for every point, point i in lane l of its 8-point block,
/// the block's terms added to S after each block when sums (the last, partial block's unused lanes
/// zero).
template <class Point, int NQ> inline void AdrPointBlocks(int32_t n, Point &&point, bool sums, AdrLaneSums<NQ> *S)
{
  const int32_t nb = n / kAdrLanes * kAdrLanes;
  for (int32_t i0 = 0; i0 < nb; i0 += kAdrLanes) {
    for (int l = 0; l < kAdrLanes; ++l) point(i0 + l, l);
    if (sums) S->Add();
  }
  for (int q = 0; q < NQ; ++q)
    for (int l = 0; l < kAdrLanes; ++l) S->t[q][l] = 0.0;
  for (int32_t i = nb; i < n; ++i) point(i, i - nb);
  if (sums) S->Add();
}

/// Lane masks of the ADR's 8-point blocks (24 dofs, 3 registers of 8 in dof order): bit l of
/// fm[3 b + R] is set when dof 24 b + 8 R + l (point (8 R + l)/3 of the block, component (8 R + l)
/// mod 3) exists and is free, bit l of am[b] when point 8 b + l is active (rigid-body sums); nb =
/// ceil(n/8) blocks.
inline void AdrLaneMasks(int32_t n, const uint8_t *__restrict fixed, const uint8_t *__restrict active, uint8_t *__restrict fm, uint8_t *__restrict am)
{
  for (int32_t b = 0; 8 * b < n; ++b) {
    unsigned f3[3] = {0, 0, 0}, a = 0;
    for (int l = 0; l < kAdrLanes && 8 * b + l < n; ++l) a |= (unsigned)(active[8 * b + l] != 0) << l;
    for (int d = 0; d < 3 * kAdrLanes && 24 * (int64_t)b + d < 3 * (int64_t)n; ++d) f3[d / 8] |= (unsigned)(fixed[24 * (int64_t)b + d] == 0) << (d % 8);
    fm[3 * b] = (uint8_t)f3[0], fm[3 * b + 1] = (uint8_t)f3[1], fm[3 * b + 2] = (uint8_t)f3[2], am[b] = (uint8_t)a;
  }
}

#ifdef __AVX512F__
/// In-register layouts of one 8-point block for the AVX-512 passes, all from contiguous loads:
/// "dof" registers D_R (R = 0..2) hold dofs 8 R .. 8 R + 7 of the block as stored (x y z x y z ..),
/// "planar" registers P_q hold component q of the 8 points, and u4 registers U_r (r = 0..3) hold
/// points 2 r, 2 r + 1 as stored (x y z h x y z h). The permutes only move values.
namespace adr_simd {
inline __mmask8 Lanes(int64_t cnt) { return cnt >= 8 ? (__mmask8)0xFF : cnt <= 0 ? (__mmask8)0 : (__mmask8)((1u << cnt) - 1); }
/// Store x to p on the lanes of m: an unmasked store when m is full (AVX-512 masked stores are slow
/// on some CPUs: 2.2x the time of pass 3 on the AMD EPYC of results/bench_adr_passes).
inline void StoreLanes(double *p, __mmask8 m, __m512d x)
{
  if (m == 0xFF) _mm512_storeu_pd(p, x);
  else _mm512_mask_storeu_pd(p, m, x);
}
/// u4[0..8) += the x y z lanes of d (h lanes kept), on the lanes of live (a u4 register's worth).
inline void AddU4(double *p, __mmask8 live, __m512d d)
{
  if (live == 0xFF) {
    const __m512d u = _mm512_loadu_pd(p);
    _mm512_storeu_pd(p, _mm512_mask_add_pd(u, (__mmask8)0x77, u, d));
  } else {
    const __mmask8 m = (__mmask8)(live & 0x77);
    _mm512_mask_storeu_pd(p, m, _mm512_add_pd(_mm512_maskz_loadu_pd(m, p), d));
  }
}
/// lambda of the point of each dof of D_R: lam (8 points) permuted.
inline __m512d PointToDof(const __m512d lam, int R)
{
  static const int64_t idx[3][8] = {{0, 0, 0, 1, 1, 1, 2, 2}, {2, 3, 3, 3, 4, 4, 4, 5}, {5, 5, 6, 6, 6, 7, 7, 7}};
  return _mm512_permutex2var_pd(lam, _mm512_loadu_si512(idx[R]), lam);
}
/// The u4 values of the dofs of D_R, from U_R and U_{R+1}.
inline __m512d U4ToDof(const __m512d *U, int R)
{
  static const int64_t idx[3][8] = {{0, 1, 2, 4, 5, 6, 8, 9}, {2, 4, 5, 6, 8, 9, 10, 12}, {5, 6, 8, 9, 10, 12, 13, 14}};
  return _mm512_permutex2var_pd(U[R], _mm512_loadu_si512(idx[R]), U[R + 1]);
}
/// D_0..2 as the x y z lanes of U_r (the h lanes 3 and 7 are 0).
inline __m512d DofToU4(const __m512d *D, int r)
{
  static const int64_t idx[4][8] = {{0, 1, 2, 0, 3, 4, 5, 0}, {6, 7, 8, 0, 9, 10, 11, 0}, {4, 5, 6, 0, 7, 8, 9, 0}, {2, 3, 4, 0, 5, 6, 7, 0}};
  static const int     lo[4]     = {0, 0, 1, 2};
  return _mm512_maskz_permutex2var_pd((__mmask8)0x77, D[lo[r]], _mm512_loadu_si512(idx[r]), D[lo[r] + (r < 3 ? 1 : 0)]);
}
/// Three registers T_j from three S_k, each by two permutes: lanes from (S_0, S_1) by i1[j], then the
/// lanes of m2[j] from S_2 by i2[j] (indices 8..15).
inline void Shuffle3(const __m512d *S, __m512d *T, const int64_t (*i1)[8], const int64_t (*i2)[8], const __mmask8 *m2)
{
  for (int j = 0; j < 3; ++j) {
    const __m512d t = _mm512_permutex2var_pd(S[0], _mm512_loadu_si512(i1[j]), S[1]);
    T[j]            = _mm512_mask_permutex2var_pd(t, m2[j], _mm512_loadu_si512(i2[j]), S[2]);
  }
}
/// Planar P_0..2 from dof D_0..2.
inline void DofToPlanar(const __m512d *D, __m512d *P)
{
  static const int64_t  i1[3][8] = {{0, 3, 6, 9, 12, 15, 0, 0}, {1, 4, 7, 10, 13, 0, 0, 0}, {2, 5, 8, 11, 14, 0, 0, 0}};
  static const int64_t  i2[3][8] = {{0, 0, 0, 0, 0, 0, 10, 13}, {0, 0, 0, 0, 0, 8, 11, 14}, {0, 0, 0, 0, 0, 9, 12, 15}};
  static const __mmask8 m2[3]    = {0xC0, 0xE0, 0xE0};
  Shuffle3(D, P, i1, i2, m2);
}
/// Dof D_0..2 from planar P_0..2.
inline void PlanarToDof(const __m512d *P, __m512d *D)
{
  static const int64_t  i1[3][8] = {{0, 8, 0, 1, 9, 0, 2, 10}, {0, 3, 11, 0, 4, 12, 0, 5}, {13, 0, 6, 14, 0, 7, 15, 0}};
  static const int64_t  i2[3][8] = {{0, 0, 8, 0, 0, 9, 0, 0}, {10, 0, 0, 11, 0, 0, 12, 0}, {0, 13, 0, 0, 14, 0, 0, 15}};
  static const __mmask8 m2[3]    = {0x24, 0x49, 0x92};
  Shuffle3(P, D, i1, i2, m2);
}
/// The rigid sums of a block on the active lanes on (planar x = r, w = v): quantities 0-2 sum w,
/// 3-5 sum r x w, double-double in (hs, ls).
inline void AddRigidSums(__m512d *hs, __m512d *ls, __mmask8 on, const __m512d *x, const __m512d *w)
{
  for (int q = 0; q < 3; ++q) DDAdd8(&hs[q], &ls[q], _mm512_maskz_mov_pd(on, w[q]));
  DDAdd8(&hs[3], &ls[3], _mm512_maskz_sub_pd(on, _mm512_mul_pd(x[1], w[2]), _mm512_mul_pd(x[2], w[1])));
  DDAdd8(&hs[4], &ls[4], _mm512_maskz_sub_pd(on, _mm512_mul_pd(x[2], w[0]), _mm512_mul_pd(x[0], w[2])));
  DDAdd8(&hs[5], &ls[5], _mm512_maskz_sub_pd(on, _mm512_mul_pd(x[0], w[1]), _mm512_mul_pd(x[1], w[0])));
}
} // namespace adr_simd
#endif

/// ADR pass 1 over owned points [0, n), 8 points per block (a loop GCC vectorises): the max norm r
/// of the free force components (bad when one is not finite) and, when sums, the double-double sums
/// of u K u (quantity 0) and u u (1) over the free dofs with v != 0, K = -(F - F_prev)/(lambda v)
/// (Kilic & Madenci 2010). Each term is the same IEEE expression as a per-dof loop's, and a
/// double-double total does not depend on the lane a term came in, so the sums are those of any
/// other order or partition.
template <bool kDrive>
inline void AdrResidualSumsT(int32_t n, const double *__restrict f, const double *__restrict fp, const double *__restrict v, const double *__restrict u4, const double *__restrict lambda,
                             const uint8_t *__restrict fixed, const uint8_t *__restrict fmask, bool sums, double beta, double *__restrict drive, double *r_out, bool *bad_out, AdrLaneSums<2> *S)
{
  alignas(64) double r8[kAdrLanes] = {}, bad8[kAdrLanes] = {};
  auto               term = [&](int32_t i, int a, int l) __attribute__((always_inline))
  {
    const int32_t k  = 3 * i + a;
    const bool    fr = !fixed[k];
    const double  fa = std::fabs(f[k]);
    bad8[l]          = (fr && !(fa < INFINITY)) ? 1.0 : bad8[l];
    r8[l]            = (fr && fa < INFINITY && fa > r8[l]) ? fa : r8[l];
    const double vk = v[k], u = u4[4 * i + a];
    const double Kk = -(f[k] - fp[k]) / (lambda[i] * vk);
    const bool   ok = sums && fr && vk != 0;
    S->t[0][l]      = ok ? u * Kk * u : 0.0;
    S->t[1][l]      = ok ? u * u : 0.0;
    if (kDrive) drive[k] = f[k] + beta * (f[k] - fp[k]);
  };
#ifdef __AVX512F__
  // The same terms, 8 points (24 dofs) at a time from contiguous loads (adr_simd); the last block
  // is masked, so every dof goes through the same arithmetic on any partition.
  using namespace adr_simd;
  (void)term, (void)fixed;
  const __m512d zero = _mm512_setzero_pd(), inf = _mm512_set1_pd(INFINITY), vbeta = _mm512_set1_pd(beta);
  __m512d       rv = zero, hK = zero, lK = zero, hU = zero, lU = zero;
  __mmask8      badm = 0;
  for (int32_t i0 = 0; i0 < n; i0 += kAdrLanes) {
    const int64_t L = n - i0 < kAdrLanes ? n - i0 : kAdrLanes, d0 = 3 * (int64_t)i0;
    const __m512d lam = _mm512_maskz_loadu_pd(Lanes(L), lambda + i0);
    __m512d       U[4];
    for (int r = 0; r < 4; ++r) U[r] = _mm512_maskz_loadu_pd(Lanes(4 * L - 8 * r), u4 + 4 * (int64_t)i0 + 8 * r);
    for (int R = 0; R < 3; ++R) {
      const __mmask8 live = Lanes(3 * L - 8 * R), fr = fmask[3 * (i0 / kAdrLanes) + R];
      const __m512d  fk = _mm512_maskz_loadu_pd(live, f + d0 + 8 * R), fpk = _mm512_maskz_loadu_pd(live, fp + d0 + 8 * R);
      const __m512d  vk = _mm512_maskz_loadu_pd(live, v + d0 + 8 * R), u = U4ToDof(U, R);
      if (kDrive) StoreLanes(drive + d0 + 8 * R, live, _mm512_fmadd_pd(vbeta, _mm512_sub_pd(fk, fpk), fk)); // f + beta (f - fp), as the scalar form contracts
      const __m512d  fa  = _mm512_abs_pd(fk);
      const __mmask8 fin = _mm512_mask_cmp_pd_mask(fr, fa, inf, _CMP_LT_OQ);
      badm               = (__mmask8)(badm | (fr & ~fin));
      rv                 = _mm512_mask_max_pd(rv, fin, rv, fa);
      const __mmask8 ok  = sums ? _mm512_mask_cmp_pd_mask(fr, vk, zero, _CMP_NEQ_UQ) : (__mmask8)0;
      const __m512d  Kk  = _mm512_maskz_div_pd(ok, _mm512_sub_pd(fpk, fk), _mm512_mul_pd(PointToDof(lam, R), vk));
      DDAdd8(&hK, &lK, _mm512_maskz_mul_pd(ok, _mm512_mul_pd(u, Kk), u));
      DDAdd8(&hU, &lU, _mm512_maskz_mul_pd(ok, u, u));
    }
  }
  _mm512_store_pd(S->hi[0], hK), _mm512_store_pd(S->lo[0], lK), _mm512_store_pd(S->hi[1], hU), _mm512_store_pd(S->lo[1], lU);
  _mm512_store_pd(r8, rv);
  if (badm) bad8[0] = 1.0;
#else
  (void)fmask;
  const int32_t nb = n / kAdrLanes * kAdrLanes;
  for (int32_t i0 = 0; i0 < nb; i0 += kAdrLanes)
    for (int a = 0; a < 3; ++a) {
      for (int l = 0; l < kAdrLanes; ++l) term(i0 + l, a, l);
      S->Add();
    }
  for (int a = 0; a < 3; ++a) {
    for (int l = 0; l < kAdrLanes; ++l) S->t[0][l] = S->t[1][l] = 0.0;
    for (int32_t i = nb; i < n; ++i) term(i, a, i - nb);
    S->Add();
  }
#endif
  double r   = 0;
  bool   bad = false;
  for (int l = 0; l < kAdrLanes; ++l) r = r8[l] > r ? r8[l] : r, bad = bad || bad8[l] != 0;
  *r_out = r, *bad_out = bad;
}
inline void AdrResidualSums(int32_t n, const double *f, const double *fp, const double *v, const double *u4, const double *lambda, const uint8_t *fixed, const uint8_t *fmask, bool sums, double *r_out,
                            bool *bad_out, AdrLaneSums<2> *S)
{
  AdrResidualSumsT<false>(n, f, fp, v, u4, lambda, fixed, fmask, sums, 0.0, nullptr, r_out, bad_out, S);
}
/// Pass 1 as AdrResidualSums, and in the same pass drive[k] = f[k] + beta (f[k] - fp[k]) on every
/// dof: the force of the stiffness-damped step (-mech_adr_stiffness_damping), one read of f and fp
/// less than a loop of its own after the sums.
inline void AdrResidualSumsDrive(int32_t n, const double *f, const double *fp, const double *v, const double *u4, const double *lambda, const uint8_t *fixed, const uint8_t *fmask, bool sums, double beta,
                                 double *drive, double *r_out, bool *bad_out, AdrLaneSums<2> *S)
{
  AdrResidualSumsT<true>(n, f, fp, v, u4, lambda, fixed, fmask, sums, beta, drive, r_out, bad_out, S);
}

/// ADR pass 2: v^{n+1/2} = a v^{n-1/2} + b F/lambda (first: F/(2 lambda)) on free dofs, 0 on
/// fixed ones. rigid: the sums of v (quantities 0-2) and of r x v (3-5, r = x - xbar) over the
/// active points; otherwise u += v here.
inline void AdrVelocityStep(int32_t n, bool first, double a, double b, const double *__restrict f, const double *__restrict lambda, const uint8_t *__restrict fixed, const uint8_t *__restrict active,
                            const uint8_t *__restrict fmask, const uint8_t *__restrict amask, const double *__restrict X, const double xbar[3], bool rigid, double *__restrict v, double *__restrict u4,
                            AdrLaneSums<6> *S)
{
  const double cx = xbar[0], cy = xbar[1], cz = xbar[2];
  auto         point = [&](int32_t i, int l) __attribute__((always_inline))
  {
    double w[3];
    for (int q = 0; q < 3; ++q) {
      const int32_t k = 3 * i + q;
      w[q]            = fixed[k] ? 0.0 : first ? f[k] / (2 * lambda[i]) : a * v[k] + b * f[k] / lambda[i];
      v[k]            = w[q];
    }
    if (rigid) {
      const bool   on = active[i];
      const double x0 = X[3 * i] - cx, x1 = X[3 * i + 1] - cy, x2 = X[3 * i + 2] - cz;
      S->t[0][l] = on ? w[0] : 0.0, S->t[1][l] = on ? w[1] : 0.0, S->t[2][l] = on ? w[2] : 0.0;
      S->t[3][l] = on ? x1 * w[2] - x2 * w[1] : 0.0, S->t[4][l] = on ? x2 * w[0] - x0 * w[2] : 0.0, S->t[5][l] = on ? x0 * w[1] - x1 * w[0] : 0.0;
    } else
      for (int q = 0; q < 3; ++q) u4[4 * i + q] += w[q];
  };
#ifdef __AVX512F__
  // The same arithmetic, 8 points (24 dofs) at a time from contiguous loads (adr_simd); the last
  // block masked (as in AdrResidualSums).
  using namespace adr_simd;
  (void)point, (void)fixed, (void)active;
  const __m512d va = _mm512_set1_pd(a), vb = _mm512_set1_pd(b), two = _mm512_set1_pd(2.0), zero = _mm512_setzero_pd();
  const __m512d c3[3] = {_mm512_set1_pd(cx), _mm512_set1_pd(cy), _mm512_set1_pd(cz)};
  __m512d       hs[6], ls[6];
  for (int q = 0; q < 6; ++q) hs[q] = ls[q] = zero;
  for (int32_t i0 = 0; i0 < n; i0 += kAdrLanes) {
    const int64_t L = n - i0 < kAdrLanes ? n - i0 : kAdrLanes, d0 = 3 * (int64_t)i0;
    const __m512d lam = _mm512_mask_loadu_pd(_mm512_set1_pd(1.0), Lanes(L), lambda + i0);
    __m512d       W[3];
    for (int R = 0; R < 3; ++R) {
      const __mmask8 live = Lanes(3 * L - 8 * R), fm = fmask[3 * (i0 / kAdrLanes) + R];
      const __m512d  fk = _mm512_maskz_loadu_pd(live, f + d0 + 8 * R), lk = PointToDof(lam, R);
      const __m512d  nv = first ? _mm512_div_pd(fk, _mm512_mul_pd(two, lk)) : _mm512_add_pd(_mm512_mul_pd(va, _mm512_maskz_loadu_pd(live, v + d0 + 8 * R)), _mm512_div_pd(_mm512_mul_pd(vb, fk), lk));
      W[R] = _mm512_maskz_mov_pd(fm, nv);
      StoreLanes(v + d0 + 8 * R, live, W[R]);
    }
    if (rigid) {
      __m512d Xd[3], x[3], w[3];
      for (int R = 0; R < 3; ++R) Xd[R] = _mm512_maskz_loadu_pd(Lanes(3 * L - 8 * R), X + d0 + 8 * R);
      DofToPlanar(Xd, x), DofToPlanar(W, w);
      for (int q = 0; q < 3; ++q) x[q] = _mm512_sub_pd(x[q], c3[q]);
      const __mmask8 on = amask[i0 / kAdrLanes];
      AddRigidSums(hs, ls, on, x, w);
    } else
      for (int r = 0; r < 4; ++r) AddU4(u4 + 4 * (int64_t)i0 + 8 * r, Lanes(4 * L - 8 * r), DofToU4(W, r));
  }
  for (int q = 0; q < 6; ++q) _mm512_store_pd(S->hi[q], hs[q]), _mm512_store_pd(S->lo[q], ls[q]);
#else
  (void)fmask, (void)amask;
  AdrPointBlocks(n, point, rigid, S);
#endif
}

/// The former ADR pass 3 of a free specimen (AdrSolver now uses AdrVelocityStepLag; this stays for
/// tools/bench_adr_passes' before-and-after): remove the rigid velocity t + om x r from the active points'
/// v, then u += v on every owned point.
inline void AdrRigidMove(int32_t n, const double t[3], const double om[3], const uint8_t *__restrict active, const uint8_t *__restrict amask, const double *__restrict X, const double xbar[3],
                         double *__restrict v, double *__restrict u4)
{
  const double cx = xbar[0], cy = xbar[1], cz = xbar[2];
#ifdef __AVX512F__
  // The same arithmetic, 8 points at a time in planar registers from contiguous loads (adr_simd).
  using namespace adr_simd;
  (void)active;
  const __m512d c3[3] = {_mm512_set1_pd(cx), _mm512_set1_pd(cy), _mm512_set1_pd(cz)};
  const __m512d T[3] = {_mm512_set1_pd(t[0]), _mm512_set1_pd(t[1]), _mm512_set1_pd(t[2])}, O[3] = {_mm512_set1_pd(om[0]), _mm512_set1_pd(om[1]), _mm512_set1_pd(om[2])};
  for (int32_t i0 = 0; i0 < n; i0 += kAdrLanes) {
    const int64_t L = n - i0 < kAdrLanes ? n - i0 : kAdrLanes, d0 = 3 * (int64_t)i0;
    const __mmask8 on = amask[i0 / kAdrLanes];
    __m512d        Vd[3], Xd[3], vq[3], x[3], w[3];
    for (int R = 0; R < 3; ++R) {
      const __mmask8 live = Lanes(3 * L - 8 * R);
      Vd[R] = _mm512_maskz_loadu_pd(live, v + d0 + 8 * R), Xd[R] = _mm512_maskz_loadu_pd(live, X + d0 + 8 * R);
    }
    DofToPlanar(Vd, vq), DofToPlanar(Xd, x);
    for (int q = 0; q < 3; ++q) x[q] = _mm512_sub_pd(x[q], c3[q]);
    w[0] = _mm512_mask_sub_pd(vq[0], on, vq[0], _mm512_sub_pd(_mm512_add_pd(T[0], _mm512_mul_pd(O[1], x[2])), _mm512_mul_pd(O[2], x[1])));
    w[1] = _mm512_mask_sub_pd(vq[1], on, vq[1], _mm512_sub_pd(_mm512_add_pd(T[1], _mm512_mul_pd(O[2], x[0])), _mm512_mul_pd(O[0], x[2])));
    w[2] = _mm512_mask_sub_pd(vq[2], on, vq[2], _mm512_sub_pd(_mm512_add_pd(T[2], _mm512_mul_pd(O[0], x[1])), _mm512_mul_pd(O[1], x[0])));
    PlanarToDof(w, Vd);
    for (int R = 0; R < 3; ++R) StoreLanes(v + d0 + 8 * R, Lanes(3 * L - 8 * R), Vd[R]);
    for (int r = 0; r < 4; ++r) AddU4(u4 + 4 * (int64_t)i0 + 8 * r, Lanes(4 * L - 8 * r), DofToU4(Vd, r));
  }
#else
  (void)amask;
  for (int32_t i = 0; i < n; ++i) {
    const bool   on = active[i];
    const double x0 = X[3 * i] - cx, x1 = X[3 * i + 1] - cy, x2 = X[3 * i + 2] - cz;
    double      *vi = &v[3 * i], *ui = &u4[4 * i];
    const double w0 = on ? vi[0] - (t[0] + om[1] * x2 - om[2] * x1) : vi[0];
    const double w1 = on ? vi[1] - (t[1] + om[2] * x0 - om[0] * x2) : vi[1];
    const double w2 = on ? vi[2] - (t[2] + om[0] * x1 - om[1] * x0) : vi[2];
    vi[0] = w0, vi[1] = w1, vi[2] = w2;
    ui[0] += w0, ui[1] += w1, ui[2] += w2;
  }
#endif
}

/// ADR passes 2 and 3 of a free specimen in one, with the rigid part of each step removed one
/// step late. Ru = tu + omu x r (r = x - xbar) is the rigid part of the last step's unprojected
/// velocity, Rv = tv + omv x r what v (the last step's actual increment of u) still holds of it
/// (Ru minus the part removed before), so v - Rv is the last step's projected velocity. On the
/// active points (R = 0 elsewhere), on free dofs
///   w = a (v - Rv) + b F/lambda (first: F/(2 lambda)), 0 on fixed dofs;  v <- w - Ru;  u += w - Ru,
/// and the sums of w (quantities 0-2) and r x w (3-5) over the active points: their rigid part is
/// the next step's Ru. So v stays the increment of u, and u carries one step's rigid velocity,
/// which the bond forces do not see to first order (AdrRemoveRigid removes it at the end). One
/// global reduction per ADR iteration (not two) and one pass over v and u (not two).
inline void AdrVelocityStepLag(int32_t n, bool first, double a, double b, const double *__restrict f, const double *__restrict lambda, const uint8_t *__restrict fixed,
                               const uint8_t *__restrict active, const uint8_t *__restrict fmask, const uint8_t *__restrict amask, const double *__restrict X, const double xbar[3], const double tv[3],
                               const double omv[3], const double tu[3], const double omu[3], double *__restrict v, double *__restrict u4, AdrLaneSums<6> *S)
{
  const double cx = xbar[0], cy = xbar[1], cz = xbar[2];
  auto         point = [&](int32_t i, int l) __attribute__((always_inline))
  {
    const bool   on = active[i];
    const double x0 = X[3 * i] - cx, x1 = X[3 * i + 1] - cy, x2 = X[3 * i + 2] - cz;
    const double Rv[3] = {on ? tv[0] + omv[1] * x2 - omv[2] * x1 : 0.0, on ? tv[1] + omv[2] * x0 - omv[0] * x2 : 0.0, on ? tv[2] + omv[0] * x1 - omv[1] * x0 : 0.0};
    const double Ru[3] = {on ? tu[0] + omu[1] * x2 - omu[2] * x1 : 0.0, on ? tu[1] + omu[2] * x0 - omu[0] * x2 : 0.0, on ? tu[2] + omu[0] * x1 - omu[1] * x0 : 0.0};
    double       w[3];
    for (int q = 0; q < 3; ++q) {
      const int32_t k = 3 * i + q;
      w[q]            = fixed[k] ? 0.0 : first ? f[k] / (2 * lambda[i]) : a * (v[k] - Rv[q]) + b * f[k] / lambda[i];
      const double d  = w[q] - Ru[q];
      v[k]            = d;
      u4[4 * i + q] += d;
    }
    S->t[0][l] = on ? w[0] : 0.0, S->t[1][l] = on ? w[1] : 0.0, S->t[2][l] = on ? w[2] : 0.0;
    S->t[3][l] = on ? x1 * w[2] - x2 * w[1] : 0.0, S->t[4][l] = on ? x2 * w[0] - x0 * w[2] : 0.0, S->t[5][l] = on ? x0 * w[1] - x1 * w[0] : 0.0;
  };
#ifdef __AVX512F__
  // 8 points at a time from contiguous loads (adr_simd); Rv and Ru are formed planar and permuted to dofs.
  using namespace adr_simd;
  (void)point, (void)fixed, (void)active;
  const __m512d va = _mm512_set1_pd(a), vb = _mm512_set1_pd(b), two = _mm512_set1_pd(2.0), zero = _mm512_setzero_pd();
  const __m512d c3[3] = {_mm512_set1_pd(cx), _mm512_set1_pd(cy), _mm512_set1_pd(cz)};
  const __m512d TV[3] = {_mm512_set1_pd(tv[0]), _mm512_set1_pd(tv[1]), _mm512_set1_pd(tv[2])}, OV[3] = {_mm512_set1_pd(omv[0]), _mm512_set1_pd(omv[1]), _mm512_set1_pd(omv[2])};
  const __m512d TU[3] = {_mm512_set1_pd(tu[0]), _mm512_set1_pd(tu[1]), _mm512_set1_pd(tu[2])}, OU[3] = {_mm512_set1_pd(omu[0]), _mm512_set1_pd(omu[1]), _mm512_set1_pd(omu[2])};
  auto          rigid = [&](const __m512d *T, const __m512d *O, const __m512d *x, __mmask8 on, __m512d *Rd) __attribute__((always_inline))
  {
    __m512d Rp[3];
    Rp[0] = _mm512_maskz_sub_pd(on, _mm512_add_pd(T[0], _mm512_mul_pd(O[1], x[2])), _mm512_mul_pd(O[2], x[1]));
    Rp[1] = _mm512_maskz_sub_pd(on, _mm512_add_pd(T[1], _mm512_mul_pd(O[2], x[0])), _mm512_mul_pd(O[0], x[2]));
    Rp[2] = _mm512_maskz_sub_pd(on, _mm512_add_pd(T[2], _mm512_mul_pd(O[0], x[1])), _mm512_mul_pd(O[1], x[0]));
    PlanarToDof(Rp, Rd);
  };
  __m512d hs[6], ls[6];
  for (int q = 0; q < 6; ++q) hs[q] = ls[q] = zero;
  for (int32_t i0 = 0; i0 < n; i0 += kAdrLanes) {
    const int64_t  L = n - i0 < kAdrLanes ? n - i0 : kAdrLanes, d0 = 3 * (int64_t)i0;
    const __mmask8 on  = amask[i0 / kAdrLanes];
    const __m512d  lam = _mm512_mask_loadu_pd(_mm512_set1_pd(1.0), Lanes(L), lambda + i0);
    __m512d        Xd[3], x[3], Rvd[3], Rud[3], W[3], D[3], w[3];
    for (int R = 0; R < 3; ++R) Xd[R] = _mm512_maskz_loadu_pd(Lanes(3 * L - 8 * R), X + d0 + 8 * R);
    DofToPlanar(Xd, x);
    for (int q = 0; q < 3; ++q) x[q] = _mm512_sub_pd(x[q], c3[q]);
    rigid(TV, OV, x, on, Rvd), rigid(TU, OU, x, on, Rud);
    for (int R = 0; R < 3; ++R) {
      const __mmask8 live = Lanes(3 * L - 8 * R), fm = fmask[3 * (i0 / kAdrLanes) + R];
      const __m512d  fk = _mm512_maskz_loadu_pd(live, f + d0 + 8 * R), lk = PointToDof(lam, R);
      const __m512d  nv = first ? _mm512_div_pd(fk, _mm512_mul_pd(two, lk))
                                : _mm512_add_pd(_mm512_mul_pd(va, _mm512_sub_pd(_mm512_maskz_loadu_pd(live, v + d0 + 8 * R), Rvd[R])), _mm512_div_pd(_mm512_mul_pd(vb, fk), lk));
      W[R] = _mm512_maskz_mov_pd(fm, nv);
      D[R] = _mm512_sub_pd(W[R], Rud[R]);
      StoreLanes(v + d0 + 8 * R, live, D[R]);
    }
    for (int r = 0; r < 4; ++r) AddU4(u4 + 4 * (int64_t)i0 + 8 * r, Lanes(4 * L - 8 * r), DofToU4(D, r));
    DofToPlanar(W, w);
    AddRigidSums(hs, ls, on, x, w);
  }
  for (int q = 0; q < 6; ++q) _mm512_store_pd(S->hi[q], hs[q]), _mm512_store_pd(S->lo[q], ls[q]);
#else
  (void)fmask, (void)amask;
  AdrPointBlocks(n, point, true, S);
#endif
}

/// The rigid velocity R = t + om x r that AdrVelocityStepLag left in u and v: removed from both on
/// the active points (the end of a relaxation, or before a Krylov tail solve).
inline void AdrRemoveRigid(int32_t n, const double t[3], const double om[3], const uint8_t *__restrict active, const double *__restrict X, const double xbar[3], double *__restrict v,
                           double *__restrict u4)
{
  for (int32_t i = 0; i < n; ++i) {
    if (!active[i]) continue;
    const double x0 = X[3 * i] - xbar[0], x1 = X[3 * i + 1] - xbar[1], x2 = X[3 * i + 2] - xbar[2];
    const double R[3] = {t[0] + om[1] * x2 - om[2] * x1, t[1] + om[2] * x0 - om[0] * x2, t[2] + om[0] * x1 - om[1] * x0};
    for (int q = 0; q < 3; ++q) v[3 * i + q] -= R[q], u4[4 * i + q] -= R[q];
  }
}

} // namespace pdshrink
