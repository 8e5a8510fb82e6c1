#pragma once
/// The coupled drying simulation (options prefix -time_): flow steps at their own adaptive step;
/// the mechanics is re-equilibrated (relax, break, re-relax) whenever the largest change of S P
/// since the last equilibrium exceeds -time_mech_dsp, and at every output time; the lagged
/// dilatation rate theta_dot = [theta(u^k; psi^k) - theta(u^{k-1}; psi^k)]/(t_k - t_{k-1}) enters
/// the following flow steps as -alpha S theta_dot (docs/model.md §5).
///
/// Fixed-stress split (-time_fixed_stress_its N > 0): every coupling interval ends with an
/// equilibrium, and the interval [t_eq, t] is iterated to convergence of the split: the first pass
/// is the lagged scheme above (its steps and fields are recorded); then, for j = 0, 1, ...: relax
/// the mechanics (no breaking) under S P^j(t) to u^{j+1}; theta_dot = [theta(u^{j+1}) - theta(u_eq)]/(t - t_eq)
/// with one bond set; restore the flow at t_eq and repeat exactly the same steps with the extra
/// residual term (alpha^2 S^2/K)(P^{j+1} - P^j)/dt, P^j the previous pass's pressure at the end of
/// the same step; stop when max|P^{j+1}(t) - P^j(t)| <= rtol max|P^{j+1}(t)| or after N passes.
/// Then the normal equilibrium (relax and break) at t. Checkpoints are written after equilibria
/// only, so a restart needs no pass history.
///
/// Crack flow (-flow_crack_flow cubic): after each equilibrium, the openings of the broken bonds
/// give the flow's per-bond conductance factors (CubicLawFactors), held until the next equilibrium.
///
/// Checkpoints (checkpoint.h: HDF5, temporary name then rename) hold every field in natural
/// lattice order and the broken bonds as pairs of natural ids, so a restart may use another number
/// of ranks, and the solver history the next step needs (flow step extrapolation, step plan, the
/// preconditioner's data and schedule): writing one changes nothing, so the results do not depend
/// on when (or whether) checkpoints are written, and a restart continues bitwise as the
/// uninterrupted run on the same rank count. The flow rebuilds its preconditioner after every
/// output time (a point fixed by the simulation). A checkpoint records the problem it belongs to
/// and is refused for another; output times are taken by time (those at or before the last one
/// written are done), and a restart appends to the run's CSV, .h5 and .xmf.
#include <string>
#include <vector>

#include "pdshrink/checkpoint.h"
#include "pdshrink/cracks.h"
#include "pdshrink/flow.h"
#include "pdshrink/io.h"
#include "pdshrink/mechanics.h"
#include "pdshrink/mesostructure.h"
#include "pdshrink/tables.h"

namespace pdshrink {

/// The meso-structure as the Domain's phase function (aggregate particle id or -1 for paste).
struct MesoPhases : PhaseFunction {
  explicit MesoPhases(const Mesostructure &m) : meso(m) {}
  int                  ParticleAt(const double x[3]) const override { return meso.Locate(x); }
  const Mesostructure &meso;
};

enum CouplingKind { COUPLING_TWO_WAY, COUPLING_ONE_WAY, COUPLING_FLOW_ONLY };
extern const char *const CouplingKinds[];

/// Start of each equilibrium: the last one's u (none), or u extrapolated linearly in S P from the
/// last two equilibria (linear): u_n + a (u_n - u_{n-1}), a the least-squares ratio of the S P
/// change since equilibrium n to the change from n-1 to n, clamped to [0, 4].
enum MechExtrapolate { MECH_EXTRAPOLATE_NONE, MECH_EXTRAPOLATE_LINEAR };
extern const char *const MechExtrapolates[];

struct TimeOptions {
  std::vector<double> outputs                     = {1800, 3600, 18000}; // output times [s]
  double              mech_dsp                    = 2.0;                 // re-equilibrate when max |Delta(S P)| exceeds this [MPa]
  double              mech_rtol_between           = 0;                   // relative residual of the equilibria between output times, 0 = -mech_rtol [-]
  double              interval_initial            = 1.0;                 // first coupling interval [s]
  double              interval_max                = 600;                 // largest coupling interval [s]
  CouplingKind        coupling                    = COUPLING_TWO_WAY;
  double              checkpoint_wall             = 600; // checkpoint every this many wall seconds, 0 = off [s]
  double              checkpoint_sim              = 0;   // and every this much simulated time, 0 = off [s]
  double              progress_interval           = 5;   // progress line every this many wall seconds [s]
  char                restart[PETSC_MAX_PATH_LEN] = "";
  double              stop_after_wall             = 0;    // write a checkpoint and stop after this wall time, 0 = off [s]
  PetscInt            fixed_stress_its            = 0;    // fixed-stress passes per coupling interval, 0 = off (lagged split) [-]
  double              fixed_stress_rtol           = 1e-6; // stop when max|P^{j+1} - P^j| <= rtol max|P| [-]
  double              fixed_stress_K              = 0;    // modulus K of the term alpha^2 S^2/K [MPa], 0 = paste E/(3(1 - 2 nu))
  PetscBool           fixed_stress_monitor        = PETSC_FALSE;
  MechExtrapolate     mech_extrapolate            = MECH_EXTRAPOLATE_NONE; // start of each equilibrium
};

/// Statistics of the fixed-stress split over the run.
struct FixedStressStats {
  PetscInt            intervals = 0, passes = 0, unconverged = 0; // iterated intervals, flow passes after the first, intervals that hit N
  double              max_ratio      = 0;                         // largest ratio of successive P changes, max|P^{j+1} - P^j| / max|P^j - P^{j-1}| [-]
  double              max_rel_change = 0;                         // largest final relative P change of an interval [-]
  double              max_imbalance  = 0;                         // largest |water-balance miss of the final pass| / |its dt Q_shell| [-]
  std::vector<double> last_changes;                               // max|P^{j+1} - P^j| [MPa] of the last interval, j = 0, 1, ...
};

PetscErrorCode TimeProcessOptions(MPI_Comm comm, TimeOptions *opt);

/// Install SIGTERM/SIGINT handlers that request a checkpoint and a clean stop. Not collective.
void InstallStopHandlers();

/// The broken bonds of this rank as rows of natural ids (lower id first), each pair once: from
/// the row of its lower id. Counted at construction, produced in chunks (PairRows). Not collective.
class BrokenPairRows : public PairRows {
public:
  BrokenPairRows(const Domain &d, const BondBits &broken);
  int64_t Count() const override { return n_; }
  size_t  Next(int64_t *rows, size_t max) override;

private:
  /// Bond b of row l is a row: broken, and l the pair's lower natural id.
  bool IsRow(PetscInt l, int32_t b) const { return br_[b] && d_.natural[l] < d_.natural[d_.Partner(l, b)]; }
  const Domain   &d_;
  const BondBits &br_;
  int64_t         n_ = 0;
  PetscInt        l_ = 0;
  int32_t         b_ = 0;
};

class Simulation {
public:
  /// Everything the run needs, set up from the options database. Collective.
  PetscErrorCode Setup(MPI_Comm comm, const GeomOptions &geom, const PartitionOptions &part, const Materials &mat, const MesoOptions *meso, const FlowOptions &flow, const MechOptions &mech,
                       const TimeOptions &time, const OutputOptions &out);
  /// Run from t = 0 (or the restart time) to the last output time. Collective.
  PetscErrorCode Run();

  const Domain                   &GetDomain() const { return dom_; }
  const std::vector<CrackReport> &Reports() const { return reports_; }
  const Flow                     &GetFlow() const { return flow_; }
  const FixedStressStats         &FixedStress() const { return fs_; }
  /// Force sweeps plus Krylov products with a bond operator so far. Not collective.
  PetscInt64 OperatorApplications() const { return mech_.OperatorApplications(); }

private:
  /// u_eq: displacement (3 per owned point) of the last equilibrium, null = the current state.
  PetscErrorCode Equilibrate(double t, bool at_out, const double *u_eq = nullptr);
  /// Nonlocal dilatation theta of the owned points at the current u. Collective.
  PetscErrorCode OwnedDilatation(std::vector<double> *theta);
  /// After a flow interval ending at t: the fixed-stress passes (fs), the S P change since the last
  /// equilibrium and check, the next coupling interval, and the equilibrium when it is due.
  PetscErrorCode CouplingCheck(double t, bool at_out, bool fs, const FlowHistory &h_eq, FlowPass *pass, std::vector<double> *sp, std::vector<double> *u_eq);
  PetscErrorCode IterateFixedStress(double t, const FlowHistory &h_eq, FlowPass *pass, std::vector<double> *u_eq);
  PetscErrorCode UpdateCrackFlow();
  /// -time_mech_extrapolate linear: move the state to the start extrapolated for the load sp (once
  /// two equilibria are recorded); record u and S P of a completed equilibrium. Collective.
  PetscErrorCode ExtrapolateStart(const std::vector<double> &sp);
  PetscErrorCode ChargeDilatation(double h);
  PetscErrorCode RecordForExtrapolation();
  PetscErrorCode HygralInput(std::vector<double> *sp) const;
  PetscErrorCode WriteOutput(double t);
  PetscErrorCode WriteCheckpoint(double t);
  PetscErrorCode WriteCheckpointTo(H5Checked &f, const std::string &path, double t);
  PetscErrorCode ReadCheckpoint(const char *path);
  PetscErrorCode Progress(double t, bool force);
  /// End of the run: the crack measures and water loss per output time, and the files written.
  PetscErrorCode PrintRunSummary() const;
  PetscErrorCode BrokenDomainBonds(BondBits *broken) const;
  PetscErrorCode LocalDisplacement(std::vector<double> *u) const;

  MPI_Comm      comm_ = MPI_COMM_NULL;
  Materials     mat_;
  TimeOptions   topt_;
  OutputOptions oopt_;
  FlowOptions   fopt_;
  Mesostructure meso_;
  bool          have_meso_ = false;
  Domain        dom_;
  Flow          flow_;
  Mechanics     mech_;
  Output        out_;

  std::vector<double> sp_eq_;      // S P at the last equilibrium, per owned point [MPa]
  std::vector<double> theta_owed_; // dilatation not yet charged to the flow (lagged coupling), per owned point
  std::vector<double> theta_dot_;  // lagged dilatation rate of the last equilibrium interval [1/s]
  std::vector<double> theta_rate_; // the rate charged over the current flow interval [1/s]
  std::vector<double> sp_check_;   // S P at the last coupling check, per owned point [MPa]
  double              t_eq_ = 0, interval_ = 1;
  PetscInt            next_output_ = 0, n_equilibria_ = 0, adr_its_ = 0, flow_steps_ = 0;
  PetscInt            adr_its_restart_ = 0; // sweeps done before the restart (progress counter)
  // A stop signal during an equilibrium ends the relaxation at its iterate: the checkpoint then
  // holds that iterate and u of the last equilibrium, and the restart finishes the equilibrium.
  bool                pending_eq_ = false;
  std::vector<double> u_prev_eq_; // u at the last completed equilibrium (3 per owned point)
  // -time_mech_extrapolate linear: u and S P of the last two completed equilibria (checkpointed).
  std::vector<double> xu_last_, xu_older_, xsp_older_;
  PetscInt            x_count_    = 0; // equilibria stored for it: 0, 1 or 2
  PetscLogDouble      wall_start_ = 0, last_progress_ = 0, last_checkpoint_ = 0;
  double              t_start_ = 0, last_checkpoint_sim_ = 0, progress_t0_ = 0; // progress_t0_: first progress line's t in this run
  PetscLogDouble      progress_wall0_    = 0;
  PetscInt            n_equilibria_run0_ = 0; // equilibria before this run (restart)
  // Time-left estimate (printing only): equilibria and sweeps at the run's first step, the
  // fraction of -time_mech_dsp reached since the last equilibrium, the last equilibria's sweeps
  // per equilibrium and those of the last one before any bond broke.
  PetscInt                 eta_eq0_ = 0, eta_sweeps0_ = 0, eta_eq_seen_ = 0, eta_sweeps_seen_ = 0;
  double                   eta_dsp_frac_ = 0, eta_sweeps_per_eq_ = 0, eta_sweeps_uncracked_ = 0;
  std::vector<CrackReport> reports_;
  std::vector<double>      out_times_, out_water_loss_; // output times of this run and the water loss at each [s], [mm^3]
  FixedStressStats         fs_;
  CrackCsv                 csv_;
  std::string              csv_rows_;              // the CSV rows written so far (recorded in checkpoints)
  ProblemRecord            problem_;               // what this run solves (checkpoints are checked against it)
  bool                     first_eq_done_ = false; // -run_memory_phases: the first equilibrium's line printed
  double                   last_output_t_ = -1;    // time of the last output written, -1 = none [s]
  bool                     nothing_to_do_ = false; // restarted after the last output time
};

} // namespace pdshrink
