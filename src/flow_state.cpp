/// The flow's state in and out: pressure and dilatation-rate input, bond permeability factors
/// (crack flow), plane fluxes, water content, and the solver history a checkpoint stores.
#include "pdshrink/flow.h"

#include <algorithm>
#include <cmath>

#include "pdshrink/config.h"
#include "pdshrink/ddsum.h"
#include "pdshrink/kernels_bond.h"
#include "pdshrink/log.h"

namespace pdshrink {

namespace {
constexpr double kRhoWater = 9.982e-10; // [t/mm^3]

/// Deterministic sums (ddsum.h): a double-double accumulator (sum, low part) in s[0], s[1].
inline void Add(double *s, double v) { DDAdd(&s[0], &s[1], v); }

/// Sum of n double-double pairs over the ranks: the same bits on any rank count. Collective.
PetscErrorCode ReduceCompensated(MPI_Comm comm, const double *local, int n, double *global) { return DDSum(comm, local, n, global); }
} // namespace

PetscErrorCode Flow::SetBondPermeabilityFactor(const double *factor)
{
  PetscFunctionBeginUser;
  PetscCheck(d_, PETSC_COMM_SELF, PETSC_ERR_ARG_WRONGSTATE, "Flow::SetBondPermeabilityFactor before Setup");
  PetscCheck(!factor || opt_.scheme == FLOW_IMPLICIT, PETSC_COMM_SELF, PETSC_ERR_ARG_WRONGSTATE, "bond permeability factors need -flow_scheme implicit");
  // Until the first factor, fb_eff_ is a_ij itself: keep a copy of a_ij only from now on.
  if (fb_coef_.empty()) fb_coef_ = fb_eff_;
  // The flow bonds of row r are the Domain's BOND_FLOW bonds of its point, in order.
  const Domain &d = *d_;
  size_t        k = 0;
  for (PetscInt r = 0; r < n_; ++r)
    for (int32_t b = d.bond_start[paste_[r]]; b < d.bond_start[paste_[r] + 1]; ++b) {
      if (!d.FlowFromPaste(d.Partner(paste_[r], b))) continue;
      const double f = factor ? factor[b] : 1.0;
      PetscCheck(std::isfinite(f) && f >= 0, PETSC_COMM_SELF, PETSC_ERR_ARG_OUTOFRANGE, "bond permeability factor %g is not a finite number >= 0", f);
      fb_eff_[k] = fb_coef_[k] * f;
      ++k;
    }
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::PlaneFlux(int axis, double position, double *q) const
{
  PetscFunctionBeginUser;
  PetscCheck(axis >= 0 && axis < 3, PETSC_COMM_SELF, PETSC_ERR_ARG_OUTOFRANGE, "PlaneFlux: axis %d is not 0, 1 or 2", axis);
  const double cap = 0.0;
  auto         kr  = [&](PetscInt l) {
    if (opt_.linear) return 1.0;
    if (d_->phase[l] == PHASE_SHELL) return kr_env_;
    return EvaluateFlowPoint(opt_.retention, sp_, P_[l], cap).kr;
  };
  double s[2] = {0, 0};
  for (PetscInt r = 0; r < n_; ++r) {
    const int32_t l  = paste_[r];
    const double  xi = d_->x[3 * l + axis];
    const Domain::BondRow row = d_->Row(l);
    for (int32_t e = 0, k = row_start_[r]; e < row.n; ++e) {
      const int32_t j = row.Partner(e);
      if (!d_->FlowFromPaste(j)) continue;
      const int32_t b = k++;
      const double  xj = d_->x[3 * j + axis];
      const bool    sh = d_->phase[j] == PHASE_SHELL;
      // Each crossing pair once: from its lower end, or from the paste end when the lower end is shell.
      double sign = 0;
      if (xi < position && xj > position) sign = 1;
      else if (sh && xj < position && xi > position) sign = -1;
      if (sign == 0) continue;
      const double kb = sh && surface_kirchhoff_ ? SurfaceMean(P_[l], kr(l)) : BondRelativePermeability(opt_.kr_average, kr(l), kr(j), P_[l], P_[j]);
      Add(s, sign * fb_eff_[b] * kb * (P_[l] - P_[j]));
    }
  }
  PetscCall(ReduceCompensated(d_->comm, s, 1, q));
  PetscFunctionReturn(0);
}

void CubicLawFactors(const Domain &d, const BondBits &broken, const double *u, const double *h, double k, std::vector<double> *f)
{
  f->assign(d.NumBonds(), 1.0);
  for (PetscInt l = 0; l < d.n_owned; ++l)
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
      if (!broken[b]) continue;
      const int32_t q = d.Partner(l, b);
      if (!(d.Flags(l, b) & BOND_FLOW)) continue;
      const StencilEntry &e     = d.stencil.entries[d.StencilOf(l, b)];
      const double        xi[3] = {e.d[0] * d.dx, e.d[1] * d.dx, e.d[2] * d.dx};
      const double        w     = BondOpening(xi, &u[3 * l], &u[3 * q], h[l] + h[q], e.length);
      (*f)[b]                   = CubicLawFactor(w, d.dx, k);
    }
}

PetscErrorCode Flow::SetDilatationRate(const double *theta_dot_owned)
{
  PetscFunctionBeginUser;
  for (PetscInt r = 0; r < n_; ++r) theta_dot_[r] = theta_dot_owned[paste_[r]];
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::SetPressure(const double *P_owned)
{
  PetscFunctionBeginUser;
  for (PetscInt r = 0; r < n_; ++r) P_[paste_[r]] = P_owned[paste_[r]];
  PetscCall(UpdateGhosts(P_));
  EvaluateStates(P_);
  for (PetscInt r = 0; r < n_; ++r) {
    W_old_[r]     = WaterOf(P_[paste_[r]]);
    S_[paste_[r]] = Sl_[paste_[r]];
  }
  P_prev_    = P_;
  have_prev_ = false;
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::GetHistory(FlowHistory *h) const
{
  PetscFunctionBeginUser;
  const PetscInt n = d_->n_owned;
  h->t             = t_;
  h->dt_next       = dt_next_;
  h->dt_prev       = dt_prev_;
  h->loss          = loss_;
  h->have_prev     = have_prev_;
  h->P.assign(P_.begin(), P_.begin() + n);
  h->P_prev.assign(P_prev_.begin(), P_prev_.begin() + n);
  h->pc_dt  = pc_dt_;
  h->pc_age = pc_age_;
  h->pc_diag.assign(n, 0.0);
  for (PetscInt r = 0; r < n_; ++r) h->pc_diag[paste_[r]] = pc_diag_[r];
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::SetHistory(const FlowHistory &h)
{
  PetscFunctionBeginUser;
  PetscCall(SetPressure(h.P.data()));
  const PetscInt n = d_->n_owned;
  for (PetscInt l = 0; l < n; ++l) P_prev_[l] = h.P_prev[l];
  PetscCall(UpdateGhosts(P_prev_));
  t_         = h.t;
  dt_next_   = h.dt_next;
  dt_prev_   = h.dt_prev;
  loss_      = h.loss;
  have_prev_ = h.have_prev;
  pc_dt_     = 0;
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::RestorePreconditioner(const FlowHistory &h)
{
  PetscFunctionBeginUser;
  pc_dt_ = 0, pc_age_ = 0;
  if (opt_.scheme != FLOW_IMPLICIT || !(h.pc_dt > 0)) PetscFunctionReturn(0);
  PC        pc;
  PetscBool diagonal;
  PetscCall(KSPGetPC(ksp_, &pc));
  PetscCall(PreconditionerReadsDiagonal(&diagonal));
  int ok = diagonal ? 1 : 0, all = 0;
  PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, d_->comm));
  if (!all) PetscFunctionReturn(0); // another preconditioner: rebuilt at the next step
  // A matrix with the stored diagonal: the Jacobi preconditioner built from it is the stored one.
  if (bond_matrix_) {
    std::fill(mv_.begin(), mv_.end(), 0.0);
    for (PetscInt r = 0; r < n_; ++r) pc_diag_[r] = diag_[r] = h.pc_diag[paste_[r]];
    PetscCall(MarkBondMatrixChanged());
  } else {
    PetscScalar *aa, *ba;
    PetscCall(GetMatrixArrays(&aa, &ba));
    std::fill(aa, aa + a_start_[n_], 0.0);
    if (ba) std::fill(ba, ba + b_start_[n_], 0.0);
    for (PetscInt r = 0; r < n_; ++r) pc_diag_[r] = diag_[r] = aa[a_start_[r] + diag_slot_[r]] = h.pc_diag[paste_[r]];
    PetscCall(RestoreMatrixArrays(&aa, &ba));
  }
  PetscCall(KSPSetReusePreconditioner(ksp_, PETSC_FALSE));
  PetscCall(KSPSetOperators(ksp_, Amat(), Pmat()));
  PetscCall(KSPSetUp(ksp_));
  // PCJACOBI takes the diagonal at its first application, not in PCSetUp: apply it once now
  // (r_ and x_ are overwritten before they are used), else it would take the next matrix's.
  PetscCall(VecSet(r_, 1.0));
  PetscCall(PCApply(pc, r_, x_));
  pc_dt_ = h.pc_dt, pc_age_ = h.pc_age;
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::WaterVolume(double *v) const
{
  double s[2] = {0, 0};
  PetscFunctionBeginUser;
  for (PetscInt r = 0; r < n_; ++r) Add(s, (phi_ + W_old_[r]) * d_->volume);
  PetscCall(ReduceCompensated(d_->comm, s, 1, v));
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::WaterMass(double *m) const
{
  PetscFunctionBeginUser;
  PetscCall(WaterVolume(m));
  *m *= kRhoWater;
  PetscFunctionReturn(0);
}

} // namespace pdshrink
