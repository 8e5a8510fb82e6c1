#include "pdshrink/ddsum.h"

#include <vector>

namespace pdshrink {

namespace {
// MPI reduction of double-double pairs: the rounded sum does not depend on the reduction order.
MPI_Datatype g_dd_type = MPI_DATATYPE_NULL;
MPI_Op       g_dd_op   = MPI_OP_NULL;

void DDReduce(void *in, void *inout, int *len, MPI_Datatype *)
{
  const double *a = (const double *)in;
  double       *b = (double *)inout;
  for (int i = 0; i < *len; ++i) DDCombine(&b[2 * i], &b[2 * i + 1], a[2 * i], a[2 * i + 1]);
}

PetscErrorCode DDSetup()
{
  PetscFunctionBeginUser;
  if (g_dd_op != MPI_OP_NULL) PetscFunctionReturn(0);
  PetscCallMPI(MPI_Type_contiguous(2, MPI_DOUBLE, &g_dd_type));
  PetscCallMPI(MPI_Type_commit(&g_dd_type));
  PetscCallMPI(MPI_Op_create(DDReduce, 1, &g_dd_op));
  PetscFunctionReturn(0);
}
} // namespace

PetscErrorCode DDAllreduce(MPI_Comm comm, double *pairs, int n)
{
  PetscFunctionBeginUser;
  PetscCall(DDSetup());
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, pairs, n, g_dd_type, g_dd_op, comm));
  for (int i = 0; i < n; ++i) pairs[2 * i] += pairs[2 * i + 1], pairs[2 * i + 1] = 0;
  PetscFunctionReturn(0);
}

PetscErrorCode DDSum(MPI_Comm comm, const double *local, int n, double *sums)
{
  PetscFunctionBeginUser;
  double              buf[16];
  std::vector<double> big;
  double             *p = buf;
  if (2 * n > 16) big.resize(2 * (size_t)n), p = big.data();
  for (int i = 0; i < 2 * n; ++i) p[i] = local[i];
  PetscCall(DDAllreduce(comm, p, n));
  for (int i = 0; i < n; ++i) sums[i] = p[2 * i];
  PetscFunctionReturn(0);
}

} // namespace pdshrink
