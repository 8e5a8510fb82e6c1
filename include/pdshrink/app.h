#pragma once
/// The pdshrink application: reads all module options, builds the scene and runs it.
#include "pdshrink/petsc_compat.h"

namespace pdshrink {

/// Error handler: every error is one line "pdshrink: error: ..." where it is first raised (rank 0
/// for a collective error; the raising rank for a rank-local one, which then ends the job with
/// MPI_Abort so that no rank waits for it). No traceback. Non-input errors name the function.
PetscErrorCode ErrorHandler(MPI_Comm comm, int line, const char *fun, const char *file, PetscErrorCode n, PetscErrorType p, const char *mess, void *ctx);

/// Fail (collectively) on any option nobody read: a misspelled option is an error, not a silent
/// default. Collective.
PetscErrorCode CheckUnusedOptions(MPI_Comm comm, bool skip_solver_options);

/// Stop signals (SIGTERM, SIGINT) before the time loop: one line on rank `rank` 0 and exit code
/// 128 + signal at once (nothing computed, nothing to checkpoint). Run installs it again after
/// PetscInitialize and replaces it with the checkpointing handlers once the set-up is done.
void InstallSetupStopHandlers(int rank);

/// Run pdshrink on the options database; scene says where the options came from (printed; null
/// or empty: the built-in default scene). Collective.
PetscErrorCode Run(MPI_Comm comm, const char *scene);

} // namespace pdshrink
