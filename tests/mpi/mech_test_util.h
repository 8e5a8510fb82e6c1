#pragma once
// Helpers shared by the mechanics MPI tests: box domains, phase functions, natural-order gathers.
#include <algorithm>
#include <cmath>
#include <vector>

#include "pdshrink/domain.h"
#include "pdshrink/log.h"
#include "pdshrink/mechanics.h"
#include "pdshrink/reference/box.h"

namespace mechtest {

using pdshrink::reference::BuildBox;
using pdshrink::reference::SpherePhase;

/// Gather nc values per owned point into natural order on rank 0 of d.comm (size nc n_global there).
inline PetscErrorCode GatherNatural(const pdshrink::Domain &d, const double *vals, int nc, std::vector<double> *out)
{
  PetscFunctionBeginUser;
  int              n = (int)d.n_owned;
  std::vector<int> counts(d.size), displ(d.size + 1, 0);
  PetscCallMPI(MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, d.comm));
  for (int r = 0; r < d.size; ++r) displ[r + 1] = displ[r] + counts[r];
  std::vector<int64_t> ids(d.rank == 0 ? displ[d.size] : 0);
  std::vector<int64_t> mine(d.natural.begin(), d.natural.begin() + n);
  PetscCallMPI(MPI_Gatherv(mine.data(), n, MPI_INT64_T, ids.data(), counts.data(), displ.data(), MPI_INT64_T, 0, d.comm));
  std::vector<double> all(d.rank == 0 ? (size_t)nc * displ[d.size] : 0);
  std::vector<int>    c2(d.size), d2(d.size);
  for (int r = 0; r < d.size; ++r) c2[r] = nc * counts[r], d2[r] = nc * displ[r];
  PetscCallMPI(MPI_Gatherv(vals, nc * n, MPI_DOUBLE, all.data(), c2.data(), d2.data(), MPI_DOUBLE, 0, d.comm));
  if (d.rank == 0) {
    out->assign((size_t)nc * d.n_global, 0.0);
    for (size_t k = 0; k < ids.size(); ++k)
      for (int c = 0; c < nc; ++c) (*out)[nc * ids[k] + c] = all[nc * k + c];
  }
  PetscFunctionReturn(0);
}

/// Owned displacement (3 per point) from the mechanics state.
inline std::vector<double> OwnedDisplacement(const pdshrink::Domain &d, const pdshrink::Mechanics &m)
{
  std::vector<double> u(3 * d.n_owned);
  for (PetscInt i = 0; i < d.n_owned; ++i)
    for (int a = 0; a < 3; ++a) u[3 * i + a] = m.State()[4 * i + a];
  return u;
}

/// Global max of a local value.
inline double GlobalMax(MPI_Comm comm, double v)
{
  double g = v;
  MPI_Allreduce(&v, &g, 1, MPI_DOUBLE, MPI_MAX, comm);
  return g;
}

} // namespace mechtest
