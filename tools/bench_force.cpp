static const char help[] = "Force-sweep throughput of the mechanics (directed bond evaluations per second per core) on the paper's lattice,\n"
                           "beside a STREAM-like triad, at 1 .. size ranks (sub-communicators of one run), and one ADR relaxation.\n"
                           "Kernels: both_ends (AVX-512 when built with it), both_ends_portable, pair_once, and both_ends with the fused\n"
                           "breaking test (both_ends+break), and both_ends without point groups (rows only), alternated sweep by sweep.\n"
                           "  f_ij = c g psi (s - s*) V beta e_ij,  one sqrt + one division per directed bond.\n"
                           "Run: mpirun -n 2 ./bench_force [-bench_sweeps 7] [-bench_adr 1] [-bench_copies 1] [-bench_interleave 21] [-geom_dx 0.2] [-mech_monitor]\n";
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include <petscsys.h>

#include "bench_util.h"

#include "pdshrink/domain.h"
#include "pdshrink/log.h"
#include "pdshrink/materials.h"
#include "pdshrink/mechanics.h"

using namespace pdshrink;

namespace {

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

// The last entry is both_ends with the breaking test fused into the sweep (what every iteration of
// -mech_break_mode during does), with s0 = inf so that no bond breaks and the sweeps stay comparable.
// Entry 4 is both_ends without point groups (every row by the gather kernel), entry 5 the point
// groups sweeping every stencil entry (-mech_skip_empty_entries 0).
constexpr int    kNumKernels           = 6;
const MechKernel kKernels[kNumKernels] = {MECH_KERNEL_BOTH_ENDS, MECH_KERNEL_BOTH_ENDS_PORTABLE, MECH_KERNEL_PAIR_ONCE, MECH_KERNEL_BOTH_ENDS, MECH_KERNEL_BOTH_ENDS, MECH_KERNEL_BOTH_ENDS};
constexpr int    kFusedBreak = 3, kRowsOnly = 4, kAllEntries = 5;

struct Row {
  int         ranks, copies; // copies > 1: that many independent 1-rank runs at once (one per rank, MPI_COMM_SELF)
  double      ms[kNumKernels], rate[kNumKernels], triad, adr_s, adr_ms_it, adr_sweep_ms_it, maxrel, grouped, swept;
  PetscInt    adr_its;
  PetscInt64  bonds, adr_sweeps, skip_diff;
  int         avx512;
  const char *kind;
  // Per-rank spread of the default kernel: own median sweep time and lane slots + row bonds (work units).
  double ms_rank_min, ms_rank_max, work_rank_min, work_rank_max;
};

/// LAMMPS data file (atom_style peri, SI units) of the specimen points of a 1-rank Domain:
/// id type volume density x y z, coordinates in m.
PetscErrorCode WriteLammpsData(const Domain &d, const char *path)
{
  PetscFunctionBeginUser;
  FILE *fp = std::fopen(path, "w");
  PetscCheck(fp, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "cannot write %s", path);
  double     lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  PetscInt64 n = 0;
  for (PetscInt i = 0; i < d.n_owned; ++i) {
    if (d.phase[i] == PHASE_SHELL) continue;
    ++n;
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], d.x[3 * i + a]), hi[a] = std::max(hi[a], d.x[3 * i + a]);
  }
  const double s = 1e-3, pad = 2 * d.dx; // mm -> m
  std::fprintf(fp, "pdshrink specimen lattice, dx %g mm, %lld points\n\n%lld atoms\n1 atom types\n\n", d.dx, (long long)n, (long long)n);
  const char *ax[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) std::fprintf(fp, "%.9e %.9e %slo %shi\n", s * (lo[a] - pad), s * (hi[a] + pad), ax[a], ax[a]);
  std::fprintf(fp, "\nAtoms # peri\n\n");
  const double V  = std::pow(s * d.dx, 3);
  PetscInt64   id = 0;
  for (PetscInt i = 0; i < d.n_owned; ++i)
    if (d.phase[i] != PHASE_SHELL) std::fprintf(fp, "%lld 1 %.9e 2000 %.9e %.9e %.9e\n", (long long)++id, V, s * d.x[3 * i], s * d.x[3 * i + 1], s * d.x[3 * i + 2]);
  std::fclose(fp);
  PetscFunctionReturn(0);
}

/// Mechanics on d in a smooth, non-trivial state: a drying-like free-stretch gradient and a small
/// displacement.
PetscErrorCode SetupBenchState(const Domain &d, const GeomOptions &geom, const Materials &mat, const MechOptions &o, Mechanics *m)
{
  PetscFunctionBeginUser;
  std::vector<double> sstar(d.n_owned), u(3 * d.n_owned);
  const Specimen     &sp = geom.specimen;
  for (PetscInt i = 0; i < d.n_owned; ++i) {
    const double *x = &d.x[3 * i];
    sstar[i]        = -1e-3 * std::exp(-std::max(0.0, sp.DistanceToSurface(x)) / 0.5);
    for (int a = 0; a < 3; ++a) u[3 * i + a] = 1e-4 * std::sin(x[a] + a);
  }
  PetscCall(m->Setup(d, mat, o));
  PetscCall(m->SetFreeStretch(sstar.data()));
  PetscCall(m->SetDisplacement(u.data()));
  PetscFunctionReturn(0);
}

/// The scaling of the default sweep measured side by side: a 1-rank copy (rank 0) and the whole
/// communicator sweep in alternation, so the machine's drift from minute to minute hits both alike.
/// Returns the medians [s] of the 1-rank and the size-rank sweeps.
PetscErrorCode Interleaved(const GeomOptions &geom, const PartitionOptions &part, const Materials &mat, const MechOptions &mopt, PetscInt sweeps, double *t1, double *tn)
{
  PetscFunctionBeginUser;
  PetscMPIInt rank;
  PetscCallMPI(MPI_Comm_rank(PETSC_COMM_WORLD, &rank));
  MPI_Comm one;
  PetscCallMPI(MPI_Comm_split(PETSC_COMM_WORLD, rank == 0 ? 0 : MPI_UNDEFINED, rank, &one));
  std::vector<double> a, b;
  { // the Domains and Mechanics go before the communicator they were built on
    Domain    d1, dn;
    Mechanics m1, mn;
    if (one != MPI_COMM_NULL) {
      PetscCall(d1.Build(one, geom, part, nullptr));
      PetscCall(SetupBenchState(d1, geom, mat, mopt, &m1));
    }
    PetscCall(dn.Build(PETSC_COMM_WORLD, geom, part, nullptr));
    PetscCall(SetupBenchState(dn, geom, mat, mopt, &mn));
    for (PetscInt s = 0; s < sweeps + 1; ++s) {
      PetscCallMPI(MPI_Barrier(PETSC_COMM_WORLD));
      double t0 = MPI_Wtime();
      if (one != MPI_COMM_NULL) m1.ForceSweep();
      double dt1 = MPI_Wtime() - t0;
      PetscCallMPI(MPI_Barrier(PETSC_COMM_WORLD));
      t0 = MPI_Wtime();
      mn.ForceSweep();
      double dtn = MPI_Wtime() - t0;
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &dtn, 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD));
      if (s) a.push_back(dt1), b.push_back(dtn); // a: meaningful on rank 0 only
    }
  }
  if (one != MPI_COMM_NULL) PetscCallMPI(MPI_Comm_free(&one));
  *t1 = Median(a), *tn = Median(b);
  PetscCallMPI(MPI_Bcast(t1, 1, MPI_DOUBLE, 0, PETSC_COMM_WORLD));
  PetscFunctionReturn(0);
}

PetscErrorCode RunOn(MPI_Comm comm, const GeomOptions &geom, const PartitionOptions &part, const Materials &mat, const MechOptions &mopt, PetscInt sweeps, PetscBool adr, const char *lammps_data,
                     Row *row)
{
  PetscFunctionBeginUser;
  PetscMPIInt size;
  PetscCallMPI(MPI_Comm_size(comm, &size));
  row->ranks  = size;
  row->copies = 1;
  Domain d;
  PetscCall(d.Build(comm, geom, part, nullptr));
  PetscCall(d.PrintSummary());
  if (size == 1 && lammps_data && lammps_data[0]) PetscCall(WriteLammpsData(d, lammps_data));
  // Kernels alternate sweep by sweep (one Mechanics each), so load changes hit them alike.
  Mechanics           m[kNumKernels];
  std::vector<double> t[kNumKernels];
  for (int kern = 0; kern < kNumKernels; ++kern) {
    MechOptions o = mopt;
    o.kernel      = kKernels[kern];
    if (kern == kRowsOnly) o.point_groups = PETSC_FALSE;
    if (kern == kAllEntries) o.skip_empty_entries = PETSC_FALSE;
    PetscCall(SetupBenchState(d, geom, mat, o, &m[kern]));
  }
  row->avx512 = m[0].SweepUsesAvx512();
  row->kind   = m[0].SweepKind();
  std::vector<uint8_t> cls(m[kFusedBreak].LocalDirectedBonds(), 0); // class 0, s0 = inf: tested, never broken
  std::vector<int32_t> broken_out;
  MechBreakSink        sink;
  sink.cls = cls.data();
  for (double &v : sink.s0) v = INFINITY;
  sink.out = &broken_out;
  std::vector<double> own0; // this rank's own sweep times, default kernel
  for (PetscInt s = 0; s < sweeps + 1; ++s)
    for (int kern = 0; kern < kNumKernels; ++kern) {
      PetscCallMPI(MPI_Barrier(comm));
      const double t0 = MPI_Wtime();
      m[kern].ForceSweep(kern == kFusedBreak ? &sink : nullptr);
      double dt = MPI_Wtime() - t0;
      if (s && kern == 0) own0.push_back(dt);
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &dt, 1, MPI_DOUBLE, MPI_MAX, comm));
      if (s) t[kern].push_back(dt); // first sweep warms caches and pages
    }
  {
    // Work of a rank's sweep: lane slots of its point groups plus the bonds of its remaining rows.
    const double w     = (double)(m[0].LocalGroupSlots() + m[0].LocalDirectedBonds() - m[0].LocalGroupedBonds());
    const double ms    = 1e3 * Median(own0);
    double       mx[4] = {ms, w, -ms, -w}; // one MAX reduction gives both ends
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, mx, 4, MPI_DOUBLE, MPI_MAX, comm));
    row->ms_rank_max = mx[0], row->work_rank_max = mx[1], row->ms_rank_min = -mx[2], row->work_rank_min = -mx[3];
  }
  PetscInt64 loc[2] = {m[0].LocalDirectedBonds(), m[0].LocalGroupedBonds()}, globs[2];
  PetscCallMPI(MPI_Allreduce(loc, globs, 2, MPIU_INT64, MPI_SUM, comm));
  const PetscInt64 glob = globs[0];
  row->bonds            = glob;
  row->grouped          = (double)globs[1] / (double)glob;
  for (int kern = 0; kern < kNumKernels; ++kern) {
    row->ms[kern]   = 1e3 * Median(t[kern]);
    row->rate[kern] = (double)glob / Median(t[kern]) / size;
  }
  // Default kernel vs the portable one: max |F - F_portable| / max |F_portable| (owned points).
  {
    const std::vector<double> &fa = m[0].Force(), &fb = m[1].Force();
    double                     e[2] = {0, 0};
    for (size_t k = 0; k < fa.size(); ++k) e[0] = std::max(e[0], std::fabs(fa[k] - fb[k])), e[1] = std::max(e[1], std::fabs(fb[k]));
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, e, 2, MPI_DOUBLE, MPI_MAX, comm));
    row->maxrel = e[1] > 0 ? e[0] / e[1] : 0.0;
    // Skipping the empty entries changes no bit: count the force components that differ.
    const std::vector<double> &fc = m[kAllEntries].Force();
    PetscInt64                 nd = 0;
    for (size_t k = 0; k < fa.size(); ++k) nd += std::memcmp(&fa[k], &fc[k], sizeof(double)) != 0;
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &nd, 1, MPIU_INT64, MPI_SUM, comm));
    row->skip_diff = nd;
    PetscInt64 ent[2] = {m[0].LocalSweptEntries(), m[0].LocalHalfEntries()};
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, ent, 2, MPIU_INT64, MPI_SUM, comm));
    row->swept = (double)ent[0] / (double)std::max<PetscInt64>(ent[1], 1);
  }
  if (adr) {
    PetscCall(m[0].SetDisplacement(nullptr));
    const PetscInt64   s0 = m[0].ForceSweeps();
    PetscEventPerfInfo e0, e1;
    PetscCall(PetscLogEventGetPerfInfo(PETSC_DETERMINE, g_log.mech_force, &e0));
    PetscCallMPI(MPI_Barrier(comm));
    const double t0 = MPI_Wtime();
    PetscCall(m[0].Relax());
    row->adr_s = MPI_Wtime() - t0;
    PetscCall(PetscLogEventGetPerfInfo(PETSC_DETERMINE, g_log.mech_force, &e1));
    double tf = e1.time - e0.time; // time in force evaluations during this relaxation (slowest rank)
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &tf, 1, MPI_DOUBLE, MPI_MAX, comm));
    row->adr_its    = m[0].Iterations();
    row->adr_sweeps = m[0].ForceSweeps() - s0;
    row->adr_ms_it  = 1e3 * row->adr_s / std::max<PetscInt>(1, m[0].Iterations());
    // force-evaluation share, timed inside the relaxation (PETSc event MechForce)
    row->adr_sweep_ms_it = 1e3 * tf / std::max<PetscInt>(1, m[0].Iterations());
  }
  PetscCall(Triad(comm, (size_t)1 << 23, 5, &row->triad));
  PetscFunctionReturn(0);
}

} // namespace

int main(int argc, char **argv)
{
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  PetscCall(LogRegister());
  PetscCall(PetscLogDefaultBegin()); // event times for the ADR breakdown
  GeomOptions      geom;
  PartitionOptions part;
  Materials        mat;
  MechOptions      mopt;
  PetscInt         sweeps = 7;
  PetscBool        adr = PETSC_TRUE, copies = PETSC_TRUE;
  PetscInt         interleave                      = 21;
  char             lammps_data[PETSC_MAX_PATH_LEN] = "";
  PetscCall(GeomProcessOptions(PETSC_COMM_WORLD, &geom));
  PetscCall(PartitionProcessOptions(PETSC_COMM_WORLD, &part));
  PetscCall(MaterialsProcessOptions(PETSC_COMM_WORLD, &mat));
  PetscCall(MechProcessOptions(PETSC_COMM_WORLD, &mopt));
  PetscOptionsBegin(PETSC_COMM_WORLD, "bench_", "Force-sweep benchmark", "");
  PetscCall(PetscOptionsInt("-sweeps", "Timed sweeps per kernel (median reported) [-], >= 5", "", sweeps, &sweeps, nullptr));
  PetscCall(PetscOptionsBool("-adr", "Also time one ADR relaxation under a drying-like free-stretch gradient", "", adr, &adr, nullptr));
  PetscCall(PetscOptionsInt("-interleave", "Sweeps of the 1-rank / size-rank alternation that measures the efficiency side by side (0: skip) [-], >= 0", "", interleave, &interleave, nullptr));
  PetscCall(PetscOptionsBool("-copies", "Also time size independent 1-rank copies swept at once (the machine's scaling ceiling)", "", copies, &copies, nullptr));
  PetscCall(PetscOptionsString("-lammps_data", "Write the specimen points as a LAMMPS atom_style peri data file (SI units) for tools/bench_lammps.sh", "", lammps_data, lammps_data, sizeof lammps_data,
                               nullptr));
  PetscOptionsEnd();
  PetscCheck(interleave >= 0, PETSC_COMM_WORLD, PETSC_ERR_USER_INPUT, "-bench_interleave %" PetscInt_FMT " is out of range [0, inf)", interleave);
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
      PetscCall(RunOn(sub, geom, part, mat, mopt, sweeps, adr, lammps_data, &row));
      PetscCallMPI(MPI_Comm_free(&sub));
    }
    PetscCallMPI(MPI_Bcast(&row, sizeof row, MPI_BYTE, 0, PETSC_COMM_WORLD));
    rows.push_back(row);
  }
  double t_il[2] = {0, 0};
  if (size > 1 && interleave > 0) PetscCall(Interleaved(geom, part, mat, mopt, interleave, &t_il[0], &t_il[1]));
  if (size > 1 && copies) {
    // The machine's own ceiling on scaling: every rank sweeps a whole 1-rank copy at the same time, so the
    // cores share memory bandwidth and caches as in a size-rank run but with no partition and no imbalance.
    Row row{};
    PetscCall(RunOn(PETSC_COMM_SELF, geom, part, mat, mopt, sweeps, PETSC_FALSE, "", &row));
    for (int kern = 0; kern < kNumKernels; ++kern) PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &row.ms[kern], 1, MPI_DOUBLE, MPI_MAX, PETSC_COMM_WORLD));
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &row.triad, 1, MPI_DOUBLE, MPI_SUM, PETSC_COMM_WORLD));
    for (int kern = 0; kern < kNumKernels; ++kern) row.rate[kern] = (double)row.bonds / (1e-3 * row.ms[kern]);
    row.copies = size;
    rows.push_back(row);
  }
  double load[3] = {0, 0, 0};
  if (FILE *fl = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(fl, "%lf %lf %lf", &load[0], &load[1], &load[2]) != 3) load[0] = load[1] = load[2] = -1;
    std::fclose(fl);
  }
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\nForce sweep, %" PetscInt64_FMT " directed mechanical bonds (median of %" PetscInt_FMT " sweeps, kernels alternated); load average %.2f %.2f %.2f\n",
                        (PetscInt64)rows[0].bonds, sweeps, load[0], load[1], load[2]));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "both_ends = %s%s; max |F - F_portable|/max |F| = %.2e; force components differing from all entries: %" PetscInt64_FMT
                        " (it sweeps %.3f of the half-group entries)\n", rows[0].kind, rows[0].avx512 ? " (rsqrt14 + 2 Newton)" : "", rows[0].maxrel, rows[0].skip_diff, rows[0].swept));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "both_ends sweeps %.1f %% of the bonds in point groups (contiguous loads; -mech_point_groups) on 1 rank, %.1f %% on %d\n", 100 * rows[0].grouped,
                        100 * rows.back().grouped, rows.back().ranks));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "ranks    | kernel              |     ms | bonds/s/core | eff  | triad GB/s\n"));
  const char *names[kNumKernels] = {"both_ends", "both_ends_portable", "pair_once", "both_ends+break", "both_ends rows only", "groups all entries"};
  for (const Row &r : rows)
    for (int kern = 0; kern < kNumKernels; ++kern) {
      char who[16];
      if (r.copies > 1) std::snprintf(who, sizeof who, "1 x%d", r.copies);
      else std::snprintf(who, sizeof who, "%d", r.ranks);
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%8s | %-19s | %6.2f | %12.3e | %4.2f | %10.1f\n", who, names[kern], r.ms[kern], r.rate[kern], r.rate[kern] / rows[0].rate[kern], r.triad));
    }
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "(1 xN: N independent 1-rank copies swept at once, one per rank: what the cores' shared memory and caches allow.)\n"));
  for (const Row &r : rows)
    if (r.copies == 1 && r.ranks > 1)
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%d ranks, both_ends per rank: own median sweep %.2f .. %.2f ms, work (lane slots + row bonds) %.4g .. %.4g (imbalance %.3f)\n", r.ranks, r.ms_rank_min,
                            r.ms_rank_max, r.work_rank_min, r.work_rank_max, r.work_rank_max / r.work_rank_min));
  if (t_il[1] > 0)
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "both_ends, 1 rank and %d ranks alternated sweep by sweep (median of %" PetscInt_FMT "): %.2f ms / %.2f ms, efficiency %.3f\n", size, interleave,
                          1e3 * t_il[0], 1e3 * t_il[1], t_il[0] / (size * t_il[1])));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "(pair_once evaluates each owned pair once; its rate counts directed bonds = 2 x pairs for comparison.)\n"));
  if (adr) {
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "ADR (both_ends) | its | sweeps |     s  | ms/it | of which force evaluation | other\n"));
    for (const Row &r : rows)
      if (r.copies == 1)
        PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%5d rank(s)   | %3d | %6d | %6.2f | %5.1f | %25.1f | %5.1f\n", r.ranks, (int)r.adr_its, (int)r.adr_sweeps, r.adr_s, r.adr_ms_it, r.adr_sweep_ms_it,
                              r.adr_ms_it - r.adr_sweep_ms_it));
  }
  PetscCall(PetscFinalize());
  return 0;
}
