#pragma once
/// Pointwise and bond kernels of the mechanics (pure math over raw arrays: no PETSc, no MPI).
/// Units: mm, N, MPa; force densities in N/mm^3.
///
/// Bond force density on i from j (MODEL.md "Mechanics", paper Eqs 12-16):
///   f_ij = c_ij g_ij psi_ij (s_ij - s*_ij) V_j beta_ij e_ij,   s = (|xi+eta| - |xi|)/|xi|,
///   e = (xi+eta)/|xi+eta|.  With k_b = c g psi V beta (one float per bond, 0 when broken) and
///   y = xi + eta, r = |y|:  f = k (s - s*) y/r = k [1/|xi| - (1 + s*)/r] y,
/// so a bond costs one sqrt and one division. The free stretch is s*_ij = h_i + h_j with the
/// per-point half free stretch h = s*_i/2 (hygral: h = alpha gamma S P/2, 0 at aggregates).
///
/// Data layout read by the sweeps:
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
/// Sweep kernels used by Mechanics (tools/NOTES_mech.md has the measurements):
///   MechForceBothEndsRows   portable; bitwise the same forces as MechForceBothEnds, but full rows
///                           (interior points: every stencil entry, in stencil order) read xi and
///                           1/|xi| contiguously from a structure-of-arrays table (MechRowTable).
///   MechForceBothEndsAvx512 (#ifdef __AVX512F__) 8 bonds per step with in-register lane sums in
///                           the LaneSum lane order, rsqrt14 + 2 Newton steps instead of sqrt and
///                           division; partition-independent bits, ~1e-13 relative to the portable.
#include <cmath>
#include <cstdint>
#include <vector>
#ifdef __AVX512F__
#include <immintrin.h>
#endif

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
  const double r  = std::sqrt(yx * yx + yy * yy + yz * yz);
  *r_out          = r;
  return r * tab4[3] - 1.0 - (ui[3] + uj[3]);
}

/// Force density of every owned point i in [i0, i1), each bond evaluated from both ends.
/// scratch: 3 arrays of at least (max row length rounded up to kMechLanes) doubles.
inline void MechForceBothEnds(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil,
                              const float *__restrict k, const double *__restrict tab, const double *__restrict u4, double *__restrict f, double *__restrict sx,
                              double *__restrict sy, double *__restrict sz)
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
      const double  r  = std::sqrt(yx * yx + yy * yy + yz * yz);
      const double  t  = (double)kp[q] * (tab[4 * s + 3] - (1.0 + (hi + u4[4 * j + 3])) / r);
      sx[q]            = t * yx;
      sy[q]            = t * yy;
      sz[q]            = t * yz;
    }
    const int mp = (m + kMechLanes - 1) / kMechLanes * kMechLanes;
    for (int q = m; q < mp; ++q) sx[q] = sy[q] = sz[q] = 0;
    f[3 * i]     = LaneSum(sx, mp);
    f[3 * i + 1] = LaneSum(sy, mp);
    f[3 * i + 2] = LaneSum(sz, mp);
  }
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

/// Bond breaking fused into a force sweep (break_mode during): a bond that is intact (k != 0) and
/// whose mechanical stretch s - s* reaches s0 of its class breaks on this iterate. It contributes no
/// force to this sweep and its CSR index is appended to out; the caller then marks it broken (k = 0)
/// before the next sweep. Both directed copies of a bond see the same stretch bits, so both ends
/// break it in the same sweep on any partition.
struct MechBreakSink {
  const uint8_t        *cls = nullptr;                        // bond class per CSR bond
  alignas(64) double    s0[8] = {0, 0, 0, 0, 0, 0, 0, 0};    // critical stretch per class
  std::vector<int32_t> *out = nullptr;                         // CSR indices of the bonds broken
};

/// MechForceBothEnds with contiguous table loads for full rows: the same arithmetic in the same
/// order, so bitwise the same forces (the portable kernel).
inline void MechForceBothEndsRows(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil,
                                  const float *__restrict k, const double *__restrict tab, const MechRowTable &rt, const double *__restrict u4, double *__restrict f,
                                  double *__restrict sx, double *__restrict sy, double *__restrict sz, const MechBreakSink *brk = nullptr)
{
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
        const double  r  = std::sqrt(yx * yx + yy * yy + yz * yz);
        const double  t  = (double)kp[q] * (il[q] - (1.0 + (hi + u4[4 * j + 3])) / r);
        sx[q]            = t * yx;
        sy[q]            = t * yy;
        sz[q]            = t * yz;
      }
    } else {
      // A surface row: with rows in stencil order (rt.n > 0) bond q goes to the slot of its stencil
      // entry, absent entries 0, so the lane sums are those of the padded row of the point groups.
      if (rt.n > 0)
        for (int32_t q = 0; q < rt.n; ++q) sx[q] = sy[q] = sz[q] = 0;
      for (int32_t q = 0; q < m; ++q) {
        const int32_t j  = p[q];
        const int     s  = sp[q], w = rt.n > 0 ? s : q;
        const double  yx = tab[4 * s] + (u4[4 * j] - uxi), yy = tab[4 * s + 1] + (u4[4 * j + 1] - uyi), yz = tab[4 * s + 2] + (u4[4 * j + 2] - uzi);
        const double  r  = std::sqrt(yx * yx + yy * yy + yz * yz);
        const double  t  = (double)kp[q] * (tab[4 * s + 3] - (1.0 + (hi + u4[4 * j + 3])) / r);
        sx[w]            = t * yx;
        sy[w]            = t * yy;
        sz[w]            = t * yz;
      }
    }
    if (brk) {
      // The breaking test of Mechanics::Break (the same stretch and ratio bits); a bond that
      // breaks drops out of this sweep's sum.
      for (int32_t q = 0; q < m; ++q) {
        if (kp[q] == 0.0f) continue;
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
  __m512d       y  = _mm512_maskz_rsqrt14_pd((__mmask8)0xFF, x);
  y                = _mm512_mul_pd(y, _mm512_fnmadd_pd(_mm512_mul_pd(hx, y), y, th));
  y                = _mm512_mul_pd(y, _mm512_fnmadd_pd(_mm512_mul_pd(hx, y), y, th));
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

/// The smallest critical stretch of the sink's classes (the breaking test's prefilter).
inline double MechMinS0(const MechBreakSink *brk)
{
  double m = brk->s0[0];
  for (int c = 1; c < 8; ++c) m = brk->s0[c] < m ? brk->s0[c] : m;
  return m;
}

/// Fused breaking test of 8 bonds whose lanes cand have a mechanical stretch ms at or above the
/// smallest s0: the lanes that are intact (k != 0) and reach s0 of their own class (cls, 8 bytes
/// read only for cand lanes; s0t the 8-entry class table).
inline __mmask8 MechBreakMask(__mmask8 cand, __m512d kk, __m512d ms, const uint8_t *cls, __m512d s0t)
{
  const __m512d s0 = _mm512_maskz_permutexvar_pd((__mmask8)0xFF, _mm512_maskz_cvtepu8_epi64(cand, _mm_maskz_loadu_epi8(cand, cls)), s0t);
  return _mm512_mask_cmp_pd_mask(_mm512_mask_cmp_pd_mask(cand, kk, _mm512_setzero_pd(), _CMP_NEQ_OQ), ms, s0, _CMP_GE_OQ);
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
inline void MechForceBothEndsAvx512T(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil,
                                     const float *__restrict k, const MechRowTable &rt, const double *__restrict u4, double *__restrict f, const MechBreakSink *brk,
                                     const int32_t *__restrict list = nullptr, const uint8_t *__restrict oct = nullptr)
{
  const int32_t noct = (rt.n + kMechLanes - 1) / kMechLanes;
  const __m512d zero = _mm512_setzero_pd();
  const __m512d s0t = kBreak ? _mm512_load_pd(brk->s0) : zero, s0min = _mm512_set1_pd(kBreak ? MechMinS0(brk) : 0.0);
  for (int32_t ii = i0; ii < i1; ++ii) {
    const int32_t  i   = list ? list[ii] : ii;
    const __m512d  uxi = _mm512_set1_pd(u4[4 * i]), uyi = _mm512_set1_pd(u4[4 * i + 1]), uzi = _mm512_set1_pd(u4[4 * i + 2]), hi = _mm512_set1_pd(u4[4 * i + 3]);
    const int32_t  b0 = start[i], m = start[i + 1] - b0;
    const int32_t *p  = partner + b0;
    const uint8_t *sp = stencil + b0;
    const float   *kp = k + b0;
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
        const __m256i j4 = _mm256_slli_epi32(_mm256_maskz_expandloadu_epi32(mk, p + q), 2);
        const __m512d kk = _mm512_maskz_cvtps_pd((__mmask8)0xFF, _mm256_maskz_expandloadu_ps(mk, kp + q));
        const __m512d il = _mm512_loadu_pd(rt.inv_len + 8 * o);
        const MechBond8 B = MechRowBond8(j4, kk, _mm512_loadu_pd(rt.x + 8 * o), _mm512_loadu_pd(rt.y + 8 * o), _mm512_loadu_pd(rt.z + 8 * o), il, uxi, uyi, uzi, hi, u4);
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
      const __m256i  j4  = _mm256_slli_epi32(_mm256_maskz_loadu_epi32(mk, p + q), 2);
      const __m512d  kk  = _mm512_maskz_cvtps_pd((__mmask8)0xFF, _mm256_maskz_loadu_ps(mk, kp + q));
      __m512d        tx, ty, tz, il;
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
        const __m512d  ms = _mm512_fmsub_pd(_mm512_mul_pd(B.r2, B.ri), il, B.oh);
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
inline void MechForceBothEndsAvx512(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil,
                                    const float *__restrict k, const MechRowTable &rt, const double *__restrict u4, double *__restrict f, const MechBreakSink *brk = nullptr,
                                    const int32_t *__restrict list = nullptr, const uint8_t *__restrict oct = nullptr)
{
  if (brk) MechForceBothEndsAvx512T<true>(i0, i1, start, partner, stencil, k, rt, u4, f, brk, list, oct);
  else MechForceBothEndsAvx512T<false>(i0, i1, start, partner, stencil, k, rt, u4, f, nullptr, list, oct);
}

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
  int32_t        n = 0, ns = 0;           // groups, stencil entries per (full) row
  const int32_t *rows  = nullptr;         // 8 local row indices per group (-1: a dummy lane, k = 0)
  const int32_t *self  = nullptr;         // SoA index of the group's first point
  const int32_t *base  = nullptr;         // ns SoA indices per group: partner of lane 0 for entry q
  const float   *k     = nullptr;         // 8 per (group, q): k of lane l (0 when broken)
  const uint8_t *cls   = nullptr;         // 8 per (group, q): bond class (fused breaking)
  const int32_t *start   = nullptr;       // CSR row starts and stencil entries (bond index of a broken lane)
  const uint8_t *stencil = nullptr;
  const double  *ux = nullptr, *uy = nullptr, *uz = nullptr, *h = nullptr; // SoA state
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

template <bool kBreak>
inline void MechForceGroupsAvx512T(const MechPointGroups &G, const MechRowTable &rt, double *__restrict f, const MechBreakSink *brk)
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
    auto bond = [&](int32_t q, int r) __attribute__((always_inline)) {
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
    const __m512d X = _mm512_add_pd(_mm512_add_pd(_mm512_add_pd(ax[0], ax[1]), _mm512_add_pd(ax[2], ax[3])), _mm512_add_pd(_mm512_add_pd(ax[4], ax[5]), _mm512_add_pd(ax[6], ax[7])));
    const __m512d Y = _mm512_add_pd(_mm512_add_pd(_mm512_add_pd(ay[0], ay[1]), _mm512_add_pd(ay[2], ay[3])), _mm512_add_pd(_mm512_add_pd(ay[4], ay[5]), _mm512_add_pd(ay[6], ay[7])));
    const __m512d Z = _mm512_add_pd(_mm512_add_pd(_mm512_add_pd(az[0], az[1]), _mm512_add_pd(az[2], az[3])), _mm512_add_pd(_mm512_add_pd(az[4], az[5]), _mm512_add_pd(az[6], az[7])));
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

/// Once-per-pair variant over a half CSR (row i holds the bonds with partner j > i, ghosts
/// included): adds the pair force to f_i and subtracts it from f_j (V_i = V_j on the lattice, so
/// f_ji = -f_ij). f has 3 entries per local point and must be zeroed by the caller; the ghost
/// entries receive contributions that the caller discards (cross-rank pairs are evaluated on both
/// ranks). Not bitwise partition-independent: the accumulation order into f_j follows the
/// numbering.
inline void MechForcePairOnce(int32_t i0, int32_t i1, const int32_t *__restrict start, const int32_t *__restrict partner, const uint8_t *__restrict stencil,
                              const float *__restrict k, const double *__restrict tab, const double *__restrict u4, double *__restrict f, double *__restrict sx,
                              double *__restrict sy, double *__restrict sz)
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
      const double  r  = std::sqrt(yx * yx + yy * yy + yz * yz);
      const double  t  = (double)kp[q] * (tab[4 * s + 3] - (1.0 + (hi + u4[4 * j + 3])) / r);
      sx[q]            = t * yx;
      sy[q]            = t * yy;
      sz[q]            = t * yz;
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

/// ADR fictitious mass contribution of one bond (Kilic & Madenci 2010 with the MODEL.md
/// Gershgorin bound): lambda_i = 1/4 SF sum_j c g beta V / |xi|, psi not applied.
inline double FictitiousMassTerm(double c, double g, double volume, double beta, double length) { return c * g * beta * volume / length; }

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

/// Critical bond energy (what a bond releases when it breaks at s - s* = s0) per unit volume^2.
inline double CriticalBondEnergy(double c, double g, double s0, double length) { return 0.5 * c * g * s0 * s0 * length; }

/// Damage of a point from its bond sums (paper Eq 16): D = 1 - sum psi V beta / sum V beta.
inline double Damage(double intact_sum, double total_sum) { return total_sum > 0 ? 1.0 - intact_sum / total_sum : 0.0; }

/// ADR damping (Kilic & Madenci 2010): c = 2 sqrt(num/den), num = sum u K u, den = sum u^2;
/// c = 0 when the Rayleigh quotient is not positive, 1.9 when c > 2.
inline double AdrDamping(double num, double den)
{
  if (!(den > 0) || !(num > 0)) return 0.0;
  const double c = 2.0 * std::sqrt(num / den);
  return c > 2.0 ? 1.9 : c;
}

/// Error-free sum (Knuth TwoSum) into a double-double accumulator (hi, lo): hi + lo carries the
/// sum to about 2^-106 relative, so the rounded result is independent of the summation order.
inline void DDAdd(double *hi, double *lo, double b)
{
  const double s  = *hi + b;
  const double bb = s - *hi;
  const double e  = (*hi - (s - bb)) + (b - bb);
  *hi             = s;
  *lo += e;
}

/// Lane-parallel DDAdd: lane l of (hi, lo) accumulates b[l]. The lanes are independent chains, so
/// the loop vectorises (one TwoSum latency per call instead of one per value); combine the lanes
/// with DDCombine at the end. Like any double-double sum, the rounded total does not depend on the
/// order (or the lane) in which the values came.
template <int L>
inline void DDAddLanes(double *__restrict hi, double *__restrict lo, const double *__restrict b)
{
  for (int l = 0; l < L; ++l) {
    const double s  = hi[l] + b[l];
    const double bb = s - hi[l];
    const double e  = (hi[l] - (s - bb)) + (b[l] - bb);
    hi[l]           = s;
    lo[l] += e;
  }
}

/// Combine two double-double values a += b, renormalised.
inline void DDCombine(double *ahi, double *alo, double bhi, double blo)
{
  double lo = *alo + blo;
  DDAdd(ahi, &lo, bhi);
  const double s = *ahi + lo; // fast two-sum renormalisation
  *alo           = lo - (s - *ahi);
  *ahi           = s;
}

/// Lanes of the ADR's vector passes: point i goes to lane i mod kAdrLanes of every accumulator.
constexpr int kAdrLanes = 8;

/// Double-double accumulators of the ADR passes: nq quantities of kAdrLanes lanes each.
template <int NQ>
struct AdrLaneSums {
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

/// Lane masks of the ADR's 8-point blocks: bit l of fm[3 b + a] is set when dof a of point 8 b + l
/// is free, bit l of am[b] when that point is active (rigid-body sums); nb = ceil(n/8) blocks.
inline void AdrLaneMasks(int32_t n, const uint8_t *__restrict fixed, const uint8_t *__restrict active, uint8_t *__restrict fm, uint8_t *__restrict am)
{
  for (int32_t b = 0; 8 * b < n; ++b) {
    unsigned f3[3] = {0, 0, 0}, a = 0;
    for (int l = 0; l < kAdrLanes && 8 * b + l < n; ++l) {
      const int32_t i = 8 * b + l;
      for (int q = 0; q < 3; ++q) f3[q] |= (unsigned)(fixed[3 * i + q] == 0) << l;
      a |= (unsigned)(active[i] != 0) << l;
    }
    fm[3 * b] = (uint8_t)f3[0], fm[3 * b + 1] = (uint8_t)f3[1], fm[3 * b + 2] = (uint8_t)f3[2], am[b] = (uint8_t)a;
  }
}

#ifdef __AVX512F__
/// TwoSum of 8 lanes into the double-double accumulator (h, l): DDAddLanes in registers.
inline void DDAdd8(__m512d *h, __m512d *l, __m512d t)
{
  const __m512d s  = _mm512_add_pd(*h, t);
  const __m512d bb = _mm512_sub_pd(s, *h);
  const __m512d e  = _mm512_add_pd(_mm512_sub_pd(*h, _mm512_sub_pd(s, bb)), _mm512_sub_pd(t, bb));
  *h               = s;
  *l               = _mm512_add_pd(*l, e);
}
#endif

/// ADR pass 1 over owned points [0, n), 8 points per block (a loop GCC vectorises): the max norm r
/// of the free force components (bad when one is not finite) and, when sums, the double-double sums
/// of u K u (quantity 0) and u u (1) over the free dofs with v != 0, K = -(F - F_prev)/(lambda v)
/// (Kilic & Madenci 2010). Each term is the same IEEE expression as a per-dof loop's, and a
/// double-double total does not depend on the lane a term came in, so the sums are those of any
/// other order or partition.
inline void AdrResidualSums(int32_t n, const double *__restrict f, const double *__restrict fp, const double *__restrict v, const double *__restrict u4,
                            const double *__restrict lambda, const uint8_t *__restrict fixed, const uint8_t *__restrict fmask, bool sums, double *r_out, bool *bad_out,
                            AdrLaneSums<2> *S)
{
  alignas(64) double r8[kAdrLanes] = {}, bad8[kAdrLanes] = {};
  auto term = [&](int32_t i, int a, int l) __attribute__((always_inline)) {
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
  };
#ifdef __AVX512F__
  // The same terms, 8 points at a time (one gather per array and component); the last block is
  // masked, so every point goes through the same arithmetic on any partition.
  (void)term, (void)fixed;
  const __m256i p3 = _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21), p4 = _mm256_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28);
  const __m512d zero = _mm512_setzero_pd(), inf = _mm512_set1_pd(INFINITY);
  __m512d       rv = zero, hK = zero, lK = zero, hU = zero, lU = zero;
  __mmask8      badm = 0;
  for (int32_t i0 = 0; i0 < n; i0 += kAdrLanes) {
    const int      L    = n - i0 < kAdrLanes ? n - i0 : kAdrLanes;
    const __mmask8 live = (__mmask8)((1u << L) - 1);
    const __m512d  lam  = _mm512_maskz_loadu_pd(live, lambda + i0);
    for (int a = 0; a < 3; ++a) {
      const __m256i  j3 = _mm256_add_epi32(p3, _mm256_set1_epi32(3 * i0 + a)), j4 = _mm256_add_epi32(p4, _mm256_set1_epi32(4 * i0 + a));
      const __mmask8 fr = fmask[3 * (i0 / kAdrLanes) + a];
      const __m512d  fk  = _mm512_mask_i32gather_pd(zero, live, j3, f, 8), fpk = _mm512_mask_i32gather_pd(zero, live, j3, fp, 8);
      const __m512d  vk  = _mm512_mask_i32gather_pd(zero, live, j3, v, 8), u = _mm512_mask_i32gather_pd(zero, live, j4, u4, 8);
      const __m512d  fa  = _mm512_abs_pd(fk);
      const __mmask8 fin = _mm512_mask_cmp_pd_mask(fr, fa, inf, _CMP_LT_OQ);
      badm               = (__mmask8)(badm | (fr & ~fin));
      rv                 = _mm512_mask_max_pd(rv, fin, rv, fa);
      const __mmask8 ok  = sums ? _mm512_mask_cmp_pd_mask(fr, vk, zero, _CMP_NEQ_UQ) : (__mmask8)0;
      const __m512d  Kk  = _mm512_maskz_div_pd(ok, _mm512_sub_pd(fpk, fk), _mm512_mul_pd(lam, vk));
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
  double r = 0;
  bool   bad = false;
  for (int l = 0; l < kAdrLanes; ++l) r = r8[l] > r ? r8[l] : r, bad = bad || bad8[l] != 0;
  *r_out = r, *bad_out = bad;
}

/// ADR pass 2: v^{n+1/2} = a v^{n-1/2} + b F/lambda (first: F/(2 lambda)) on free dofs, 0 on
/// fixed ones. rigid: the sums of v (quantities 0-2) and of r x v (3-5, r = x - xbar) over the
/// active points; otherwise u += v here.
inline void AdrVelocityStep(int32_t n, bool first, double a, double b, const double *__restrict f, const double *__restrict lambda, const uint8_t *__restrict fixed,
                            const uint8_t *__restrict active, const uint8_t *__restrict fmask, const uint8_t *__restrict amask, const double *__restrict X, const double xbar[3],
                            bool rigid, double *__restrict v, double *__restrict u4, AdrLaneSums<6> *S)
{
  const double cx = xbar[0], cy = xbar[1], cz = xbar[2];
  auto point = [&](int32_t i, int l) __attribute__((always_inline)) {
    double w[3];
    for (int q = 0; q < 3; ++q) {
      const int32_t k = 3 * i + q;
      w[q] = fixed[k] ? 0.0 : first ? f[k] / (2 * lambda[i]) : a * v[k] + b * f[k] / lambda[i];
      v[k] = w[q];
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
  // The same arithmetic, 8 points at a time; the last block masked (as in AdrResidualSums).
  (void)point, (void)fixed, (void)active;
  const __m256i p3 = _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21), p4 = _mm256_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28);
  const __m512d va = _mm512_set1_pd(a), vb = _mm512_set1_pd(b), two = _mm512_set1_pd(2.0), zero = _mm512_setzero_pd();
  const __m512d c3[3] = {_mm512_set1_pd(cx), _mm512_set1_pd(cy), _mm512_set1_pd(cz)};
  __m512d hs[6], ls[6];
  for (int q = 0; q < 6; ++q) hs[q] = ls[q] = zero;
  for (int32_t i0 = 0; i0 < n; i0 += kAdrLanes) {
    const int      L    = n - i0 < kAdrLanes ? n - i0 : kAdrLanes;
    const __mmask8 live = (__mmask8)((1u << L) - 1);
    const __m512d  lam  = _mm512_mask_loadu_pd(_mm512_set1_pd(1.0), live, lambda + i0);
    __m512d        w[3], x[3];
    for (int q = 0; q < 3; ++q) {
      const __m256i  j3 = _mm256_add_epi32(p3, _mm256_set1_epi32(3 * i0 + q));
      const __mmask8 fm = fmask[3 * (i0 / kAdrLanes) + q];
      const __m512d fk = _mm512_mask_i32gather_pd(zero, live, j3, f, 8);
      const __m512d nv = first ? _mm512_div_pd(fk, _mm512_mul_pd(two, lam)) : _mm512_add_pd(_mm512_mul_pd(va, _mm512_mask_i32gather_pd(zero, live, j3, v, 8)), _mm512_div_pd(_mm512_mul_pd(vb, fk), lam));
      w[q]             = _mm512_maskz_mov_pd((__mmask8)fm, nv);
      _mm512_mask_i32scatter_pd(v, live, j3, w[q], 8);
      if (rigid) x[q] = _mm512_sub_pd(_mm512_mask_i32gather_pd(zero, live, j3, X, 8), c3[q]);
      else {
        const __m256i j4 = _mm256_add_epi32(p4, _mm256_set1_epi32(4 * i0 + q));
        _mm512_mask_i32scatter_pd(u4, live, j4, _mm512_add_pd(_mm512_mask_i32gather_pd(zero, live, j4, u4, 8), w[q]), 8);
      }
    }
    if (rigid) {
      const __mmask8 on = amask[i0 / kAdrLanes];
      for (int q = 0; q < 3; ++q) DDAdd8(&hs[q], &ls[q], _mm512_maskz_mov_pd(on, w[q]));
      DDAdd8(&hs[3], &ls[3], _mm512_maskz_sub_pd(on, _mm512_mul_pd(x[1], w[2]), _mm512_mul_pd(x[2], w[1])));
      DDAdd8(&hs[4], &ls[4], _mm512_maskz_sub_pd(on, _mm512_mul_pd(x[2], w[0]), _mm512_mul_pd(x[0], w[2])));
      DDAdd8(&hs[5], &ls[5], _mm512_maskz_sub_pd(on, _mm512_mul_pd(x[0], w[1]), _mm512_mul_pd(x[1], w[0])));
    }
  }
  for (int q = 0; q < 6; ++q) _mm512_store_pd(S->hi[q], hs[q]), _mm512_store_pd(S->lo[q], ls[q]);
#else
  (void)fmask, (void)amask;
  const int32_t nb = n / kAdrLanes * kAdrLanes;
  for (int32_t i0 = 0; i0 < nb; i0 += kAdrLanes) {
    for (int l = 0; l < kAdrLanes; ++l) point(i0 + l, l);
    if (rigid) S->Add();
  }
  for (int q = 0; q < 6; ++q)
    for (int l = 0; l < kAdrLanes; ++l) S->t[q][l] = 0.0;
  for (int32_t i = nb; i < n; ++i) point(i, i - nb);
  if (rigid) S->Add();
#endif
}

/// ADR pass 3 of a free specimen: remove the rigid velocity t + om x r from the active points'
/// v, then u += v on every owned point.
inline void AdrRigidMove(int32_t n, const double t[3], const double om[3], const uint8_t *__restrict active, const double *__restrict X, const double xbar[3],
                         double *__restrict v, double *__restrict u4)
{
  const double cx = xbar[0], cy = xbar[1], cz = xbar[2];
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
}

} // namespace pdshrink
