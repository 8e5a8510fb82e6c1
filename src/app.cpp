#include "pdshrink/app.h"

#include <sys/resource.h>

#include <cstring>

#include "pdshrink/coupling.h"
#include "pdshrink/domain.h"
#include "pdshrink/io.h"
#include "pdshrink/log.h"
#include "pdshrink/materials.h"

namespace pdshrink {

const char *const kDefaultScene = "-geom_diameter 6 -geom_height 6 -geom_dx 0.3 -meso_shape sphere -meso_fraction 0.4 -meso_diameter 2 -meso_seed 1 "
                                  "-meso_gap_particles 0.1 -meso_gap_surface 0.1 -paste_gamma_factor 3 -time_outputs 60,300 -out_dir pdshrink_out";

namespace {
enum RunMode { RUN_SIMULATE, RUN_MESO, RUN_LATTICE };
const char *const RunModes[] = {"simulate", "meso", "lattice", "RunMode", "RUN_", nullptr};
} // namespace

PetscErrorCode ErrorHandler(MPI_Comm comm, int line, const char *fun, const char *file, PetscErrorCode n, PetscErrorType p, const char *mess, void *ctx)
{
  const bool user = n == PETSC_ERR_USER_INPUT || n == PETSC_ERR_USER || n == PETSC_ERR_ARG_OUTOFRANGE || n == PETSC_ERR_ARG_WRONG || n == PETSC_ERR_ARG_UNKNOWN_TYPE || n == PETSC_ERR_FILE_OPEN ||
                    n == PETSC_ERR_ARG_INCOMP;
  if (!user) return PetscTraceBackErrorHandler(comm, line, fun, file, n, p, mess, ctx);
  if (p == PETSC_ERROR_INITIAL) {
    PetscMPIInt rank = 0;
    MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
    if (!rank) {
      std::fprintf(stderr, "pdshrink: error: %s\n", mess ? mess : "(no message)");
      std::fflush(stderr);
    }
  }
  return n;
}

PetscErrorCode CheckUnusedOptions(MPI_Comm comm, bool skip_solver_options)
{
  PetscInt N;
  char   **names, **values;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsLeftGet(nullptr, &N, &names, &values));
  // Options PETSc itself reads only at PetscFinalize or on demand.
  static const char *const late[] = {"log_view", "log_view_memory", "log_all", "log_trace", "options_left", "malloc_dump", "malloc_debug", "memory_view", "objects_dump", "options_view", "check_pointer_intensity", nullptr};
  const char *unknown = nullptr;
  for (PetscInt i = 0; i < N && !unknown; ++i) {
    bool ok = false;
    for (int k = 0; late[k]; ++k)
      if (!std::strcmp(names[i], late[k])) ok = true;
    // Solver options are read when the solvers are created, after this early check.
    if (skip_solver_options && (!std::strncmp(names[i], "flow_ksp_", 9) || !std::strncmp(names[i], "flow_pc_", 8) || !std::strncmp(names[i], "flow_mg_", 8))) ok = true;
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

PetscErrorCode Run(MPI_Comm comm)
{
  GeomOptions      geom;
  PartitionOptions part;
  OutputOptions    out;
  Materials        mat;
  MesoOptions      meso;
  FlowOptions      flow;
  MechOptions      mech;
  TimeOptions      time;
  RunMode          mode = RUN_SIMULATE;
  PetscBool        help = PETSC_FALSE;

  PetscFunctionBeginUser;
  PetscCall(LogRegister());
  PetscCall(PetscOptionsHasHelp(nullptr, &help));
  PetscCall(PetscLogStagePush(g_log.stage_setup));
  PetscOptionsBegin(comm, "run_", "What to run", "");
  PetscCall(PetscOptionsEnum("-mode", "simulate (drying and cracking), meso (generate and write the meso-structure only), lattice (lattice, bonds, partition and output only)", "", RunModes,
                             (PetscEnum)mode, (PetscEnum *)&mode, nullptr));
  PetscOptionsEnd();
  PetscCall(GeomProcessOptions(comm, &geom));
  PetscCall(PartitionProcessOptions(comm, &part));
  PetscCall(MaterialsProcessOptions(comm, &mat));
  PetscCall(MesoProcessOptions(comm, &meso, geom.dx));
  PetscCall(FlowProcessOptions(comm, &flow));
  PetscCall(MechProcessOptions(comm, &mech));
  PetscCall(TimeProcessOptions(comm, &time));
  PetscCall(OutputProcessOptions(comm, &out));
  if (help) {
    // The flow KSP reads its options only once created: show them too.
    KSP ksp;
    PetscCall(KSPCreate(comm, &ksp));
    PetscCall(KSPSetOptionsPrefix(ksp, "flow_"));
    PetscCall(KSPSetFromOptions(ksp));
    PetscCall(KSPDestroy(&ksp));
    PetscCall(PetscLogStagePop());
    PetscFunctionReturn(0);
  }
  const bool with_meso = !meso.none;
  if (with_meso) PetscCall(MesoCheckOptions(comm, meso, geom.specimen));
  PetscCall(CheckUnusedOptions(comm, true));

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

  InstallStopHandlers();
  Simulation sim;
  PetscLogDouble t0, t1, t2;
  PetscCall(PetscTime(&t0));
  PetscCall(sim.Setup(comm, geom, part, mat, with_meso ? &meso : nullptr, flow, mech, time, out));
  PetscCall(PetscTime(&t1));
  PetscCall(PrintResources(comm, "Setup", t1 - t0));
  PetscCall(CheckUnusedOptions(comm, false));
  PetscCall(PetscLogStagePop());
  PetscCall(sim.Run());
  PetscCall(PetscTime(&t2));
  PetscCall(PrintResources(comm, "Run", t2 - t1));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
