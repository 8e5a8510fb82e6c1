// Fracture energy of the lattice. A bond broken at s - s* = s0 releases w V V beta with
// w = 1/2 c g s0^2 |xi| (energy per unit volume squared). Summed over the pairs crossing a lattice
// plane x = const between two layers (d_x cells of points per offset with d_x > 0, 1/dx^2 points
// per unit area), the energy per unit area of a bulk plane is
//   G = 1/2 c s0^2 dx^4 sum_{s: d_x > 0} d_x beta_s |xi_s|,
// which is 0.967 G0 with the linear partial-volume factor and the lattice calibration (docs/model.md §2.4).
// A notched bar pulled apart by prescribed end displacements must break exactly the bonds of one
// plane, so the energy of the broken bonds per unit area equals the plane sum.
#include <gtest/gtest.h>

#include "mech_test_util.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

TEST(MechFracture, BulkPlaneEnergyIsLatticeValue)
{
  Domain d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 1.4, 1.4, 1.4, 0.2, 0, false, nullptr, &d), 0);
  Materials           mat;
  const BondConstants bc  = mat.Constants(d.delta, d.calibration);
  double              sum = 0;
  for (const auto &e : d.stencil.entries)
    if (e.d[0] > 0) sum += e.d[0] * e.beta * e.length;
  const double G = 0.5 * bc.c[BOND_PASTE] * bc.s0[BOND_PASTE] * bc.s0[BOND_PASTE] * std::pow(d.dx, 4) * sum;
  PetscPrintf(PETSC_COMM_WORLD, "  bulk (001) plane: G = %.5f N/mm = %.4f G0\n", G, G / mat.paste.G0);
  EXPECT_NEAR(G / mat.paste.G0, 0.967, 0.001);
}

// Both breaking strategies: relax-then-break passes, and breaking on the ADR iterate (during).
class NotchedBar : public ::testing::TestWithParam<MechBreakMode> {};

TEST_P(NotchedBar, SeparatesAlongOnePlane)
{
  const double L = 4.0, w = 1.2, dx = 0.2, x0 = 0.5 * L;
  Domain       d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, L, w, w, dx, 0, true, nullptr, &d), 0);
  Materials           mat;
  const BondConstants bc = mat.Constants(d.delta, d.calibration);
  MechOptions         opt;
  opt.rtol       = 1e-5;
  opt.break_max  = 40; // a crack grows from the notch tip instead of breaking every tie at once
  opt.max_passes = 1000;
  opt.break_mode = GetParam();
  // During mode breaks on the ADR iterate once the residual is below break_rtol x load. With the
  // default gate (1e-2) and break_max 40 this single crack is path-unstable: a round-off change of
  // the force sum (portable vs AVX-512 kernel, padded point-group rows) decides between a clean
  // separation (about 2,000 pairs) and a second crack (about 4,100 pairs, 2.3 G0). At 1e-4 all
  // kernels give 2,048 pairs and 1.08 G0 (measured), so the test checks the mode, not the luck.
  opt.break_rtol = 1e-4;
  Mechanics mech;
  ASSERT_EQ(mech.Setup(d, mat, opt), 0);
  // Energy of all bonds crossing the plane x = x0, with and without g (directed sums / 2).
  double loc[2] = {0, 0}, plane[2];
  for (PetscInt i = 0; i < d.n_owned; ++i)
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      const int32_t j = d.bond_partner[b];
      if (!(d.bond_flags[b] & BOND_MECH) || (d.x[3 * i] - x0) * (d.x[3 * j] - x0) > 0) continue;
      const auto  &e  = d.stencil.entries[d.bond_stencil[b]];
      const double wb = 0.5 * bc.c[BOND_PASTE] * bc.s0[BOND_PASTE] * bc.s0[BOND_PASTE] * e.length * d.volume * d.volume * e.beta;
      loc[0] += 0.5 * wb * d.g_mech[b], loc[1] += 0.5 * wb;
    }
  MPI_Allreduce(loc, plane, 2, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
  const double area = w * w;
  // Notch: the plane's bonds between points of the first layer at the y = 0 face.
  PetscInt64 n_notch;
  auto       notch = [&](const double *xi, const double *xj) { return xi[0] < x0 && xj[0] > x0 && xi[1] < dx && xj[1] < dx; };
  ASSERT_EQ(mech.BreakBondsIf(notch, &n_notch), 0);
  MechRegion left, right;
  left.hi[0]           = d.delta;
  right.lo[0]          = L - d.delta;
  const double zero[3] = {0, 0, 0};
  ASSERT_EQ(mech.AddDisplacementBC(left, 7u, zero), 0);
  double   D = 0, Fmax = 0, F[3] = {0, 0, 0};
  PetscInt steps = 0;
  for (steps = 1; steps <= 120; ++steps) {
    D += (Fmax > 0 && F[0] < 0.5 * Fmax) ? 1e-3 : 2.5e-4; // coarser steps once the crack has run
    const double ud[3] = {D, 0, 0};
    ASSERT_EQ(mech.ClearLoads(), 0);
    ASSERT_EQ(mech.AddDisplacementBC(left, 7u, zero), 0);
    ASSERT_EQ(mech.AddDisplacementBC(right, 7u, ud), 0);
    PetscInt   passes;
    PetscInt64 nb;
    ASSERT_EQ(mech.RelaxAndBreak(&passes, &nb), 0);
    ASSERT_EQ(mech.PlaneForce(0, x0, F), 0);
    Fmax = std::max(Fmax, F[0]);
    if (F[0] < 1e-3 * Fmax && mech.NumBrokenPairs() > n_notch) break;
  }
  double Eg, E0;
  ASSERT_EQ(mech.BrokenBondEnergy(&Eg, &E0), 0);
  // Notch bonds carry the same critical energy; add them from the plane sum's share.
  double nloc[2] = {0, 0}, nsum[2];
  for (PetscInt i = 0; i < d.n_owned; ++i)
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      const int32_t j = d.bond_partner[b];
      if (!(d.bond_flags[b] & BOND_MECH) || !(notch(&d.x[3 * i], &d.x[3 * j]) || notch(&d.x[3 * j], &d.x[3 * i]))) continue;
      const auto  &e  = d.stencil.entries[d.bond_stencil[b]];
      const double wb = 0.5 * bc.c[BOND_PASTE] * bc.s0[BOND_PASTE] * bc.s0[BOND_PASTE] * e.length * d.volume * d.volume * e.beta;
      nloc[0] += 0.5 * wb * d.g_mech[b], nloc[1] += 0.5 * wb;
    }
  MPI_Allreduce(nloc, nsum, 2, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
  const double G0 = mat.paste.G0;
  PetscPrintf(PETSC_COMM_WORLD,
              "  notched bar %g x %g x %g, dx %g, break mode %s: separated at step %d (D = %.4f mm, peak force %.4f N = %.3f MPa); broken pairs %lld (notch %lld)\n"
              "  broken-bond energy per area: %.4f G0 with g, %.4f G0 without; plane sum: %.4f G0 with g, %.4f G0 without (bulk lattice 0.967)\n",
              L, w, w, dx, MechBreakModes[GetParam()], (int)steps, D, Fmax, Fmax / area, (long long)mech.NumBrokenPairs(), (long long)n_notch, (Eg + nsum[0]) / area / G0, (E0 + nsum[1]) / area / G0,
              plane[0] / area / G0, plane[1] / area / G0);
  EXPECT_LE(F[0], 1e-3 * Fmax); // separated (residual bridging below 0.1 % of the peak)
  // The crack is not a perfect lattice plane: near the notch and the faces a few off-plane bonds
  // break too (measured at dx 0.2: 1.31 x the plane sum at 1 rank, 1.33 at 3 ranks: the path under
  // break_max depends on round-off-level ties, which differ between rank counts). Bound [1, 1.4].
  EXPECT_GE((Eg + nsum[0]) / plane[0], 1.0);
  EXPECT_LE((Eg + nsum[0]) / plane[0], 1.4);
  // The plane energy per area, with g, is the lattice value 0.967 G0 within 5 % (surface layers).
  EXPECT_NEAR(plane[0] / area / G0, 0.967, 0.05);
}

INSTANTIATE_TEST_SUITE_P(MechFracture, NotchedBar, ::testing::Values(MECH_BREAK_PASSES, MECH_BREAK_DURING),
                         [](const ::testing::TestParamInfo<MechBreakMode> &i) { return std::string(MechBreakModes[i.param]); });
