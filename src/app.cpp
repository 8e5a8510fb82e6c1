#include "pdshrink/app.h"

#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <cstring>

#include "pdshrink/config.h"
#include "pdshrink/coupling.h"
#include "pdshrink/domain.h"
#include "pdshrink/io.h"
#include "pdshrink/log.h"
#include "pdshrink/materials.h"

namespace pdshrink {

namespace {
enum RunMode { RUN_SIMULATE, RUN_MESO, RUN_LATTICE };
const char *const RunModes[] = {"simulate", "meso", "lattice", "RunMode", "RUN_", nullptr};
} // namespace

PetscErrorCode ErrorHandler(MPI_Comm comm, int line, const char *fun, const char *file, PetscErrorCode n, PetscErrorType p, const char *mess, void *ctx)
{
  (void)line, (void)file, (void)ctx;
  // One line per error, where it is first raised; the levels it passes through stay silent.
  if (p != PETSC_ERROR_INITIAL) return n;
  const bool user = n == PETSC_ERR_USER_INPUT || n == PETSC_ERR_USER || n == PETSC_ERR_ARG_OUTOFRANGE || n == PETSC_ERR_ARG_WRONG || n == PETSC_ERR_ARG_UNKNOWN_TYPE || n == PETSC_ERR_FILE_OPEN ||
                    n == PETSC_ERR_ARG_INCOMP || n == PETSC_ERR_MEM;
  PetscMPIInt rank = 0, size = 1, csize = 1, init = 0;
  MPI_Initialized(&init);
  if (init) {
    MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
    MPI_Comm_size(PETSC_COMM_WORLD, &size);
    if (comm != MPI_COMM_NULL) MPI_Comm_size(comm, &csize);
  }
  // An error raised on one rank only (PETSC_COMM_SELF) would leave the others waiting in the next
  // collective call: that rank reports it and ends the job at once.
  // PETSc's options parsing raises its errors on PETSC_COMM_SELF, but every rank parses the same
  // database and fails alike: those count as collective.
  const bool parse = fun && !std::strncmp(fun, "PetscOptions", 12);
  const bool local = size > 1 && csize == 1 && !parse;
  if (!rank || local) {
    char        what[640];
    const char *m = mess && mess[0] ? mess : "(no message)";
    // PETSc's own parse errors do not name the option: find the option holding that value.
    char val[256] = "", opt[160] = "";
    if (std::sscanf(m, "Input string %255s has no", val) == 1 || std::sscanf(m, "Unknown logical value: %255s", val) == 1) {
      char *all = nullptr;
      if (!PetscOptionsGetAll(nullptr, &all) && all) {
        for (char *tok = std::strtok(all, " "), *prev = nullptr; tok; prev = tok, tok = std::strtok(nullptr, " "))
          if (prev && prev[0] == '-' && !std::strcmp(tok, val)) std::snprintf(opt, sizeof opt, "%s: ", prev);
        PetscFree(all);
      }
    }
    if (user) std::snprintf(what, sizeof what, "%s%s", opt, m);
    else std::snprintf(what, sizeof what, "%s%s (in %s, PETSc error %d)", opt, m, fun ? fun : "?", (int)n);
    std::fprintf(stderr, "pdshrink: error: %s\n", what);
    std::fflush(stderr);
  }
  if (local) MPI_Abort(PETSC_COMM_WORLD, 1);
  return n;
}

PetscErrorCode CheckUnusedOptions(MPI_Comm comm, bool skip_solver_options)
{
  PetscInt N;
  char   **names, **values;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsLeftGet(nullptr, &N, &names, &values));
  // Options PETSc itself reads only at PetscFinalize or on demand.
  static const char *const late[]  = {"log_view",     "log_view_memory",         "log_all", "log_trace", "options_left", "malloc_dump", "malloc_debug", "memory_view", "objects_dump",
                                      "options_view", "check_pointer_intensity", nullptr};
  const char              *unknown = nullptr;
  for (PetscInt i = 0; i < N && !unknown; ++i) {
    bool ok = false;
    for (int k = 0; late[k]; ++k)
      if (!std::strcmp(names[i], late[k])) ok = true;
    // Solver options are read when the solvers are created, after this early check.
    if (skip_solver_options && IsSolverOption(names[i])) ok = true;
    if (!ok) unknown = names[i];
  }
  char name[256] = "";
  if (unknown) std::snprintf(name, sizeof name, "%s", unknown);
  PetscCall(PetscOptionsLeftRestore(nullptr, &N, &names, &values));
  PetscCheck(!name[0], comm, PETSC_ERR_USER_INPUT, "unknown option -%s (misspelled? 'pdshrink -help' lists every option)", name);
  PetscFunctionReturn(0);
}

/// Wall time of a phase and the peak resident memory so far (max over ranks, and summed). Collective.
static PetscErrorCode PrintResources(MPI_Comm comm, const char *what, PetscLogDouble seconds)
{
  struct rusage ru;
  PetscFunctionBeginUser;
  getrusage(RUSAGE_SELF, &ru);
  double mb = ru.ru_maxrss / 1024.0, mx = 0, sum = 0, t = seconds, tmax = 0;
  PetscCallMPI(MPI_Allreduce(&mb, &mx, 1, MPI_DOUBLE, MPI_MAX, comm));
  PetscCallMPI(MPI_Allreduce(&mb, &sum, 1, MPI_DOUBLE, MPI_SUM, comm));
  PetscCallMPI(MPI_Allreduce(&t, &tmax, 1, MPI_DOUBLE, MPI_MAX, comm));
  PetscCall(PetscPrintf(comm, "%s: %.3f s wall, peak memory %.1f MB per rank (max), %.1f MB in all\n", what, tmax, mx, sum));
  PetscFunctionReturn(0);
}

namespace {
int g_setup_rank = 0;
/// A stop signal during set-up: nothing is computed yet, so there is nothing to checkpoint.
void OnSetupSignal(int sig)
{
  if (!g_setup_rank) {
    char      m[160];
    const int len = std::snprintf(m, sizeof m, "pdshrink: stopped by signal %d during set-up: nothing computed yet, no checkpoint written (exit code %d)\n", sig, 128 + sig);
    if (len > 0 && write(2, m, (size_t)len) < 0) {
    }
  }
  _exit(128 + sig);
}
} // namespace

void InstallSetupStopHandlers(int rank)
{
  g_setup_rank = rank;
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = OnSetupSignal;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
}

PetscErrorCode Run(MPI_Comm comm, const char *scene)
{
  Configuration     c;
  GeomOptions      &geom = c.geom;
  PartitionOptions &part = c.part;
  OutputOptions    &out  = c.out;
  Materials        &mat  = c.mat;
  MesoOptions      &meso = c.meso;
  FlowOptions      &flow = c.flow;
  MechOptions      &mech = c.mech;
  TimeOptions      &time = c.time;
  RunMode           mode = RUN_SIMULATE;
  PetscBool         help = PETSC_FALSE;

  PetscFunctionBeginUser;
  {
    PetscMPIInt rank;
    PetscCallMPI(MPI_Comm_rank(comm, &rank));
    InstallSetupStopHandlers(rank); // again: PetscInitialize installed its own
  }
  PetscCall(LogRegister());
  PetscCall(PetscOptionsHasHelp(nullptr, &help));
  PetscCall(PetscLogStagePush(g_log.stage_setup));
  PetscCall(CheckOptionValues(comm));
  SetSceneDefaults(&geom, &meso, &mat, &time);
  PetscOptionsBegin(comm, "run_", "What to run", "");
  PetscCall(PetscOptionsEnum("-mode", "simulate (drying and cracking), meso (generate and write the meso-structure only), lattice (lattice, bonds, partition and output only)", "", RunModes,
                             (PetscEnum)mode, (PetscEnum *)&mode, nullptr));
  {
    PetscBool mp = g_memory_phases ? PETSC_TRUE : PETSC_FALSE;
    PetscCall(PetscOptionsBool("-memory_phases", "Print the resident memory (now and peak, summed over ranks) after each set-up phase", "", mp, &mp, nullptr));
    g_memory_phases = mp;
  }
  PetscOptionsEnd();
  c.simulate = mode == RUN_SIMULATE;
  PetscCall(GeomProcessOptions(comm, &geom));
  PetscCall(PartitionProcessOptions(comm, &part));
  PetscCall(MaterialsProcessOptions(comm, &mat));
  PetscCall(MesoProcessOptions(comm, &meso, 0.0)); // the gaps keep the scene defaults
  PetscCall(FlowProcessOptions(comm, &flow));
  PetscCall(MechProcessOptions(comm, &mech));
  PetscCall(TimeProcessOptions(comm, &time));
  PetscCall(OutputProcessOptions(comm, &out));
  if (help) {
    // The flow KSP reads its options only once created: show them, with the defaults Flow sets.
    KSP ksp;
    PC  pc;
    PetscCall(KSPCreate(comm, &ksp));
    PetscCall(KSPSetOptionsPrefix(ksp, "flow_"));
    PetscCall(KSPSetType(ksp, flow.nonlinear == FLOW_PICARD && flow.kr_average != KR_UPWIND ? KSPCG : KSPGMRES));
    PetscCall(KSPGetPC(ksp, &pc));
    PetscCall(PCSetType(pc, PCJACOBI));
    PetscCall(KSPSetTolerances(ksp, 1e-8, PETSC_DEFAULT, PETSC_DEFAULT, 1000));
    PetscCall(KSPSetFromOptions(ksp));
    PetscCall(KSPDestroy(&ksp));
    // The Newton mechanics' KSP (-mech_solver newton), with the defaults NewtonSolver sets.
    PetscCall(KSPCreate(comm, &ksp));
    PetscCall(KSPSetOptionsPrefix(ksp, "mech_newton_"));
    PetscCall(KSPSetType(ksp, KSPCG));
    PetscCall(KSPGetPC(ksp, &pc));
    PetscCall(PCSetType(pc, mech.newton_pmat == MECH_PMAT_NONE ? PCJACOBI : PCGAMG));
    PetscCall(KSPSetFromOptions(ksp));
    PetscCall(KSPDestroy(&ksp));
    PetscCall(PetscLogStagePop());
    PetscFunctionReturn(0);
  }
  PetscCall(PetscPrintf(comm, "Scene: %s\n", scene && scene[0] ? scene : "the built-in default scene (cylinder 6 x 6 mm, dx 0.3 mm, 40 % spheres of 2 mm, outputs 60, 300 s)"));
  PetscCall(CheckUnusedOptions(comm, true));
  PetscCall(VerifyConfiguration(comm, c));
  const bool with_meso = !meso.none;

  if (mode == RUN_LATTICE || mode == RUN_MESO) {
    PetscLogDouble t0, t1;
    PetscCall(PetscTime(&t0));
    Mesostructure    m;
    const MesoPhases ad(m);
    if (mode == RUN_MESO && with_meso) {
      PetscCall(PetscLogEventBegin(g_log.meso_generate, 0, 0, 0, 0));
      PetscCall(MesoGenerate(comm, meso, geom.specimen, &m));
      PetscCall(PetscLogEventEnd(g_log.meso_generate, 0, 0, 0, 0));
    }
    Domain dom;
    PetscCall(dom.Build(comm, geom, part, mode == RUN_MESO && with_meso ? &ad : nullptr));
    PetscCall(PetscTime(&t1));
    PetscCall(dom.PrintSummary());
    PetscCall(PrintResources(comm, "Setup", t1 - t0));
    if (mode == RUN_MESO && with_meso) {
      int64_t nagg = 0, all = 0;
      for (PetscInt l = 0; l < dom.n_owned; ++l) nagg += dom.phase[l] == PHASE_AGGREGATE;
      PetscCallMPI(MPI_Allreduce(&nagg, &all, 1, MPI_INT64_T, MPI_SUM, comm));
      PetscCall(MesoPrintSummary(comm, m, geom.specimen, (double)all * dom.volume / geom.specimen.Volume()));
    }
    PetscCall(PetscLogStagePop());
    if (out.enable) {
      PetscCall(PetscLogStagePush(g_log.stage_output));
      Output o;
      PetscCall(o.Open(dom, out));
      if (mode == RUN_MESO && with_meso) PetscCall(MesoWriteHDF5(o.File(), m));
      PetscCall(o.Close());
      PetscCall(PetscPrintf(comm, "Output: %s (open %s in ParaView)\n", o.H5Path().c_str(), o.XdmfPath().c_str()));
      PetscCall(PetscLogStagePop());
    }
    PetscFunctionReturn(0);
  }

  Simulation     sim;
  PetscLogDouble t0, t1, t2;
  PetscCall(PetscTime(&t0));
  PetscCall(sim.Setup(comm, geom, part, mat, with_meso ? &meso : nullptr, flow, mech, time, out));
  InstallStopHandlers(); // from here a stop signal checkpoints and stops cleanly
  PetscCall(PetscTime(&t1));
  PetscCall(MemoryPhase(comm, "set-up (mechanics, output)"));
  PetscCall(PrintResources(comm, "Setup", t1 - t0));
  PetscCall(CheckUnusedOptions(comm, false));
  PetscCall(PetscLogStagePop());
  PetscCall(sim.Run());
  PetscCall(PetscTime(&t2));
  PetscCall(PrintResources(comm, "Run", t2 - t1));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
