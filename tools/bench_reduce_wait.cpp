static const char help[] = "The wait at a global reduction after a memory-bound pass of the same size on every rank: the machine's share\n"
                           "of the ADR's MechAdrReduce time. Each iteration every rank runs a STREAM triad over its own arrays\n"
                           "(-bench_doubles per array; the default, 6e6, takes about as long as one rank's force sweep of the paper\n"
                           "lattice on 2 ranks) and then the ADR's one reduction (21 doubles). Per rank: the median and mean of the\n"
                           "pass and of the wait. The work is the same on every rank, so any wait is the machine's (cores that run\n"
                           "the same pass at different speeds, or descheduled), not the partition's.\n"
                           "Run: mpirun -n 2 build/bench_reduce_wait [-bench_doubles 6000000] [-bench_iters 600]\n";
#include <algorithm>
#include <cstdio>
#include <vector>

#include <petscsys.h>

int main(int argc, char **argv)
{
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  PetscInt n = 6000000, iters = 600;
  PetscCall(PetscOptionsGetInt(nullptr, nullptr, "-bench_doubles", &n, nullptr));
  PetscCall(PetscOptionsGetInt(nullptr, nullptr, "-bench_iters", &iters, nullptr));
  PetscCheck(n >= 1000 && n <= 200000000, PETSC_COMM_WORLD, PETSC_ERR_ARG_OUTOFRANGE, "-bench_doubles %" PetscInt_FMT " is out of range [1000, 2e8]", n);
  PetscCheck(iters >= 11 && iters <= 1000000, PETSC_COMM_WORLD, PETSC_ERR_ARG_OUTOFRANGE, "-bench_iters %" PetscInt_FMT " is out of range [11, 1e6]", iters);
  int rank, size;
  PetscCallMPI(MPI_Comm_rank(PETSC_COMM_WORLD, &rank));
  PetscCallMPI(MPI_Comm_size(PETSC_COMM_WORLD, &size));
  std::vector<double> a(n, 1.0), b(n, 2.0), c(n, 0.0), pass(iters), wait(iters);
  double              s[21], g[21];
  for (PetscInt k = 0; k < iters; ++k) {
    const double t0 = MPI_Wtime();
    for (PetscInt i = 0; i < n; ++i) c[i] = a[i] + 1.0001 * b[i];
    for (int j = 0; j < 21; ++j) s[j] = c[(7 * k + j) % n];
    const double t1 = MPI_Wtime();
    PetscCallMPI(MPI_Allreduce(s, g, 21, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD));
    const double t2 = MPI_Wtime();
    pass[k] = t1 - t0, wait[k] = t2 - t1;
  }
  auto mean = [](const std::vector<double> &x) {
    double m = 0;
    for (double v : x) m += v;
    return m / (double)x.size();
  };
  auto median = [](std::vector<double> x) {
    std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
    return x[x.size() / 2];
  };
  char line[256];
  std::snprintf(line, sizeof line, "rank %d of %d: pass median %.3f ms, mean %.3f ms; wait median %.3f ms, mean %.3f ms (%.1f %% of the pass) [sum %g]\n", rank, size, 1e3 * median(pass),
                1e3 * mean(pass), 1e3 * median(wait), 1e3 * mean(wait), 100 * mean(wait) / mean(pass), g[0]);
  PetscCall(PetscSynchronizedPrintf(PETSC_COMM_WORLD, "%s", line));
  PetscCall(PetscSynchronizedFlush(PETSC_COMM_WORLD, PETSC_STDOUT));
  PetscCall(PetscFinalize());
  return 0;
}
