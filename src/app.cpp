#include "pdshrink/app.h"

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

PetscErrorCode CheckUnusedOptions(MPI_Comm comm)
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
    if (!ok) unknown = names[i];
  }
  char name[256] = "";
  if (unknown) std::snprintf(name, sizeof name, "%s", unknown);
  PetscCall(PetscOptionsLeftRestore(nullptr, &N, &names, &values));
  PetscCheck(!name[0], comm, PETSC_ERR_USER_INPUT, "unknown option -%s (misspelled? 'pdshrink -help' lists every option)", name);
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
  PetscCall(CheckUnusedOptions(comm));

  Domain dom;
  PetscCall(dom.Build(comm, geom, part, nullptr));
  PetscCall(dom.PrintSummary());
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
