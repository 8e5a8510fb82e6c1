#include "pdshrink/cracks.h"

#include <array>
#include <cmath>
#include <vector>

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

PetscErrorCode MeasureCracks(const Domain &d, const BondBits *broken, const double *u, const double *h, CrackReport *rep)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.crack_measure, 0, 0, 0, 0));
  // Aggregate points of the whole lattice as a bitmap over natural ids (NumPoints/8 bytes, the
  // same on every rank): a bond midpoint's delta-ball reaches 1.5 delta from its end points, beyond
  // the ghosts, and the region must be a property of the pair, not of the partition.
  const int64_t        npts = d.lattice.NumPoints();
  std::vector<uint8_t> agg_bits((size_t)(npts + 7) / 8, 0);
  for (PetscInt l = 0; l < d.n_owned; ++l)
    if (d.phase[l] == PHASE_AGGREGATE) agg_bits[(size_t)(d.natural[l] >> 3)] |= (uint8_t)(1u << (d.natural[l] & 7));
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, agg_bits.data(), (int)agg_bits.size(), MPI_UNSIGNED_CHAR, MPI_BOR, d.comm));
  // Cell offsets o within delta of a midpoint base + p/2 (p in {0,1}^3: the parity of the bond
  // offset), one list per parity class, tolerance 1e-9 dx as for the bonds.
  std::vector<std::array<int, 3>> ball[8];
  {
    const int    R   = (int)std::ceil(d.delta / d.dx) + 1;
    const double rc2 = std::pow(d.delta / d.dx + 1e-9, 2);
    for (int pc = 0; pc < 8; ++pc)
      for (int oz = -R; oz <= R; ++oz)
        for (int oy = -R; oy <= R; ++oy)
          for (int ox = -R; ox <= R; ++ox) {
            const double ex = ox - 0.5 * (pc & 1), ey = oy - 0.5 * ((pc >> 1) & 1), ez = oz - 0.5 * ((pc >> 2) & 1);
            if (ex * ex + ey * ey + ez * ez <= rc2) ball[pc].push_back({ox, oy, oz});
          }
  }
  auto is_agg = [&](int i, int j, int k) {
    const int64_t id = d.lattice.NaturalId(i, j, k);
    return id >= 0 && ((agg_bits[(size_t)(id >> 3)] >> (id & 7)) & 1u);
  };
  // Midpoint of the pair (l, l + e.d) within delta of an aggregate point.
  auto near_aggregate = [&](PetscInt l, const StencilEntry &e) {
    int ci, cj, ck;
    d.lattice.CellOf(&d.x[3 * l], &ci, &cj, &ck);
    int       base[3], pc = 0;
    const int c[3] = {ci, cj, ck};
    for (int a = 0; a < 3; ++a) {
      const int fl = e.d[a] >= 0 ? e.d[a] / 2 : -((1 - e.d[a]) / 2); // floor(d/2)
      base[a]      = c[a] + fl;
      pc |= (e.d[a] - 2 * fl) << a;
    }
    for (const auto &o : ball[pc])
      if (is_agg(base[0] + o[0], base[1] + o[1], base[2] + o[2])) return true;
    return false;
  };

  double  acc[3][2] = {{0, 0}, {0, 0}, {0, 0}}; // region x (area weight, volume weight)
  int64_t nb[3] = {0, 0, 0}, damaged = 0;
  for (PetscInt l = 0; l < d.n_owned; ++l) {
    double vb_all = 0, vb_intact = 0;
    const Domain::BondRow row = d.Row(l);
    for (int32_t b = row.b0; b < row.b0 + row.n; ++b) {
      const int32_t q = row.Partner(b - row.b0);
      if (!(d.FlagsOf(l, q) & BOND_MECH)) continue;
      const auto &e   = d.stencil.entries[row.Stencil(b - row.b0)];
      const bool  brk = broken && (*broken)[b];
      vb_all += d.volume * e.beta;
      if (!brk) {
        vb_intact += d.volume * e.beta;
        continue;
      }
      // Each pair once: owned pairs from the smaller local index, cross-rank pairs from the smaller global index.
      const PetscInt gl = d.rstart + l, gq = q < d.n_owned ? d.rstart + q : d.ghosts[q - d.n_owned];
      if (gq < gl) continue;
      const double w    = (double)d.MechCorrection(l, b) * d.volume * d.volume * e.beta;
      double       open = 0;
      if (u) {
        const double xi[3] = {e.d[0] * d.dx, e.d[1] * d.dx, e.d[2] * d.dx};
        open               = BondOpening(xi, &u[3 * l], &u[3 * q], h ? h[l] + h[q] : 0.0, e.length);
      }
      double mid[3];
      for (int a = 0; a < 3; ++a) mid[a] = 0.5 * (d.x[3 * l + a] + d.x[3 * q + a]);
      int region = CRACK_INTERNAL;
      if (d.lattice.GetSpecimen().DistanceToDryingFace(mid) <= d.delta) region = CRACK_SURFACE;
      else if (d.phase[l] == PHASE_AGGREGATE || d.phase[q] == PHASE_AGGREGATE || near_aggregate(l, e)) region = CRACK_NEAR_AGGREGATE;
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
  PetscCall(PetscPrintf(
    comm, "Cracks at t = %g s: length %.4g mm, area %.4g mm^2, volume %.4g mm^3, mean width %.4g mm, L*w %.4g mm^2, %" PetscInt64_FMT " broken bonds, %" PetscInt64_FMT " points with D >= %g\n", time,
    t.length, t.area, t.volume, t.width, t.length * t.width, (PetscInt64)t.bonds, (PetscInt64)rep.damaged_points, rep.damage_threshold));
  for (int r = 0; r < 3; ++r) {
    const CrackMeasure &m = rep.region[r];
    PetscCall(PetscPrintf(comm, "  %-15s length %.4g mm, volume %.4g mm^3, mean width %.4g mm, %" PetscInt64_FMT " bonds\n", CrackRegionNames[r], m.length, m.volume, m.width, (PetscInt64)m.bonds));
  }
  PetscFunctionReturn(0);
}

} // namespace pdshrink
