#pragma once
/// Unsaturated moisture flow in peridynamic form (paper Eqs 6-11, docs/model.md §4), options
/// prefix -flow_ (the KSP uses the same prefix: -flow_ksp_type, -flow_pc_type).
///
/// Unknown: liquid pressure P [MPa] at PASTE points only (aggregates are impermeable, SHELL points
/// hold the Kelvin pressure P_env of the environment). Per paste point i, backward Euler in the
/// mixed (water-content) form, Celia et al. 1990:
///
///   R_i = [W(P_i^{n+1}) - W(P_i^n)] V_i/dt - sum_j a_ij kbar_ij (P_j - P_i) + alpha S_i thetadot_i V_i = 0,
///   a_ij = kappa g^f_ij beta_ij V_j V_i / |xi_ij|   [mm^3/(MPa s)],  kappa = 6k/(pi mu delta^4) calibrated,
///
/// with W(P) the water content (dW/dP = C, kernels_flow.h). Water-volume closure per step:
///   sum_i [W_i^{n+1} - W_i^n] V_i + sum_i alpha S_i dtheta_i V_i - dt Q_shell = dt sum_i R_i,
/// so the nonlinear loop stops on the absolute residual dt ||R||_1 <= atol max(|dt Q_shell|, 1e-12 sum phi V).
/// Explicit forward Euler (the paper's 0.1 s) is kept in the same mixed form, so it closes too.
///
/// Crack flow (-flow_crack_flow cubic): a per-bond factor f_ij multiplies a_ij, f = 1 + w_ij^3/(12 dx k)
/// on broken bonds (CubicLawFactors), set from the mechanics after each equilibrium.
/// Fixed-stress split (Replay): the residual gets the extra term beta S_i^2 V_i (P_i - P_i^ref)/dt,
/// beta = alpha^2/K [1/MPa], with P^ref the previous iterate's pressure at the end of the same step.
#include <petscksp.h>

#include <vector>

#include "pdshrink/domain.h"
#include "pdshrink/flow_boundary.h"
#include "pdshrink/kernels_flow.h"
#include "pdshrink/materials.h"

namespace pdshrink {

enum FlowScheme { FLOW_IMPLICIT, FLOW_EXPLICIT };
extern const char *const FlowSchemes[];
enum FlowNonlinear { FLOW_PICARD, FLOW_NEWTON };
extern const char *const FlowNonlinears[];
enum CrackFlow { CRACK_FLOW_NONE, CRACK_FLOW_CUBIC };
extern const char *const CrackFlows[];

/// Flow parameters (options prefix -flow_). Units: s, MPa, K.
struct FlowOptions {
  double          rh           = 0.5;    // ambient relative humidity [-], (0, 1]
  double          temperature  = 293.15; // [K]
  FlowScheme      scheme       = FLOW_IMPLICIT;
  FlowNonlinear   nonlinear    = FLOW_NEWTON; // Newton (capped k_r slope) or modified Picard (symmetric)
  double          kr_slope_cap = 1.0;         // Newton: cap of |dk_r/dP| [1/MPa]
  double          dt_explicit  = 0.1;         // forward Euler step [s], <= stability limit
  double          dS_max       = 0.02;        // max |Delta S| per implicit step [-]
  double          dt_min       = 1e-6;        // [s]
  double          dt_max       = 600;         // [s]
  double          dt_initial   = 0.01;        // [s]
  KrAverage       kr_average   = KR_ARITHMETIC;
  FlowBoundary    boundary     = FLOW_BOUNDARY_SHELL; // drying-boundary treatment (flow_boundary.h)
  PetscBool       linear       = PETSC_FALSE;         // k_r = 1, S = 1, constant storage (verification)
  double          storage      = 0;                   // linear storage [1/MPa]; 0 = C(P = 0)
  CrackFlow       crack_flow   = CRACK_FLOW_NONE;
  double          atol         = 1e-10;      // closure tolerance relative to max(|dt Q_shell|, 1e-12 sum phi V) [-]
  PetscInt        max_it       = 25;         // nonlinear iterations per step
  PetscBool       extrapolate  = PETSC_TRUE; // initial guess by linear extrapolation in time
  PetscInt        pc_lag       = 20;         // -flow_lag_preconditioner: rebuild the PC every pc_lag steps, or when dt moved > 2x
  PetscBool       monitor      = PETSC_FALSE;
  PetscBool       reproducible = PETSC_TRUE; // the Krylov solve in partition-independent bits (flow_reproducible.cpp)
  PetscBool       aij          = PETSC_FALSE; // keep the AIJ Jacobian even when the preconditioner reads only its diagonal
  RetentionParams retention; // van Genuchten eps [1/MPa], n, m
};

/// Read -flow_* options (one block) and check their ranges. Collective.
PetscErrorCode FlowProcessOptions(MPI_Comm comm, FlowOptions *opt);

/// Statistics of one accepted step.
struct FlowStepStats {
  double   t = 0, dt = 0;       // time at the end of the step, step [s]
  PetscInt nonlinear_its   = 0; // Picard/Newton iterations (explicit: max local W-inversion iterations)
  PetscInt linear_its      = 0; // KSP iterations summed over the step
  PetscInt rejected        = 0; // rejected attempts before this step
  double   dS              = 0; // max |Delta S| (linear mode: |Delta P|/|P_env|) [-]
  double   q_shell_dt      = 0; // dt Q_shell: water volume entering from the shell [mm^3] (< 0 drying)
  double   closure         = 0; // water-volume closure error [mm^3]
  double   closure_rel     = 0; // closure / max(|dt Q_shell|, 1e-12 sum phi V) [-]
  double   split_imbalance = 0; // dt sum of the fixed-stress term [mm^3]: the water balance misses this (0 off the split)
};

/// Totals over the run.
struct FlowTotals {
  PetscInt steps = 0, rejected = 0, nonlinear_its = 0, linear_its = 0;
  double   max_closure_rel = 0;
};

/// One pass of the flow over a coupling interval (fixed-stress split): per accepted step, its end
/// time [s] and the pressure [MPa] per flow row (owned paste points in the flow numbering).
struct FlowPass {
  std::vector<double>              t;
  std::vector<std::vector<double>> P;
  double                           q_shell_dt = 0, imbalance = 0; // sums over the steps of dt Q_shell and split_imbalance [mm^3]
};

/// Cubic-law conductance factors of the broken bonds (docs/model.md §4.7): per
/// Domain CSR bond, f = (k + w^3/(12 dx))/k with w = BondOpening (kernels_bond.h) =
/// max(0, |y_j - y_i| - (1 + s*_ij)|xi_ij|), y = x + u, s*_ij = h_i + h_j; f = 1 on intact bonds.
/// broken: a bit per CSR bond, set when the mechanical bond is broken. u: 3 per local point, h: the
/// half free stretch per local point, owned and ghosts up to date (Mechanics::LocalDisplacement,
/// LocalHalfFreeStretch). k [mm^2], lengths [mm]. Not collective.
void CubicLawFactors(const Domain &d, const BondBits &broken, const double *u, const double *h, double k, std::vector<double> *f);

/// The state a restart needs to continue a run bitwise: pressure, the extrapolation history, the
/// step controller and the preconditioner's schedule and data (pc_dt = 0: rebuilt at the next
/// step; pc_diag: the matrix diagonal of its last build, which is all a Jacobi preconditioner holds).
/// Per-point arrays hold n_owned Domain values (non-paste entries 0).
struct FlowHistory {
  double              t = 0, dt_next = 0, dt_prev = 0, loss = 0, pc_dt = 0;
  PetscInt            pc_age    = 0;
  bool                have_prev = false;
  std::vector<double> P, P_prev, pc_diag;
};

class Flow {
public:
  Flow() = default;
  ~Flow();
  Flow(const Flow &)            = delete;
  Flow &operator=(const Flow &) = delete;

  /// Number the paste points, precompute bond coefficients, create the matrix and KSP, set the
  /// saturated initial state P = 0. The Domain and Materials must outlive the Flow. Collective.
  PetscErrorCode Setup(const Domain &d, const Materials &mat, const FlowOptions &opt);

  /// Step until exactly t_target [s] (>= Time()). Collective.
  PetscErrorCode Advance(double t_target);

  /// Dilatation rate thetadot [1/s] per owned Domain point (n_owned values; non-paste entries are
  /// ignored). Stays in force until set again. Not collective.
  PetscErrorCode SetDilatationRate(const double *theta_dot_owned);

  /// Conductance factor per Domain CSR bond (Domain::NumBonds() values, e.g. CubicLawFactors), or
  /// nullptr for 1 everywhere: a_ij becomes f_ij a_ij in the residual and the Jacobian. Stays in
  /// force until set again. Implicit scheme only (the forward-Euler limit assumes f = 1). Not collective.
  PetscErrorCode SetBondPermeabilityFactor(const double *factor);

  /// Record every accepted step (end time and pressure) into rec, nullptr to stop. Not collective.
  void SetRecorder(FlowPass *rec) { rec_ = rec; }

  /// Fixed-stress pass (implicit scheme): restore start, then take exactly the steps of ref (one
  /// backward-Euler step to each ref.t[k], no step control) with beta S_i^2 V_i (P_i - ref.P[k]_i)/dt
  /// added to R_i, beta [1/MPa]; the steps are recorded into out. The step plan (dt_next) is left as
  /// it was at entry. Errors when a step does not converge. Collective.
  PetscErrorCode Replay(const FlowHistory &start, const FlowPass &ref, double beta, FlowPass *out);

  /// Water flux [mm^3/s] through the plane x_axis = position at the current pressure, from the side
  /// below to the side above, summed over the flow bonds crossing it (factors included). Collective.
  PetscErrorCode PlaneFlux(int axis, double position, double *q) const;

  /// Replace the state by P [MPa] per owned Domain point (paste entries used), e.g. to restart.
  /// Resets the step history. Collective.
  PetscErrorCode SetPressure(const double *P_owned);

  /// Copy out / restore the restart state. Set is collective (ghost update).
  PetscErrorCode GetHistory(FlowHistory *h) const;
  PetscErrorCode SetHistory(const FlowHistory &h);
  /// Restart: rebuild the preconditioner of h (pc_diag, pc_dt, pc_age) as the run that wrote h had
  /// it, so the next steps are bitwise those of that run. Exact for the default Jacobi (diagonal)
  /// and none; any other -flow_pc_type is rebuilt at the next step instead. Collective.
  PetscErrorCode RestorePreconditioner(const FlowHistory &h);
  /// Rebuild the preconditioner at the next step (done at every output time). Not collective.
  PetscErrorCode ResetPreconditioner()
  {
    pc_dt_ = 0;
    return 0;
  }

  /// Per owned Domain point (n_owned values): liquid pressure [MPa] (shell: P_env; aggregate: 0),
  /// saturation (aggregate: 0), capillary pressure p_c = -P. Not collective.
  const double *Pressure() const { return P_.data(); }
  const double *Saturation() const { return S_.data(); }
  double        CapillaryPressure(PetscInt l) const { return -P_[l]; }

  double Time() const { return t_; }
  double EnvironmentPressure() const { return P_env_; }
  /// Forward-Euler stability limit [s] (Gershgorin bound on C^-1 A with the minimum storage).
  double ExplicitStableDt() const { return dt_stable_; }
  /// Diffusivity k/(mu C) of the linear mode [mm^2/s] (0 unless -flow_linear).
  double LinearDiffusivity() const { return opt_.linear ? k_over_mu_ / C_lin_ : 0.0; }

  /// Water volume sum_i W_i V_i [mm^3] over paste points. Collective.
  PetscErrorCode WaterVolume(double *v) const;
  /// Water mass rho_w sum_i W_i V_i [t] (rho_w = 998.2 kg/m^3). Collective.
  PetscErrorCode WaterMass(double *m) const;
  /// Cumulative water volume lost through the shell since Setup, -sum dt Q_shell [mm^3]. Not collective.
  double WaterLoss() const { return loss_; }

  const FlowStepStats &LastStep() const { return last_; }
  const FlowTotals    &Totals() const { return totals_; }
  PetscInt             NumPasteGlobal() const { return N_; }

  /// y = J x with each row summed in the Domain's bond order (-flow_reproducible). Collective.
  PetscErrorCode FixedOrderMult(Vec x, Vec y);
  /// The Jacobian's diagonal of the last assembly into d (flow layout). Not collective.
  PetscErrorCode CopyDiagonal(Vec d) const;
  Vec            SolutionVec() const { return x_; }
  Vec            ResidualVec() const { return r_; }

private:
  PetscErrorCode UpdateGhosts(std::vector<double> &P);
  void           EvaluateStates(const std::vector<double> &P);
  PetscErrorCode Residual(const std::vector<double> &P, double dt, double *norm1, double *floor, double *q_dt);
  PetscErrorCode AssembleJacobian(const std::vector<double> &P, double dt);
  /// Matrix set-up: the AIJ pattern (preallocated exactly, filled with zeros) and the slots. Collective.
  PetscErrorCode CreateMatrix();
  /// The Jacobian in bond order without an AIJ matrix (bond_matrix_): per bond to a paste partner
  /// its value and its partner's place in the Krylov vector's owned part or its gathered ghosts.
  PetscErrorCode CreateBondMatrix();
  PetscErrorCode SetupReproducible();
  /// The bond-order Jacobian's values changed: raise the shell's state, so that a preconditioner
  /// set up again reads the new diagonal (the AIJ's array release does this for it). Not collective.
  PetscErrorCode MarkBondMatrixChanged();
  /// Whether the flow's preconditioner reads only the matrix diagonal (Jacobi of the diagonal, or
  /// none), so that its state is the diagonal alone. Not collective.
  PetscErrorCode PreconditionerReadsDiagonal(PetscBool *diagonal) const;
  /// The value arrays of the diagonal and off-diagonal AIJ blocks (off-diagonal null on one rank),
  /// and their release, which marks the matrix changed (collective on more than one rank).
  PetscErrorCode GetMatrixArrays(PetscScalar **a, PetscScalar **b);
  PetscErrorCode RestoreMatrixArrays(PetscScalar **a, PetscScalar **b);
  PetscErrorCode TryImplicit(double dt, PetscBool *ok, PetscInt *nits, PetscInt *lits);
  PetscErrorCode TryExplicit(double dt, PetscInt *nits);
  PetscErrorCode Accept(double t_new, double dt, PetscInt nits, PetscInt lits, PetscInt rejected);
  PetscErrorCode StepChange(double *dS) const;
  /// Water content relative to saturation, W(P) - W(0) [-] (dW/dP = C), computed so that its
  /// rounding error is relative to itself, not to phi: nearly saturated points then add no
  /// rounding to the closure of a small step.
  double WaterOf(double P) const;
  double ScaleFloor() const { return 1e-12 * pore_volume_; }
  /// Bond k_r of a shell bond of a paste point at P_i (k_r kr_i) in -flow_boundary surface: the
  /// Kirchhoff mean [phi(P_i) - phi(P_env)]/(P_i - P_env), so a kbar (P_env - P_i) = a [phi(P_env) - phi(P_i)].
  double SurfaceMean(double Pi, double kri) const
  {
    const double dq = -P_env_ - (-Pi);
    if (!(std::fabs(dq) > 1e-9 * std::fabs(P_env_))) return kri;
    return (kirchhoff_(-P_env_) - kirchhoff_(-Pi)) / dq;
  }

  const Domain      *d_ = nullptr;
  FlowOptions        opt_;
  StorageParams      sp_;
  WaterContent       wc_;
  double             alpha_ = 0, phi_ = 0, k_over_mu_ = 0, C_lin_ = 0, pore_volume_ = 0;
  double             P_env_ = 0, S_env_ = 1, kr_env_ = 1, dt_stable_ = 0;
  KirchhoffPotential kirchhoff_;
  bool               surface_kirchhoff_ = false; // shell bonds in the Kirchhoff form (-flow_boundary surface, nonlinear)

  // Storage (docs/NOTES_memory.md): per flow bond 10 bytes (conductance, matrix slot; the partner is the Domain's),
  // per matrix entry the AIJ's own 12 bytes; the Jacobian values are written in place. With the
  // bond-order Jacobian (bond_matrix_: -flow_reproducible with the Jacobi or no preconditioner,
  // which read only the diagonal) no AIJ matrix and no slot: per bond to a paste partner its value
  // and the position of its partner (12 bytes).
  static constexpr uint16_t kShellSlot = 0xFFFF;         // fb_slot_ of a shell bond (no matrix entry)
  bool                      bond_matrix_ = false;        // the Jacobian in bond order (mv_, mcol_), J_ null
  PetscInt                  n_ = 0, N_ = 0, fstart_ = 0; // owned paste points, global, first flow index
  std::vector<int32_t>      paste_;                      // Domain local index of flow row r
  std::vector<int32_t>      row_start_;                  // flow bonds per row (CSR): the Domain's BOND_FLOW bonds of the row's point, in order
  std::vector<uint16_t>     fb_slot_;                    // entry of the bond in its AIJ row (diagonal block for owned partners, else off-diagonal), kShellSlot for shell
  std::vector<double>       fb_eff_;                     // f_ij a_ij, the conductance used [mm^3/(MPa s)]
  std::vector<double>       fb_coef_;                    // a_ij [mm^3/(MPa s)]: kept only once a factor is set (until then fb_eff_ holds it)
  std::vector<int32_t>      a_start_, b_start_;          // per flow row (n_ + 1): first entry in the diagonal / off-diagonal AIJ block
  std::vector<uint16_t>     diag_slot_;                  // per flow row: the diagonal's entry in its diagonal-block row
  std::vector<double>       diag_;                       // per flow row: the matrix diagonal of the last assembly
  std::vector<int32_t>      mrow_start_;                 // bond_matrix_: per flow row (n_ + 1) its first matrix bond (a flow bond to a paste partner)
  std::vector<double>       mv_;                         // bond_matrix_: per matrix bond, in the row's bond order, its off-diagonal value
  std::vector<int32_t>      mcol_;                       // bond_matrix_: per matrix bond its partner's position in xx_
  std::vector<double>       xx_;                         // bond_matrix_: the Krylov vector's owned values, then its gathered ghosts
  std::vector<PetscInt>     xg_cols_;                    // bond_matrix_, set-up only: the ghosts' global flow indices

  // State per Domain local point (owned then ghosts): P, and k_r, dk_r/dP, S, dS/dP, C.
  std::vector<double>        P_, P_prev_, P_try_;
  std::vector<double>        kr_, dkr_, Sl_, dSl_, Cl_;
  std::vector<double>        S_;                                    // per owned point, accessor
  std::vector<double>        W_old_, theta_dot_;                    // per flow row: W(P^n) - W(0), thetadot [1/s]
  std::vector<double>        W_try_;                                // per flow row: W at the trial state
  double                     acc_[8]    = {0, 0, 0, 0, 0, 0, 0, 0}; // per-rank double-double sums (hi, lo; ddsum.h) of dW V, alpha S dtheta V, dt Q, dt x fixed-stress term
  const std::vector<double> *stab_ref_  = nullptr;                  // fixed-stress reference P per flow row, or null
  double                     stab_beta_ = 0;                        // fixed-stress coefficient alpha^2/K [1/MPa]
  FlowPass                  *rec_       = nullptr;
  double                     t_ = 0, dt_next_ = 0, dt_prev_ = 0, loss_ = 0;
  bool                       have_prev_ = false;
  double                     pc_dt_     = 0; // dt of the last preconditioner build
  PetscInt                   pc_age_    = 0; // steps since then
  std::vector<double>        pc_diag_;       // per flow row: the matrix diagonal of the last build

  Vec Pg_ = nullptr;              // ghosted Domain vector for the P exchange
  Vec x_ = nullptr, r_ = nullptr; // flow vectors: update, residual
  Mat J_   = nullptr;
  Mat Js_  = nullptr; // -flow_reproducible: the fixed-order product of J_ (flow_reproducible.cpp), the Krylov operator
  KSP ksp_ = nullptr;
  // -flow_reproducible (FixedOrderMult): per AIJ entry (diagonal block a, off-diagonal block b)
  // its place in the row's bond order, in one byte when the rank's rows have at most 256
  // entries, else two; a row's terms; the off-diagonal block's columns gathered from the Krylov
  // vector (more than one rank).
  template <class T> struct Places {
    std::vector<T> a, b;
  };
  Places<uint8_t>      place8_;
  Places<uint16_t>     place16_;
  std::vector<double>  row_terms_;
  Vec                  xg_         = nullptr;
  VecScatter           xg_scatter_ = nullptr;
  Mat                 Amat() const { return Js_ ? Js_ : J_; }
  Mat                 Pmat() const { return J_ ? J_ : Js_; }

  FlowStepStats last_;
  FlowTotals    totals_;
};

} // namespace pdshrink
