#pragma once
/// The pdshrink application: reads all module options, builds the scene and runs it.
#include "pdshrink/petsc_compat.h"

namespace pdshrink {

/// The options of the built-in default scene, inserted when pdshrink runs with no options.
extern const char *const kDefaultScene;

/// Error handler that prints user-input errors as one line on rank 0 ("pdshrink: error: ...")
/// and defers to PETSc's traceback handler for everything else.
PetscErrorCode ErrorHandler(MPI_Comm comm, int line, const char *fun, const char *file, PetscErrorCode n, PetscErrorType p, const char *mess, void *ctx);

/// Fail (collectively) on any option nobody read: a misspelled option is an error, not a silent
/// default. Collective.
PetscErrorCode CheckUnusedOptions(MPI_Comm comm, bool skip_solver_options);

/// Run pdshrink on the options database. Collective.
PetscErrorCode Run(MPI_Comm comm);

} // namespace pdshrink
