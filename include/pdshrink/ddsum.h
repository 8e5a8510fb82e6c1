#pragma once
/// Deterministic sums: double-double (Knuth TwoSum) accumulation, whose rounded result does not
/// depend on the order of the terms, and its MPI reduction (src/ddsum.cpp), so a global sum is the
/// same bits on any rank count. Used by the mechanics (ADR passes, rigid modes, energies) and the
/// flow (water balance).
#include <mpi.h>
#include <petscsys.h>
#ifdef __AVX512F__
#include <immintrin.h>
#endif

namespace pdshrink {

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
template <int L> inline void DDAddLanes(double *__restrict hi, double *__restrict lo, const double *__restrict b)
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

/// In-place global double-double sum of n (hi, lo) pairs over comm: on return pairs[2 i] holds the
/// rounded sum and pairs[2 i + 1] = 0. The same bits for any rank count. Collective.
PetscErrorCode DDAllreduce(MPI_Comm comm, double *pairs, int n);

/// Global double-double sum of n locally accumulated (hi, lo) pairs: sums[i] = rounded sum of pair
/// i over comm (local is not modified). Collective.
PetscErrorCode DDSum(MPI_Comm comm, const double *local, int n, double *sums);

} // namespace pdshrink
