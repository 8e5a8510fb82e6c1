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
#include <cmath>
#include <cstdint>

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

/// Combine two double-double values a += b, renormalised.
inline void DDCombine(double *ahi, double *alo, double bhi, double blo)
{
  double lo = *alo + blo;
  DDAdd(ahi, &lo, bhi);
  const double s = *ahi + lo; // fast two-sum renormalisation
  *alo           = lo - (s - *ahi);
  *ahi           = s;
}

} // namespace pdshrink
