static const char help[] =
  "pdshrink: drying-shrinkage cracking of concrete at the meso scale with a coupled 3D\n"
  "hydro-mechanical bond-based peridynamic model.\n\n"
  "Flow (paste points, liquid pressure P [MPa], p_c = -P):\n"
  "  dW(P)/dt = sum_j kappa g k_r (P_j - P_i)/|xi| V_j beta_j - alpha S dtheta/dt,\n"
  "  kappa = 6k/(pi mu delta^4), van Genuchten S(p_c), Mualem k_r.\n"
  "Mechanics (bond-based PD, quasi-static by adaptive dynamic relaxation):\n"
  "  f_ij = c g psi (s - s*) e V_j beta_j,  s* = alpha gamma (S_i P_i + S_j P_j)/2,\n"
  "  a bond breaks when s - s* >= s0.\n"
  "Units: mm, s, N, MPa, tonne/mm^3.\n\n"
  "Runs:\n"
  "  mpirun -n 2 pdshrink                              built-in default scene\n"
  "  mpirun -n 2 pdshrink -options_file inputs/FILE    a scene from inputs/\n"
  "  pdshrink -help                                    every option with unit and range\n"
  "  mpirun -n 2 pdshrink -log_view                    time per phase\n\n";

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "pdshrink/app.h"

/// A missing options file would abort inside PetscInitialize with a traceback; check it first.
static int CheckOptionsFiles(int argc, char **argv)
{
  for (int i = 1; i + 1 < argc; ++i)
    if (!std::strcmp(argv[i], "-options_file") || !std::strcmp(argv[i], "-options_file_yaml")) {
      if (access(argv[i + 1], R_OK)) {
        const char *r = std::getenv("OMPI_COMM_WORLD_RANK");
        if (!r || !std::strcmp(r, "0")) std::fprintf(stderr, "pdshrink: error: %s '%s' cannot be read\n", argv[i], argv[i + 1]);
        return 1;
      }
    }
  return 0;
}

int main(int argc, char **argv)
{
  if (CheckOptionsFiles(argc, argv)) return 1;
  const bool no_options = argc == 1;
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  PetscCall(PetscPushErrorHandler(pdshrink::ErrorHandler, nullptr));
  if (no_options) {
    PetscCall(PetscOptionsInsertString(nullptr, pdshrink::kDefaultScene));
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "pdshrink: no options given, running the built-in default scene: %s\n", pdshrink::kDefaultScene));
  }
  const PetscErrorCode ierr = pdshrink::Run(PETSC_COMM_WORLD);
  if (ierr) {
    PetscPopErrorHandler();
    PetscFinalize();
    return 1;
  }
  PetscCall(PetscFinalize());
  return 0;
}
