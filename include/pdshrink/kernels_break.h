#pragma once
/// Bond-breaking kernels (pure math: no PETSc, no MPI). A bond breaks irreversibly when its
/// mechanical stretch s - s* (BondMechanicalStretch, kernels_bond.h) reaches the critical stretch
/// s0 of its class (docs/model.md §3.4); it then releases CriticalBondEnergy.
#include <cstdint>
#include <vector>
#ifdef __AVX512F__
#include <immintrin.h>
#endif

namespace pdshrink {

/// Bond breaking fused into a force sweep (break_mode during): a bond that is intact (k != 0) and
/// whose mechanical stretch s - s* reaches s0 of its class breaks on this iterate. It contributes no
/// force to this sweep and its CSR index is appended to out; the caller then marks it broken (k = 0)
/// before the next sweep. Both directed copies of a bond see the same stretch bits, so both ends
/// break it in the same sweep on any partition.
struct MechBreakSink {
  const uint8_t *cls        = nullptr;                  // bond class per CSR bond
  alignas(64) double s0[8]  = {0, 0, 0, 0, 0, 0, 0, 0}; // critical stretch per class
  std::vector<int32_t> *out = nullptr;                  // CSR indices of the bonds broken
};

/// The smallest critical stretch of the sink's classes (the breaking test's prefilter).
inline double MechMinS0(const MechBreakSink *brk)
{
  double m = brk->s0[0];
  for (int c = 1; c < 8; ++c) m = brk->s0[c] < m ? brk->s0[c] : m;
  return m;
}

/// Critical bond energy (what a bond releases when it breaks at s - s* = s0) per unit volume^2.
inline double CriticalBondEnergy(double c, double g, double s0, double length) { return 0.5 * c * g * s0 * s0 * length; }

#ifdef __AVX512F__
/// Fused breaking test of 8 bonds whose lanes cand have a mechanical stretch ms at or above the
/// smallest s0: the lanes that are intact (k != 0) and reach s0 of their own class (cls, 8 bytes
/// read only for cand lanes; s0t the 8-entry class table).
inline __mmask8 MechBreakMask(__mmask8 cand, __m512d kk, __m512d ms, const uint8_t *cls, __m512d s0t)
{
  const __m512d s0 = _mm512_maskz_permutexvar_pd((__mmask8)0xFF, _mm512_maskz_cvtepu8_epi64(cand, _mm_maskz_loadu_epi8(cand, cls)), s0t);
  return _mm512_mask_cmp_pd_mask(_mm512_mask_cmp_pd_mask(cand, kk, _mm512_setzero_pd(), _CMP_NEQ_OQ), ms, s0, _CMP_GE_OQ);
}
#endif

} // namespace pdshrink
