#pragma once
/// Bond kernels of the mechanics: the bond force, the mechanical stretch, the force sweeps and the
/// per-bond quantities of the diagnostics (pure math over raw arrays: no PETSc, no MPI).
/// Units: mm, N, MPa; force densities in N/mm^3.
///
/// Bond force density on i from j (docs/model.md §3.1, paper Eqs 12-16):
///   f_ij = c_ij g_ij psi_ij (s_ij - s*_ij) V_j beta_ij e_ij,   s = (|xi+eta| - |xi|)/|xi|,
///   e = (xi+eta)/|xi+eta|.  With k_b = c g psi V beta (one float per bond, 0 when broken) and
///   y = xi + eta, r = |y|:  f = k (s - s*) y/r = k [1/|xi| - (1 + s*)/r] y,
/// so a bond costs one sqrt and one division. The free stretch is s*_ij = h_i + h_j with the
/// per-point half free stretch h = s*_i/2 (hygral: HalfFreeStretch in materials.h, 0 at aggregates).
///
/// Data layout read by the sweeps (private to the bond operator, bond_operator.h):
///   u4[4 l + {0,1,2,3}] = {u_x, u_y, u_z, h} per local point l (owned, then ghosts);
///   tab[4 s + {0,1,2,3}] = {xi_x, xi_y, xi_z, 1/|xi|} per stencil entry s (the reference bond
///   vector comes from the stencil: a one-byte index per bond replaces 24 bytes of geometry);
///   CSR rows start/partner (int32)/stencil (uint8)/k (float).
/// The sweeps are two-pass per row: a gather loop that GCC vectorises (no reduction inside, so
/// each bond's value is exact IEEE arithmetic independent of vector width, peeling or alignment),
/// then a fixed-order 8-lane sum. The force on a point is therefore bitwise identical for any
/// partition (rows hold the same bonds in stencil order on every rank count). Bond quantities are
/// formed as xi + (u_j - u_i) and 1 + (h_i + h_j), so the two directed copies of a bond see the
/// same |y| and stretch bit for bit (identical break decisions on both ranks of a cut bond).
///
/// Sweep kernels used by the bond operator (docs/NOTES_mech.md has the measurements):
///   MechForceBothEndsRows   portable; each bond from both ends, full rows (interior points: every
///                           stencil entry, in stencil order) read xi and 1/|xi| contiguously from a
///                           structure-of-arrays table (MechRowTable).
///   MechForceBothEndsAvx512 (#ifdef __AVX512F__) 8 bonds per step with in-register lane sums in
///                           the LaneSum lane order, rsqrt14 + 2 Newton steps instead of sqrt and
///                           division; partition-independent bits, ~1e-13 relative to the portable.
///   MechForceGroupsAvx512T  the same bits, 8 x-consecutive points per step with contiguous loads.
///   MechForceGroupsAvx2T    (#if __AVX2__ and __FMA__ without __AVX512F__) the point groups in two
///                           halves of 4 lanes, one accumulator per lane summed in increasing stencil
///                           entry, exact sqrt and division; partition-independent bits, ~1e-13
///                           relative to the portable kernel (not bitwise).
///   MechForcePairOnce       each owned pair once (not bitwise partition-independent).
/// The fused breaking test inside a sweep is described in kernels_break.h.
#include <cmath>
#include <cstdint>
#include <vector>
#if defined(__AVX512F__) || (defined(__AVX2__) && defined(__FMA__))
#include <immintrin.h>
#endif

#include "pdshrink/kernels_break.h"

namespace pdshrink {

constexpr int kMechLanes = 8;

/// Fixed-order sum of n values (n padded by the caller to a multiple of kMechLanes with zeros).
inline double LaneSum(const double *__restrict a, int n)
{
  double acc[kMechLanes] = {0, 0, 0, 0, 0, 0, 0, 0};
  for (int q = 0; q < n; q += kMechLanes)
    for (int l = 0; l < kMechLanes; ++l) acc[l] += a[q + l];
  return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}

/// Per-bond force factor t with f = t y (see header); y = xi + eta on output.
inline double BondForceFactor(const double *__restrict tab4, const double *__restrict ui, const double *__restrict uj, double k, double y[3])
{
  y[0]           = tab4[0] + (uj[0] - ui[0]);
  y[1]           = tab4[1] + (uj[1] - ui[1]);
  y[2]           = tab4[2] + (uj[2] - ui[2]);
  const double r = std::sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
  return k * (tab4[3] - (1.0 + (ui[3] + uj[3])) / r);
}

/// Mechanical stretch s - s* of one bond (the quantity compared with s0 for breaking) and, on
/// output, the deformed length r [mm].
inline double BondMechanicalStretch(const double *__restrict tab4, const double *__restrict ui, const double *__restrict uj, double *r_out)
{
  const double yx = tab4[0] + (uj[0] - ui[0]), yy = tab4[1] + (uj[1] - ui[1]), yz = tab4[2] + (uj[2] - ui[2]);
  const double r = std::sqrt(yx * yx + yy * yy + yz * yz);
  *r_out         = r;
  return r * tab4[3] - 1.0 - (ui[3] + uj[3]);
}

/// Opening of a bond: max(0, |y_j - y_i| - (1 + s*_ij)|xi|) [mm], with y_j - y_i = xi + (u_j - u_i)
/// and s*_ij = h_i + h_j: bitwise the same from both ends (xi and u_j - u_i change sign exactly).
/// The one opening formula: crack volumes (cracks.cpp) and the cubic-law crack flow (flow.cpp).
inline double BondOpening(const double xi[3], const double ui[3], const double uj[3], double sstar, double len)
{
  double l2 = 0;
  for (int a = 0; a < 3; ++a) {
    const double y = xi[a] + (uj[a] - ui[a]);
    l2 += y * y;
  }
  return std::fmax(0.0, std::sqrt(l2) - (1 + sstar) * len);
}

/// Stencil table in structure-of-arrays form for full rows: a row that holds every stencil entry
/// (an interior point) stores its bonds in stencil order, so bond q has stencil entry q and its
/// xi and 1/|xi| are contiguous loads instead of gathers. x, y, z, inv_len have n_pad >= n entries
/// (n_pad a multiple of kMechLanes, padded with copies of entry 0 so full-width loads stay finite);
/// n = number of stencil entries, or -1 when the rows are not known to be in stencil order.
struct MechRowTable {
  const double *x = nullptr, *y = nullptr, *z = nullptr, *inv_len = nullptr;
  int32_t       n = -1;
};

/// Force density of every owned point i in [i0, i1), each bond evaluated from both ends, full rows
/// with contiguous table loads (the portable kernel). scratch sx, sy, sz: 3 arrays of at least the
/// padded stencil size (MechRowTable) or the longest row rounded up to kMechLanes.
/// With brk, ss (a fourth scratch array) takes each bond's mechanical stretch from the sweep's own r,
/// and only bonds within 1e-9 relative of the smallest s0 get the exact test of Mechanics::Break.
template <bool kTest>
inline void MechForceBothEndsRowsT(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil, const float *__restrict k,
                                   const double *__restrict tab, const MechRowTable &rt, const double *__restrict u4, double *__restrict f, double *__restrict sx, double *__restrict sy,
                                   double *__restrict sz, const MechBreakSink       *brk, double *__restrict ss)
{
  // A candidate's estimate and Break()'s stretch differ by round-off (~1e-16 absolute), far inside
  // the margin (1e-9 s0 ~ 1e-13).
  const double thr            = kTest ? MechMinS0(brk) * (1 - 1e-9) : 0.0;
  const double *__restrict tx = rt.x, *__restrict ty = rt.y, *__restrict tz = rt.z, *__restrict il = rt.inv_len;
  for (int32_t i = i0; i < i1; ++i) {
    const double   uxi = u4[4 * i], uyi = u4[4 * i + 1], uzi = u4[4 * i + 2], hi = u4[4 * i + 3];
    const int32_t  b0 = start[i], m = start[i + 1] - b0;
    const int32_t *p  = partner + b0;
    const uint8_t *sp = stencil + b0;
    const float   *kp = k + b0;
    if (m == rt.n) {
      for (int32_t q = 0; q < m; ++q) {
        const int32_t j  = p[q];
        const double  yx = tx[q] + (u4[4 * j] - uxi), yy = ty[q] + (u4[4 * j + 1] - uyi), yz = tz[q] + (u4[4 * j + 2] - uzi);
        const double  r = std::sqrt(yx * yx + yy * yy + yz * yz);
        const double  t = (double)kp[q] * (il[q] - (1.0 + (hi + u4[4 * j + 3])) / r);
        sx[q]           = t * yx;
        sy[q]           = t * yy;
        sz[q]           = t * yz;
        if constexpr (kTest) ss[q] = r * il[q] - 1.0 - (hi + u4[4 * j + 3]);
      }
    } else {
      // A surface row: with rows in stencil order (rt.n > 0) bond q goes to the slot of its stencil
      // entry, absent entries 0, so the lane sums are those of the padded row of the point groups.
      if (rt.n > 0)
        for (int32_t q = 0; q < rt.n; ++q) sx[q] = sy[q] = sz[q] = 0;
      for (int32_t q = 0; q < m; ++q) {
        const int32_t j = p[q];
        const int     s = sp[q], w = rt.n > 0 ? s : q;
        const double  yx = tab[4 * s] + (u4[4 * j] - uxi), yy = tab[4 * s + 1] + (u4[4 * j + 1] - uyi), yz = tab[4 * s + 2] + (u4[4 * j + 2] - uzi);
        const double  r = std::sqrt(yx * yx + yy * yy + yz * yz);
        const double  t = (double)kp[q] * (tab[4 * s + 3] - (1.0 + (hi + u4[4 * j + 3])) / r);
        sx[w]           = t * yx;
        sy[w]           = t * yy;
        sz[w]           = t * yz;
        if constexpr (kTest) ss[q] = r * tab[4 * s + 3] - 1.0 - (hi + u4[4 * j + 3]);
      }
    }
    if constexpr (kTest) {
      // The breaking test of Mechanics::Break (the same stretch and ratio bits); a bond that
      // breaks drops out of this sweep's sum.
      for (int32_t q = 0; q < m; ++q) {
        if (!(ss[q] >= thr) || kp[q] == 0.0f) continue;
        const int32_t j  = p[q];
        const double *t4 = &tab[4 * sp[q]];
        double        r;
        const double  ms = BondMechanicalStretch(t4, &u4[4 * i], &u4[4 * j], &r);
        if (ms / brk->s0[brk->cls[b0 + q]] >= 1.0) {
          const int w = rt.n > 0 ? sp[q] : q;
          sx[w] = sy[w] = sz[w] = 0;
          brk->out->push_back(b0 + q);
        }
      }
    }
    const int ml = rt.n > 0 ? rt.n : m, mp = (ml + kMechLanes - 1) / kMechLanes * kMechLanes;
    for (int q = ml; q < mp; ++q) sx[q] = sy[q] = sz[q] = 0;
    f[3 * i]     = LaneSum(sx, mp);
    f[3 * i + 1] = LaneSum(sy, mp);
    f[3 * i + 2] = LaneSum(sz, mp);
  }
}
/// The portable kernel (see MechForceBothEndsRowsT); with brk, ss must be given.
inline void MechForceBothEndsRows(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil, const float *__restrict k,
                                  const double *__restrict tab, const MechRowTable &rt, const double *__restrict u4, double *__restrict f, double *__restrict sx, double *__restrict sy,
                                  double *__restrict sz, const MechBreakSink       *brk = nullptr, double *__restrict ss = nullptr)
{
  if (brk) MechForceBothEndsRowsT<true>(i0, i1, start, partner, stencil, k, tab, rt, u4, f, sx, sy, sz, brk, ss);
  else MechForceBothEndsRowsT<false>(i0, i1, start, partner, stencil, k, tab, rt, u4, f, sx, sy, sz, nullptr, nullptr);
}

/// Stencil octets of rows [0, n) in stencil order: oct[noct i + o] has bit l set when entry 8 o + l
/// is a bond of row i, noct = ceil(ns/8).
inline void MechStencilOctets(int32_t n, int32_t ns, const int32_t *__restrict start, const uint8_t *__restrict stencil, std::vector<uint8_t> *oct)
{
  const int32_t noct = (ns + kMechLanes - 1) / kMechLanes;
  oct->assign((size_t)n * noct, 0);
  for (int32_t i = 0; i < n; ++i)
    for (int32_t b = start[i]; b < start[i + 1]; ++b) (*oct)[(size_t)i * noct + stencil[b] / kMechLanes] |= (uint8_t)(1u << (stencil[b] % kMechLanes));
}

#ifdef __AVX512F__
constexpr bool kMechHaveAvx512 = true;

/// Fixed-order sum of the 8 lanes (the LaneSum tree).
inline double MechHSum8(__m512d v)
{
  alignas(64) double a[8];
  _mm512_store_pd(a, v);
  return ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
}

/// 1/sqrt(x): rsqrt14 (relative error < 2^-14) and two Newton steps (about 1 ulp).
inline __m512d MechRsqrt(__m512d x)
{
  const __m512d th = _mm512_set1_pd(1.5), hx = _mm512_mul_pd(_mm512_set1_pd(0.5), x);
  __m512d       y = _mm512_maskz_rsqrt14_pd((__mmask8)0xFF, x);
  y               = _mm512_mul_pd(y, _mm512_fnmadd_pd(_mm512_mul_pd(hx, y), y, th));
  y               = _mm512_mul_pd(y, _mm512_fnmadd_pd(_mm512_mul_pd(hx, y), y, th));
  return y;
}

/// One step of 8 bonds of row i in the row kernel: partner state gathered at j4 (4 x partner index),
/// table values given; y = xi + eta, r2 = |y|^2, ri = 1/|y|, oh = 1 + s*, t = k (1/|xi| - oh/|y|).
struct MechBond8 {
  __m512d yx, yy, yz, r2, ri, oh, t;
};
inline MechBond8 MechRowBond8(__m256i j4, __m512d kk, __m512d tx, __m512d ty, __m512d tz, __m512d il, __m512d uxi, __m512d uyi, __m512d uzi, __m512d hi, const double *__restrict u4)
{
  const __m512d zero = _mm512_setzero_pd();
  const __m512d ux = _mm512_mask_i32gather_pd(zero, (__mmask8)0xFF, j4, u4, 8), uy = _mm512_mask_i32gather_pd(zero, (__mmask8)0xFF, j4, u4 + 1, 8);
  const __m512d uz = _mm512_mask_i32gather_pd(zero, (__mmask8)0xFF, j4, u4 + 2, 8), hj = _mm512_mask_i32gather_pd(zero, (__mmask8)0xFF, j4, u4 + 3, 8);
  MechBond8     b;
  b.yx = _mm512_add_pd(tx, _mm512_sub_pd(ux, uxi)), b.yy = _mm512_add_pd(ty, _mm512_sub_pd(uy, uyi)), b.yz = _mm512_add_pd(tz, _mm512_sub_pd(uz, uzi));
  b.r2 = _mm512_fmadd_pd(b.yz, b.yz, _mm512_fmadd_pd(b.yy, b.yy, _mm512_mul_pd(b.yx, b.yx)));
  b.oh = _mm512_add_pd(_mm512_set1_pd(1.0), _mm512_add_pd(hi, hj));
  b.ri = MechRsqrt(b.r2);
  b.t  = _mm512_mul_pd(kk, _mm512_fnmadd_pd(b.oh, b.ri, il));
  return b;
}

/// AVX-512 both-ends kernel: 8 bonds per step (lane l accumulates bonds l, l + 8, ... of the row,
/// masked tail, then the fixed LaneSum tree), u gathered, the table loaded contiguously for full
/// rows, 1/r from rsqrt14 + 2 Newton steps (no divider: sqrt and division cap a kernel near
/// 7e8 bonds/s/core). A row's force depends only on the row's values, so it is bitwise the same for
/// any partition; it agrees with the portable kernel to about 1e-13 relative (round-off of 1/r
/// and FMA contraction), not bitwise.
/// With brk, the fused breaking test: mechanical stretch r/|xi| - (1 + s*) with r = r^2 (1/r) from
/// the same rsqrt, compared with s0 of the class (a mask; the rare lanes that break are appended
/// one by one and masked out of the sums).
/// list (optional): the rows to sweep are list[i0 .. i1) instead of i0 .. i1.
template <bool kBreak>
inline void MechForceBothEndsAvx512T(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil, const float *__restrict k,
                                     const MechRowTable &rt, const double *__restrict u4, double *__restrict f, const MechBreakSink *brk, const int32_t *__restrict list = nullptr,
                                     const uint8_t *__restrict oct = nullptr)
{
  const int32_t noct = (rt.n + kMechLanes - 1) / kMechLanes;
  const __m512d zero = _mm512_setzero_pd();
  const __m512d s0t = kBreak ? _mm512_load_pd(brk->s0) : zero, s0min = _mm512_set1_pd(kBreak ? MechMinS0(brk) : 0.0);
  for (int32_t ii = i0; ii < i1; ++ii) {
    const int32_t  i   = list ? list[ii] : ii;
    const __m512d  uxi = _mm512_set1_pd(u4[4 * i]), uyi = _mm512_set1_pd(u4[4 * i + 1]), uzi = _mm512_set1_pd(u4[4 * i + 2]), hi = _mm512_set1_pd(u4[4 * i + 3]);
    const int32_t  b0 = start[i], m = start[i + 1] - b0;
    const int32_t *p    = partner + b0;
    const uint8_t *sp   = stencil + b0;
    const float   *kp   = k + b0;
    const bool     full = m == rt.n;
    __m512d        ax = zero, ay = zero, az = zero;
    if (!full && oct) {
      // A surface row in stencil octets: lane l of octet o is entry 8 o + l (absent entries masked
      // off), the row's bonds of an octet consecutive in CSR and expanded into their lanes. So bond
      // q accumulates in lane (entry mod 8) in entry order: the padded row of the point groups.
      const uint8_t *om = oct + (size_t)i * noct;
      int32_t        q  = 0;
      for (int32_t o = 0; o < noct; ++o) {
        const __mmask8 mk = om[o];
        if (!mk) continue;
        const __m256i   j4 = _mm256_slli_epi32(_mm256_maskz_expandloadu_epi32(mk, p + q), 2);
        const __m512d   kk = _mm512_maskz_cvtps_pd((__mmask8)0xFF, _mm256_maskz_expandloadu_ps(mk, kp + q));
        const __m512d   il = _mm512_loadu_pd(rt.inv_len + 8 * o);
        const MechBond8 B  = MechRowBond8(j4, kk, _mm512_loadu_pd(rt.x + 8 * o), _mm512_loadu_pd(rt.y + 8 * o), _mm512_loadu_pd(rt.z + 8 * o), il, uxi, uyi, uzi, hi, u4);
        __mmask8        ma = mk;
        if (kBreak) {
          const __m512d  ms   = _mm512_fmsub_pd(_mm512_mul_pd(B.r2, B.ri), il, B.oh);
          const __mmask8 cand = _mm512_mask_cmp_pd_mask(_mm512_mask_cmp_pd_mask(mk, kk, zero, _CMP_NEQ_OQ), ms, s0min, _CMP_GE_OQ);
          if (cand) {
            alignas(64) double msv[kMechLanes];
            _mm512_store_pd(msv, ms);
            for (int l = 0; l < kMechLanes; ++l) {
              if (!(cand & (1u << l))) continue;
              const int32_t b = b0 + q + __builtin_popcount((unsigned)mk & ((1u << l) - 1));
              if (msv[l] >= brk->s0[brk->cls[b]]) brk->out->push_back(b), ma = (__mmask8)(ma & ~(1u << l));
            }
          }
        }
        ax = _mm512_mask3_fmadd_pd(B.t, B.yx, ax, ma);
        ay = _mm512_mask3_fmadd_pd(B.t, B.yy, ay, ma);
        az = _mm512_mask3_fmadd_pd(B.t, B.yz, az, ma);
        q += __builtin_popcount((unsigned)mk);
      }
      f[3 * i]     = MechHSum8(ax);
      f[3 * i + 1] = MechHSum8(ay);
      f[3 * i + 2] = MechHSum8(az);
      continue;
    }
    for (int32_t q = 0; q < m; q += kMechLanes) {
      const int      rem = m - q;
      const __mmask8 mk  = rem >= kMechLanes ? (__mmask8)0xFF : (__mmask8)((1u << rem) - 1);
      // Masked-off lanes read partner 0 and stencil entry 0 (finite) with k = 0.
      const __m256i j4 = _mm256_slli_epi32(_mm256_maskz_loadu_epi32(mk, p + q), 2);
      const __m512d kk = _mm512_maskz_cvtps_pd((__mmask8)0xFF, _mm256_maskz_loadu_ps(mk, kp + q));
      __m512d       tx, ty, tz, il;
      if (full) {
        tx = _mm512_loadu_pd(rt.x + q), ty = _mm512_loadu_pd(rt.y + q), tz = _mm512_loadu_pd(rt.z + q), il = _mm512_loadu_pd(rt.inv_len + q);
      } else {
        const __m256i ss = _mm256_cvtepu8_epi32(_mm_maskz_loadu_epi8(mk, sp + q));
        tx = _mm512_mask_i32gather_pd(zero, (__mmask8)0xFF, ss, rt.x, 8), ty = _mm512_mask_i32gather_pd(zero, (__mmask8)0xFF, ss, rt.y, 8);
        tz = _mm512_mask_i32gather_pd(zero, (__mmask8)0xFF, ss, rt.z, 8), il = _mm512_mask_i32gather_pd(zero, (__mmask8)0xFF, ss, rt.inv_len, 8);
      }
      const MechBond8 B  = MechRowBond8(j4, kk, tx, ty, tz, il, uxi, uyi, uzi, hi, u4);
      __mmask8        ma = mk;
      if (kBreak) {
        // Prefilter on the smallest s0: the class lookup runs only for the rare candidate lanes.
        const __m512d  ms   = _mm512_fmsub_pd(_mm512_mul_pd(B.r2, B.ri), il, B.oh);
        const __mmask8 cand = _mm512_mask_cmp_pd_mask(mk, ms, s0min, _CMP_GE_OQ);
        const __mmask8 ov   = cand ? MechBreakMask(cand, kk, ms, brk->cls + b0 + q, s0t) : (__mmask8)0;
        if (ov) {
          for (int l = 0; l < kMechLanes; ++l)
            if (ov & (1u << l)) brk->out->push_back(b0 + q + l);
          ma = (__mmask8)(mk & ~ov);
        }
      }
      ax = _mm512_mask3_fmadd_pd(B.t, B.yx, ax, ma);
      ay = _mm512_mask3_fmadd_pd(B.t, B.yy, ay, ma);
      az = _mm512_mask3_fmadd_pd(B.t, B.yz, az, ma);
    }
    f[3 * i]     = MechHSum8(ax);
    f[3 * i + 1] = MechHSum8(ay);
    f[3 * i + 2] = MechHSum8(az);
  }
}

/// oct (rows in stencil order): per row ceil(ns/8) bytes, bit l of byte o set when entry 8 o + l is a
/// bond of the row (MechStencilOctets); surface rows then sum in the padded order of the groups.
inline void MechForceBothEndsAvx512(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil, const float *__restrict k,
                                    const MechRowTable &rt, const double *__restrict u4, double *__restrict f, const MechBreakSink *brk = nullptr, const int32_t *__restrict list = nullptr,
                                    const uint8_t *__restrict oct = nullptr)
{
  if (brk) MechForceBothEndsAvx512T<true>(i0, i1, start, partner, stencil, k, rt, u4, f, brk, list, oct);
  else MechForceBothEndsAvx512T<false>(i0, i1, start, partner, stencil, k, rt, u4, f, nullptr, list, oct);
}

#endif

/// Point groups: 8 consecutive lattice cells along x, each lane an owned point with bonds or a
/// dummy. Every row is padded to all ns stencil entries (k = 0 where the bond is absent: at a
/// surface, or for a dummy lane), so for every entry q the 8 partners are again 8 consecutive cells.
/// In a structure-of-arrays copy of the state with one padded stretch of slots per lattice line
/// those partners are 8 consecutive slots, so the sweep vectorises over the 8 points with
/// contiguous loads instead of gathers. Lane l accumulates entry q into accumulator q mod 8, in
/// increasing q, and the 8 accumulators are summed in the LaneSum tree: exactly the operations and
/// order of MechForceBothEndsAvx512 on each row (a surface row there runs in stencil octets, the
/// same padded order), so the forces are bitwise the same. A lane's force depends only on its own
/// row, so they are bitwise the same for any partition too.
struct MechPointGroups {
  int32_t        n = 0, ns = 0;     // groups, stencil entries per (full) row
  const int32_t *rows    = nullptr; // 8 local row indices per group (-1: a dummy lane, k = 0)
  const int32_t *self    = nullptr; // SoA index of the group's first point
  const int32_t *base    = nullptr; // ns SoA indices per group: partner of lane 0 for entry q
  const float   *k       = nullptr; // 8 per (group, q): k of lane l (0 when broken)
  const uint8_t *cls     = nullptr; // 8 per (group, q): bond class (fused breaking)
  const int32_t *start   = nullptr; // CSR row starts and stencil entries (bond index of a broken lane)
  const uint8_t *stencil = nullptr;
  const double  *ux = nullptr, *uy = nullptr, *uz = nullptr, *h = nullptr; // SoA state
  // The runs of consecutive entries of each half group (4 lanes) where some lane has k != 0, in
  // increasing q: run r = entries act[2 r] .. act[2 r] + act[2 r + 1] - 1, for r in
  // [act_start[2 g + half], act_start[2 g + half + 1]). Null: every entry (AVX2 kernel only).
  const uint8_t *act       = nullptr;
  const int32_t *act_start = nullptr;
};

/// CSR index of the bond of row i at stencil entry q (rows in increasing stencil order; the entry
/// must be present).
inline int32_t MechRowBond(const int32_t *start, const uint8_t *stencil, int32_t i, int32_t q)
{
  int32_t lo = start[i], hi = start[i + 1];
  while (hi - lo > 1) {
    const int32_t mid = (lo + hi) / 2;
    if (stencil[mid] <= q) lo = mid;
    else hi = mid;
  }
  return lo;
}

#ifdef __AVX512F__
template <bool kBreak> inline void MechForceGroupsAvx512T(const MechPointGroups &G, const MechRowTable &rt, double *__restrict f, const MechBreakSink *brk)
{
  const __m512d one = _mm512_set1_pd(1.0), zero = _mm512_setzero_pd();
  const __m512d s0t = kBreak ? _mm512_load_pd(brk->s0) : zero, s0min = _mm512_set1_pd(kBreak ? MechMinS0(brk) : 0.0);
  const int32_t ns = G.ns, nfull = ns / kMechLanes * kMechLanes;
  for (int32_t g = 0; g < G.n; ++g) {
    const int32_t  s0i = G.self[g];
    const __m512d  uxi = _mm512_loadu_pd(G.ux + s0i), uyi = _mm512_loadu_pd(G.uy + s0i), uzi = _mm512_loadu_pd(G.uz + s0i), hi = _mm512_loadu_pd(G.h + s0i);
    const int32_t *bq = G.base + (size_t)g * ns;
    const float   *kq = G.k + (size_t)g * ns * kMechLanes;
    __m512d        ax[kMechLanes], ay[kMechLanes], az[kMechLanes];
    for (int r = 0; r < kMechLanes; ++r) ax[r] = ay[r] = az[r] = zero;
    auto bond = [&](int32_t q, int r) __attribute__((always_inline))
    {
      const int32_t j  = bq[q];
      const __m512d kk = _mm512_maskz_cvtps_pd((__mmask8)0xFF, _mm256_loadu_ps(kq + (size_t)q * kMechLanes));
      const __m512d yx = _mm512_add_pd(_mm512_set1_pd(rt.x[q]), _mm512_sub_pd(_mm512_loadu_pd(G.ux + j), uxi));
      const __m512d yy = _mm512_add_pd(_mm512_set1_pd(rt.y[q]), _mm512_sub_pd(_mm512_loadu_pd(G.uy + j), uyi));
      const __m512d yz = _mm512_add_pd(_mm512_set1_pd(rt.z[q]), _mm512_sub_pd(_mm512_loadu_pd(G.uz + j), uzi));
      const __m512d r2 = _mm512_fmadd_pd(yz, yz, _mm512_fmadd_pd(yy, yy, _mm512_mul_pd(yx, yx)));
      const __m512d oh = _mm512_add_pd(one, _mm512_add_pd(hi, _mm512_loadu_pd(G.h + j)));
      const __m512d il = _mm512_set1_pd(rt.inv_len[q]);
      const __m512d ri = MechRsqrt(r2);
      const __m512d t  = _mm512_mul_pd(kk, _mm512_fnmadd_pd(oh, ri, il));
      if (kBreak) {
        const __m512d  ms   = _mm512_fmsub_pd(_mm512_mul_pd(r2, ri), il, oh);
        const __mmask8 cand = _mm512_mask_cmp_pd_mask(_mm512_cmp_pd_mask(kk, zero, _CMP_NEQ_OQ), ms, s0min, _CMP_GE_OQ); // intact lanes only (padding has k = 0)
        const __mmask8 ov   = cand ? MechBreakMask(cand, kk, ms, G.cls + (size_t)(g * ns + q) * kMechLanes, s0t) : (__mmask8)0;
        if (ov) {
          for (int l = 0; l < kMechLanes; ++l)
            if (ov & (1u << l)) brk->out->push_back(MechRowBond(G.start, G.stencil, G.rows[8 * g + l], q));
          const __mmask8 keep = (__mmask8)~ov;
          ax[r] = _mm512_mask3_fmadd_pd(t, yx, ax[r], keep), ay[r] = _mm512_mask3_fmadd_pd(t, yy, ay[r], keep), az[r] = _mm512_mask3_fmadd_pd(t, yz, az[r], keep);
          return;
        }
      }
      ax[r] = _mm512_fmadd_pd(t, yx, ax[r]);
      ay[r] = _mm512_fmadd_pd(t, yy, ay[r]);
      az[r] = _mm512_fmadd_pd(t, yz, az[r]);
    };
    for (int32_t q0 = 0; q0 < nfull; q0 += kMechLanes) {
#pragma GCC unroll 8
      for (int r = 0; r < kMechLanes; ++r) bond(q0 + r, r);
    }
    for (int32_t q = nfull; q < ns; ++q) bond(q, q - nfull);
    const __m512d      X = _mm512_add_pd(_mm512_add_pd(_mm512_add_pd(ax[0], ax[1]), _mm512_add_pd(ax[2], ax[3])), _mm512_add_pd(_mm512_add_pd(ax[4], ax[5]), _mm512_add_pd(ax[6], ax[7])));
    const __m512d      Y = _mm512_add_pd(_mm512_add_pd(_mm512_add_pd(ay[0], ay[1]), _mm512_add_pd(ay[2], ay[3])), _mm512_add_pd(_mm512_add_pd(ay[4], ay[5]), _mm512_add_pd(ay[6], ay[7])));
    const __m512d      Z = _mm512_add_pd(_mm512_add_pd(_mm512_add_pd(az[0], az[1]), _mm512_add_pd(az[2], az[3])), _mm512_add_pd(_mm512_add_pd(az[4], az[5]), _mm512_add_pd(az[6], az[7])));
    alignas(64) double xs[kMechLanes], ys[kMechLanes], zs[kMechLanes];
    _mm512_store_pd(xs, X), _mm512_store_pd(ys, Y), _mm512_store_pd(zs, Z);
    const int32_t *rw = G.rows + 8 * (size_t)g;
    for (int l = 0; l < kMechLanes; ++l)
      if (rw[l] >= 0) f[3 * rw[l]] = xs[l], f[3 * rw[l] + 1] = ys[l], f[3 * rw[l] + 2] = zs[l];
  }
}
#else
constexpr bool kMechHaveAvx512 = false;
#endif

#if !defined(__AVX512F__) && defined(__AVX2__) && defined(__FMA__)
constexpr bool kMechHaveAvx2 = true;
/// The AVX2 sweep prefetches, at each entry of a group's first half, the partners' state this many
/// slots on: the lines the groups 4 further along the lattice line will read. Per stencil entry
/// the partner loads walk 49 lattice lines x 4 arrays, too many streams for the hardware
/// prefetcher. On the AMD EPYC of session 32 (bench_force, binaries alternated): 0.87 of the sweep
/// time on 1 rank, 0.90 on 2, at 8, 16 or 32 slots alike (docs/NOTES_mech.md). The state arrays
/// carry this many slots of padding, so the address stays inside them.
constexpr int32_t kMechPrefetchSlots = 32;

/// The point groups (MechPointGroups) with AVX2: each group in two halves of 4 lanes; lane l sums
/// its padded row in increasing stencil entry into one accumulator per component (FMA), so a
/// lane's force depends only on its own row: bitwise the same for any partition. Exact sqrt and
/// division (on the AMD EPYC of docs/NOTES_mech.md faster than rsqrt_ps with 3 Newton steps, and
/// than 1/sqrt times oh); not bitwise the portable kernel's (FMA in |y|^2 and in the sums, the
/// accumulation order; ~1e-13 relative). The two directed copies of a bond see the same |y| and
/// stretch bits (y changes sign exactly). With brk, the fused breaking test: mechanical stretch
/// r/|xi| - (1 + s*) against the smallest s0 first, then s0 of the lane's class; a lane that breaks
/// adds no force and its CSR index is appended (in group, half, entry, lane order).
template <bool kBreak> inline void MechForceGroupsAvx2T(const MechPointGroups &G, const MechRowTable &rt, double *__restrict f, const MechBreakSink *brk)
{
  const __m256d one = _mm256_set1_pd(1.0), zero = _mm256_setzero_pd();
  const __m256d s0min = _mm256_set1_pd(kBreak ? MechMinS0(brk) : 0.0);
  const int32_t ns    = G.ns;
  for (int32_t g = 0; g < G.n; ++g) {
    const int32_t      s0i = G.self[g];
    const int32_t     *bq  = G.base + (size_t)g * ns;
    const float       *kq  = G.k + (size_t)g * ns * kMechLanes;
    alignas(32) double xs[kMechLanes], ys[kMechLanes], zs[kMechLanes];
    for (int half = 0; half < 2; ++half) {
      const int     o   = 4 * half;
      const __m256d uxi = _mm256_loadu_pd(G.ux + s0i + o), uyi = _mm256_loadu_pd(G.uy + s0i + o), uzi = _mm256_loadu_pd(G.uz + s0i + o), hi = _mm256_loadu_pd(G.h + s0i + o);
      __m256d       ax = zero, ay = zero, az = zero;
      // An entry where all 4 lanes have k = 0 adds t y = +-0 to every accumulator, which leaves
      // it unchanged (the accumulators start at +0, and +0 + -0 = +0), so skipping it changes no bit.
      const int32_t r0 = G.act ? G.act_start[2 * g + half] : 0, r1 = G.act ? G.act_start[2 * g + half + 1] : 1;
      for (int32_t run = r0; run < r1; ++run) {
       const int32_t q0 = G.act ? G.act[2 * run] : 0, q1 = G.act ? q0 + G.act[2 * run + 1] : ns;
       for (int32_t q = q0; q < q1; ++q) {
        const int32_t j  = bq[q] + o;
        if (half == 0) { // the partners' state kMechPrefetchSlots slots on (a hint: no bit changes)
          _mm_prefetch((const char *)(G.ux + j + kMechPrefetchSlots), _MM_HINT_T0);
          _mm_prefetch((const char *)(G.uy + j + kMechPrefetchSlots), _MM_HINT_T0);
          _mm_prefetch((const char *)(G.uz + j + kMechPrefetchSlots), _MM_HINT_T0);
          _mm_prefetch((const char *)(G.h + j + kMechPrefetchSlots), _MM_HINT_T0);
        }
        const __m256d kk = _mm256_cvtps_pd(_mm_loadu_ps(kq + (size_t)q * kMechLanes + o));
        const __m256d yx = _mm256_add_pd(_mm256_set1_pd(rt.x[q]), _mm256_sub_pd(_mm256_loadu_pd(G.ux + j), uxi));
        const __m256d yy = _mm256_add_pd(_mm256_set1_pd(rt.y[q]), _mm256_sub_pd(_mm256_loadu_pd(G.uy + j), uyi));
        const __m256d yz = _mm256_add_pd(_mm256_set1_pd(rt.z[q]), _mm256_sub_pd(_mm256_loadu_pd(G.uz + j), uzi));
        const __m256d r2 = _mm256_fmadd_pd(yz, yz, _mm256_fmadd_pd(yy, yy, _mm256_mul_pd(yx, yx)));
        const __m256d oh = _mm256_add_pd(one, _mm256_add_pd(hi, _mm256_loadu_pd(G.h + j)));
        const __m256d il = _mm256_set1_pd(rt.inv_len[q]);
        const __m256d r  = _mm256_sqrt_pd(r2);
        __m256d       t  = _mm256_mul_pd(kk, _mm256_sub_pd(il, _mm256_div_pd(oh, r)));
        if (kBreak) {
          // Intact lanes only (the padding and broken bonds have k = 0).
          const __m256d ms   = _mm256_fmsub_pd(r, il, oh);
          const int     cand = _mm256_movemask_pd(_mm256_and_pd(_mm256_cmp_pd(kk, zero, _CMP_NEQ_OQ), _mm256_cmp_pd(ms, s0min, _CMP_GE_OQ)));
          if (cand) {
            alignas(32) double msv[4], keep[4] = {1, 1, 1, 1};
            _mm256_store_pd(msv, ms);
            const uint8_t *cl = G.cls + ((size_t)g * ns + q) * kMechLanes + o;
            for (int l = 0; l < 4; ++l)
              if ((cand & (1 << l)) && msv[l] >= brk->s0[cl[l]]) {
                brk->out->push_back(MechRowBond(G.start, G.stencil, G.rows[kMechLanes * g + o + l], q));
                keep[l] = 0;
              }
            t = _mm256_mul_pd(t, _mm256_load_pd(keep));
          }
        }
        ax = _mm256_fmadd_pd(t, yx, ax);
        ay = _mm256_fmadd_pd(t, yy, ay);
        az = _mm256_fmadd_pd(t, yz, az);
       }
      }
      _mm256_store_pd(xs + o, ax), _mm256_store_pd(ys + o, ay), _mm256_store_pd(zs + o, az);
    }
    const int32_t *rw = G.rows + kMechLanes * (size_t)g;
    for (int l = 0; l < kMechLanes; ++l)
      if (rw[l] >= 0) f[3 * rw[l]] = xs[l], f[3 * rw[l] + 1] = ys[l], f[3 * rw[l] + 2] = zs[l];
  }
}
#else
constexpr bool    kMechHaveAvx2      = false;
constexpr int32_t kMechPrefetchSlots = 0;
#endif

/// Once-per-pair variant over a half CSR (row i holds the bonds with partner j > i, ghosts
/// included): adds the pair force to f_i and subtracts it from f_j (V_i = V_j on the lattice, so
/// f_ji = -f_ij). f has 3 entries per local point and must be zeroed by the caller; the ghost
/// entries receive contributions that the caller discards (cross-rank pairs are evaluated on both
/// ranks). Not bitwise partition-independent: the accumulation order into f_j follows the
/// numbering.
inline void MechForcePairOnce(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil, const float *__restrict k,
                              const double *__restrict tab, const double *__restrict u4, double *__restrict f, double *__restrict sx, double *__restrict sy, double *__restrict sz)
{
  for (int32_t i = i0; i < i1; ++i) {
    const double   uxi = u4[4 * i], uyi = u4[4 * i + 1], uzi = u4[4 * i + 2], hi = u4[4 * i + 3];
    const int32_t  b0 = start[i], m = start[i + 1] - b0;
    const int32_t *p  = partner + b0;
    const uint8_t *sp = stencil + b0;
    const float   *kp = k + b0;
    for (int32_t q = 0; q < m; ++q) {
      const int32_t j  = p[q];
      const int     s  = sp[q];
      const double  yx = tab[4 * s] + (u4[4 * j] - uxi), yy = tab[4 * s + 1] + (u4[4 * j + 1] - uyi), yz = tab[4 * s + 2] + (u4[4 * j + 2] - uzi);
      const double  r = std::sqrt(yx * yx + yy * yy + yz * yz);
      const double  t = (double)kp[q] * (tab[4 * s + 3] - (1.0 + (hi + u4[4 * j + 3])) / r);
      sx[q]           = t * yx;
      sy[q]           = t * yy;
      sz[q]           = t * yz;
    }
    for (int32_t q = 0; q < m; ++q) {
      const int32_t j = p[q];
      f[3 * j] -= sx[q];
      f[3 * j + 1] -= sy[q];
      f[3 * j + 2] -= sz[q];
    }
    const int mp = (m + kMechLanes - 1) / kMechLanes * kMechLanes;
    for (int q = m; q < mp; ++q) sx[q] = sy[q] = sz[q] = 0;
    f[3 * i] += LaneSum(sx, mp);
    f[3 * i + 1] += LaneSum(sy, mp);
    f[3 * i + 2] += LaneSum(sz, mp);
  }
}

/// Bond coefficient k = c g psi V beta [N/mm^6 per unit stretch... times mm^3 = MPa/mm].
inline float BondCoefficient(double c, double g, double volume, double beta, bool intact) { return intact ? (float)(c * g * volume * beta) : 0.0f; }

/// Dilatation terms of one bond: numerator psi (r - |xi|) |xi| V beta, weight |xi|^2 V beta;
/// theta_i = 3 sum(numerator)/sum(weight) over all mechanical bonds.
inline void DilatationTerms(double r, double length, double volume, double beta, bool intact, double *num, double *weight)
{
  *num    = intact ? (r - length) * length * volume * beta : 0.0;
  *weight = length * length * volume * beta;
}

/// Strain energy of one bond per unit volume of each end [N mm / mm^6]:
/// w = 1/2 c g psi (s - s*)^2 |xi|; the pair energy is w V_i V_j beta and the strain-energy
/// density of point i is W_i = 1/2 sum_j w_ij V_j beta_ij.
inline double BondEnergy(double c, double g, double mech_stretch, double length, bool intact) { return intact ? 0.5 * c * g * mech_stretch * mech_stretch * length : 0.0; }

/// Damage of a point from its bond sums (paper Eq 16): D = 1 - sum psi V beta / sum V beta.
inline double Damage(double intact_sum, double total_sum) { return total_sum > 0 ? 1.0 - intact_sum / total_sum : 0.0; }

} // namespace pdshrink
