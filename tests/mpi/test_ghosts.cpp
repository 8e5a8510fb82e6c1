// Fields computed through the ghost exchange equal the serial result at any rank count.
#include <gtest/gtest.h>

#include <cmath>

#include "pdshrink/domain.h"
#include "pdshrink/log.h"

using namespace pdshrink;

namespace {
/// Serial reference for a point: the sum over stored-bond partners of their coordinates and of
/// a scalar (natural id), computed from the lattice alone.
void Reference(const Domain &d, PetscInt l, double sx[3], double *sid)
{
  int i, j, k;
  d.lattice.Cell(d.natural[l], &i, &j, &k);
  sx[0] = sx[1] = sx[2] = *sid = 0;
  for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
    const int *o = d.stencil.entries[d.StencilOf(l, b)].d;
    double     x[3];
    d.lattice.Coordinates(i + o[0], j + o[1], k + o[2], x);
    for (int a = 0; a < 3; ++a) sx[a] += x[a];
    *sid += (double)d.lattice.NaturalId(i + o[0], j + o[1], k + o[2]);
  }
}
} // namespace

TEST(Ghosts, PartnerSumsMatchSerial)
{
  ASSERT_EQ(0, LogRegister());
  GeomOptions g;
  g.dx = 0.4; // 32,691 points: quick at 3 ranks
  PartitionOptions p;
  Domain           d;
  ASSERT_EQ(d.Build(PETSC_COMM_WORLD, g, p, nullptr), 0);
  Vec v3, v1;
  ASSERT_EQ(0, d.CreateGhostVec(3, &v3));
  ASSERT_EQ(0, d.CreateGhostVec(1, &v1));
  {
    PetscScalar *a3, *a1;
    ASSERT_EQ(0, VecGetArray(v3, &a3));
    ASSERT_EQ(0, VecGetArray(v1, &a1));
    for (PetscInt l = 0; l < d.n_owned; ++l) {
      for (int a = 0; a < 3; ++a) a3[3 * l + a] = d.x[3 * l + a];
      a1[l] = (double)d.natural[l];
    }
    ASSERT_EQ(0, VecRestoreArray(v3, &a3));
    ASSERT_EQ(0, VecRestoreArray(v1, &a1));
  }
  for (Vec v : {v3, v1}) {
    ASSERT_EQ(0, VecGhostUpdateBegin(v, INSERT_VALUES, SCATTER_FORWARD));
    ASSERT_EQ(0, VecGhostUpdateEnd(v, INSERT_VALUES, SCATTER_FORWARD));
  }
  Vec l3, l1;
  ASSERT_EQ(0, VecGhostGetLocalForm(v3, &l3));
  ASSERT_EQ(0, VecGhostGetLocalForm(v1, &l1));
  const PetscScalar *a3, *a1;
  ASSERT_EQ(0, VecGetArrayRead(l3, &a3));
  ASSERT_EQ(0, VecGetArrayRead(l1, &a1));
  int bad = 0;
  for (PetscInt l = 0; l < d.n_owned; ++l) {
    double sx[3] = {0, 0, 0}, sid = 0, rx[3], rid;
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
      const int32_t q = d.Partner(l, b);
      for (int a = 0; a < 3; ++a) sx[a] += a3[3 * q + a];
      sid += a1[q];
    }
    Reference(d, l, rx, &rid);
    for (int a = 0; a < 3; ++a)
      if (std::fabs(sx[a] - rx[a]) > 1e-12 * (1 + std::fabs(rx[a]))) ++bad;
    if (sid != rid) ++bad;
    // Ghost coordinates held by the Domain equal the exchanged ones.
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
      const int32_t q = d.Partner(l, b);
      for (int a = 0; a < 3; ++a)
        if (a3[3 * q + a] != d.x[3 * q + a]) ++bad;
    }
  }
  ASSERT_EQ(0, VecRestoreArrayRead(l3, &a3));
  ASSERT_EQ(0, VecRestoreArrayRead(l1, &a1));
  ASSERT_EQ(0, VecGhostRestoreLocalForm(v3, &l3));
  ASSERT_EQ(0, VecGhostRestoreLocalForm(v1, &l1));
  ASSERT_EQ(0, VecDestroy(&v3));
  ASSERT_EQ(0, VecDestroy(&v1));
  int bad_all = 0;
  MPI_Allreduce(&bad, &bad_all, 1, MPI_INT, MPI_SUM, PETSC_COMM_WORLD);
  EXPECT_EQ(bad_all, 0);
  // Ghosts are exactly the off-rank partners: every ghost is referenced by some bond.
  std::vector<char> used(d.n_ghost, 0);
  for (PetscInt l = 0; l < d.n_owned; ++l)
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b)
      if (d.Partner(l, b) >= d.n_owned) used[d.Partner(l, b) - d.n_owned] = 1;
  int unused = 0;
  for (char u : used) unused += !u;
  EXPECT_EQ(unused, 0);
  // Global counts do not depend on the partition.
  EXPECT_EQ(d.n_global, 32691);
  EXPECT_EQ(d.n_specimen_points, 18045);
  // Rows stored implicitly (every stencil entry a bond): from the lattice alone, a specimen point
  // of homogeneous paste whose every stencil cell is an active point (a shell point has no bond to
  // another shell point, so its row is never full).
  int64_t full = 0;
  for (int64_t id = 0; id < d.lattice.NumPoints(); ++id) {
    int i, j, k;
    d.lattice.Cell(id, &i, &j, &k);
    if (!d.lattice.IsSpecimen(i, j, k)) continue;
    bool all = true;
    for (const auto &e : d.stencil.entries) all = all && d.lattice.NaturalId(i + e.d[0], j + e.d[1], k + e.d[2]) >= 0;
    full += all;
  }
  EXPECT_GT(full, 0);
  EXPECT_EQ(d.n_full_rows, full);
}

// The partition balances the force sweep: every owned specimen point costs the sweep a full padded
// row, the shell nothing. Weighting METIS by every lattice pair (-part_balance lattice) gives the
// ranks that hold the end caps' shell too few specimen points: at 3 ranks 1.106 here (dx 0.4) and
// 1.097 in sweep work on the paper lattice, against 1.001 and 1.004 with the stored rows
// (bench_force prints the sweep work per rank).
TEST(Ghosts, PartitionBalancesSpecimenPoints)
{
  ASSERT_EQ(0, LogRegister());
  PetscMPIInt size;
  MPI_Comm_size(PETSC_COMM_WORLD, &size);
  GeomOptions g;
  g.dx = 0.4;
  double imb[2];
  for (int mode = 0; mode < 2; ++mode) {
    PartitionOptions p;
    p.balance = mode ? PART_BALANCE_STORED : PART_BALANCE_LATTICE;
    Domain d;
    ASSERT_EQ(d.Build(PETSC_COMM_WORLD, g, p, nullptr), 0);
    double spec = 0;
    for (PetscInt l = 0; l < d.n_owned; ++l) spec += d.phase[l] != PHASE_SHELL;
    double mx = spec, sum = spec;
    MPI_Allreduce(MPI_IN_PLACE, &mx, 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD);
    MPI_Allreduce(MPI_IN_PLACE, &sum, 1, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD);
    imb[mode] = mx / (sum / size);
  }
  // Blocks of 2^3 cells against about 6,000 specimen points per rank at 3 ranks.
  PetscCallAbort(PETSC_COMM_WORLD, PetscPrintf(PETSC_COMM_WORLD, "specimen points, max / mean over %d ranks: %.4f (lattice weights), %.4f (stored rows)\n", size, imb[0], imb[1]));
  EXPECT_LE(imb[1], 1.01) << "stored-row weights; lattice weights give " << imb[0];
  if (size == 3) {
    EXPECT_GT(imb[0], 1.05) << "the lattice weights were expected to unbalance the specimen points here";
  }
}
