/// Options of the flow (prefix -flow_): reading and range checks. Split from flow.cpp.
#include "pdshrink/flow.h"

#include <algorithm>
#include <cmath>

#include "pdshrink/config.h"
#include "pdshrink/ddsum.h"
#include "pdshrink/kernels_bond.h"
#include "pdshrink/log.h"

namespace pdshrink {

PetscErrorCode FlowProcessOptions(MPI_Comm comm, FlowOptions *o)
{
  PetscFunctionBeginUser;
  PetscOptionsBegin(comm, "flow_", "Moisture flow (unsaturated Darcy in PD form)", "");
  // Drying conditions (docs/model.md §4.5): RH 50 %, 20 C.
  PetscCall(PetscOptionsReal("-rh", "Ambient relative humidity [-], (0, 1]", "", o->rh, &o->rh, nullptr));
  PetscCall(PetscOptionsReal("-temperature", "Temperature of the Kelvin law [K], [250, 400]", "", o->temperature, &o->temperature, nullptr));
  PetscCall(PetscOptionsEnum("-scheme", "Time integration: backward Euler (adaptive) or forward Euler (fixed dt)", "", FlowSchemes, (PetscEnum)o->scheme, (PetscEnum *)&o->scheme, nullptr));
  PetscCall(PetscOptionsEnum("-nonlinear", "Implicit nonlinear solver: Newton with capped dk_r/dP, or modified Picard (Celia 1990, symmetric matrix)", "", FlowNonlinears, (PetscEnum)o->nonlinear,
                             (PetscEnum *)&o->nonlinear, nullptr));
  PetscCall(PetscOptionsReal("-kr_slope_cap", "Newton: cap of |dk_r/dP| [1/MPa], > 0", "", o->kr_slope_cap, &o->kr_slope_cap, nullptr));
  // The paper's explicit step.
  PetscCall(PetscOptionsReal("-dt_explicit", "Forward Euler step [s], (0, stability limit] (the limit is computed at setup)", "", o->dt_explicit, &o->dt_explicit, nullptr));
  PetscCall(PetscOptionsReal("-dS_max", "Max |Delta S| per implicit step [-] (linear mode: |Delta P|/|P_env|), (0, 1]", "", o->dS_max, &o->dS_max, nullptr));
  PetscCall(PetscOptionsReal("-dt_min", "Smallest implicit step before giving up [s], > 0", "", o->dt_min, &o->dt_min, nullptr));
  PetscCall(PetscOptionsReal("-dt_max", "Largest implicit step [s], >= dt_min", "", o->dt_max, &o->dt_max, nullptr));
  PetscCall(PetscOptionsReal("-dt_initial", "First implicit step [s], [dt_min, dt_max]", "", o->dt_initial, &o->dt_initial, nullptr));
  PetscCall(PetscOptionsEnum("-kr_average", "Bond relative permeability from its endpoints", "", KrAverages, (PetscEnum)o->kr_average, (PetscEnum *)&o->kr_average, nullptr));
  PetscCall(PetscOptionsEnum(
    "-boundary", "Drying boundary: shell (P_env over the shell, first order), surface (P_env where each bond crosses the surface, Kirchhoff bond k_r), surface_mean (crossing point, -flow_kr_average)",
    "", FlowBoundaries, (PetscEnum)o->boundary, (PetscEnum *)&o->boundary, nullptr));
  PetscCall(PetscOptionsBool("-linear", "Linear diffusion for verification: k_r = 1, S = 1, constant storage", "", o->linear, &o->linear, nullptr));
  PetscCall(PetscOptionsReal("-storage", "Storage of the linear mode [1/MPa], >= 0 (0: C(P = 0) = 1.695e-4 at defaults)", "", o->storage, &o->storage, nullptr));
  PetscCall(PetscOptionsEnum("-crack_flow",
                             "Flow along broken bonds: none, or cubic law: a broken bond uses k + w^3/(12 dx) [mm^2], w its opening [mm] (needs -time_coupling two_way, -flow_scheme implicit)", "",
                             CrackFlows, (PetscEnum)o->crack_flow, (PetscEnum *)&o->crack_flow, nullptr));
  PetscCall(PetscOptionsReal("-atol", "Nonlinear stop: dt ||R||_1 <= atol max(|dt Q_shell|, 1e-12 sum phi V) [-], (0, 1e-2]", "", o->atol, &o->atol, nullptr));
  PetscCall(PetscOptionsInt("-max_it", "Nonlinear iterations per step before the step is rejected [-], [1, 1000]", "", o->max_it, &o->max_it, nullptr));
  PetscCall(PetscOptionsBool("-extrapolate", "Initial guess of a step by linear extrapolation of the last two states", "", o->extrapolate, &o->extrapolate, nullptr));
  PetscCall(PetscOptionsInt("-lag_preconditioner", "Rebuild the preconditioner every this many steps, or when dt changed > 2x since [-], [1, 10000]", "", o->pc_lag, &o->pc_lag, nullptr));
  PetscCall(PetscOptionsBool("-monitor", "Print time, dt, iterations and closure of every step", "", o->monitor, &o->monitor, nullptr));
  PetscCall(PetscOptionsBool("-reproducible",
                             "Implicit scheme: the Krylov solve in partition-independent bits (the product summed in each row's bond order, dot products and norms as exact "
                             "pre-rounded fold sums; with a pointwise -flow_pc_type such as the default jacobi), so a run gives the same bits on any rank count; "
                             "about 1.3x the wall time of a flow-only run (docs/NOTES_flow.md); with -flow_pc_type jacobi or none the Jacobian is kept in bond order, "
                             "without an AIJ matrix (12 B per flow bond, docs/NOTES_memory.md)",
                             "", o->reproducible, &o->reproducible, nullptr));
  PetscCall(PetscOptionsBool("-aij",
                             "With -flow_reproducible and -flow_pc_type jacobi or none: keep the Jacobian as an AIJ matrix instead of in bond order "
                             "(the same bits, 3 B more per flow bond; the bond-order form's check, regression.ranks_bitwise)",
                             "", o->aij, &o->aij, nullptr));
  // van Genuchten retention, paper Eq 19.
  PetscCall(PetscOptionsReal("-vg_eps", "van Genuchten scale eps [1/MPa], > 0", "", o->retention.eps, &o->retention.eps, nullptr));
  PetscCall(PetscOptionsReal("-vg_n", "van Genuchten exponent n [-], (1, 10]", "", o->retention.n, &o->retention.n, nullptr));
  PetscCall(PetscOptionsReal("-vg_m", "van Genuchten exponent m [-], (0, 1]", "", o->retention.m, &o->retention.m, nullptr));
  PetscOptionsEnd();

  PetscCall(CheckRange(comm, "-flow_rh", o->rh, "(0, 1]"));
  PetscCall(CheckRange(comm, "-flow_temperature", o->temperature, "[250, 400]", "K"));
  PetscCall(CheckRange(comm, "-flow_kr_slope_cap", o->kr_slope_cap, "(0, inf)", "1/MPa"));
  PetscCall(CheckRange(comm, "-flow_dt_explicit", o->dt_explicit, "(0, inf)", "s"));
  PetscCall(CheckRange(comm, "-flow_dS_max", o->dS_max, "(0, 1]"));
  PetscCall(CheckRange(comm, "-flow_dt_min", o->dt_min, "(0, inf)", "s"));
  {
    char iv[96];
    std::snprintf(iv, sizeof iv, "[%.17g, inf)", o->dt_min);
    PetscCall(CheckRange(comm, "-flow_dt_max", o->dt_max, iv, "s", "the range starts at -flow_dt_min"));
    std::snprintf(iv, sizeof iv, "[%.17g, %.17g]", o->dt_min, o->dt_max);
    PetscCall(CheckRange(comm, "-flow_dt_initial", o->dt_initial, iv, "s", "the range is [-flow_dt_min, -flow_dt_max]"));
  }
  PetscCall(CheckRange(comm, "-flow_storage", o->storage, "[0, inf)", "1/MPa"));
  PetscCall(CheckRange(comm, "-flow_atol", o->atol, "(0, 1e-2]"));
  PetscCall(CheckRange(comm, "-flow_max_it", (double)o->max_it, "[1, 1000]"));
  PetscCall(CheckRange(comm, "-flow_lag_preconditioner", (double)o->pc_lag, "[1, 10000]"));
  PetscCall(CheckRange(comm, "-flow_vg_eps", o->retention.eps, "(0, inf)", "1/MPa"));
  PetscCall(CheckRange(comm, "-flow_vg_n", o->retention.n, "(1, 10]"));
  PetscCall(CheckRange(comm, "-flow_vg_m", o->retention.m, "(0, 1]"));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
