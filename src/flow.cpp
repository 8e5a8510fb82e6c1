#include "pdshrink/flow.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pdshrink/config.h"
#include "pdshrink/ddsum.h"
#include "pdshrink/kernels_bond.h"
#include "pdshrink/log.h"

namespace pdshrink {

const char *const FlowSchemes[]    = {"implicit", "explicit", "FlowScheme", "FLOW_", nullptr};
const char *const FlowNonlinears[] = {"picard", "newton", "FlowNonlinear", "FLOW_", nullptr};
const char *const CrackFlows[]     = {"none", "cubic", "CrackFlow", "CRACK_FLOW_", nullptr};

namespace {
constexpr double kEps      = std::numeric_limits<double>::epsilon();
constexpr double kRhoWater = 9.982e-10; // [t/mm^3]

/// Deterministic sums (ddsum.h): a double-double accumulator (sum, low part) in s[0], s[1].
inline void Add(double *s, double v) { DDAdd(&s[0], &s[1], v); }

/// Sum of n double-double pairs over the ranks: the same bits on any rank count. Collective.
PetscErrorCode ReduceCompensated(MPI_Comm comm, const double *local, int n, double *global) { return DDSum(comm, local, n, global); }
} // namespace

Flow::~Flow()
{
  // Destructors cannot propagate errors; PETSc reports them itself.
  (void)VecDestroy(&Pg_);
  (void)VecDestroy(&x_);
  (void)VecDestroy(&r_);
  (void)MatDestroy(&J_);
  (void)MatDestroy(&Js_);
  (void)VecDestroy(&xg_);
  (void)VecScatterDestroy(&xg_scatter_);
  (void)KSPDestroy(&ksp_);
}

PetscErrorCode Flow::Setup(const Domain &d, const Materials &mat, const FlowOptions &opt)
{
  PetscFunctionBeginUser;
  PetscCheck(!d_, d.comm, PETSC_ERR_ARG_WRONGSTATE, "Flow::Setup called twice");
  PetscCheck(opt.crack_flow == CRACK_FLOW_NONE || opt.scheme == FLOW_IMPLICIT, d.comm, PETSC_ERR_USER_INPUT,
             "-flow_crack_flow cubic needs -flow_scheme implicit: the crack conductance w^3/(12 dx) has no forward-Euler step bound");
  d_                    = &d;
  opt_                  = opt;
  const PasteParams &pp = mat.paste;
  sp_.phi = pp.phi, sp_.alpha = pp.alpha, sp_.Ks = pp.Ks, sp_.Kf = pp.Kf;
  wc_        = WaterContent(opt.retention, sp_);
  alpha_     = pp.alpha;
  phi_       = pp.phi;
  k_over_mu_ = pp.k / pp.mu;
  C_lin_     = opt.storage > 0 ? opt.storage : Storage(opt.retention, sp_, 0.0);
  P_env_     = KelvinPressure(opt.rh, opt.temperature);
  if (opt.linear) S_env_ = 1, kr_env_ = 1;
  else {
    const FlowPointState st = EvaluateFlowPoint(opt.retention, sp_, P_env_);
    S_env_ = st.S, kr_env_ = st.kr;
  }
  const double kappa = mat.Constants(d.delta, d.calibration).kappa;
  kirchhoff_         = KirchhoffPotential(opt.retention);
  surface_kirchhoff_ = opt.boundary == FLOW_BOUNDARY_SURFACE && !opt.linear;
  const double V     = d.volume;

  // Flow numbering of the owned paste points, contiguous per rank.
  const PetscInt nloc = d.n_owned + d.n_ghost;
  paste_.clear();
  for (PetscInt l = 0; l < d.n_owned; ++l)
    if (d.phase[l] == PHASE_PASTE) paste_.push_back((int32_t)l);
  n_ = (PetscInt)paste_.size();
  PetscCallMPI(MPI_Exscan(&n_, &fstart_, 1, MPIU_INT, MPI_SUM, d.comm));
  if (d.rank == 0) fstart_ = 0;
  PetscCallMPI(MPI_Allreduce(&n_, &N_, 1, MPIU_INT, MPI_SUM, d.comm));
  PetscCheck(N_ > 0, d.comm, PETSC_ERR_USER_INPUT, "the specimen holds no paste point: nothing to solve for the flow");

  // Ghost paste points learn their flow index through one ghost exchange.
  PetscCall(d.CreateGhostVec(1, &Pg_));
  std::vector<PetscInt> flow_of(nloc, -1); // per Domain local point: flow index or -1
  {
    PetscScalar *a;
    PetscCall(VecGetArray(Pg_, &a));
    for (PetscInt l = 0; l < d.n_owned; ++l) a[l] = -1;
    for (PetscInt r = 0; r < n_; ++r) a[paste_[r]] = (PetscScalar)(fstart_ + r);
    PetscCall(VecRestoreArray(Pg_, &a));
    PetscCall(VecGhostUpdateBegin(Pg_, INSERT_VALUES, SCATTER_FORWARD));
    PetscCall(VecGhostUpdateEnd(Pg_, INSERT_VALUES, SCATTER_FORWARD));
    Vec                lv;
    const PetscScalar *b;
    PetscCall(VecGhostGetLocalForm(Pg_, &lv));
    PetscCall(VecGetArrayRead(lv, &b));
    for (PetscInt l = 0; l < nloc; ++l) flow_of[l] = (PetscInt)std::llround(PetscRealPart(b[l]));
    PetscCall(VecRestoreArrayRead(lv, &b));
    PetscCall(VecGhostRestoreLocalForm(Pg_, &lv));
  }

  // Krylov solver and preconditioner first: the preconditioner decides the Jacobian's storage.
  const bool symmetric = opt.nonlinear == FLOW_PICARD && opt.kr_average != KR_UPWIND;
  PetscCall(KSPCreate(d.comm, &ksp_));
  PetscCall(KSPSetOptionsPrefix(ksp_, "flow_"));
  PetscCall(KSPSetType(ksp_, symmetric ? KSPCG : KSPGMRES));
  {
    PC pc;
    PetscCall(KSPGetPC(ksp_, &pc));
    // Measured (docs/NOTES_flow.md): Jacobi beats hypre BoomerAMG and GAMG here, because the
    // 122-point stencil makes AMG coarse levels dense and |dS|-limited steps keep C V/dt large.
    PetscCall(PCSetType(pc, PCJACOBI));
  }
  PetscCall(KSPSetTolerances(ksp_, 1e-8, PETSC_DEFAULT, PETSC_DEFAULT, 1000));
  PetscCall(KSPSetFromOptions(ksp_));
  { // the flow KSP reads its own options: record the ones it resolved
    PC        pc;
    KSPType   kt;
    PCType    pt;
    PetscReal rtol, atol, dtol;
    PetscInt  maxit;
    PetscCall(KSPGetPC(ksp_, &pc));
    PetscCall(KSPGetType(ksp_, &kt));
    PetscCall(PCGetType(pc, &pt));
    PetscCall(KSPGetTolerances(ksp_, &rtol, &atol, &dtol, &maxit));
    RecordOption("flow_", "ksp_type", kt), RecordOption("flow_", "pc_type", pt), RecordOption("flow_", "ksp_max_it", std::to_string((long long)maxit));
    RecordOption("flow_", "ksp_rtol", OptionText(rtol)), RecordOption("flow_", "ksp_atol", OptionText(atol)), RecordOption("flow_", "ksp_divtol", OptionText(dtol));
    // With the reproducible product and a preconditioner that reads only the matrix diagonal the
    // Jacobian needs no AIJ matrix (CreateBondMatrix).
    PetscBool diagonal;
    PetscCall(PreconditionerReadsDiagonal(&diagonal));
    bond_matrix_ = opt.reproducible && opt.scheme == FLOW_IMPLICIT && !opt.aij && diagonal; // the same options on every rank
  }

  // Flow bonds per row with a_ij = kappa g beta V_j V_i / |xi|; the Gershgorin row sum of C^-1 A.
  // Exact sizes first: no vector grows past its need.
  size_t nfb = 0;
  for (PetscInt r = 0; r < n_; ++r)
    for (int32_t b = d.bond_start[paste_[r]]; b < d.bond_start[paste_[r] + 1]; ++b) nfb += d.FlowFromPaste(d.Partner(paste_[r], b));
  row_start_.assign(n_ + 1, 0);
  fb_slot_.clear(), fb_eff_.clear(), fb_coef_.clear();
  if (!bond_matrix_) fb_slot_.reserve(nfb);
  fb_eff_.reserve(nfb);
  double max_row = 0;
  for (PetscInt r = 0; r < n_; ++r) {
    const int32_t l   = paste_[r];
    double        sum = 0;
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
      const int32_t q = d.Partner(l, b);
      if (!d.FlowFromPaste(q)) continue;
      const StencilEntry &e = d.stencil.entries[d.StencilOf(l, b)];
      const double        a   = kappa * (double)d.FlowCorrection(l, b) * e.beta * V * V / e.length;
      PetscInt            col = -1;
      if (d.phase[q] == PHASE_PASTE) {
        col = flow_of[q];
        PetscCheck(col >= 0, PETSC_COMM_SELF, PETSC_ERR_PLIB, "paste partner without a flow index");
      } else PetscCheck(d.phase[q] == PHASE_SHELL, PETSC_COMM_SELF, PETSC_ERR_PLIB, "flow bond to an aggregate point");
      // -flow_boundary surface*: P_env at the surface crossing, fraction theta of the bond (flow_boundary.h).
      const double theta = col < 0 && opt.boundary != FLOW_BOUNDARY_SHELL ? std::max(kSurfaceThetaMin, SurfaceCrossingFraction(d.geom.specimen, &d.x[3 * l], &d.x[3 * q])) : 1.0;
      if (!bond_matrix_) fb_slot_.push_back(col < 0 ? kShellSlot : 0); // the matrix slot comes with the pattern
      fb_eff_.push_back(a / theta);
      sum += a;
    }
    row_start_[r + 1] = (int32_t)fb_eff_.size();
    max_row           = std::max(max_row, sum);
  }
  PetscCall(MemoryPhase(d.comm, "flow bonds"));
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &max_row, 1, MPI_DOUBLE, MPI_MAX, d.comm));

  // Forward Euler on C dP/dt = -A P + b is stable for dt <= 2/lambda_max(C^-1 A); Gershgorin with
  // k_r <= 1 and the smallest storage gives lambda_max <= 2 max_i sum_j a_ij / (C_min V).
  double C_min = C_lin_;
  if (!opt.linear) {
    C_min = Storage(opt.retention, sp_, 0.0);
    for (int s = 1; s <= 2000; ++s) C_min = std::min(C_min, Storage(opt.retention, sp_, P_env_ * s / 2000.0));
  }
  dt_stable_ = max_row > 0 ? C_min * V / max_row : INFINITY;
  if (opt.scheme == FLOW_EXPLICIT)
    PetscCheck(opt.dt_explicit <= dt_stable_, d.comm, PETSC_ERR_USER_INPUT,
               "-flow_dt_explicit %g s exceeds the forward-Euler stability limit %g s (Gershgorin bound with the minimum storage %g 1/MPa at dx %g mm); use a smaller step or -flow_scheme implicit",
               opt.dt_explicit, dt_stable_, C_min, d.dx);

  // Matrix and vectors: the bond-order Jacobian has no AIJ matrix, whose vectors it makes itself.
  PetscCall(CreateMatrix());
  PetscCall(MemoryPhase(d.comm, "flow matrix"));
  if (bond_matrix_) {
    PetscCall(VecCreateMPI(d.comm, n_, N_, &x_));
    PetscCall(VecDuplicate(x_, &r_));
  } else PetscCall(MatCreateVecs(J_, &x_, &r_));
  if (opt.reproducible && opt.scheme == FLOW_IMPLICIT) PetscCall(SetupReproducible());
  if (symmetric) PetscCall(MatSetOption(Pmat(), MAT_SPD, PETSC_TRUE));

  // Saturated initial state.
  P_.assign(nloc, 0.0);
  for (PetscInt l = 0; l < nloc; ++l)
    if (d.phase[l] == PHASE_SHELL) P_[l] = P_env_;
  P_prev_ = P_try_ = P_;
  kr_.assign(nloc, kr_env_), dkr_.assign(nloc, 0), Sl_.assign(nloc, S_env_), dSl_.assign(nloc, 0), Cl_.assign(nloc, C_lin_);
  W_old_.assign(n_, WaterOf(0.0));
  W_try_ = W_old_;
  theta_dot_.assign(n_, 0.0);
  S_.assign(d.n_owned, 0.0);
  for (PetscInt l = 0; l < d.n_owned; ++l) S_[l] = d.phase[l] == PHASE_PASTE ? 1.0 : (d.phase[l] == PHASE_SHELL ? S_env_ : 0.0);
  double pv[2] = {0, 0};
  for (PetscInt r = 0; r < n_; ++r) Add(pv, phi_ * V);
  PetscCall(ReduceCompensated(d.comm, pv, 1, &pore_volume_));
  t_ = 0, loss_ = 0, dt_next_ = opt.dt_initial, dt_prev_ = 0, have_prev_ = false;
  last_ = FlowStepStats(), totals_ = FlowTotals();
  PetscCall(MemoryPhase(d.comm, "flow set-up"));
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::PreconditionerReadsDiagonal(PetscBool *diagonal) const
{
  PC        pc;
  PetscBool jacobi, none;
  PetscFunctionBeginUser;
  PetscCall(KSPGetPC(ksp_, &pc));
  PetscCall(PetscObjectTypeCompare((PetscObject)pc, PCJACOBI, &jacobi));
  PetscCall(PetscObjectTypeCompare((PetscObject)pc, PCNONE, &none));
  if (jacobi) {
    PCJacobiType type;
    PetscCall(PCJacobiGetType(pc, &type));
    jacobi = type == PC_JACOBI_DIAGONAL ? PETSC_TRUE : PETSC_FALSE;
  }
  *diagonal = jacobi || none ? PETSC_TRUE : PETSC_FALSE;
  PetscFunctionReturn(0);
}

double Flow::WaterOf(double P) const
{
  if (opt_.linear) return C_lin_ * P;
  if (P >= 0) return Storage(opt_.retention, sp_, 0.0) * P;
  // W - phi = phi (S - 1) - (alpha - phi)/K_s I_2 - phi/K_f I_1, S - 1 = expm1(-m log1p(x)).
  double I1, I2;
  wc_.Integrals(-P, &I1, &I2);
  const double x = VanGenuchtenX(opt_.retention, -P);
  return sp_.phi * std::expm1(-opt_.retention.m * std::log1p(x)) - (sp_.alpha - sp_.phi) / sp_.Ks * I2 - sp_.phi / sp_.Kf * I1;
}

PetscErrorCode Flow::UpdateGhosts(std::vector<double> &P)
{
  const PetscInt no = d_->n_owned, ng = d_->n_ghost;
  PetscFunctionBeginUser;
  if (d_->size == 1) PetscFunctionReturn(0);
  PetscScalar *a;
  PetscCall(VecGetArray(Pg_, &a));
  for (PetscInt r = 0; r < n_; ++r) a[paste_[r]] = P[paste_[r]];
  PetscCall(VecRestoreArray(Pg_, &a));
  PetscCall(VecGhostUpdateBegin(Pg_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(Pg_, INSERT_VALUES, SCATTER_FORWARD));
  Vec                lv;
  const PetscScalar *b;
  PetscCall(VecGhostGetLocalForm(Pg_, &lv));
  PetscCall(VecGetArrayRead(lv, &b));
  for (PetscInt g = no; g < no + ng; ++g)
    if (d_->phase[g] == PHASE_PASTE) P[g] = PetscRealPart(b[g]);
  PetscCall(VecRestoreArrayRead(lv, &b));
  PetscCall(VecGhostRestoreLocalForm(Pg_, &lv));
  PetscFunctionReturn(0);
}

void Flow::EvaluateStates(const std::vector<double> &P)
{
  const PetscInt nloc = d_->n_owned + d_->n_ghost;
  if (opt_.linear) return; // k_r = 1, S = 1, C = C_lin set once
  const double cap = opt_.nonlinear == FLOW_NEWTON ? opt_.kr_slope_cap : 0.0;
  for (PetscInt l = 0; l < nloc; ++l) {
    if (d_->phase[l] != PHASE_PASTE) continue;
    const FlowPointState st = EvaluateFlowPoint(opt_.retention, sp_, P[l], cap);
    kr_[l] = st.kr, dkr_[l] = st.dkr_dP, Sl_[l] = st.S, dSl_[l] = st.dS, Cl_[l] = st.C;
  }
}

PetscErrorCode Flow::Residual(const std::vector<double> &P, double dt, double *norm1, double *floor, double *q_dt)
{
  const double   V  = d_->volume;
  PetscScalar   *ra;
  double         n1[2] = {0, 0}, fl[2] = {0, 0}; // double-double (ddsum.h): the same bits on any rank count
  PetscFunctionBeginUser;
  std::fill(acc_, acc_ + 8, 0.0);
  PetscCall(VecGetArray(r_, &ra));
  for (PetscInt r = 0; r < n_; ++r) {
    const int32_t l  = paste_[r];
    const double  Pi = P[l], kri = kr_[l];
    const double  Wi  = WaterOf(Pi);
    W_try_[r]         = Wi;
    const double dW   = (Wi - W_old_[r]) * V;
    double       flux = 0, q = 0, fabs_sum = 0, kK = -1; // kK: Kirchhoff k_r of the shell bonds, once per row
    // Flow bonds: the Domain's bonds of the row whose partner is not aggregate, in order.
    const Domain::BondRow row = d_->Row(l);
    for (int32_t e = 0, k = row_start_[r]; e < row.n; ++e) {
      const int32_t j = row.Partner(e);
      if (!d_->FlowFromPaste(j)) continue;
      const int32_t b = k++;
      const bool    sh = d_->phase[j] == PHASE_SHELL;
      const double  Pj = P[j];
      const double  kb = sh && surface_kirchhoff_ ? (kK < 0 ? (kK = SurfaceMean(Pi, kri)) : kK) : BondRelativePermeability(opt_.kr_average, kri, sh ? kr_env_ : kr_[j], Pi, Pj);
      const double  f  = fb_eff_[b] * kb * (Pj - Pi);
      flux += f;
      fabs_sum += std::fabs(f);
      if (sh) q += f;
    }
    const double cpl = alpha_ * Sl_[l] * theta_dot_[r] * V;
    double       Ri  = dW / dt - flux + cpl;
    // Rounding floor of dt R_i: the W difference and the bond sum.
    Add(fl, kEps * ((std::fabs(Wi) + std::fabs(W_old_[r])) * V + dt * (fabs_sum + std::fabs(cpl))));
    if (stab_ref_) { // fixed-stress term; kept apart so the split-free path rounds as before
      const double stab = stab_beta_ * Sl_[l] * Sl_[l] * V * (Pi - (*stab_ref_)[r]) / dt;
      Ri += stab;
      Add(fl, kEps * dt * std::fabs(stab));
      Add(acc_ + 6, stab * dt);
    }
    ra[r] = Ri;
    Add(n1, std::fabs(Ri));
    Add(acc_, dW);
    Add(acc_ + 2, cpl * dt);
    Add(acc_ + 4, q * dt);
  }
  PetscCall(VecRestoreArray(r_, &ra));
  const double loc[6] = {n1[0], n1[1], fl[0], fl[1], acc_[4], acc_[5]};
  double       glob[3];
  PetscCall(ReduceCompensated(d_->comm, loc, 3, glob));
  *norm1 = glob[0], *floor = 8 * glob[1], *q_dt = glob[2];
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::AssembleJacobian(const std::vector<double> &P, double dt)
{
  const double   V      = d_->volume;
  const bool     newton = opt_.nonlinear == FLOW_NEWTON;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.flow_assemble, 0, 0, 0, 0));
  const PetscInt no = d_->n_owned;
  PetscScalar   *aa = nullptr, *ba = nullptr;
  if (!bond_matrix_) PetscCall(GetMatrixArrays(&aa, &ba));
  for (PetscInt r = 0; r < n_; ++r) {
    const int32_t l  = paste_[r];
    const double  Pi = P[l], kri = kr_[l];
    PetscScalar  *ar = aa ? aa + a_start_[r] : nullptr, *br = ba ? ba + b_start_[r] : nullptr;
    int32_t       m  = bond_matrix_ ? mrow_start_[r] : 0; // the row's next matrix bond (bond-order Jacobian)
    double        diag = Cl_[l] * V / dt + (newton ? alpha_ * dSl_[l] * theta_dot_[r] * V : 0.0), kK = -1;
    // Flow bonds: the Domain's bonds of the row whose partner is not aggregate, in order.
    const Domain::BondRow row = d_->Row(l);
    for (int32_t e = 0, k = row_start_[r]; e < row.n; ++e) {
      const int32_t j = row.Partner(e);
      if (!d_->FlowFromPaste(j)) continue;
      const int32_t b = k++;
      const bool    sh = d_->phase[j] == PHASE_SHELL;
      const double  Pj = P[j], krj = sh ? kr_env_ : kr_[j];
      const double  a = fb_eff_[b];
      if (sh && surface_kirchhoff_) { // a [phi(P_i) - phi(P_env)]: derivative a k_r(P_i) exactly
        diag += a * (newton ? kri : (kK < 0 ? (kK = SurfaceMean(Pi, kri)) : kK));
        continue;
      }
      const double kb  = BondRelativePermeability(opt_.kr_average, kri, krj, Pi, Pj);
      double       off = -a * kb;
      diag += a * kb;
      if (newton) {
        double wi, wj;
        BondRelativePermeabilityWeights(opt_.kr_average, kri, krj, Pi, Pj, &wi, &wj);
        diag -= a * wi * dkr_[l] * (Pj - Pi);
        if (!sh) off -= a * wj * dkr_[j] * (Pj - Pi);
      }
      if (sh) continue;
      if (bond_matrix_) mv_[m++] = off;
      else (j < no ? ar : br)[fb_slot_[b]] = off;
    }
    // Fixed-stress term beta S^2 V (P - P_ref)/dt; added last so the split-free path rounds as before.
    if (stab_ref_) {
      const double dstab = stab_beta_ * V / dt * Sl_[l] * (Sl_[l] + (newton ? 2 * dSl_[l] * (Pi - (*stab_ref_)[r]) : 0.0));
      diag += dstab;
    }
    diag_[r] = diag;
    if (ar) ar[diag_slot_[r]] = diag;
  }
  // The operator changed: the bond-order Jacobian says so itself (the AIJ's release does it).
  if (bond_matrix_) PetscCall(MarkBondMatrixChanged());
  else PetscCall(RestoreMatrixArrays(&aa, &ba));
  PetscCall(PetscLogEventEnd(g_log.flow_assemble, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::TryImplicit(double dt, PetscBool *ok, PetscInt *nits, PetscInt *lits)
{
  PetscFunctionBeginUser;
  *ok = PETSC_FALSE, *nits = 0, *lits = 0;
  P_try_ = P_;
  if (opt_.extrapolate && have_prev_) {
    const double w = dt / dt_prev_;
    for (PetscInt r = 0; r < n_; ++r) {
      const int32_t l = paste_[r];
      P_try_[l] += w * (P_[l] - P_prev_[l]);
    }
    PetscCall(UpdateGhosts(P_try_));
  }
  for (PetscInt it = 0;; ++it) {
    double norm1, floor, q_dt;
    EvaluateStates(P_try_);
    PetscCall(Residual(P_try_, dt, &norm1, &floor, &q_dt));
    if (!std::isfinite(norm1)) break;
    const double tol = std::max(opt_.atol * std::max(std::fabs(q_dt), ScaleFloor()), floor);
    if (dt * norm1 <= tol) {
      *ok = PETSC_TRUE;
      break;
    }
    if (it >= opt_.max_it) break;
    *nits = it + 1;
    PetscCall(AssembleJacobian(P_try_, dt));
    PetscCall(PetscLogEventBegin(g_log.flow_solve, 0, 0, 0, 0));
    // The preconditioner of a nearby matrix is still SPD and good: rebuild only when dt moved by
    // more than 2x or after pc_lag steps (the PC setup of AMG on 122-point stencils is costly).
    const bool rebuild = pc_dt_ <= 0 || dt > 2 * pc_dt_ || dt < 0.5 * pc_dt_ || (it == 0 && pc_age_ >= opt_.pc_lag);
    if (rebuild) {
      pc_dt_ = dt, pc_age_ = 0;
      pc_diag_ = diag_; // for a checkpoint
    }
    PetscCall(KSPSetReusePreconditioner(ksp_, rebuild ? PETSC_FALSE : PETSC_TRUE));
    PetscCall(KSPSetOperators(ksp_, Amat(), Pmat()));
    PetscCall(KSPSolve(ksp_, r_, x_));
    if (totals_.steps == 0 && it == 0) PetscCall(MemoryPhase(d_->comm, "first flow solve"));
    PetscCall(PetscLogEventEnd(g_log.flow_solve, 0, 0, 0, 0));
    KSPConvergedReason reason;
    PetscInt           its;
    PetscCall(KSPGetConvergedReason(ksp_, &reason));
    PetscCall(KSPGetIterationNumber(ksp_, &its));
    *lits += its;
    if (reason < 0) break;
    const PetscScalar *xa;
    PetscCall(VecGetArrayRead(x_, &xa));
    for (PetscInt r = 0; r < n_; ++r) P_try_[paste_[r]] -= PetscRealPart(xa[r]);
    PetscCall(VecRestoreArrayRead(x_, &xa));
    PetscCall(UpdateGhosts(P_try_));
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::TryExplicit(double dt, PetscInt *nits)
{
  const double   V     = d_->volume;
  PetscInt       maxit = 0;
  PetscFunctionBeginUser;
  std::fill(acc_, acc_ + 8, 0.0);
  EvaluateStates(P_);
  P_try_ = P_;
  for (PetscInt r = 0; r < n_; ++r) {
    const int32_t l  = paste_[r];
    const double  Pi = P_[l], kri = kr_[l];
    double        flux = 0, q = 0, kK = -1;
    // Flow bonds: the Domain's bonds of the row whose partner is not aggregate, in order.
    const Domain::BondRow row = d_->Row(l);
    for (int32_t e = 0, k = row_start_[r]; e < row.n; ++e) {
      const int32_t j = row.Partner(e);
      if (!d_->FlowFromPaste(j)) continue;
      const int32_t b = k++;
      const bool    sh = d_->phase[j] == PHASE_SHELL;
      const double  Pj = P_[j];
      const double  kb = sh && surface_kirchhoff_ ? (kK < 0 ? (kK = SurfaceMean(Pi, kri)) : kK) : BondRelativePermeability(opt_.kr_average, kri, sh ? kr_env_ : kr_[j], Pi, Pj);
      const double  f  = fb_eff_[b] * kb * (Pj - Pi);
      flux += f;
      if (sh) q += f;
    }
    const double cpl   = alpha_ * Sl_[l] * theta_dot_[r] * V;
    const double W_new = W_old_[r] + dt * (flux - cpl) / V;
    // Invert W(P) = W_new by Newton from the pressure-form step (W is increasing, C > 0).
    double P = Pi + (W_new - W_old_[r]) / Cl_[l], W = 0;
    if (opt_.linear) P = Pi + (W_new - W_old_[r]) / C_lin_, W = WaterOf(P);
    else {
      // Stop on the W residual itself: it is the closure error of this point.
      const double tol = 4 * kEps * (std::fabs(W_new) + std::fabs(W_old_[r]));
      PetscInt     k   = 0;
      for (; k < 50; ++k) {
        W              = WaterOf(P);
        const double f = W - W_new;
        if (std::fabs(f) <= tol) break;
        P -= f / wc_.Derivative(P);
      }
      PetscCheck(k < 50, PETSC_COMM_SELF, PETSC_ERR_CONV_FAILED, "W(P) inversion did not converge at flow row %" PetscInt_FMT, r);
      maxit = std::max(maxit, k + 1);
    }
    P_try_[l] = P;
    W_try_[r] = W;
    Add(acc_, (W - W_old_[r]) * V);
    Add(acc_ + 2, cpl * dt);
    Add(acc_ + 4, q * dt);
  }
  PetscCall(UpdateGhosts(P_try_));
  EvaluateStates(P_try_); // S at the new state for the step-change statistic
  PetscCallMPI(MPI_Allreduce(&maxit, nits, 1, MPIU_INT, MPI_MAX, d_->comm));
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::StepChange(double *dS) const
{
  double m = 0;
  PetscFunctionBeginUser;
  for (PetscInt r = 0; r < n_; ++r) {
    const int32_t l = paste_[r];
    m               = std::max(m, opt_.linear ? std::fabs(P_try_[l] - P_[l]) / std::fabs(P_env_) : std::fabs(Sl_[l] - S_[l]));
  }
  PetscCallMPI(MPI_Allreduce(&m, dS, 1, MPI_DOUBLE, MPI_MAX, d_->comm));
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::Accept(double t_new, double dt, PetscInt nits, PetscInt lits, PetscInt rejected)
{
  double sums[4];
  PetscFunctionBeginUser;
  PetscCall(ReduceCompensated(d_->comm, acc_, 4, sums));
  // The closure checks the solver: it includes the fixed-stress term (zero off the split), whose
  // own contribution to the water balance is reported as split_imbalance.
  double c[2] = {0, 0};
  Add(c, sums[0]), Add(c, sums[1]), Add(c, -sums[2]), Add(c, sums[3]);
  FlowStepStats &s = last_;
  s.t = t_new, s.dt = dt, s.nonlinear_its = nits, s.linear_its = lits, s.rejected = rejected;
  PetscCall(StepChange(&s.dS));
  s.q_shell_dt      = sums[2];
  s.closure         = c[0] + c[1];
  s.closure_rel     = std::fabs(s.closure) / std::max(std::fabs(sums[2]), ScaleFloor());
  s.split_imbalance = sums[3];
  totals_.steps++;
  totals_.rejected += rejected;
  totals_.nonlinear_its += nits;
  totals_.linear_its += lits;
  totals_.max_closure_rel = std::max(totals_.max_closure_rel, s.closure_rel);
  loss_ -= sums[2];
  P_prev_.swap(P_);
  P_.swap(P_try_);
  have_prev_ = true;
  dt_prev_   = dt;
  ++pc_age_;
  W_old_ = W_try_;
  for (PetscInt r = 0; r < n_; ++r) S_[paste_[r]] = Sl_[paste_[r]];
  t_ = t_new;
  if (rec_) {
    rec_->t.push_back(t_);
    rec_->P.emplace_back(n_);
    rec_->q_shell_dt += s.q_shell_dt;
    rec_->imbalance += s.split_imbalance;
    for (PetscInt r = 0; r < n_; ++r) rec_->P.back()[r] = P_[paste_[r]];
  }
  if (opt_.monitor)
    PetscCall(PetscPrintf(d_->comm,
                          "flow step %4" PetscInt_FMT " t %.6e s dt %.4e s  its %" PetscInt_FMT "/%" PetscInt_FMT " rejected %" PetscInt_FMT "  max|dS| %.3e  dtQ %.6e mm^3  closure %.3e (rel %.2e)\n",
                          totals_.steps, t_, dt, nits, lits, rejected, s.dS, s.q_shell_dt, s.closure, s.closure_rel));
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::Advance(double t_target)
{
  PetscFunctionBeginUser;
  PetscCheck(d_, PETSC_COMM_SELF, PETSC_ERR_ARG_WRONGSTATE, "Flow::Advance before Setup");
  MPI_Comm comm = d_->comm;
  PetscCheck(t_target >= t_, comm, PETSC_ERR_ARG_OUTOFRANGE, "Flow::Advance to %g s, before the current time %g s", t_target, t_);
  while (t_ < t_target) {
    const double remaining = t_target - t_;
    PetscCall(PetscLogEventBegin(g_log.flow_step, 0, 0, 0, 0));
    if (opt_.scheme == FLOW_EXPLICIT) {
      // Within 1e-9 dt of the target (rounding of the accumulated time) the last step takes the rest.
      const bool   last = remaining <= opt_.dt_explicit * (1 + 1e-9);
      const double dt   = last ? remaining : opt_.dt_explicit;
      PetscInt     nits;
      PetscCall(TryExplicit(dt, &nits));
      PetscCall(Accept(last ? t_target : t_ + dt, dt, nits, 0, 0));
      PetscCall(PetscLogEventEnd(g_log.flow_step, 0, 0, 0, 0));
      continue;
    }
    double   planned  = std::min(dt_next_, opt_.dt_max);
    PetscInt rejected = 0;
    for (;;) {
      bool   last = planned >= remaining * (1 - 1e-12);
      double dt   = last ? remaining : planned;
      if (!last && planned > 0.5 * remaining) dt = 0.5 * remaining; // no sliver before an output time
      PetscBool ok;
      PetscInt  nits, lits;
      PetscCall(TryImplicit(dt, &ok, &nits, &lits));
      double dS = 0;
      if (ok) PetscCall(StepChange(&dS));
      if (ok && dS <= opt_.dS_max) {
        PetscCall(Accept(last ? t_target : t_ + dt, dt, nits, lits, rejected));
        // Next step aims at 0.8 dS_max (|dS| ~ dt), growing at most 2x; a step cut short to hit
        // t_target does not shrink the plan it was cut from.
        const double aim = dS > 0 ? dt * 0.8 * opt_.dS_max / dS : INFINITY;
        const double nxt = dt < planned ? std::min(aim, std::max(planned, 2 * dt)) : std::min(aim, 2 * dt);
        dt_next_         = std::clamp(nxt, opt_.dt_min, opt_.dt_max);
        break;
      }
      ++rejected;
      const double shrink = ok ? std::max(0.1, 0.8 * opt_.dS_max / dS) : 0.25;
      planned             = dt * shrink;
      if (opt_.monitor)
        PetscCall(PetscPrintf(comm, "flow step rejected at t %.6e s, dt %.4e s: %s; retry with %.4e s\n", t_, dt, ok ? "max|dS| above -flow_dS_max" : "nonlinear solve failed", planned));
      PetscCheck(planned >= opt_.dt_min, comm, PETSC_ERR_CONV_FAILED, "flow step at t = %g s failed down to dt = %g s (%s), below -flow_dt_min %g s", t_, dt,
                 ok ? "max|dS| above -flow_dS_max" : "nonlinear solve did not converge in -flow_max_it iterations", opt_.dt_min);
    }
    PetscCall(PetscLogEventEnd(g_log.flow_step, 0, 0, 0, 0));
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Flow::Replay(const FlowHistory &start, const FlowPass &ref, double beta, FlowPass *out)
{
  PetscFunctionBeginUser;
  PetscCheck(d_, PETSC_COMM_SELF, PETSC_ERR_ARG_WRONGSTATE, "Flow::Replay before Setup");
  MPI_Comm comm = d_->comm;
  PetscCheck(opt_.scheme == FLOW_IMPLICIT, comm, PETSC_ERR_ARG_WRONGSTATE, "the fixed-stress split needs -flow_scheme implicit");
  PetscCheck(ref.t.size() == ref.P.size(), comm, PETSC_ERR_ARG_SIZ, "Flow::Replay: a pass with %zu times and %zu fields", ref.t.size(), ref.P.size());
  const double dt_plan = dt_next_;
  FlowPass    *rec     = rec_;
  PetscCall(SetHistory(start));
  *out       = FlowPass();
  rec_       = out;
  stab_beta_ = beta;
  for (size_t k = 0; k < ref.t.size(); ++k) {
    const double dt = ref.t[k] - t_;
    PetscCheck(dt > 0 && (PetscInt)ref.P[k].size() == n_, comm, PETSC_ERR_ARG_WRONG, "Flow::Replay: step %zu of the reference pass does not follow t = %g s", k, t_);
    stab_ref_ = &ref.P[k];
    PetscBool ok;
    PetscInt  nits, lits;
    PetscCall(PetscLogEventBegin(g_log.flow_step, 0, 0, 0, 0));
    PetscCall(TryImplicit(dt, &ok, &nits, &lits));
    if (ok) PetscCall(Accept(ref.t[k], dt, nits, lits, 0));
    PetscCall(PetscLogEventEnd(g_log.flow_step, 0, 0, 0, 0));
    stab_ref_ = nullptr;
    PetscCheck(ok, comm, PETSC_ERR_CONV_FAILED, "fixed-stress iteration: the flow step of %g s at t = %g s did not converge in -flow_max_it %" PetscInt_FMT " iterations", dt, t_, opt_.max_it);
  }
  rec_     = rec;
  dt_next_ = dt_plan;
  PetscFunctionReturn(0);
}

} // namespace pdshrink
