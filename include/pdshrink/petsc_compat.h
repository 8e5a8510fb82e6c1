#pragma once
/// Compatibility with Debian's PETSc 3.18.
#include <petscsys.h>

#ifndef PETSC_SUCCESS
#define PETSC_SUCCESS ((PetscErrorCode)0)
#endif
