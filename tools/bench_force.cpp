static const char help[] = "Force-sweep throughput of the mechanics (directed bond evaluations per second per core) on the paper's lattice,\n"
                           "beside a STREAM-like triad, at 1 .. size ranks (sub-communicators of one run), and one ADR relaxation.\n"
                           "  f_ij = c g psi (s - s*) V beta e_ij,  one sqrt + one division per directed bond.\n"
                           "Run: mpirun -n 2 ./bench_force [-bench_sweeps 7] [-bench_adr 1] [-geom_dx 0.2] [-mech_monitor]\n";
#include <algorithm>
#include <cmath>
#include <vector>

#include <petscsys.h>

#include "pdshrink/domain.h"
#include "pdshrink/log.h"
#include "pdshrink/materials.h"
#include "pdshrink/mechanics.h"

using namespace pdshrink;

namespace {

double Median(std::vector<double> v)
{
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// STREAM triad a = b + s c on every rank of comm at once; returns the aggregate GB/s (median).
PetscErrorCode Triad(MPI_Comm comm, size_t n, int reps, double *gbs)
{
  PetscFunctionBeginUser;
  std::vector<double> a(n, 0.0), b(n, 1.0), c(n, 2.0);
  std::vector<double> t;
  PetscMPIInt         size;
  PetscCallMPI(MPI_Comm_size(comm, &size));
  for (int r = 0; r < reps + 1; ++r) {
    PetscCallMPI(MPI_Barrier(comm));
    const double t0 = MPI_Wtime();
    const double s  = 3.0 + r;
    for (size_t i = 0; i < n; ++i) a[i] = b[i] + s * c[i];
    double dt = MPI_Wtime() - t0;
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &dt, 1, MPI_DOUBLE, MPI_MAX, comm));
    if (r) t.push_back(dt);
  }
  volatile double sink = a[n / 2];
  (void)sink;
  *gbs = 24.0 * (double)n * size / Median(t) / 1e9;
  PetscFunctionReturn(0);
}

struct Row {
  int    ranks;
  double ms[2], rate[2], triad, adr_s, adr_ms_it;
  PetscInt adr_its;
  PetscInt64 bonds;
};

PetscErrorCode RunOn(MPI_Comm comm, const GeomOptions &geom, const PartitionOptions &part, const Materials &mat, const MechOptions &mopt, PetscInt sweeps, PetscBool adr, Row *row)
{
  PetscFunctionBeginUser;
  PetscMPIInt size;
  PetscCallMPI(MPI_Comm_size(comm, &size));
  row->ranks = size;
  Domain d;
  PetscCall(d.Build(comm, geom, part, nullptr));
  if (size == 1) PetscCall(d.PrintSummary());
  // A smooth, non-trivial state: drying-like free-stretch gradient and a small displacement.
  std::vector<double> sstar(d.n_owned), u(3 * d.n_owned);
  const Specimen &sp = geom.specimen;
  for (PetscInt i = 0; i < d.n_owned; ++i) {
    const double *x = &d.x[3 * i];
    sstar[i]        = -1e-3 * std::exp(-std::max(0.0, sp.DistanceToSurface(x)) / 0.5);
    for (int a = 0; a < 3; ++a) u[3 * i + a] = 1e-4 * std::sin(x[a] + a);
  }
  for (int kern = 0; kern < 2; ++kern) {
    MechOptions o = mopt;
    o.kernel      = (MechKernel)kern;
    Mechanics m;
    PetscCall(m.Setup(d, mat, o));
    PetscCall(m.SetFreeStretch(sstar.data()));
    PetscCall(m.SetDisplacement(u.data()));
    std::vector<double> t;
    for (PetscInt s = 0; s < sweeps + 1; ++s) {
      PetscCallMPI(MPI_Barrier(comm));
      const double t0 = MPI_Wtime();
      m.ForceSweep();
      double dt = MPI_Wtime() - t0;
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &dt, 1, MPI_DOUBLE, MPI_MAX, comm));
      if (s) t.push_back(dt); // first sweep warms caches and pages
    }
    PetscInt64 loc = m.LocalDirectedBonds(), glob;
    PetscCallMPI(MPI_Allreduce(&loc, &glob, 1, MPIU_INT64, MPI_SUM, comm));
    row->bonds     = glob;
    row->ms[kern]  = 1e3 * Median(t);
    row->rate[kern] = (double)glob / Median(t) / size;
    if (kern == 0 && adr) {
      PetscCall(m.SetDisplacement(nullptr));
      PetscCallMPI(MPI_Barrier(comm));
      const double t0 = MPI_Wtime();
      PetscCall(m.Relax());
      row->adr_s     = MPI_Wtime() - t0;
      row->adr_its   = m.Iterations();
      row->adr_ms_it = 1e3 * row->adr_s / std::max<PetscInt>(1, m.Iterations() + 2);
    }
  }
  PetscCall(Triad(comm, (size_t)1 << 23, 5, &row->triad));
  PetscFunctionReturn(0);
}

} // namespace

int main(int argc, char **argv)
{
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  PetscCall(LogRegister());
  GeomOptions      geom;
  PartitionOptions part;
  Materials        mat;
  MechOptions      mopt;
  PetscInt         sweeps = 7;
  PetscBool        adr    = PETSC_TRUE;
  PetscCall(GeomProcessOptions(PETSC_COMM_WORLD, &geom));
  PetscCall(PartitionProcessOptions(PETSC_COMM_WORLD, &part));
  PetscCall(MaterialsProcessOptions(PETSC_COMM_WORLD, &mat));
  PetscCall(MechProcessOptions(PETSC_COMM_WORLD, &mopt));
  PetscOptionsBegin(PETSC_COMM_WORLD, "bench_", "Force-sweep benchmark", "");
  PetscCall(PetscOptionsInt("-sweeps", "Timed sweeps per kernel (median reported) [-], >= 5", "", sweeps, &sweeps, nullptr));
  PetscCall(PetscOptionsBool("-adr", "Also time one ADR relaxation under a drying-like free-stretch gradient", "", adr, &adr, nullptr));
  PetscOptionsEnd();
  PetscCheck(sweeps >= 1, PETSC_COMM_WORLD, PETSC_ERR_USER_INPUT, "-bench_sweeps %" PetscInt_FMT " is out of range [1, inf)", sweeps);
  PetscMPIInt rank, size;
  PetscCallMPI(MPI_Comm_rank(PETSC_COMM_WORLD, &rank));
  PetscCallMPI(MPI_Comm_size(PETSC_COMM_WORLD, &size));
  std::vector<Row> rows;
  for (int k = 1; k <= size; ++k) {
    MPI_Comm sub;
    PetscCallMPI(MPI_Comm_split(PETSC_COMM_WORLD, rank < k ? 0 : MPI_UNDEFINED, rank, &sub));
    Row row{};
    if (sub != MPI_COMM_NULL) {
      PetscCall(RunOn(sub, geom, part, mat, mopt, sweeps, adr, &row));
      PetscCallMPI(MPI_Comm_free(&sub));
    }
    PetscCallMPI(MPI_Bcast(&row, sizeof row, MPI_BYTE, 0, PETSC_COMM_WORLD));
    rows.push_back(row);
  }
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\nForce sweep, %" PetscInt64_FMT " directed mechanical bonds (median of %" PetscInt_FMT " sweeps)\n", (PetscInt64)rows[0].bonds, sweeps));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "ranks | both_ends ms | bonds/s/core | eff  | pair_once ms | bonds/s/core | eff  | triad GB/s | ADR its | ADR s  | ms/it\n"));
  for (const Row &r : rows)
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%5d | %12.2f | %12.3e | %4.2f | %12.2f | %12.3e | %4.2f | %10.1f | %7d | %6.2f | %5.2f\n", r.ranks, r.ms[0], r.rate[0], r.rate[0] / rows[0].rate[0], r.ms[1], r.rate[1],
                          r.rate[1] / rows[0].rate[1], r.triad, (int)r.adr_its, r.adr_s, r.adr_ms_it));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "(pair_once evaluates each owned pair once; its rate counts directed bonds = 2 x pairs for comparison.)\n"));
  PetscCall(PetscFinalize());
  return 0;
}
