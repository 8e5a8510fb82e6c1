#include "pdshrink/equilibrium.h"

#include <algorithm>
#include <cmath>

namespace pdshrink {

void MechLoad::Reset(const BondOperator &op)
{
  const PetscInt n = op.NumOwned();
  std::vector<double>().swap(body);
  std::vector<double>().swap(u_bc);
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
  for (size_t k = 0; k < body.size() && !any; ++k) any = body[k] != 0.0;
  for (size_t k = 0; k < u_bc.size() && !any; ++k) any = fixed[k] == 2 && u_bc[k] != 0.0;
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &any, 1, MPI_INT, MPI_MAX, op.Comm()));
  *zero = !any;
  PetscFunctionReturn(0);
}

PetscErrorCode SetReferenceState(BondOperator &op, const MechLoad &load)
{
  PetscFunctionBeginUser;
  double *u4 = op.State();
  for (PetscInt i = 0; i < op.NumOwned(); ++i)
    for (int a = 0; a < 3; ++a) u4[4 * i + a] = load.fixed[3 * i + a] ? load.Prescribed(3 * i + a) : 0.0;
  PetscCall(op.GhostUpdate());
  PetscFunctionReturn(0);
}

PetscErrorCode SetOwnedDisplacement(BondOperator &op, const std::vector<double> &u3)
{
  PetscFunctionBeginUser;
  double *u4 = op.State();
  for (PetscInt i = 0; i < op.NumOwned(); ++i)
    for (int a = 0; a < 3; ++a) u4[4 * i + a] = u3[3 * i + a];
  PetscCall(op.GhostUpdate());
  PetscFunctionReturn(0);
}

double FreeMaxNorm(const std::vector<double> &f, const std::vector<uint8_t> &fixed, bool *bad)
{
  double m = 0;
  bool   b = false;
  for (size_t k = 0; k < f.size(); ++k) {
    if (fixed[k]) continue;
    const double a = std::fabs(f[k]);
    if (!(a < INFINITY)) b = true;
    else if (a > m) m = a;
  }
  *bad = b;
  return m;
}

PetscErrorCode ReferenceLoadNorm(BondOperator &op, const MechLoad &load, const std::vector<double> &u3, double *norm)
{
  PetscFunctionBeginUser;
  // The load at u_ref: prescribed values on constrained dofs, zero elsewhere.
  PetscCall(SetReferenceState(op, load));
  PetscCall(op.Evaluate(load.Body()));
  bool   bad;
  double m = FreeMaxNorm(op.Force(), load.fixed, &bad);
  if (bad) m = INFINITY;
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &m, 1, MPI_DOUBLE, MPI_MAX, op.Comm()));
  PetscCall(SetOwnedDisplacement(op, u3));
  *norm = m;
  PetscFunctionReturn(0);
}

} // namespace pdshrink
