#pragma once
/// Box domains and a one-sphere phase function for the verification problems, shared by the
/// mechanics tests (tests/mpi/mech_test_util.h) and tools/bench_verify_grid.cpp.
#include "pdshrink/domain.h"
#include "pdshrink/log.h"

namespace pdshrink::reference {

/// One spherical aggregate (particle 0) of radius a centred at c [mm].
struct SpherePhase : PhaseFunction {
  double c[3] = {0, 0, 0}, a = 0;
  int    ParticleAt(const double x[3]) const override
  {
    const double d2 = (x[0] - c[0]) * (x[0] - c[0]) + (x[1] - c[1]) * (x[1] - c[1]) + (x[2] - c[2]) * (x[2] - c[2]);
    return d2 <= a * a ? 0 : -1;
  }
};

/// Box [0,lx]x[0,ly]x[0,lz] at spacing dx; shell layers on all faces (drying) or none (sealed).
inline PetscErrorCode BuildBox(MPI_Comm comm, double lx, double ly, double lz, double dx, int shell, bool surface_correction, const PhaseFunction *ph, Domain *d)
{
  PetscFunctionBeginUser;
  GeomOptions g;
  g.specimen.type         = SPECIMEN_BOX;
  g.specimen.lx           = lx;
  g.specimen.ly           = ly;
  g.specimen.lz           = lz;
  g.dx                    = dx;
  g.shell_layers          = shell;
  g.specimen.drying_faces = shell ? FACE_ALL : 0u;
  g.surface_corr          = surface_correction ? PETSC_TRUE : PETSC_FALSE;
  PartitionOptions p;
  PetscCall(LogRegister());
  PetscCall(d->Build(comm, g, p, ph));
  PetscFunctionReturn(0);
}

} // namespace pdshrink::reference
