#include "pdshrink/log.h"

namespace pdshrink {

LogEvents g_log;

PetscErrorCode LogRegister()
{
  static bool done = false;
  PetscFunctionBeginUser;
  if (done) PetscFunctionReturn(0);
  done = true;
  PetscCall(PetscClassIdRegister("pdshrink", &g_log.classid));
  const PetscClassId c = g_log.classid;
  PetscCall(PetscLogEventRegister("LatticeBuild", c, &g_log.lattice_build));
  PetscCall(PetscLogEventRegister("MesoGenerate", c, &g_log.meso_generate));
  PetscCall(PetscLogEventRegister("Partition", c, &g_log.partition));
  PetscCall(PetscLogEventRegister("BondBuild", c, &g_log.bond_build));
  PetscCall(PetscLogEventRegister("GhostSetup", c, &g_log.ghost_setup));
  PetscCall(PetscLogEventRegister("SurfaceCorr", c, &g_log.surface_correction));
  PetscCall(PetscLogEventRegister("OutputWrite", c, &g_log.output_write));
  PetscCall(PetscLogEventRegister("FlowAssemble", c, &g_log.flow_assemble));
  PetscCall(PetscLogEventRegister("FlowSolve", c, &g_log.flow_solve));
  PetscCall(PetscLogEventRegister("FlowStep", c, &g_log.flow_step));
  PetscCall(PetscLogEventRegister("MechForce", c, &g_log.mech_force));
  PetscCall(PetscLogEventRegister("MechRelax", c, &g_log.mech_relax));
  // Inside MechRelax: the ADR's vector passes over the owned points, its global reductions (the
  // wait for the slower rank included) and the ghost update of u and h.
  PetscCall(PetscLogEventRegister("MechAdrPass", c, &g_log.mech_adr_pass));
  PetscCall(PetscLogEventRegister("MechAdrReduce", c, &g_log.mech_adr_reduce));
  PetscCall(PetscLogEventRegister("MechGhost", c, &g_log.mech_ghost));
  PetscCall(PetscLogEventRegister("MechBreak", c, &g_log.mech_break));
  PetscCall(PetscLogEventRegister("MechTangent", c, &g_log.mech_tangent));
  PetscCall(PetscLogEventRegister("MechPCBuild", c, &g_log.mech_pc_build));
  PetscCall(PetscLogEventRegister("CrackMeasure", c, &g_log.crack_measure));
  PetscCall(PetscLogEventRegister("Checkpoint", c, &g_log.checkpoint));
  PetscCall(PetscLogStageRegister("Setup", &g_log.stage_setup));
  PetscCall(PetscLogStageRegister("Flow", &g_log.stage_flow));
  PetscCall(PetscLogStageRegister("Mechanics", &g_log.stage_mech));
  PetscCall(PetscLogStageRegister("Output", &g_log.stage_output));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
