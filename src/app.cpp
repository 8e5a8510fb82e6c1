#include "pdshrink/app.h"

#include <sys/resource.h>

#include <cstring>

#include "pdshrink/domain.h"
#include "pdshrink/io.h"
#include "pdshrink/log.h"
#include "pdshrink/materials.h"

namespace pdshrink {

const char *const kDefaultScene = "-geom_dx 0.3";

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
  PetscBool        help = PETSC_FALSE;

  PetscFunctionBeginUser;
  PetscCall(LogRegister());
  PetscCall(PetscOptionsHasHelp(nullptr, &help));
  PetscCall(PetscLogStagePush(g_log.stage_setup));
  PetscCall(GeomProcessOptions(comm, &geom));
  PetscCall(PartitionProcessOptions(comm, &part));
  PetscCall(MaterialsProcessOptions(comm, &mat));
  PetscCall(OutputProcessOptions(comm, &out));
  if (help) {
    PetscCall(PetscLogStagePop());
    PetscFunctionReturn(0);
  }
  PetscCall(CheckUnusedOptions(comm, false));

  PetscLogDouble t0, t1;
  PetscCall(PetscTime(&t0));
  Domain dom;
  PetscCall(dom.Build(comm, geom, part, nullptr));
  PetscCall(PetscTime(&t1));
  PetscCall(dom.PrintSummary());
  PetscCall(PrintResources(comm, "Setup", t1 - t0));
  PetscCall(PetscLogStagePop());

  if (out.enable) {
    PetscCall(PetscLogStagePush(g_log.stage_output));
    Output o;
    PetscCall(o.Open(dom, out));
    PetscCall(o.Close());
    PetscCall(PetscPrintf(comm, "Output: %s (open %s in ParaView)\n", o.H5Path().c_str(), o.XdmfPath().c_str()));
    PetscCall(PetscLogStagePop());
  }
  PetscFunctionReturn(0);
}

} // namespace pdshrink
