#include "pdshrink/mechanics.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "pdshrink/config.h"
#include "pdshrink/ddsum.h"
#include "pdshrink/kernels_mech.h"
#include "pdshrink/log.h"

namespace pdshrink {

const char *const MechBreakModes[]  = {"passes", "during", "MechBreakMode", "MECH_BREAK_", nullptr};
const char *const MechSolverTypes[] = {"adr", "newton", "MechSolverType", "MECH_SOLVER_", nullptr};
const char *const MechAdrMasses[]   = {"spec", "bound", "MechAdrMass", "MECH_ADR_MASS_", nullptr};
const char *const MechPmats[]       = {"none", "near", "full", "MechPmat", "MECH_PMAT_", nullptr};
const char *const MechKernels[]     = {"both_ends", "pair_once", "both_ends_portable", "MechKernel", "MECH_KERNEL_", nullptr};

const char *MechConvergedReasonName(MechConvergedReason r)
{
  switch (r) {
  case MECH_CONVERGED_ITERATING: return "CONVERGED_ITERATING";
  case MECH_CONVERGED_RTOL: return "CONVERGED_RTOL";
  case MECH_CONVERGED_ZERO_LOAD: return "CONVERGED_ZERO_LOAD";
  case MECH_DIVERGED_MAX_IT: return "DIVERGED_MAX_IT";
  case MECH_DIVERGED_NANORINF: return "DIVERGED_NANORINF";
  case MECH_DIVERGED_STEP: return "DIVERGED_NEWTON_STEP";
  case MECH_INTERRUPTED: return "INTERRUPTED";
  }
  return "UNKNOWN";
}

PetscErrorCode MechProcessOptions(MPI_Comm comm, MechOptions *o)
{
  PetscFunctionBeginUser;
  PetscBool mode_set = PETSC_FALSE;
  PetscOptionsBegin(comm, "mech_", "Mechanics: bond-based PD with hygral free stretch, adaptive dynamic relaxation", "");
  // Default 1e-6: relative to the max-norm of the load at u = 0.
  PetscCall(PetscOptionsReal("-rtol", "ADR relative residual, max norm of the force density over the load's, met at two successive iterates [-], [1e-12, 1)", "", o->rtol, &o->rtol, nullptr));
  // Default 200000: a 9 x 18 mm cylinder at dx 0.2 needs a few thousand.
  PetscCall(PetscOptionsInt("-max_it", "ADR iterations per relaxation [-], >= 1", "", o->max_it, &o->max_it, nullptr));
  // Default 1.1 (docs/model.md §3.6): the Gershgorin bound of a bulk point is 1.02.
  PetscCall(PetscOptionsReal("-sf", "Fictitious-mass safety factor SF in lambda = SF/4 sum c g beta V/|xi| [-], [1.02, 100]", "", o->sf, &o->sf, nullptr));
  PetscCall(PetscOptionsBool("-monitor", "Print the ADR residual norm (max norm) [N/mm^3] and damping [-], the points above the tolerance, and where the two largest forces are once at most 8 points are above it", "", o->monitor, &o->monitor, nullptr));
  PetscCall(PetscOptionsInt("-monitor_interval", "Print every n-th ADR iteration [-], >= 1", "", o->monitor_every, &o->monitor_every, nullptr));
  PetscCall(PetscOptionsBool("-converged_reason", "Print why each relaxation stopped", "", o->converged_reason, &o->converged_reason, nullptr));
  PetscCall(PetscOptionsBool("-error_if_not_converged", "Stop with an error when max_it is reached", "", o->error_if_not_converged, &o->error_if_not_converged, nullptr));
  // Default 100 relax/break passes per equilibrium.
  PetscCall(PetscOptionsInt("-max_passes", "Relax/break passes per RelaxAndBreak [-], >= 1", "", o->max_passes, &o->max_passes, nullptr));
  // Default 1: break every over-stretched bond found at equilibrium.
  PetscCall(
    PetscOptionsReal("-break_fraction", "Fraction of the over-stretched bond pairs broken per pass, most over-stretched first [-], (0, 1]", "", o->break_fraction, &o->break_fraction, nullptr));
  PetscCall(PetscOptionsInt("-break_max", "At most this many bond pairs broken per pass, 0 = no limit [-], >= 0", "", o->break_max, &o->break_max, nullptr));
  PetscCall(PetscOptionsEnum("-break_mode", "When bonds break: after each relaxation to rtol (passes), or on the ADR iterate as it relaxes (during)", "", MechBreakModes, (PetscEnum)o->break_mode,
                             (PetscEnum *)&o->break_mode, nullptr));
  // Default 1e-2: the iterate is within 1 % of the load of equilibrium, past the dynamic overshoot.
  PetscCall(PetscOptionsReal("-break_rtol", "break_mode during: check bonds only once the residual is below this x the load [-], [rtol, 1]", "", o->break_rtol, &o->break_rtol, nullptr));
  PetscCall(PetscOptionsInt("-break_interval", "break_mode during: ADR iterations between bond checks [-], >= 1", "", o->break_interval, &o->break_interval, nullptr));
  PetscCall(PetscOptionsBool("-break_fused",
                             "break_mode during: test bonds inside the force sweep of a check iteration instead of a separate check and re-evaluation (not with -mech_break_fraction < 1, "
                             "-mech_break_max or -mech_kernel pair_once)",
                             "", o->break_fused, &o->break_fused, nullptr));
  PetscCall(PetscOptionsBool("-remove_rigid", "Remove rigid translation and rotation when no displacement is prescribed (free specimen)", "", o->remove_rigid, &o->remove_rigid, nullptr));
  PetscCall(PetscOptionsBool("-point_groups",
                             "both_ends built with AVX-512 or AVX2: sweep groups of 8 points consecutive along x, rows padded to the full stencil, with contiguous loads instead of gathers (AVX-512: "
                             "bitwise the forces of its row kernel; AVX2: within 1e-13 of the portable kernel)",
                             "", o->point_groups, &o->point_groups, nullptr));
  PetscCall(PetscOptionsBool("-skip_empty_entries",
                             "AVX2 point groups: skip the stencil entries where no lane of a half group (4 points) has an intact bond, the padding of surface rows and the bonds "
                             "broken across cracks (the same bits of F; the lists are rebuilt once 1/200 of the group slots broke)",
                             "", o->skip_empty_entries, &o->skip_empty_entries, nullptr));
  PetscCall(PetscOptionsEnum(
    "-kernel",
    "Force sweep: each bond from both ends (partition-independent bits; AVX-512 or AVX2 point groups when built for them), the same with the portable C kernel always, or each owned pair once", "",
    MechKernels, (PetscEnum)o->kernel, (PetscEnum *)&o->kernel, nullptr));
  PetscCall(PetscOptionsEnum("-solver",
                             "Equilibrium solver: adaptive dynamic relaxation (adr, the solver of record) or modified Newton-Krylov on the reference bond stiffness with breaking at equilibrium "
                             "(newton; its Krylov solver and preconditioner take the prefix -mech_newton_, default CG and GAMG)",
                             "", MechSolverTypes, (PetscEnum)o->solver, (PetscEnum *)&o->solver, nullptr));
  PetscCall(PetscOptionsEnum("-newton_pmat",
                             "newton: preconditioner matrix: none (matrix-free, Jacobi on the diagonal of K0; no storage), the full diagonal blocks with the off-diagonal blocks of the 26 nearest "
                             "neighbours (near, for GAMG) or of every bond (full)",
                             "", MechPmats, (PetscEnum)o->newton_pmat, (PetscEnum *)&o->newton_pmat, nullptr));
  PetscCall(PetscOptionsReal("-newton_eta", "newton: smallest Krylov relative tolerance (2-norm) of a Newton step [-], (0, 0.1]", "", o->newton_eta, &o->newton_eta, nullptr));
  PetscCall(PetscOptionsInt("-newton_max_it", "newton: Newton steps per equilibrium [-], >= 1", "", o->newton_max_it, &o->newton_max_it, nullptr));
  PetscCall(PetscOptionsInt("-newton_ksp_max_it", "newton: Krylov iterations per Newton step [-], >= 1", "", o->newton_ksp_max_it, &o->newton_ksp_max_it, nullptr));
  PetscCall(PetscOptionsReal("-newton_rebuild",
                             "newton: rebuild the preconditioner after breaking once a Krylov solve takes this many times the iterations of the first solve after the last build [-], >= 1", "",
                             o->newton_rebuild, &o->newton_rebuild, nullptr));
  PetscCall(PetscOptionsEnum("-adr_mass",
                             "ADR fictitious mass: the spec's SF/4 sum_j s_ij (spec), or (1 + 2 beta) SF/2 lambda_max(sum_j s_ij e_ij e_ij^T) at every point (bound: provably stable for every "
                             "bond set, 2/3 of the spec's in the bulk at beta 0)",
                             "", MechAdrMasses, (PetscEnum)o->adr_mass, (PetscEnum *)&o->adr_mass, nullptr));
  PetscCall(PetscOptionsInt("-adr_local",
                            "ADR: when at most this many points have a force above the tolerance and the residual is below 100 x the tolerance (checked every 100 iterations), each of them "
                            "solves its own equilibrium by Newton with its neighbours held, then the relaxation goes on (0: never) [-], >= 0",
                            "", o->adr_local, &o->adr_local, nullptr));
  PetscCall(PetscOptionsReal("-adr_remass",
                             "ADR: when the residual is below 100 x the tolerance (checked every 100 iterations), each point above the tolerance with fewer than this fraction of its "
                             "bonds intact takes the stability bound's mass over its intact bonds, (1 + 2 beta) SF/2 lambda_max(sum_intact s e e^T), where that is lighter, until the "
                             "equilibrium ends (0: never) [-], [0, 1]",
                             "", o->adr_remass, &o->adr_remass, nullptr));
  PetscCall(PetscOptionsReal("-adr_stiffness_damping",
                             "ADR: stiffness-proportional damping beta: the velocity step takes F^n + beta (F^n - F^{n-1}) (= F - beta K v), which damps the fast modes that breaking excites "
                             "while the slow ones keep the adaptive damping; the fictitious mass is raised where needed to keep the step stable (0: the ADR of record) [-], [0, 1]",
                             "", o->adr_stiffness_damping, &o->adr_stiffness_damping, nullptr));
  PetscCall(PetscOptionsReal("-adr_krylov_tail",
                             "ADR with breaking during: once the residual is below -mech_break_rtol x load and no bond broke for this many iterations, solve the rest of the equilibrium with the "
                             "Newton-Krylov solver of the current bonds, then check the bonds (0: never) [-], >= 0",
                             "", o->adr_krylov_tail, &o->adr_krylov_tail, nullptr));
  PetscCall(PetscOptionsHasName(nullptr, nullptr, "-mech_break_mode", &mode_set));
  PetscOptionsEnd();
  PetscCheck(!(o->solver == MECH_SOLVER_NEWTON && mode_set && o->break_mode == MECH_BREAK_DURING), comm, PETSC_ERR_ARG_INCOMP,
             "-mech_solver newton breaks bonds at equilibrium only: -mech_break_mode during is for -mech_solver adr");
  if (o->solver == MECH_SOLVER_NEWTON) o->break_mode = MECH_BREAK_PASSES;
  PetscCall(CheckRange(comm, "-mech_newton_eta", o->newton_eta, "(0, 0.1]"));
  PetscCall(CheckRange(comm, "-mech_newton_max_it", (double)o->newton_max_it, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_newton_ksp_max_it", (double)o->newton_ksp_max_it, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_newton_rebuild", o->newton_rebuild, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_adr_krylov_tail", o->adr_krylov_tail, "[0, inf)"));
  PetscCall(CheckRange(comm, "-mech_adr_stiffness_damping", o->adr_stiffness_damping, "[0, 1]"));
  PetscCall(CheckRange(comm, "-mech_adr_local", (double)o->adr_local, "[0, inf)"));
  PetscCall(CheckRange(comm, "-mech_adr_remass", o->adr_remass, "[0, 1]"));
  PetscCall(CheckRange(comm, "-mech_rtol", o->rtol, "[1e-12, 1)", "", "below 1e-12 the residual cannot fall under its round-off"));
  PetscCall(CheckRange(comm, "-mech_max_it", (double)o->max_it, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_sf", o->sf, "[1.02, 100]", "", "below 1.02 ADR is unstable"));
  PetscCall(CheckRange(comm, "-mech_monitor_interval", (double)o->monitor_every, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_max_passes", (double)o->max_passes, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_break_fraction", o->break_fraction, "(0, 1]"));
  {
    char iv[64];
    std::snprintf(iv, sizeof iv, "[%.17g, 1]", o->rtol);
    PetscCall(CheckRange(comm, "-mech_break_rtol", o->break_rtol, iv, "", "the range starts at -mech_rtol"));
  }
  PetscCall(CheckRange(comm, "-mech_break_interval", (double)o->break_interval, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_break_max", (double)o->break_max, "[0, inf)"));
  PetscFunctionReturn(0);
}

Mechanics::~Mechanics()
{
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (finalized) return;
  VecDestroy(&damage_);
  VecDestroy(&theta_);
}

PetscErrorCode Mechanics::Setup(const Domain &dom, const Materials &mat, const MechOptions &opt, const std::function<bool(const double *x)> &keep)
{
  PetscFunctionBeginUser;
  dom_  = &dom;
  mat_  = &mat;
  opt_  = opt;
  comm_ = dom.comm;
  n_    = dom.n_owned;
  PetscCall(op_.Setup(dom, mat, opt, keep));
  load_.Reset(op_);
  brk_.Setup(opt);
  PetscCall(adr_.Setup(op_, opt));
  if (opt.solver == MECH_SOLVER_NEWTON || opt.adr_krylov_tail > 0) PetscCall(newton_.Setup(op_, opt));
  PetscCall(MemoryPhase(comm_, "mechanics set-up"));
  if (opt.solver == MECH_SOLVER_NEWTON) solver_ = &newton_;
  adr_.SetTailSolver(opt.adr_krylov_tail > 0 ? &newton_ : nullptr);
  PetscCall(VecDestroy(&damage_));
  PetscCall(VecDestroy(&theta_));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::FieldInto(Vec *v, const char *name, void (Mechanics::*into)(double *) const)
{
  PetscScalar *a;
  PetscFunctionBeginUser;
  if (!*v) {
    PetscCall(VecCreateMPI(comm_, n_, PETSC_DETERMINE, v));
    PetscCall(PetscObjectSetName((PetscObject)*v, name));
  }
  PetscCall(VecGetArray(*v, &a));
  (this->*into)(a);
  PetscCall(VecRestoreArray(*v, &a));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::SetHygralInput(const double *sp)
{
  PetscFunctionBeginUser;
  // s*_ij = h_i + h_j with h = alpha gamma pi/2 (HalfFreeStretch); pi = 0 at aggregates.
  double *u4  = op_.State();
  int     bad = 0, bad_all = 0;
  for (PetscInt i = 0; i < n_; ++i) {
    if (!std::isfinite(sp[i])) bad = 1;
    u4[4 * i + 3] = dom_->phase[i] == PHASE_PASTE ? HalfFreeStretch(mat_->paste, sp[i]) : 0.0;
  }
  PetscCallMPI(MPI_Allreduce(&bad, &bad_all, 1, MPI_INT, MPI_MAX, comm_));
  PetscCheck(!bad_all, comm_, PETSC_ERR_FP, "Mechanics::SetHygralInput: the hygral input S P contains NaN or Inf");
  PetscCall(GhostUpdate());
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::SetFreeStretch(const double *s_star)
{
  PetscFunctionBeginUser;
  double *u4  = op_.State();
  int     bad = 0, bad_all = 0;
  for (PetscInt i = 0; i < n_; ++i) {
    if (!std::isfinite(s_star[i])) bad = 1;
    u4[4 * i + 3] = 0.5 * s_star[i];
  }
  PetscCallMPI(MPI_Allreduce(&bad, &bad_all, 1, MPI_INT, MPI_MAX, comm_));
  PetscCheck(!bad_all, comm_, PETSC_ERR_FP, "Mechanics::SetFreeStretch: the free stretch contains NaN or Inf");
  PetscCall(GhostUpdate());
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::SetFreeStretch(double s_star, const std::function<bool(const double *x, int phase)> &select)
{
  PetscFunctionBeginUser;
  std::vector<double> s(n_);
  for (PetscInt i = 0; i < n_; ++i) s[i] = (!select || select(&dom_->x[3 * i], dom_->phase[i])) ? s_star : 0.0;
  PetscCall(SetFreeStretch(s.data()));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::AddDisplacementBC(const MechRegion &region, unsigned components, const double value[3])
{
  PetscFunctionBeginUser;
  if (load_.u_bc.empty()) load_.u_bc.assign(load_.fixed.size(), 0.0);
  for (PetscInt i = 0; i < n_; ++i) {
    if (!op_.Active()[i] || !region.Contains(&dom_->x[3 * i])) continue;
    for (int a = 0; a < 3; ++a)
      if (components & (1u << a)) {
        load_.fixed[3 * i + a] = 2;
        load_.u_bc[3 * i + a]  = value[a];
      }
  }
  load_.has_bc = true;
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::AddBodyForce(const MechRegion &region, const double b[3])
{
  PetscFunctionBeginUser;
  if (load_.body.empty()) load_.body.assign(load_.fixed.size(), 0.0);
  for (PetscInt i = 0; i < n_; ++i)
    if (op_.Active()[i] && region.Contains(&dom_->x[3 * i]))
      for (int a = 0; a < 3; ++a) load_.body[3 * i + a] += b[a];
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::ClearLoads()
{
  PetscFunctionBeginUser;
  load_.Reset(op_);
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::CountPoints(const MechRegion &region, PetscInt64 *n) const
{
  PetscFunctionBeginUser;
  PetscInt64 loc = 0;
  for (PetscInt i = 0; i < n_; ++i) loc += op_.Active()[i] && region.Contains(&dom_->x[3 * i]);
  PetscCallMPI(MPI_Allreduce(&loc, n, 1, MPIU_INT64, MPI_SUM, comm_));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::SetDisplacement(const double *u3)
{
  PetscFunctionBeginUser;
  double *u4 = op_.State();
  for (PetscInt i = 0; i < n_; ++i)
    for (int a = 0; a < 3; ++a) u4[4 * i + a] = (u3 && op_.Active()[i]) ? u3[3 * i + a] : 0.0;
  PetscCall(GhostUpdate());
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::EvaluateForce() { return op_.Evaluate(load_.Body()); }

PetscErrorCode Mechanics::EvaluateForceAndBreak(PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscInt64 n_dir = 0;
  PetscCall(brk_.EvaluateBreaking(op_, load_.Body(), &n_dir));
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &n_dir, 1, MPIU_INT64, MPI_SUM, comm_));
  PetscCheck(n_dir % 2 == 0, comm_, PETSC_ERR_PLIB, "Fused breaking broke %" PetscInt64_FMT " directed bonds: the two ends of a bond disagreed", n_dir);
  *n_broken = n_dir / 2;
  brk_.AddBroken(n_dir / 2);
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::Relax()
{
  PetscFunctionBeginUser;
  PetscCheck(dom_, PETSC_COMM_SELF, PETSC_ERR_ORDER, "Mechanics::Setup() must come before Relax()");
  PetscCall(solver_->Equilibrate(op_, load_, nullptr, nullptr));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::Break(PetscInt64 *n_broken) { return brk_.Break(op_, n_broken); }

PetscErrorCode Mechanics::RelaxAndBreak(PetscInt *passes, PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscCheck(dom_, PETSC_COMM_SELF, PETSC_ERR_ORDER, "Mechanics::Setup() must come before RelaxAndBreak()");
  PetscInt64 total = 0, nb = 0;
  PetscInt   p = 0;
  if (opt_.break_mode == MECH_BREAK_DURING || solver_ == &newton_) { // newton: its own passes, at equilibrium
    PetscCall(solver_->Equilibrate(op_, load_, &brk_, &total));
    if (passes) *passes = 1;
    if (n_broken) *n_broken = total;
    PetscFunctionReturn(0);
  }
  for (p = 1; p <= opt_.max_passes; ++p) {
    PetscCall(Relax());
    if (Reason() == MECH_INTERRUPTED) {
      nb = 0;
      break;
    }
    PetscCall(Break(&nb));
    total += nb;
    if (!nb) break;
  }
  if (nb) {
    PetscCall(Relax());
    PetscCall(PetscPrintf(
      comm_, "WARNING: Mechanics::RelaxAndBreak hit -mech_max_passes %" PetscInt_FMT " with %" PetscInt64_FMT " bond pairs broken in the last pass; the state is relaxed but not crack-stable\n",
      opt_.max_passes, (PetscInt64)nb));
    p = opt_.max_passes;
  }
  if (passes) *passes = p;
  if (n_broken) *n_broken = total;
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::BreakBondsIf(const std::function<bool(const double *xi, const double *xj)> &cut, PetscInt64 *n_broken) { return brk_.BreakIf(op_, cut, n_broken); }

PetscErrorCode Mechanics::BrokenBondEnergy(double *with_g, double *without_g) const { return brk_.BrokenBondEnergy(comm_, with_g, without_g); }

void Mechanics::LocalDisplacement(double *u3) const
{
  const double *u4 = op_.State();
  for (PetscInt l = 0; l < op_.NumLocal(); ++l)
    for (int a = 0; a < 3; ++a) u3[3 * l + a] = u4[4 * l + a];
}

void Mechanics::LocalHalfFreeStretch(double *h) const
{
  const double *u4 = op_.State();
  for (PetscInt l = 0; l < op_.NumLocal(); ++l) h[l] = u4[4 * l + 3];
}

PetscErrorCode Mechanics::MaxBondForce(double *fmax) const
{
  PetscFunctionBeginUser;
  const int32_t *start   = op_.Start();
  const uint8_t *stencil = op_.StencilIndex();
  const double  *u4      = op_.State();
  double         m       = 0;
  for (PetscInt i = 0; i < n_; ++i)
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      double       r;
      const double ms = BondMechanicalStretch(op_.Table(stencil[b]), &u4[4 * i], &u4[4 * (size_t)op_.PartnerOf(i, b)], &r);
      const double f  = std::fabs((double)op_.K(i, b) * ms);
      if (!(f <= m)) m = std::isfinite(f) ? f : INFINITY;
    }
  PetscCallMPI(MPI_Allreduce(&m, fmax, 1, MPI_DOUBLE, MPI_MAX, comm_));
  PetscFunctionReturn(0);
}

void Mechanics::DamageInto(double *d) const
{
  const int32_t *start   = op_.Start();
  const uint8_t *stencil = op_.StencilIndex();
  for (PetscInt i = 0; i < n_; ++i) {
    double intact = 0, total = 0;
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      const double beta = dom_->stencil.entries[stencil[b]].beta;
      total += beta;
      if (!op_.Broken(i, b)) intact += beta;
    }
    d[i] = pdshrink::Damage(intact, total);
  }
}

void Mechanics::DilatationInto(double *t) const
{
  const int32_t *start   = op_.Start();
  const uint8_t *stencil = op_.StencilIndex();
  const double  *u4      = op_.State();
  const double   V       = dom_->volume;
  for (PetscInt i = 0; i < n_; ++i) {
    double num = 0, wsum = 0;
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      const auto &e = dom_->stencil.entries[stencil[b]];
      double      r, nb, wb;
      BondMechanicalStretch(op_.Table(stencil[b]), &u4[4 * i], &u4[4 * (size_t)op_.PartnerOf(i, b)], &r);
      DilatationTerms(r, e.length, V, e.beta, !op_.Broken(i, b), &nb, &wb);
      num += nb;
      wsum += wb;
    }
    t[i] = wsum > 0 ? 3 * num / wsum : 0.0;
  }
}

PetscErrorCode Mechanics::ComputeDamage() { return FieldInto(&damage_, "damage", &Mechanics::DamageInto); }

PetscErrorCode Mechanics::ComputeDilatation() { return FieldInto(&theta_, "dilatation", &Mechanics::DilatationInto); }

PetscErrorCode Mechanics::StrainEnergy(double *W) const
{
  PetscFunctionBeginUser;
  const uint8_t *stencil = op_.StencilIndex();
  const double  *u4      = op_.State();
  double         acc[2]  = {0, 0};
  const double   V       = dom_->volume;
  for (PetscInt i = 0; i < n_; ++i)
    op_.ForEachBond(i, [&](int32_t b, int32_t db) {
      const auto  &e = dom_->stencil.entries[stencil[b]];
      double       r;
      const double ms = BondMechanicalStretch(op_.Table(stencil[b]), &u4[4 * i], &u4[4 * (size_t)op_.PartnerOf(i, b)], &r);
      DDAdd(&acc[0], &acc[1], 0.5 * BondEnergy(op_.Constants().c[op_.ClassOf(i, b)], op_.SurfaceFactor(i, b, db), ms, e.length, !op_.Broken(i, b)) * V * V * e.beta);
    });
  PetscCall(DDAllreduce(comm_, acc, 1));
  *W = acc[0];
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::PlaneForce(int axis, double position, double force[3]) const
{
  PetscFunctionBeginUser;
  const int32_t *start   = op_.Start();
  const uint8_t *stencil = op_.StencilIndex();
  const double  *u4      = op_.State();
  double         acc[6]  = {0};
  const double   V       = dom_->volume;
  for (PetscInt i = 0; i < n_; ++i) {
    if (!(dom_->x[3 * i + axis] < position)) continue;
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      const int32_t j = op_.PartnerOf(i, b);
      if (!(dom_->x[3 * (size_t)j + axis] > position)) continue;
      double       y[3];
      const double t = BondForceFactor(op_.Table(stencil[b]), &u4[4 * i], &u4[4 * (size_t)j], (double)op_.K(i, b), y);
      for (int a = 0; a < 3; ++a) DDAdd(&acc[2 * a], &acc[2 * a + 1], t * y[a] * V);
    }
  }
  PetscCall(DDAllreduce(comm_, acc, 3));
  for (int a = 0; a < 3; ++a) force[a] = acc[2 * a];
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::GetDisplacement(Vec u) const
{
  PetscFunctionBeginUser;
  PetscScalar *a;
  PetscCall(VecGetArray(u, &a));
  for (PetscInt i = 0; i < n_; ++i)
    for (int c = 0; c < 3; ++c) a[3 * i + c] = op_.State()[4 * i + c];
  PetscCall(VecRestoreArray(u, &a));
  PetscCall(VecGhostUpdateBegin(u, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(u, INSERT_VALUES, SCATTER_FORWARD));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
