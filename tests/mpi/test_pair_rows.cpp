// Pair datasets written and read in chunks (the broken bonds of the output and the checkpoint):
// every rank's rows land in rank order whatever the chunk, and the keys read back are the rows'.
#include <gtest/gtest.h>

#include <petscsys.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "pdshrink/checkpoint.h"
#include "pdshrink/io.h"

using namespace pdshrink;

namespace {
/// Rank r holds 3 r + 4 rows (a, a + 1 + r) with a = 1000 r + 7 i: counts that differ between ranks,
/// so a rank runs out of chunks before the others.
struct TestRows : PairRows {
  int     rank;
  int64_t n, next = 0;
  explicit TestRows(int r) : rank(r), n(3 * r + 4) {}
  static int64_t A(int r, int64_t i) { return 1000 * r + 7 * i; }
  int64_t        Count() const override { return n; }
  size_t         Next(int64_t *rows, size_t max) override
  {
    size_t k = 0;
    for (; next < n && k < max; ++next, ++k) rows[2 * k] = A(rank, next), rows[2 * k + 1] = A(rank, next) + 1 + rank;
    return k;
  }
};
} // namespace

TEST(PairRows, ChunkedWriteAndKeysReadBack)
{
  PetscMPIInt rank, size;
  MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
  MPI_Comm_size(PETSC_COMM_WORLD, &size);
  const int64_t N = 100000;
  // The expected rows, in rank order, from the rule alone.
  std::vector<int64_t> rows, keys;
  for (int r = 0; r < size; ++r)
    for (int64_t i = 0; i < 3 * r + 4; ++i) rows.push_back(TestRows::A(r, i)), rows.push_back(TestRows::A(r, i) + 1 + r);
  for (size_t p = 0; 2 * p < rows.size(); ++p) keys.push_back(rows[2 * p] * N + rows[2 * p + 1]);
  std::sort(keys.begin(), keys.end());
  for (size_t chunk : {(size_t)1, (size_t)2, (size_t)5, kPairChunk}) {
    char path[PETSC_MAX_PATH_LEN];
    std::snprintf(path, sizeof path, "test_pair_rows_np%d_c%zu.h5", size, chunk);
    {
      H5Checked f;
      ASSERT_EQ(0, f.Create(PETSC_COMM_WORLD, path));
      TestRows src(rank);
      ASSERT_EQ(0, f.WritePairs("/pairs", src, chunk));
      ASSERT_EQ(0, f.Close());
    }
    // Rank 0 reads the dataset serially: the rows in rank order.
    if (!rank) {
      hid_t   file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT), ds = H5Dopen2(file, "/pairs", H5P_DEFAULT), fs = H5Dget_space(ds);
      hsize_t dims[2];
      ASSERT_EQ(2, H5Sget_simple_extent_dims(fs, dims, nullptr));
      ASSERT_EQ(dims[0] * 2, rows.size());
      std::vector<int64_t> got(rows.size());
      ASSERT_GE(H5Dread(ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, got.data()), 0);
      H5Sclose(fs), H5Dclose(ds), H5Fclose(file);
      EXPECT_EQ(got, rows) << "chunk " << chunk;
    }
    // Every rank reads the keys back, in chunks of another size.
    {
      H5Checked            f;
      std::vector<int64_t> got;
      ASSERT_EQ(0, f.Open(PETSC_COMM_WORLD, path));
      ASSERT_EQ(0, f.ReadPairKeys("/pairs", N, &got, chunk == 1 ? 3 : 1));
      ASSERT_EQ(0, f.Close());
      EXPECT_EQ(got, keys) << "chunk " << chunk;
    }
    MPI_Barrier(PETSC_COMM_WORLD);
    if (!rank) std::remove(path);
  }
}
