#pragma once
/// Free hygral shrinkage under a uniform free stretch s*: the exact field is the homogeneous
/// contraction u = s* (x - x_bar) about the centroid x_bar of the mechanical points (the ADR
/// removes the rigid modes about it), with zero force in every bond. Shared by the mechanics tests
/// (test_mech_hygral, test_mech_newton) and tools/bench_verify_grid.cpp.
#include <algorithm>
#include <cmath>

#include "pdshrink/domain.h"
#include "pdshrink/mechanics.h"

namespace pdshrink::reference {

/// max |u - u_exact| / max |u_exact| over the non-shell points of all ranks. Collective.
inline PetscErrorCode ContractionError(const Domain &d, const Mechanics &mech, double s_star, double *err)
{
  PetscFunctionBeginUser;
  double loc[4] = {0, 0, 0, 0}, glob[4];
  for (PetscInt i = 0; i < d.n_owned; ++i)
    if (d.phase[i] != PHASE_SHELL) {
      for (int a = 0; a < 3; ++a) loc[a] += d.x[3 * i + a];
      loc[3] += 1;
    }
  PetscCallMPI(MPI_Allreduce(loc, glob, 4, MPI_DOUBLE, MPI_SUM, d.comm));
  double em[2] = {0, 0}, gm[2];
  for (PetscInt i = 0; i < d.n_owned; ++i)
    if (d.phase[i] != PHASE_SHELL)
      for (int a = 0; a < 3; ++a) {
        const double ue = s_star * (d.x[3 * i + a] - glob[a] / glob[3]);
        em[0]           = std::max(em[0], std::fabs(mech.State()[4 * i + a] - ue));
        em[1]           = std::max(em[1], std::fabs(ue));
      }
  PetscCallMPI(MPI_Allreduce(em, gm, 2, MPI_DOUBLE, MPI_MAX, d.comm));
  *err = gm[0] / gm[1];
  PetscFunctionReturn(0);
}

} // namespace pdshrink::reference
