#include "pdshrink/equilibrium.h"

#include <algorithm>

namespace pdshrink {

void MechLoad::Reset(const BondOperator &op)
{
  const PetscInt n = op.NumOwned();
  body.assign(3 * (size_t)n, 0.0);
  u_bc.assign(3 * (size_t)n, 0.0);
  fixed.assign(3 * (size_t)n, 0);
  for (PetscInt i = 0; i < n; ++i)
    if (!op.Active()[i]) fixed[3 * i] = fixed[3 * i + 1] = fixed[3 * i + 2] = 1;
  has_bc = false;
}

PetscErrorCode MechLoad::IsZero(const BondOperator &op, bool *zero) const
{
  PetscFunctionBeginUser;
  const double *u4  = op.State();
  int           any = 0;
  for (PetscInt i = 0; i < op.NumOwned() && !any; ++i) any = u4[4 * i + 3] != 0.0;
  for (size_t k = 0; k < body.size() && !any; ++k) any = body[k] != 0.0 || (fixed[k] == 2 && u_bc[k] != 0.0);
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &any, 1, MPI_INT, MPI_MAX, op.Comm()));
  *zero = !any;
  PetscFunctionReturn(0);
}

} // namespace pdshrink
