#include "pdshrink/coupling.h"

#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "pdshrink/ddsum.h"
#include "pdshrink/log.h"

namespace pdshrink {

const char *const CouplingKinds[]    = {"two_way", "one_way", "flow_only", "CouplingKind", "COUPLING_", nullptr};
const char *const MechExtrapolates[] = {"none", "linear", "MechExtrapolate", "MECH_EXTRAPOLATE_", nullptr};

namespace {
volatile std::sig_atomic_t g_stop_signal = 0;
void                       OnStopSignal(int sig) { g_stop_signal = sig; }

} // namespace

void InstallStopHandlers()
{
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = OnStopSignal;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
}

// TimeProcessOptions: src/config.cpp, with the other configuration checks.

} // namespace pdshrink

namespace pdshrink {

PetscErrorCode Simulation::Setup(MPI_Comm comm, const GeomOptions &geom, const PartitionOptions &part, const Materials &mat, const MesoOptions *meso, const FlowOptions &flow, const MechOptions &mech,
                                 const TimeOptions &time, const OutputOptions &out)
{
  PetscFunctionBeginUser;
  comm_ = comm;
  mat_  = mat;
  topt_ = time;
  oopt_ = out;
  fopt_ = flow;
  PetscCall(PetscTime(&wall_start_));
  last_progress_ = last_checkpoint_ = wall_start_;
  if (meso) {
    PetscCall(PetscLogEventBegin(g_log.meso_generate, 0, 0, 0, 0));
    PetscCall(MesoGenerate(comm, *meso, geom.specimen, &meso_));
    PetscCall(PetscLogEventEnd(g_log.meso_generate, 0, 0, 0, 0));
    have_meso_ = true;
  }
  const MesoPhases phases(meso_);
  PetscCall(dom_.Build(comm, geom, part, have_meso_ ? &phases : nullptr));
  PetscCall(dom_.PrintSummary());
  if (have_meso_) {
    int64_t nagg = 0, all = 0;
    for (PetscInt l = 0; l < dom_.n_owned; ++l) nagg += dom_.phase[l] == PHASE_AGGREGATE;
    PetscCallMPI(MPI_Allreduce(&nagg, &all, 1, MPI_INT64_T, MPI_SUM, comm));
    PetscCall(MesoPrintSummary(comm, meso_, geom.specimen, (double)all * dom_.volume / geom.specimen.Volume()));
  }
  // The options were checked against each other before any work (VerifyConfiguration, config.cpp).
  PetscCall(flow_.Setup(dom_, mat_, flow));
  if (topt_.coupling != COUPLING_FLOW_ONLY) {
    PetscCall(mech_.Setup(dom_, mat_, mech));
    // Which sweep runs sets the cost per sweep (about 2x between the vector and portable kernels).
    PetscCall(PetscPrintf(comm, "Force sweep: %s (-mech_kernel, -mech_point_groups)\n", mech_.SweepKind()));
  }
  sp_eq_.assign(dom_.n_owned, 0.0);
  theta_dot_.assign(dom_.n_owned, 0.0);
  theta_owed_.assign(dom_.n_owned, 0.0);
  sp_check_.assign(dom_.n_owned, 0.0);
  interval_ = topt_.interval_initial;
  PetscCall(ProblemRecordOf(dom_, meso, have_meso_ ? meso_.particles.size() : 0, mat_, fopt_, mech, topt_, &problem_));
  if (topt_.restart[0]) {
    PetscCall(ReadCheckpoint(topt_.restart));
    if (next_output_ >= (PetscInt)topt_.outputs.size()) {
      // A finished run: every output time is at or before the checkpoint. Leave its files alone.
      nothing_to_do_ = true;
      PetscCall(PetscPrintf(comm_, "pdshrink: nothing to do: every output time (the last %g s) is at or before the checkpoint's last output (%g s); the files in %s are left as they are\n",
                            topt_.outputs.back(), last_output_t_, oopt_.dir));
      PetscFunctionReturn(0);
    }
  }
  if (oopt_.enable) {
    // A restart appends to the run it continues: the steps up to its last output are kept.
    PetscCall(out_.Open(dom_, oopt_, topt_.restart[0] != 0, last_output_t_, next_output_));
    PetscCall(MemoryPhase(comm_, "output open"));
    if (have_meso_ && !out_.Appended()) PetscCall(MesoWriteHDF5(out_.File(), meso_));
    PetscCall(out_.Flush()); // readable from here on, even if the run is killed before its first output
    PetscCall(csv_.Open(comm_, std::string(oopt_.dir) + "/" + oopt_.prefix + "_cracks.csv", csv_rows_));
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::HygralInput(std::vector<double> *sp) const
{
  PetscFunctionBeginUser;
  const double *P = flow_.Pressure(), *S = flow_.Saturation();
  sp->resize(dom_.n_owned);
  WaterContent wc(fopt_.retention);
  for (PetscInt l = 0; l < dom_.n_owned; ++l) {
    if (dom_.phase[l] != PHASE_PASTE) {
      (*sp)[l] = 0;
      continue;
    }
    (*sp)[l] = HygralPressureOf(mat_.paste, wc, P[l], S[l]);
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::OwnedDilatation(std::vector<double> *theta)
{
  PetscFunctionBeginUser;
  theta->resize(dom_.n_owned);
  mech_.DilatationInto(theta->data());
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::Equilibrate(double t, bool at_out, const double *u_eq)
{
  std::vector<double> sp, u_prev;
  PetscFunctionBeginUser;
  PetscCall(HygralInput(&sp));
  const PetscInt n = dom_.n_owned;
  if (u_eq) u_prev.assign(u_eq, u_eq + 3 * n);
  else PetscCall(LocalDisplacement(&u_prev));
  PetscCall(mech_.SetHygralInput(sp.data()));
  if (!u_eq && topt_.mech_extrapolate == MECH_EXTRAPOLATE_LINEAR) PetscCall(ExtrapolateStart(sp));
  PetscInt   passes = 0;
  PetscInt64 nb     = 0;
  // A stop signal ends the relaxation at its current iterate (checked collectively every ADR
  // iteration), so the run can checkpoint within mpirun's grace time instead of being killed.
  mech_.SetInterrupt([] { return g_stop_signal != 0; });
  // Between output times the equilibria only carry the crack history on: -time_mech_rtol_between.
  mech_.SetRtol(topt_.mech_rtol_between > 0 && !at_out ? topt_.mech_rtol_between : mech_.Options().rtol);
  PetscCall(mech_.RelaxAndBreak(&passes, &nb));
  mech_.SetInterrupt(nullptr);
  if (!first_eq_done_) {
    PetscCall(MemoryPhase(comm_, "first equilibrium"));
    first_eq_done_ = true;
  }
  adr_its_ = adr_its_restart_ + (PetscInt)mech_.OperatorApplications(); // every sweep counts, across restarts
  if (mech_.Reason() == MECH_INTERRUPTED) {
    pending_eq_ = true;
    u_prev_eq_  = u_prev;
    PetscFunctionReturn(0);
  }
  ++n_equilibria_;
  if (topt_.coupling == COUPLING_TWO_WAY && t > t_eq_) {
    // Lagged dilatation rate with one bond set (breaking changes no volume).
    std::vector<double> u_now, th_now, th_prev;
    PetscCall(LocalDisplacement(&u_now));
    PetscCall(OwnedDilatation(&th_now));
    PetscCall(mech_.SetDisplacement(u_prev.data()));
    PetscCall(OwnedDilatation(&th_prev));
    const double dt = t - t_eq_;
    if (topt_.fixed_stress_its > 0) {
      // Each interval is replayed with its own rate: the lagged one only starts the iteration.
      for (PetscInt l = 0; l < n; ++l) theta_dot_[l] = (th_now[l] - th_prev[l]) / dt;
      PetscCall(flow_.SetDilatationRate(theta_dot_.data()));
    } else {
      // Owed: this increment plus what the last interval left uncharged; charged at the rate of
      // the interval just ended, and never beyond what is owed: ChargeDilatation sets the flow's
      // rate before each flow interval.
      for (PetscInt l = 0; l < n; ++l) {
        theta_owed_[l] += th_now[l] - th_prev[l];
        theta_dot_[l] = theta_owed_[l] / dt;
      }
    }
    PetscCall(mech_.SetDisplacement(u_now.data()));
  }
  if (topt_.mech_extrapolate == MECH_EXTRAPOLATE_LINEAR) PetscCall(RecordForExtrapolation());
  sp_eq_ = sp;
  t_eq_  = t;
  if (fopt_.crack_flow == CRACK_FLOW_CUBIC) PetscCall(UpdateCrackFlow());
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::ChargeDilatation(double h)
{
  PetscFunctionBeginUser;
  // The lagged rate over the next flow interval [t, t + h], capped so that the flow is not
  // charged more dilatation than the equilibria have produced (docs/model.md §5.2): the intervals
  // adapt, so the one after an equilibrium can be longer than the one its rate was formed over.
  const PetscInt n = dom_.n_owned;
  theta_rate_.resize(n);
  for (PetscInt l = 0; l < n; ++l) {
    const double owed = theta_owed_[l], r = theta_dot_[l];
    theta_rate_[l] = owed * r <= 0 ? 0.0 : (std::fabs(r * h) > std::fabs(owed) ? owed / h : r);
    theta_owed_[l] -= theta_rate_[l] * h;
  }
  PetscCall(flow_.SetDilatationRate(theta_rate_.data()));
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::ExtrapolateStart(const std::vector<double> &sp)
{
  PetscFunctionBeginUser;
  if (x_count_ < 2) PetscFunctionReturn(0);
  const PetscInt n      = dom_.n_owned;
  double         loc[4] = {0, 0, 0, 0}, g[2]; // double-double (hi, lo) pairs: the same a on any rank count
  for (PetscInt l = 0; l < n; ++l) {
    const double d = sp_eq_[l] - xsp_older_[l];
    DDAdd(&loc[0], &loc[1], (sp[l] - sp_eq_[l]) * d);
    DDAdd(&loc[2], &loc[3], d * d);
  }
  PetscCall(DDSum(comm_, loc, 2, g));
  if (!(g[1] > 0)) PetscFunctionReturn(0);
  const double        a = std::min(4.0, std::max(0.0, g[0] / g[1]));
  std::vector<double> u(3 * n);
  for (PetscInt i = 0; i < 3 * n; ++i) u[i] = xu_last_[i] + a * (xu_last_[i] - xu_older_[i]);
  PetscCall(mech_.SetDisplacement(u.data()));
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::RecordForExtrapolation()
{
  std::vector<double> u;
  PetscFunctionBeginUser;
  PetscCall(LocalDisplacement(&u));
  u.resize(3 * dom_.n_owned);
  std::swap(xu_older_, xu_last_);
  xu_last_   = u;
  xsp_older_ = sp_eq_;
  x_count_   = std::min<PetscInt>(x_count_ + 1, 2); // the stored equilibria, at most two
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::UpdateCrackFlow()
{
  BondBits            broken;
  std::vector<double> f;
  PetscFunctionBeginUser;
  PetscCall(BrokenDomainBonds(&broken));
  // Ghost displacements and h are current: the last operation on the state was a SetDisplacement
  // or SetHygralInput (both update ghosts).
  const PetscInt      nloc = dom_.n_owned + dom_.n_ghost;
  std::vector<double> u(3 * nloc), h(nloc);
  mech_.LocalDisplacement(u.data());
  mech_.LocalHalfFreeStretch(h.data());
  CubicLawFactors(dom_, broken, u.data(), h.data(), mat_.paste.k, &f);
  PetscCall(flow_.SetBondPermeabilityFactor(f.data()));
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::IterateFixedStress(double t, const FlowHistory &h_eq, FlowPass *pass, std::vector<double> *u_eq)
{
  PetscFunctionBeginUser;
  const PetscInt n    = dom_.n_owned;
  const double   K    = topt_.fixed_stress_K > 0 ? topt_.fixed_stress_K : mat_.paste.K();
  const double   beta = mat_.paste.alpha * mat_.paste.alpha / K;
  PetscCall(LocalDisplacement(u_eq));
  std::vector<double> th_eq, th_dot, sp, P_old(n);
  PetscCall(OwnedDilatation(&th_eq));
  ++fs_.intervals;
  fs_.last_changes.clear();
  bool   converged = false;
  double change = 0, pmax = 0, imbalance = 0;
  for (PetscInt j = 0; j < topt_.fixed_stress_its; ++j) {
    // Mechanics under S P^j at t, no breaking (bonds break only at the equilibrium that follows).
    PetscCall(HygralInput(&sp));
    PetscCall(mech_.SetHygralInput(sp.data()));
    PetscCall(mech_.Relax());
    PetscCall(OwnedDilatation(&th_dot));
    for (PetscInt l = 0; l < n; ++l) th_dot[l] = (th_dot[l] - th_eq[l]) / (t - t_eq_);
    PetscCall(flow_.SetDilatationRate(th_dot.data()));
    const double *P = flow_.Pressure();
    for (PetscInt l = 0; l < n; ++l) P_old[l] = P[l];
    // The flow over [t_eq, t] again, with the same steps, stabilised against the previous pass.
    FlowPass next;
    PetscCall(flow_.Replay(h_eq, *pass, beta, &next));
    std::swap(*pass, next);
    P             = flow_.Pressure();
    double loc[2] = {0, 0}, glob[2];
    for (PetscInt l = 0; l < n; ++l) {
      if (dom_.phase[l] != PHASE_PASTE) continue;
      loc[0] = std::max(loc[0], std::fabs(P[l] - P_old[l]));
      loc[1] = std::max(loc[1], std::fabs(P[l]));
    }
    PetscCallMPI(MPI_Allreduce(loc, glob, 2, MPI_DOUBLE, MPI_MAX, comm_));
    const double prev = change;
    change = glob[0], pmax = glob[1];
    ++fs_.passes;
    fs_.last_changes.push_back(change);
    if (j > 0 && prev > 0) fs_.max_ratio = std::max(fs_.max_ratio, change / prev);
    imbalance = std::fabs(pass->imbalance) / std::max(std::fabs(pass->q_shell_dt), 1e-300);
    if (topt_.fixed_stress_monitor)
      PetscCall(PetscPrintf(comm_, "fixed-stress t %.6g s pass %" PetscInt_FMT ": max|dP| %.6e MPa (rel %.3e), ratio to the previous pass %.4f, water-balance miss %.3e of the interval's loss\n", t,
                            j + 1, change, pmax > 0 ? change / pmax : 0.0, j > 0 && prev > 0 ? change / prev : 0.0, imbalance));
    if (change <= topt_.fixed_stress_rtol * pmax) {
      converged = true;
      break;
    }
  }
  if (!converged) ++fs_.unconverged;
  fs_.max_rel_change = std::max(fs_.max_rel_change, pmax > 0 ? change / pmax : 0.0);
  fs_.max_imbalance  = std::max(fs_.max_imbalance, imbalance);
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::BrokenDomainBonds(BondBits *broken) const
{
  PetscFunctionBeginUser;
  broken->Assign(dom_.NumBonds());
  if (topt_.coupling != COUPLING_FLOW_ONLY) mech_.BrokenDomainBonds(broken);
  PetscFunctionReturn(0);
}

BrokenPairRows::BrokenPairRows(const Domain &d, const BondBits &broken) : d_(d), br_(broken)
{
  for (PetscInt l = 0; l < d.n_owned; ++l)
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) n_ += IsRow(l, b);
}

size_t BrokenPairRows::Next(int64_t *rows, size_t max)
{
  size_t k = 0;
  for (; l_ < d_.n_owned; ++l_, b_ = d_.bond_start[l_]) // b_ = bond_start[n_owned] at the end: harmless
    for (; b_ < d_.bond_start[l_ + 1]; ++b_) {
      if (k == max) return k;
      if (IsRow(l_, b_)) rows[2 * k] = d_.natural[l_], rows[2 * k + 1] = d_.natural[d_.Partner(l_, b_)], ++k;
    }
  return k;
}

PetscErrorCode Simulation::LocalDisplacement(std::vector<double> *u) const
{
  PetscFunctionBeginUser;
  const PetscInt nloc = dom_.n_owned + dom_.n_ghost;
  u->assign(3 * nloc, 0.0);
  if (topt_.coupling == COUPLING_FLOW_ONLY) PetscFunctionReturn(0);
  mech_.LocalDisplacement(u->data());
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::WriteOutput(double t)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogStagePush(g_log.stage_output));
  const PetscInt      n    = dom_.n_owned;
  const PetscInt      nloc = n + dom_.n_ghost;
  std::vector<double> u;
  BondBits            broken;
  PetscCall(LocalDisplacement(&u));
  PetscCall(BrokenDomainBonds(&broken));
  CrackReport rep;
  if (topt_.coupling != COUPLING_FLOW_ONLY) {
    std::vector<double> h(nloc);
    mech_.LocalHalfFreeStretch(h.data());
    PetscCall(MeasureCracks(dom_, &broken, u.data(), h.data(), &rep));
    PetscCall(PrintCracks(comm_, t, rep));
  }
  PetscCall(MemoryPhase(comm_, "crack measures"));
  reports_.push_back(rep);
  out_times_.push_back(t);
  out_water_loss_.push_back(flow_.WaterLoss());
  if (oopt_.enable) {
    PetscCall(out_.BeginStep(t));
    if (topt_.coupling != COUPLING_FLOW_ONLY) { // the pairs first: then the broken bits and the pairs are freed before the fields' scatters
      BrokenPairRows pairs(dom_, broken);
      PetscCall(out_.WriteStepPairs("broken_pairs", pairs));
      broken.Release();
    }
    PetscCall(out_.WriteStepField("P", flow_.Pressure(), 1, false));
    PetscCall(out_.WriteStepField("S", flow_.Saturation(), 1, false));
    if (topt_.coupling != COUPLING_FLOW_ONLY) {
      PetscCall(out_.WriteStepField("u", u.data(), 3, false));
      u = std::vector<double>(n); // u is written: its array now holds damage, then theta
      mech_.DamageInto(u.data());
      PetscCall(out_.WriteStepField("damage", u.data(), 1, false));
      mech_.DilatationInto(u.data());
      PetscCall(out_.WriteStepField("theta", u.data(), 1, false));
    }
    PetscCall(out_.EndStep());
    PetscCall(MemoryPhase(comm_, "output write"));
    const std::string row = CrackCsvRow(t, rep, flow_.WaterLoss());
    PetscCall(csv_.Append(row));
    csv_rows_ += row;
  }
  last_output_t_ = t;
  PetscCall(PetscLogStagePop());
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::Progress(double t, bool force)
{
  PetscLogDouble now;
  PetscFunctionBeginUser;
  PetscCall(PetscTime(&now));
  if (progress_t0_ <= 0 && t > t_start_) { // the run's first step
    progress_t0_ = t, progress_wall0_ = now;
    eta_eq0_ = eta_eq_seen_ = n_equilibria_, eta_sweeps0_ = eta_sweeps_seen_ = adr_its_;
  }
  if (n_equilibria_ > eta_eq_seen_) { // sweeps per equilibrium of the latest ones
    eta_sweeps_per_eq_ = (double)(adr_its_ - eta_sweeps_seen_) / (double)(n_equilibria_ - eta_eq_seen_);
    eta_eq_seen_ = n_equilibria_, eta_sweeps_seen_ = adr_its_;
    if (topt_.coupling != COUPLING_FLOW_ONLY && mech_.NumBrokenPairs() == 0) eta_sweeps_uncracked_ = eta_sweeps_per_eq_;
  }
  double dt_wall = now - last_progress_;
  PetscCallMPI(MPI_Bcast(&dt_wall, 1, MPI_DOUBLE, 0, comm_)); // one decision for all ranks
  if (!force && dt_wall < topt_.progress_interval) PetscFunctionReturn(0);
  last_progress_     = now;
  const double t_end = topt_.outputs.back(), elapsed = now - wall_start_;
  // Time left = equilibria still due x sweeps per equilibrium x wall per sweep (the wall is
  // spent in force sweeps; the flow's share rides on the wall per sweep). Equilibria come when
  // the S*P change reaches -time_mech_dsp, which drying makes about uniform in log t: the rate
  // is the equilibria since this run's first step plus the fraction of -time_mech_dsp reached
  // since the last one, per unit of log t; at least one per output time ahead. The sweeps per
  // equilibrium are the latest equilibrium's, but at least kEtaCrackFactor times those of the
  // last one before any bond broke (relaxing the cracking needs about 3x the sweeps, measured
  // on the default and cube scenes). Once bonds break, at least the cracking's own law: the
  // sweeps S so far grow as t^a (from the first broken bond to the end the log-log slope is 0.42 to
  // 0.60, median 0.50, over 17 runs of the default scene and the paper cylinder at dx 0.3 and 0.2:
  // the drying depth goes as sqrt(t)), slower from any later point on; a = 0.45 extrapolates S from
  // the current point (README, "Running"). Unknown (-1) until a rate and a sweep cost are measured.
  constexpr double kEtaCrackFactor = 3, kEtaSweepExponent = 0.45;
  const PetscInt64 nb   = topt_.coupling == COUPLING_FLOW_ONLY ? 0 : mech_.NumBrokenPairs();
  double           left = -1;
  if (t < t_end && t > t_start_) {
    const PetscInt dsweeps = adr_its_ - eta_sweeps0_;
    if (t > progress_t0_ * (1 + 1e-9) && dsweeps > 0 && eta_sweeps_per_eq_ > 0) {
      const double rate           = ((double)(n_equilibria_ - eta_eq0_) + std::min(1.0, eta_dsp_frac_)) / std::log(t / progress_t0_);
      const double eq_left        = std::max((double)((PetscInt)topt_.outputs.size() - next_output_), rate * std::log(t_end / t));
      const double per_eq         = std::max(eta_sweeps_per_eq_, kEtaCrackFactor * eta_sweeps_uncracked_);
      const double wall_per_sweep = (now - progress_wall0_) / dsweeps;
      left                        = eq_left * per_eq * wall_per_sweep;
      if (nb > 0) left = std::max(left, (double)adr_its_ * (std::pow(t_end / t, kEtaSweepExponent) - 1) * wall_per_sweep);
    } else if (topt_.coupling == COUPLING_FLOW_ONLY && t > 1.5 * progress_t0_) {
      left = (now - progress_wall0_) / std::log(t / progress_t0_) * std::log(t_end / t);
    }
  } else if (t >= t_end) left = 0;
  char left_s[32] = "?";
  if (left >= 0) std::snprintf(left_s, sizeof left_s, "~%.0f s", left);
  PetscCall(PetscPrintf(comm_,
                        "t %9.4g s (%5.1f %%)  flow dt %8.3g s  steps %" PetscInt_FMT "  flow its %" PetscInt_FMT "/%" PetscInt_FMT "  equilibria %" PetscInt_FMT "  force sweeps %" PetscInt_FMT
                        "  broken %" PetscInt64_FMT "  wall %.1f s  left %s\n",
                        t, 100 * t / t_end, flow_.LastStep().dt, flow_.Totals().steps, flow_.Totals().nonlinear_its, flow_.Totals().linear_its, n_equilibria_, adr_its_, nb, elapsed, left_s));
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::CouplingCheck(double t, bool at_out, bool fs, const FlowHistory &h_eq, FlowPass *pass, std::vector<double> *sp, std::vector<double> *u_eq)
{
  PetscFunctionBeginUser;
  if (fs) PetscCall(IterateFixedStress(t, h_eq, pass, u_eq));
  PetscCall(HygralInput(sp));
  double dmax[2] = {0, 0}, g[2];
  for (PetscInt l = 0; l < dom_.n_owned; ++l) {
    dmax[0] = std::max(dmax[0], std::fabs((*sp)[l] - sp_eq_[l]));
    dmax[1] = std::max(dmax[1], std::fabs((*sp)[l] - sp_check_[l]));
  }
  PetscCallMPI(MPI_Allreduce(dmax, g, 2, MPI_DOUBLE, MPI_MAX, comm_));
  // Coupling interval: aim at a quarter of the tolerance per interval.
  const double ratio = g[1] / (0.25 * topt_.mech_dsp);
  interval_          = std::min(topt_.interval_max, interval_ * std::min(2.0, std::max(0.5, ratio > 0 ? 1.0 / std::sqrt(ratio) : 2.0)));
  sp_check_          = *sp;
  eta_dsp_frac_      = g[0] / topt_.mech_dsp; // printing only (time-left estimate)
  if (fs || g[0] > topt_.mech_dsp || at_out) {
    eta_dsp_frac_ = 0;
    PetscCall(PetscLogStagePush(g_log.stage_mech));
    PetscCall(Equilibrate(t, at_out, fs ? u_eq->data() : nullptr));
    PetscCall(PetscLogStagePop());
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::Run()
{
  PetscFunctionBeginUser;
  if (nothing_to_do_) PetscFunctionReturn(0);
  const bool mech   = topt_.coupling != COUPLING_FLOW_ONLY;
  const bool fs     = mech && topt_.coupling == COUPLING_TWO_WAY && topt_.fixed_stress_its > 0;
  const bool lagged = topt_.coupling == COUPLING_TWO_WAY && !fs;
  double     t      = flow_.Time();
  t_start_          = t;
  std::vector<double> sp, u_eq;
  FlowHistory         h_eq;
  FlowPass            pass;
  bool                resume = pending_eq_; // restarted from a checkpoint written inside an equilibrium
  while (next_output_ < (PetscInt)topt_.outputs.size()) {
    const double t_out = topt_.outputs[next_output_];
    bool         at_out;
    if (resume) {
      // The flow is at t already: finish the interrupted equilibrium from its saved iterate.
      at_out = t >= t_out * (1 - 1e-12);
      resume = pending_eq_ = false;
      PetscCall(PetscLogStagePush(g_log.stage_mech));
      PetscCall(Equilibrate(t, at_out, u_prev_eq_.data()));
      PetscCall(PetscLogStagePop());
    } else {
      at_out              = t + interval_ >= t_out * (1 - 1e-12);
      const double t_next = at_out ? t_out : t + interval_;
      PetscCall(PetscLogStagePush(g_log.stage_flow));
      if (lagged) PetscCall(ChargeDilatation(t_next - t));
      if (fs) { // the first pass of the fixed-stress iteration is the lagged scheme, recorded
        PetscCall(flow_.GetHistory(&h_eq));
        pass = FlowPass();
        flow_.SetRecorder(&pass);
      }
      PetscCall(flow_.Advance(t_next));
      flow_.SetRecorder(nullptr);
      PetscCall(PetscLogStagePop());
      t = t_next;
      if (mech) PetscCall(CouplingCheck(t, at_out, fs, h_eq, &pass, &sp, &u_eq));
      else interval_ = std::min(topt_.interval_max, 2 * interval_);
    }
    if (pending_eq_) {
      // A stop signal arrived during the equilibrium: checkpoint its iterate and stop.
      if (oopt_.enable) PetscCall(WriteCheckpoint(t));
      PetscCall(Progress(t, true));
      PetscCall(PetscPrintf(comm_, "pdshrink: stopped by a signal during the equilibrium at t = %g s; resume with -time_restart %s/%s_checkpoint.h5 (it finishes that equilibrium first)\n", t,
                            oopt_.dir, oopt_.prefix));
      break;
    }
    if (at_out) {
      PetscCall(WriteOutput(t));
      ++next_output_;
      // A point fixed by the simulation (not by wall time): the flow rebuilds its preconditioner.
      PetscCall(flow_.ResetPreconditioner());
    }
    // Checkpoints: wall-clock and simulated intervals, output times, stop requests.
    PetscLogDouble now;
    PetscCall(PetscTime(&now));
    int flags[2] = {(int)g_stop_signal, topt_.stop_after_wall > 0 && now - wall_start_ >= topt_.stop_after_wall}, gflags[2];
    PetscCallMPI(MPI_Allreduce(flags, gflags, 2, MPI_INT, MPI_MAX, comm_));
    double since = now - last_checkpoint_;
    PetscCallMPI(MPI_Bcast(&since, 1, MPI_DOUBLE, 0, comm_));
    const bool stop = gflags[0] || gflags[1];
    const bool ckpt = stop || at_out || (topt_.checkpoint_wall > 0 && since >= topt_.checkpoint_wall) || (topt_.checkpoint_sim > 0 && t - last_checkpoint_sim_ >= topt_.checkpoint_sim * (1 - 1e-12));
    if (ckpt && oopt_.enable) {
      PetscCall(WriteCheckpoint(t));
      last_checkpoint_     = now;
      last_checkpoint_sim_ = t;
    }
    if (stop) {
      PetscCall(Progress(t, true));
      PetscCall(PetscPrintf(comm_, "pdshrink: stopped at t = %g s (%s); resume with -time_restart %s/%s_checkpoint.h5\n", t, gflags[0] ? "signal" : "-time_stop_after", oopt_.dir, oopt_.prefix));
      break;
    }
    PetscCall(Progress(t, at_out));
  }
  if (fs)
    PetscCall(
      PetscPrintf(comm_,
                  "Fixed-stress split: %" PetscInt_FMT " intervals, %" PetscInt_FMT " passes after the first (%.2f per interval), %" PetscInt_FMT " stopped at -time_fixed_stress_its %" PetscInt_FMT
                  " above rtol; largest final relative P change %.3e, largest ratio of successive P changes %.4f, largest water-balance miss of a final pass %.3e of its loss\n",
                  fs_.intervals, fs_.passes, fs_.intervals ? (double)fs_.passes / fs_.intervals : 0.0, fs_.unconverged, topt_.fixed_stress_its, fs_.max_rel_change, fs_.max_ratio, fs_.max_imbalance));
  PetscCall(csv_.Close());
  if (oopt_.enable) PetscCall(out_.Close());
  PetscCall(PrintRunSummary());
  PetscFunctionReturn(0);
}

} // namespace pdshrink
