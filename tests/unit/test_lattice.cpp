// Lattice, stencil and bond counts against the values docs/model.md §2 states for the paper's cylinder.
#include <gtest/gtest.h>

#include <cmath>

#include "pdshrink/domain.h"
#include "pdshrink/log.h"

using namespace pdshrink;

TEST(Stencil, BulkCountsAndLatticeConstants)
{
  GeomOptions g; // m = 3.015, linear partial volumes
  Stencil     lin = Stencil::Build(g);
  EXPECT_EQ(lin.entries.size(), 122u);
  EXPECT_NEAR(lin.bulk_sum_xi / std::pow(g.dx, 4), 230.93, 0.005);
  EXPECT_NEAR(M_PI * std::pow(g.Delta(), 4) / lin.bulk_sum_xi, 1.1241, 1e-4);
  g.volume     = PV_FULL;
  Stencil full = Stencil::Build(g);
  EXPECT_EQ(full.entries.size(), 122u);
  EXPECT_NEAR(full.bulk_sum_xi / std::pow(g.dx, 4), 285.22, 0.005);
  EXPECT_NEAR(M_PI * std::pow(g.Delta(), 4) / full.bulk_sum_xi, 0.9102, 1e-4);
  g.volume    = PV_LINEAR_EXTENDED;
  Stencil ext = Stencil::Build(g);
  EXPECT_EQ(ext.entries.size(), 178u);
  // Mirror entries and partial-volume factors in [0,1].
  for (size_t s = 0; s < lin.entries.size(); ++s) {
    const auto &a = lin.entries[s], &b = lin.entries[lin.opposite[s]];
    for (int c = 0; c < 3; ++c) EXPECT_EQ(a.d[c], -b.d[c]);
    EXPECT_GT(a.beta, 0.0);
    EXPECT_LE(a.beta, 1.0);
  }
  // No bond offset has a component above 3 cells at m = 3.015 (why 3 shell layers suffice).
  EXPECT_EQ(lin.reach_cells, 3);
}

TEST(Lattice, PaperCylinderCounts)
{
  GeomOptions g;
  Lattice     lat;
  ASSERT_EQ(lat.Build(g), 0);
  EXPECT_EQ(lat.NumSpecimenPoints(), 143730);
  EXPECT_EQ(lat.NumPoints(), 197088);
  // 1597 points per specimen layer x 90 layers; 2053 per layer with the shell x 96 layers.
  int64_t layer = 0, layer_ext = 0;
  lat.ForEach([&](int i, int j, int k, int64_t) {
    if (k == 45 && lat.IsSpecimen(i, j, k)) ++layer;
    if (k == -1) ++layer_ext;
  });
  EXPECT_EQ(layer, 1597);
  EXPECT_EQ(layer_ext, 2053);
  // Natural id and cell are inverse to each other.
  for (int64_t id : {0L, 1L, 1000L, 98765L, 197087L}) {
    int i, j, k;
    lat.Cell(id, &i, &j, &k);
    EXPECT_EQ(lat.NaturalId(i, j, k), id);
  }
}

TEST(Lattice, SealedFacesHaveNoShell)
{
  GeomOptions g;
  g.specimen.drying_faces = FACE_LATERAL; // ends sealed: shell only around the mantle
  Lattice lat;
  ASSERT_EQ(lat.Build(g), 0);
  EXPECT_EQ(lat.NumSpecimenPoints(), 143730);
  EXPECT_EQ(lat.NumPoints(), 2053 * 90);
  g.specimen.drying_faces = 0;
  ASSERT_EQ(lat.Build(g), 0);
  EXPECT_EQ(lat.NumPoints(), 143730);
}

TEST(Domain, BondsShellAndSurfaceCorrection)
{
  ASSERT_EQ(0, LogRegister());
  GeomOptions      g;
  PartitionOptions p;
  Domain           d;
  ASSERT_EQ(d.Build(PETSC_COMM_SELF, g, p, nullptr), 0);
  EXPECT_EQ(d.n_global, 197088);
  EXPECT_EQ(d.n_specimen_points, 143730);
  EXPECT_EQ(d.n_shell_without_bond, 3864);
  // Bulk point: 122 bonds, all mechanical and flow, g = 1 for both physics.
  int bulk = 0;
  for (PetscInt l = 0; l < d.n_owned; ++l) {
    const double *x = &d.x[3 * l];
    const double  r = std::hypot(x[0], x[1]);
    if (r > 2.0 || x[2] < 4 || x[2] > 14) continue;
    ++bulk;
    ASSERT_EQ(d.bond_start[l + 1] - d.bond_start[l], 122);
    double sum = 0;
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
      ASSERT_TRUE(d.Flags(l, b) & BOND_MECH);
      ASSERT_TRUE(d.Flags(l, b) & BOND_FLOW);
      EXPECT_NEAR(d.MechCorrection(l, b), 1.0, 1e-6);
      EXPECT_NEAR(d.FlowCorrection(l, b), 1.0, 1e-6);
      const auto &e = d.stencil.entries[d.StencilOf(l, b)];
      sum += e.beta * e.length * d.volume;
    }
    EXPECT_NEAR(sum / std::pow(d.dx, 4), 230.93, 0.005);
  }
  EXPECT_GT(bulk, 1000);
  // Flow g = 1 next to the drying shell (all faces dry); mechanics g > 1 at free faces.
  double gm_max = 0, gf_dev = 0;
  for (PetscInt l = 0; l < d.n_owned; ++l)
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
      if (d.Flags(l, b) & BOND_MECH) gm_max = std::max(gm_max, (double)d.MechCorrection(l, b));
      if (d.Flags(l, b) & BOND_FLOW) gf_dev = std::max(gf_dev, std::fabs(d.FlowCorrection(l, b) - 1.0));
    }
  EXPECT_LT(gf_dev, 1e-6);
  EXPECT_GT(gm_max, 1.5);
  EXPECT_LT(gm_max, 4.5);
}

TEST(Domain, ShellTooThinFailsClearly)
{
  ASSERT_EQ(0, LogRegister());
  GeomOptions g;
  g.dx           = 0.4;
  g.shell_layers = 2;
  PartitionOptions p;
  Domain           d;
  ASSERT_EQ(0, PetscPushErrorHandler(PetscReturnErrorHandler, nullptr));
  const PetscErrorCode ierr = d.Build(PETSC_COMM_SELF, g, p, nullptr);
  ASSERT_EQ(0, PetscPopErrorHandler());
  EXPECT_EQ(ierr, PETSC_ERR_USER_INPUT);
  // Sealed faces need no shell at all.
  g.shell_layers          = 0;
  g.specimen.drying_faces = 0;
  Domain d2;
  EXPECT_EQ(d2.Build(PETSC_COMM_SELF, g, p, nullptr), 0);
  EXPECT_EQ(d2.n_global, d2.n_specimen_points);
}
