#pragma once
/// PETSc log events and stages of pdshrink, registered in one place (-log_view reports them).
#include "pdshrink/petsc_compat.h"

namespace pdshrink {

struct LogEvents {
  PetscClassId  classid = 0;
  PetscLogEvent lattice_build, meso_generate, partition, bond_build, ghost_setup, surface_correction, output_write, flow_assemble, flow_solve, flow_step, mech_force, mech_relax, mech_adr_pass, mech_adr_reduce, mech_ghost, mech_break,
    mech_tangent, mech_pc_build, crack_measure, checkpoint;
  PetscLogStage stage_setup, stage_flow, stage_mech, stage_output;
};

/// The process-wide event table; valid after LogRegister(). Not collective.
extern LogEvents g_log;

/// Register the class id, events and stages once (idempotent). Not collective.
PetscErrorCode LogRegister();

} // namespace pdshrink
