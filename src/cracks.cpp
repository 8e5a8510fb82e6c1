#include "pdshrink/cracks.h"

#include <cmath>

#include "pdshrink/kernels_bond.h"
#include "pdshrink/log.h"

namespace pdshrink {

const char *const CrackRegionNames[] = {"surface", "near_aggregate", "internal", "total"};

void CrackConstants(const Domain &d, double *beta_A, double *beta_V)
{
  *beta_A = *beta_V = 0;
  for (const auto &e : d.stencil.entries) {
    if (e.d[2] <= 0) continue;
    const double xz = e.d[2] * d.dx;
    *beta_A += xz * d.volume * e.beta;
    *beta_V += xz * xz / e.length * d.volume * e.beta;
  }
}

PetscErrorCode MeasureCracks(const Domain &d, const uint8_t *broken, const double *u, const double *h, CrackReport *rep)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.crack_measure, 0, 0, 0, 0));
  const PetscInt nloc = d.n_owned + d.n_ghost;
  // Points that are, or are bonded to, an aggregate point (owned only; a bond's end points are
  // classified from the owned end and the partner's phase).
  std::vector<char> near_agg(nloc, 0);
  for (PetscInt l = 0; l < nloc; ++l) near_agg[l] = d.phase[l] == PHASE_AGGREGATE;
  for (PetscInt l = 0; l < d.n_owned; ++l)
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b)
      if ((d.bond_flags[b] & BOND_MECH) && d.phase[d.bond_partner[b]] == PHASE_AGGREGATE) near_agg[l] = 1;

  double  acc[3][2] = {{0, 0}, {0, 0}, {0, 0}}; // region x (area weight, volume weight)
  int64_t nb[3] = {0, 0, 0}, damaged = 0;
  for (PetscInt l = 0; l < d.n_owned; ++l) {
    double vb_all = 0, vb_intact = 0;
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
      if (!(d.bond_flags[b] & BOND_MECH)) continue;
      const auto   &e   = d.stencil.entries[d.bond_stencil[b]];
      const bool    brk = broken ? broken[b] != 0 : (d.bond_flags[b] & BOND_BROKEN) != 0;
      const int32_t q   = d.bond_partner[b];
      vb_all += d.volume * e.beta;
      if (!brk) {
        vb_intact += d.volume * e.beta;
        continue;
      }
      // Each pair once: owned pairs from the smaller local index, cross-rank pairs from the smaller global index.
      const PetscInt gl = d.rstart + l, gq = q < d.n_owned ? d.rstart + q : d.ghosts[q - d.n_owned];
      if (gq < gl) continue;
      const double w = (double)d.g_mech[b] * d.volume * d.volume * e.beta;
      double open = 0;
      if (u) {
        const double xi[3] = {e.d[0] * d.dx, e.d[1] * d.dx, e.d[2] * d.dx};
        open               = BondOpening(xi, &u[3 * l], &u[3 * q], h ? h[l] + h[q] : 0.0, e.length);
      }
      double mid[3];
      for (int a = 0; a < 3; ++a) mid[a] = 0.5 * (d.x[3 * l + a] + d.x[3 * q + a]);
      int region = CRACK_INTERNAL;
      if (d.lattice.GetSpecimen().DistanceToDryingFace(mid) <= d.delta) region = CRACK_SURFACE;
      else if (near_agg[l] || d.phase[q] == PHASE_AGGREGATE) region = CRACK_NEAR_AGGREGATE;
      acc[region][0] += w;
      acc[region][1] += w * open;
      ++nb[region];
    }
    if (d.phase[l] != PHASE_SHELL && vb_all > 0 && 1.0 - vb_intact / vb_all >= rep->damage_threshold) ++damaged;
  }
  double  gacc[6];
  int64_t loc_n[4] = {nb[0], nb[1], nb[2], damaged}, gn[4];
  PetscCallMPI(MPI_Allreduce(&acc[0][0], gacc, 6, MPI_DOUBLE, MPI_SUM, d.comm));
  PetscCallMPI(MPI_Allreduce(loc_n, gn, 4, MPI_INT64_T, MPI_SUM, d.comm));
  double bA, bV;
  CrackConstants(d, &bA, &bV);
  CrackMeasure &t = rep->region[CRACK_TOTAL];
  t               = CrackMeasure{};
  for (int r = 0; r < 3; ++r) {
    CrackMeasure &m = rep->region[r];
    m.area          = gacc[2 * r] / bA;
    m.volume        = gacc[2 * r + 1] / bV;
    m.length        = m.area / d.dx;
    m.width         = m.area > 0 ? m.volume / m.area : 0;
    m.bonds         = gn[r];
    t.area += m.area;
    t.volume += m.volume;
    t.bonds += m.bonds;
  }
  t.length            = t.area / d.dx;
  t.width             = t.area > 0 ? t.volume / t.area : 0;
  rep->damaged_points = gn[3];
  PetscCall(PetscLogEventEnd(g_log.crack_measure, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode PrintCracks(MPI_Comm comm, double time, const CrackReport &rep)
{
  PetscFunctionBeginUser;
  const CrackMeasure &t = rep.region[CRACK_TOTAL];
  PetscCall(PetscPrintf(comm, "Cracks at t = %g s: length %.4g mm, area %.4g mm^2, volume %.4g mm^3, mean width %.4g mm, L*w %.4g mm^2, %" PetscInt64_FMT " broken bonds, %" PetscInt64_FMT " points with D >= %g\n",
                        time, t.length, t.area, t.volume, t.width, t.length * t.width, (PetscInt64)t.bonds, (PetscInt64)rep.damaged_points, rep.damage_threshold));
  for (int r = 0; r < 3; ++r) {
    const CrackMeasure &m = rep.region[r];
    PetscCall(PetscPrintf(comm, "  %-15s length %.4g mm, volume %.4g mm^3, mean width %.4g mm, %" PetscInt64_FMT " bonds\n", CrackRegionNames[r], m.length, m.volume, m.width, (PetscInt64)m.bonds));
  }
  PetscFunctionReturn(0);
}

} // namespace pdshrink
