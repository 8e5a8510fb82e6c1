// Fracture energy of the lattice. A bond broken at s - s* = s0 releases w V V beta with
// w = 1/2 c g s0^2 |xi| (energy per unit volume squared). Summed over the pairs crossing a lattice
// plane x = const between two layers (d_x cells of points per offset with d_x > 0, 1/dx^2 points
// per unit area), the energy per unit area of a bulk plane is
//   G = 1/2 c s0^2 dx^4 sum_{s: d_x > 0} d_x beta_s |xi_s|,
// which is 0.967 G0 with the linear partial-volume factor and the lattice calibration (docs/model.md §2.4);
// over 18 horizons m = 3.015 ... 11.515 it tends to G0 of the class like 1/m (fit extrapolated).
// A notched bar pulled apart by prescribed end displacements must separate along the notch plane:
// no broken bond away from it (besides a few at the grips' corners), and the crack's broken-bond
// energy between the plane sum (the cheapest cut) and the energy of all bonds near the plane; the
// plane sum of the finite section, extrapolated in 1/side from two sections, is the bulk value.
#include <gtest/gtest.h>

#include "mech_test_util.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

namespace {
// The bulk (001) plane sum per area over G0 for the horizon factor m (dx 0.2).
double BulkPlaneSum(double m)
{
  GeomOptions g;
  g.specimen.type         = SPECIMEN_BOX;
  g.specimen.lx           = 1.4;
  g.specimen.ly           = 1.4;
  g.specimen.lz           = 1.4;
  g.specimen.drying_faces = 0;
  g.dx                    = 0.2;
  g.m                     = m;
  g.shell_layers          = 0;
  PartitionOptions part;
  Domain           d;
  if (LogRegister() || d.Build(PETSC_COMM_WORLD, g, part, nullptr)) return -1;
  Materials           mat;
  const BondConstants bc  = mat.Constants(d.delta, d.calibration);
  double              sum = 0;
  for (const auto &e : d.stencil.entries)
    if (e.d[0] > 0) sum += e.d[0] * e.beta * e.length;
  return 0.5 * bc.c[BOND_PASTE] * bc.s0[BOND_PASTE] * bc.s0[BOND_PASTE] * std::pow(d.dx, 4) * sum / mat.paste.G0;
}
} // namespace

TEST(MechFracture, BulkPlaneEnergyIsLatticeValue)
{
  const double G = BulkPlaneSum(3.015);
  PetscPrintf(PETSC_COMM_WORLD, "  bulk (001) plane: G = %.4f G0 at m = 3.015\n", G);
  EXPECT_NEAR(G, 0.967, 0.001);
  // G0 of the class is the continuum limit (m -> infinity at fixed delta): the discrete sum misses
  // the partial volumes at the horizon's edge, a share of order 1/m, and jitters by about 1 % with
  // the lattice points that fall near that edge. Least-squares fit G/G0 = G_inf + C/m over
  // m = 3.015, 3.515, ..., 11.515 (18 horizons): G_inf must be 1 within three standard errors of
  // the fit (the scatter about the 1/m law; measured G_inf = 1.0012, standard error 0.0043).
  double S[5] = {0, 0, 0, 0, 0}, mv[18], gv[18];
  for (int k = 0; k < 18; ++k) {
    mv[k] = 3.015 + 0.5 * k, gv[k] = k ? BulkPlaneSum(mv[k]) : G;
    const double x = 1 / mv[k];
    S[0] += 1, S[1] += x, S[2] += x * x, S[3] += gv[k], S[4] += x * gv[k];
  }
  const double det = S[0] * S[2] - S[1] * S[1], Ginf = (S[2] * S[3] - S[1] * S[4]) / det, C = (S[0] * S[4] - S[1] * S[3]) / det;
  double       rss = 0;
  for (int k = 0; k < 18; ++k) rss += std::pow(gv[k] - Ginf - C / mv[k], 2);
  const double se = std::sqrt(rss / (18 - 2) * S[2] / det);
  PetscPrintf(PETSC_COMM_WORLD, "  plane sum vs m: %.4f (m 3.015) ... %.4f (m 11.515) G0; fit G_inf %.4f + %.4f/m, standard error of G_inf %.4f, rms scatter %.4f\n", gv[0], gv[17], Ginf, C, se,
              std::sqrt(rss / 18));
  EXPECT_NEAR(Ginf, 1.0, 3 * se);
  EXPECT_LT(se, 0.01); // the fit is informative
}

namespace {

struct NotchedResult {
  double    broken = 0, plane = 0, plane_nog = 0, broken_nog = 0, D = 0, Fmax = 0, F = 0; // energies per area / G0
  PetscInt  steps = 0;
  long long pairs = 0, notch = 0, off_zone = 0;
  double    crack = 0, grips = 0; // broken-bond energy within delta of the plane (notch included), next to the grips, per area / G0
  double    zone = 0;             // energy of all bonds with an end within delta of the plane, per area / G0
};

// A notched bar L x w x w (dx 0.2) pulled apart by prescribed end displacements until separated.
PetscErrorCode PullNotched(double w, MechBreakMode mode, bool run, NotchedResult *res)
{
  PetscFunctionBeginUser;
  const double L = 4.0, dx = 0.2, x0 = 0.5 * L;
  Domain       d;
  PetscCall(mechtest::BuildBox(PETSC_COMM_WORLD, L, w, w, dx, 0, true, nullptr, &d));
  Materials           mat;
  const BondConstants bc = mat.Constants(d.delta, d.calibration);
  MechOptions         opt;
  opt.rtol       = 1e-5;
  opt.break_max  = 40; // a crack grows from the notch tip instead of breaking every tie at once
  opt.max_passes = 1000;
  opt.break_mode = mode;
  // During mode breaks on the ADR iterate once the residual is below break_rtol x load. With the
  // default gate (1e-2) and break_max 40 this single crack is path-unstable: a round-off change of
  // the force sum (portable vs AVX-512 kernel, padded point-group rows) decides between a clean
  // separation (about 2,000 pairs) and a second crack (about 4,100 pairs, 2.3 G0). At 1e-4 all
  // kernels give 2,048 pairs and 1.08 G0 (measured), so the test checks the mode, not the luck.
  opt.break_rtol = 1e-4;
  Mechanics mech;
  PetscCall(mech.Setup(d, mat, opt));
  // Energy of all bonds crossing the plane x = x0, with and without g (directed sums / 2).
  auto bond_energy = [&](PetscInt i, int32_t b) {
    const auto &e = d.stencil.entries[d.StencilOf(i, b)];
    return 0.5 * bc.c[BOND_PASTE] * bc.s0[BOND_PASTE] * bc.s0[BOND_PASTE] * e.length * d.volume * d.volume * e.beta;
  };
  // The crack's zone: bonds with an end within delta of the plane.
  auto near_plane = [&](double xi, double xj) { return std::min(std::fabs(xi - x0), std::fabs(xj - x0)) < d.delta; };
  // Notch: the plane's bonds between points of the first layer at the y = 0 face.
  auto   notch  = [&](const double *xi, const double *xj) { return xi[0] < x0 && xj[0] > x0 && xi[1] < dx && xj[1] < dx; };
  double loc[5] = {0, 0, 0, 0, 0}, sum[5];
  for (PetscInt i = 0; i < d.n_owned; ++i)
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      const int32_t j = d.Partner(i, b);
      if (!(d.Flags(i, b) & BOND_MECH)) continue;
      const double wb = bond_energy(i, b);
      if ((d.x[3 * i] - x0) * (d.x[3 * j] - x0) < 0) loc[0] += 0.5 * wb * d.MechCorrection(i, b), loc[1] += 0.5 * wb;
      if (notch(&d.x[3 * i], &d.x[3 * j]) || notch(&d.x[3 * j], &d.x[3 * i])) loc[2] += 0.5 * wb * d.MechCorrection(i, b), loc[3] += 0.5 * wb;
      if (near_plane(d.x[3 * i], d.x[3 * j])) loc[4] += 0.5 * wb * d.MechCorrection(i, b);
    }
  PetscCallMPI(MPI_Allreduce(loc, sum, 5, MPI_DOUBLE, MPI_SUM, d.comm));
  if (!run) { // the plane sums only
    const double norm = w * w * mat.paste.G0;
    res->plane = sum[0] / norm, res->plane_nog = sum[1] / norm, res->zone = sum[4] / norm;
    PetscFunctionReturn(0);
  }
  PetscInt64 n_notch;
  PetscCall(mech.BreakBondsIf(notch, &n_notch));
  MechRegion left, right;
  left.hi[0]           = d.delta;
  right.lo[0]          = L - d.delta;
  const double zero[3] = {0, 0, 0};
  double       D = 0, Fmax = 0, F[3] = {0, 0, 0};
  PetscInt     steps = 0;
  for (steps = 1; steps <= 120; ++steps) {
    D += (Fmax > 0 && F[0] < 0.5 * Fmax) ? 1e-3 : 2.5e-4; // coarser steps once the crack has run
    const double ud[3] = {D, 0, 0};
    PetscCall(mech.ClearLoads());
    PetscCall(mech.AddDisplacementBC(left, 7u, zero));
    PetscCall(mech.AddDisplacementBC(right, 7u, ud));
    PetscInt   passes;
    PetscInt64 nb;
    PetscCall(mech.RelaxAndBreak(&passes, &nb));
    PetscCall(mech.PlaneForce(0, x0, F));
    Fmax = std::max(Fmax, F[0]);
    if (F[0] < 1e-3 * Fmax && mech.NumBrokenPairs() > n_notch) break;
  }
  double Eg, E0;
  PetscCall(mech.BrokenBondEnergy(&Eg, &E0));
  // Broken bonds by where they lie: an end within delta of the plane (the crack), else an end
  // within delta of a grip's inner face (the clamped corners, where g reaches 4, break a few),
  // else anywhere in the gauge length (a second crack or a branch).
  BondBits broken(d.NumBonds());
  mech.BrokenDomainBonds(&broken);
  double bl[3] = {0, 0, 0}, bg[3]; // energy near the plane (with g), next to the grips, count elsewhere
  for (PetscInt i = 0; i < d.n_owned; ++i)
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      if (!broken[b]) continue;
      const double xi = d.x[3 * i], xj = d.x[3 * d.Partner(i, b)];
      if (near_plane(xi, xj)) bl[0] += 0.5 * bond_energy(i, b) * d.MechCorrection(i, b);
      else if (std::min(xi, xj) < 2 * d.delta || std::max(xi, xj) > L - 2 * d.delta) bl[1] += 0.5 * bond_energy(i, b) * d.MechCorrection(i, b);
      else bl[2] += 1;
    }
  PetscCallMPI(MPI_Allreduce(bl, bg, 3, MPI_DOUBLE, MPI_SUM, d.comm));
  res->crack = bg[0] / (w * w * mat.paste.G0), res->grips = bg[1] / (w * w * mat.paste.G0);
  const long long goff = (long long)bg[2];
  res->off_zone        = goff;
  // Notch bonds carry the same critical energy: added from the plane sum's share.
  const double norm = w * w * mat.paste.G0;
  res->broken = (Eg + sum[2]) / norm, res->broken_nog = (E0 + sum[3]) / norm;
  res->plane = sum[0] / norm, res->plane_nog = sum[1] / norm, res->zone = sum[4] / norm;
  res->D = D, res->Fmax = Fmax, res->F = F[0], res->steps = steps;
  res->pairs = (long long)mech.NumBrokenPairs(), res->notch = (long long)n_notch;
  PetscFunctionReturn(0);
}

} // namespace

// Both breaking strategies: relax-then-break passes, and breaking on the ADR iterate (during).
class NotchedBar : public ::testing::TestWithParam<MechBreakMode> {};

TEST_P(NotchedBar, SeparatesAlongOnePlane)
{
  NotchedResult r, wide;
  ASSERT_EQ(PullNotched(1.2, GetParam(), true, &r), 0);
  ASSERT_EQ(PullNotched(2.4, GetParam(), false, &wide), 0);
  PetscPrintf(PETSC_COMM_WORLD,
              "  notched bar 4 x 1.2 x 1.2, dx 0.2, break mode %s: separated at step %d (D = %.4f mm, peak force %.4f N = %.3f MPa); broken pairs %lld (notch %lld), directed broken bonds "
              "elsewhere in the gauge length %lld\n"
              "  broken-bond energy per area: %.4f G0 with g, %.4f G0 without; plane sum: %.4f G0 with g (%.4f at a 2.4 mm section), %.4f G0 without; bonds with an end within delta of the plane %.4f "
              "G0; broken "
              "there %.4f G0, next to the grips %.4f G0\n",
              MechBreakModes[GetParam()], (int)r.steps, r.D, r.Fmax, r.Fmax / 1.44, r.pairs, r.notch, r.off_zone, r.broken, r.broken_nog, r.plane, wide.plane, r.plane_nog, r.zone, r.crack, r.grips);
  EXPECT_LE(r.F, 1e-3 * r.Fmax); // separated (residual bridging below 0.1 % of the peak)
  // One crack at the notch plane: no broken bond in the gauge length outside the horizon of the
  // plane (a second crack or a branch would break bonds there; the path-unstable default gate of
  // the during mode gives such a second crack, see above). Besides the crack, only bonds next to
  // the grips' corners break (measured 0.020-0.021 G0 per area).
  EXPECT_EQ(r.off_zone, 0);
  // The crack's energy is bracketed by geometry: at least the bonds crossing the plane (the
  // cheapest cut through the lattice: a stepped cut adds the bonds of its steps), at most all
  // bonds with an end within delta of it. Measured 1.057 G0 (during) and 1.228 G0 (passes, whose
  // path under break_max depends on round-off-level ties between rank counts) against 0.928 and
  // 5.68 G0.
  EXPECT_GE(r.crack, r.plane);
  EXPECT_LE(r.crack, r.zone);
  // The energy release counted by Mechanics (critical energy of each bond it breaks) is the
  // same bonds' energy: the crack's, the grips' and the notch's (broken before the load).
  EXPECT_NEAR(r.broken, r.crack + r.grips, 1e-9 * r.broken);
  // The plane sum of a finite section: the bulk lattice value 0.967 G0 (the hand sum above) less
  // the surface layers, whose share falls like delta/side; extrapolated from the 1.2 and 2.4 mm
  // sections at that order it must give the bulk value within half the first-order correction
  // (the next-order remainder), as in test_mech_bar. Measured 0.9278 / 0.9464: 0.9650.
  const double corr = wide.plane - r.plane, inf = wide.plane + corr;
  PetscPrintf(PETSC_COMM_WORLD, "  plane sum extrapolated to an infinite section: %.4f G0 (bulk lattice 0.9672, bound %.4f)\n", inf, 0.5 * std::fabs(corr));
  EXPECT_NEAR(inf, 0.9672, 0.5 * std::fabs(corr));
}

INSTANTIATE_TEST_SUITE_P(MechFracture, NotchedBar, ::testing::Values(MECH_BREAK_PASSES, MECH_BREAK_DURING),
                         [](const ::testing::TestParamInfo<MechBreakMode> &i) { return std::string(MechBreakModes[i.param]); });
