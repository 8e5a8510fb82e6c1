#pragma once
/// Mechanics options (prefix -mech_), solver outcomes and load regions, shared by the parts of the
/// mechanics (mechanics.h: the facade; bond_operator.h, adr.h, breaking.h, equilibrium.h).
#include <petscsys.h>

namespace pdshrink {

/// both_ends: each bond from both ends, AVX-512 when compiled with it (rsqrt + Newton), else the
/// AVX2 point groups when compiled with AVX2 and FMA, else the portable kernel; both_ends_portable: the portable C kernel always (exact sqrt and division);
/// pair_once: each owned pair once (not bitwise partition-independent).
enum MechKernel { MECH_KERNEL_BOTH_ENDS, MECH_KERNEL_PAIR_ONCE, MECH_KERNEL_BOTH_ENDS_PORTABLE };
extern const char *const MechKernels[];

/// passes: relax to rtol, break, re-relax from the broken state until a pass breaks none;
/// during: one ADR run that breaks on the current iterate every break_interval iterations once the
/// residual is below break_rtol x load, and stops at rtol only when a check there breaks none.
/// With break_fused the test runs inside that iteration's force sweep (no extra sweeps).
enum MechBreakMode { MECH_BREAK_PASSES, MECH_BREAK_DURING };
extern const char *const MechBreakModes[];

/// adr: adaptive dynamic relaxation (the solver of record, adr.h); newton: modified Newton-Krylov
/// with breaking at equilibrium (newton.h).
enum MechSolverType { MECH_SOLVER_ADR, MECH_SOLVER_NEWTON };
extern const char *const MechSolverTypes[];
/// The preconditioner matrix of the Newton solver: off-diagonal blocks of the 26 nearest
/// neighbours only (near) or of every bond (full).
enum MechPmat { MECH_PMAT_NONE, MECH_PMAT_NEAR, MECH_PMAT_FULL };
extern const char *const MechPmats[];
/// ADR fictitious mass: the spec's lambda_i = SF/4 sum_j s_ij (spec), or the bound that makes the
/// step provably stable for every bond set, lambda_i = (1 + 2 beta) SF/2 lambda_max(D_i) with
/// D_i = sum_j s_ij e_ij e_ij^T (bound: 2/3 of the spec's on the full stencil at beta 0; docs/model.md §3.6).
enum MechAdrMass { MECH_ADR_MASS_SPEC, MECH_ADR_MASS_BOUND };
extern const char *const MechAdrMasses[];

enum MechConvergedReason {
  MECH_CONVERGED_ITERATING = 0,
  MECH_CONVERGED_RTOL      = 2,
  MECH_CONVERGED_ZERO_LOAD = 3,
  MECH_DIVERGED_MAX_IT     = -3,
  MECH_DIVERGED_NANORINF   = -9,
  MECH_DIVERGED_STEP       = -5,  // a Newton step raised the residual (u is back at the step's start)
  MECH_INTERRUPTED         = -10, // the interrupt test (SetInterrupt) was true on some rank: u is an iterate
};
const char *MechConvergedReasonName(MechConvergedReason r);

/// Mechanics solver options (prefix -mech_).
struct MechOptions {
  double         rtol                   = 1e-6;   // relative residual (max norm) [-], (0, 1)
  PetscInt       max_it                 = 200000; // ADR iterations per relaxation [-], >= 1
  double         sf                     = 1.1;    // fictitious-mass safety factor [-], >= 1.02
  PetscBool      monitor                = PETSC_FALSE;
  PetscInt       monitor_every          = 1; // print every n-th iteration [-], >= 1
  PetscBool      converged_reason       = PETSC_FALSE;
  PetscBool      error_if_not_converged = PETSC_TRUE;
  PetscInt       max_passes             = 100; // relax/break passes per RelaxAndBreak [-], >= 1
  double         break_fraction         = 1.0; // fraction of the over-stretched bonds broken per pass [-], (0, 1]
  PetscInt       break_max              = 0;   // at most this many pairs per pass, 0 = no limit [-]
  MechBreakMode  break_mode             = MECH_BREAK_DURING;
  double         break_rtol             = 1e-2;       // during: break only once the residual is below this x load [-], [rtol, 1]
  PetscInt       break_interval         = 1;          // during: ADR iterations between break checks [-], >= 1
  PetscBool      break_fused            = PETSC_TRUE; // during: test bonds inside the force sweep of a check iteration
  PetscBool      point_groups           = PETSC_TRUE; // both_ends AVX-512 or AVX2: sweep groups of 8 x-consecutive points with contiguous loads
  PetscBool      skip_empty_entries     = PETSC_TRUE; // AVX2 point groups: skip the stencil entries where all 4 lanes of a half group have k = 0 (the same bits)
  PetscBool      remove_rigid           = PETSC_TRUE; // remove rigid modes when no displacement is prescribed
  MechKernel     kernel                 = MECH_KERNEL_BOTH_ENDS;
  MechSolverType solver                 = MECH_SOLVER_ADR;
  MechPmat       newton_pmat            = MECH_PMAT_NONE;
  MechAdrMass    adr_mass               = MECH_ADR_MASS_SPEC;
  PetscInt       adr_local              = 0;     // ADR: when 1..adr_local points are above the tolerance (the rest converged), each takes a local Newton solve, neighbours held (0: never) [-]
  double         adr_remass             = 0;     // ADR: a point above the tolerance (residual below 100 x it) with fewer than this fraction of its bonds intact takes the stability bound's mass over its intact bonds (0: never) [-], [0, 1]
  double         adr_stiffness_damping  = 0;     // ADR: stiffness-proportional damping beta, F + beta (F^n - F^{n-1}) drives the step (0: the spec's ADR) [-], [0, 1]
  double         adr_krylov_tail        = 0;     // ADR: Krylov-solve the tail once no bond broke for this many iterations x 100 below break_rtol (0: never) [-]
  double         newton_eta             = 1e-3;  // smallest Krylov relative tolerance per Newton step [-], (0, 0.1]
  PetscInt       newton_max_it          = 50;    // Newton steps per equilibrium [-], >= 1
  PetscInt       newton_ksp_max_it      = 20000; // Krylov iterations per Newton step [-], >= 1
  double         newton_rebuild         = 2.0;   // rebuild P after breaking once a solve takes this x the iterations after the last build [-], >= 1
};

/// Read -mech_* options and check their ranges. Collective.
PetscErrorCode MechProcessOptions(MPI_Comm comm, MechOptions *opt);

/// Axis-aligned box region [lo, hi] (closed) in reference coordinates [mm].
struct MechRegion {
  double lo[3] = {-1e300, -1e300, -1e300}, hi[3] = {1e300, 1e300, 1e300};
  bool   Contains(const double x[3]) const { return x[0] >= lo[0] && x[0] <= hi[0] && x[1] >= lo[1] && x[1] <= hi[1] && x[2] >= lo[2] && x[2] <= hi[2]; }
};

} // namespace pdshrink
