#include "pdshrink/coupling.h"

#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <unordered_set>

#include "pdshrink/log.h"

namespace pdshrink {

const char *const CouplingKinds[] = {"two_way", "one_way", "flow_only", "CouplingKind", "COUPLING_", nullptr};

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

PetscErrorCode TimeProcessOptions(MPI_Comm comm, TimeOptions *opt)
{
  PetscReal outs[64];
  PetscInt  nout = 64;
  PetscBool set  = PETSC_FALSE;
  PetscFunctionBeginUser;
  for (size_t i = 0; i < opt->outputs.size(); ++i) outs[i] = opt->outputs[i];
  PetscOptionsBegin(comm, "time_", "Coupled time loop, output and checkpoints", "");
  PetscCall(PetscOptionsRealArray("-outputs", "Output times, comma list, increasing [s], > 0", "", outs, &nout, &set));
  PetscCall(PetscOptionsReal("-mech_dsp", "Re-equilibrate the mechanics when max |Delta(S P)| since the last equilibrium exceeds this [MPa], > 0", "", opt->mech_dsp, &opt->mech_dsp, nullptr));
  PetscCall(PetscOptionsReal("-interval_initial", "First coupling interval [s], > 0", "", opt->interval_initial, &opt->interval_initial, nullptr));
  PetscCall(PetscOptionsReal("-interval_max", "Largest coupling interval [s], > 0", "", opt->interval_max, &opt->interval_max, nullptr));
  PetscCall(PetscOptionsEnum("-coupling", "two_way (flow <-> mechanics), one_way (flow -> mechanics), flow_only", "", CouplingKinds, (PetscEnum)opt->coupling, (PetscEnum *)&opt->coupling, nullptr));
  PetscCall(PetscOptionsReal("-checkpoint_interval", "Checkpoint every this many wall seconds [s], >= 0 (0: off)", "", opt->checkpoint_wall, &opt->checkpoint_wall, nullptr));
  PetscCall(PetscOptionsReal("-checkpoint_sim_interval", "Checkpoint every this much simulated time [s], >= 0 (0: off)", "", opt->checkpoint_sim, &opt->checkpoint_sim, nullptr));
  PetscCall(PetscOptionsReal("-progress_interval", "Progress line every this many wall seconds [s], >= 0", "", opt->progress_interval, &opt->progress_interval, nullptr));
  PetscCall(PetscOptionsReal("-stop_after", "Checkpoint and stop after this wall time [s], >= 0 (0: off)", "", opt->stop_after_wall, &opt->stop_after_wall, nullptr));
  PetscCall(PetscOptionsString("-restart", "Resume from this checkpoint file", "", opt->restart, opt->restart, sizeof opt->restart, nullptr));
  PetscCall(PetscOptionsInt("-fixed_stress_its", "Fixed-stress passes per coupling interval [-], [0, 1000] (0: lagged split; > 0: every interval ends with an equilibrium)", "", opt->fixed_stress_its, &opt->fixed_stress_its, nullptr));
  PetscCall(PetscOptionsReal("-fixed_stress_rtol", "Fixed-stress stop: max|P^{j+1} - P^j| <= rtol max|P| at the interval end [-], (0, 1)", "", opt->fixed_stress_rtol, &opt->fixed_stress_rtol, nullptr));
  PetscCall(PetscOptionsReal("-fixed_stress_K", "Modulus K of the fixed-stress term (alpha^2 S^2/K)(P^{j+1} - P^j)/dt [MPa], >= 0 (0: paste E/(3(1 - 2 nu)), 10000 MPa at defaults)", "", opt->fixed_stress_K, &opt->fixed_stress_K, nullptr));
  PetscCall(PetscOptionsBool("-fixed_stress_monitor", "Print the pressure change of every fixed-stress pass", "", opt->fixed_stress_monitor, &opt->fixed_stress_monitor, nullptr));
  PetscOptionsEnd();
  {
    char      alias[PETSC_MAX_PATH_LEN] = "";
    PetscBool aset                      = PETSC_FALSE;
    PetscOptionsBegin(comm, nullptr, "Restart", "");
    PetscCall(PetscOptionsString("-restart", "Resume from this checkpoint file (the same as -time_restart)", "", alias, alias, sizeof alias, &aset));
    PetscOptionsEnd();
    if (aset) {
      PetscCheck(!opt->restart[0] || std::strcmp(opt->restart, alias) == 0, comm, PETSC_ERR_USER_INPUT, "-restart '%s' and -time_restart '%s' name different checkpoints: give one", alias, opt->restart);
      std::snprintf(opt->restart, sizeof opt->restart, "%s", alias);
    }
  }
  if (set) {
    PetscCheck(nout > 0, comm, PETSC_ERR_USER_INPUT, "-time_outputs needs at least one time");
    opt->outputs.assign(outs, outs + nout);
  }
  for (size_t i = 0; i < opt->outputs.size(); ++i) {
    PetscCheck(opt->outputs[i] > 0 && std::isfinite(opt->outputs[i]), comm, PETSC_ERR_USER_INPUT, "-time_outputs must be > 0 s, got %g", opt->outputs[i]);
    PetscCheck(i == 0 || opt->outputs[i] > opt->outputs[i - 1], comm, PETSC_ERR_USER_INPUT, "-time_outputs must increase, got %g after %g", opt->outputs[i], opt->outputs[i - 1]);
  }
  PetscCheck(opt->mech_dsp > 0, comm, PETSC_ERR_USER_INPUT, "-time_mech_dsp must be > 0 MPa, got %g", opt->mech_dsp);
  PetscCheck(opt->interval_initial > 0, comm, PETSC_ERR_USER_INPUT, "-time_interval_initial must be > 0 s, got %g", opt->interval_initial);
  PetscCheck(opt->interval_max >= opt->interval_initial, comm, PETSC_ERR_USER_INPUT, "-time_interval_max must be >= -time_interval_initial, got %g", opt->interval_max);
  PetscCheck(opt->checkpoint_wall >= 0 && opt->checkpoint_sim >= 0 && opt->progress_interval >= 0 && opt->stop_after_wall >= 0, comm, PETSC_ERR_USER_INPUT,
             "-time_checkpoint_interval, -time_checkpoint_sim_interval, -time_progress_interval and -time_stop_after must be >= 0");
  PetscCheck(opt->fixed_stress_its >= 0 && opt->fixed_stress_its <= 1000, comm, PETSC_ERR_USER_INPUT, "-time_fixed_stress_its, %" PetscInt_FMT ", is out of range, [0, 1000]", opt->fixed_stress_its);
  PetscCheck(std::isfinite(opt->fixed_stress_rtol) && opt->fixed_stress_rtol > 0 && opt->fixed_stress_rtol < 1, comm, PETSC_ERR_USER_INPUT, "-time_fixed_stress_rtol, %g, is out of range, (0, 1)", opt->fixed_stress_rtol);
  PetscCheck(std::isfinite(opt->fixed_stress_K) && opt->fixed_stress_K >= 0, comm, PETSC_ERR_USER_INPUT, "-time_fixed_stress_K, %g MPa, must be >= 0", opt->fixed_stress_K);
  if (opt->restart[0]) {
    PetscMPIInt rank;
    int         ok = 1;
    PetscCallMPI(MPI_Comm_rank(comm, &rank));
    if (!rank) {
      FILE *f = std::fopen(opt->restart, "rb");
      ok      = f != nullptr;
      if (f) std::fclose(f);
    }
    PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm));
    PetscCheck(ok, comm, PETSC_ERR_USER_INPUT, "-time_restart '%s' cannot be read", opt->restart);
  }
  PetscFunctionReturn(0);
}
} // namespace pdshrink

namespace pdshrink {

PetscErrorCode Simulation::Setup(MPI_Comm comm, const GeomOptions &geom, const PartitionOptions &part, const Materials &mat, const MesoOptions *meso, const FlowOptions &flow,
                                 const MechOptions &mech, const TimeOptions &time, const OutputOptions &out)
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
  PetscCheck(flow.crack_flow == CRACK_FLOW_NONE || topt_.coupling == COUPLING_TWO_WAY, comm, PETSC_ERR_USER_INPUT,
             "-flow_crack_flow cubic feeds the crack openings back to the flow: it needs -time_coupling two_way");
  PetscCheck(topt_.fixed_stress_its == 0 || topt_.coupling == COUPLING_TWO_WAY, comm, PETSC_ERR_USER_INPUT, "-time_fixed_stress_its %" PetscInt_FMT " iterates the two-way split: it needs -time_coupling two_way",
             topt_.fixed_stress_its);
  PetscCheck(topt_.fixed_stress_its == 0 || flow.scheme == FLOW_IMPLICIT, comm, PETSC_ERR_USER_INPUT, "-time_fixed_stress_its %" PetscInt_FMT " needs -flow_scheme implicit", topt_.fixed_stress_its);
  PetscCall(flow_.Setup(dom_, mat_, flow));
  if (topt_.coupling != COUPLING_FLOW_ONLY) PetscCall(mech_.Setup(dom_, mat_, mech));
  sp_eq_.assign(dom_.n_owned, 0.0);
  theta_eq_.assign(dom_.n_owned, 0.0);
  theta_dot_.assign(dom_.n_owned, 0.0);
  sp_check_.assign(dom_.n_owned, 0.0);
  interval_ = topt_.interval_initial;
  if (topt_.restart[0]) PetscCall(ReadCheckpoint(topt_.restart));
  if (oopt_.enable) {
    PetscCall(out_.Open(dom_, oopt_, topt_.restart[0] != 0, flow_.Time())); // a restart appends to the run it continues
    if (have_meso_ && !out_.Appended()) PetscCall(MesoWriteHDF5(out_.File(), meso_));
    if (!dom_.rank) {
      const std::string path = std::string(oopt_.dir) + "/" + oopt_.prefix + "_cracks.csv";
      csv_                   = std::fopen(path.c_str(), "w");
      PetscCheck(csv_, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "cannot write %s", path.c_str());
      std::fprintf(csv_, "time_s,length_mm,area_mm2,volume_mm3,width_mm,L_times_w_mm2,broken_bonds,damaged_points");
      for (int r = 0; r < 3; ++r) std::fprintf(csv_, ",%s_length_mm,%s_volume_mm3,%s_width_mm", CrackRegionNames[r], CrackRegionNames[r], CrackRegionNames[r]);
      std::fprintf(csv_, ",water_loss_mm3\n");
      std::fflush(csv_);
    }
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
    if (mat_.paste.hygral == HYGRAL_COUSSY) {
      // pi = int_0^P S dP' = -int_0^{p_c} S dp_c' (S = 1 for P > 0).
      double I1 = 0, I2 = 0;
      if (P[l] < 0) wc.Integrals(-P[l], &I1, &I2);
      (*sp)[l] = P[l] >= 0 ? P[l] : -I1;
    } else (*sp)[l] = S[l] * P[l];
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::OwnedDilatation(std::vector<double> *theta)
{
  const PetscScalar *a;
  PetscFunctionBeginUser;
  PetscCall(mech_.ComputeDilatation());
  theta->resize(dom_.n_owned);
  PetscCall(VecGetArrayRead(mech_.Dilatation(), &a));
  for (PetscInt l = 0; l < dom_.n_owned; ++l) (*theta)[l] = PetscRealPart(a[l]);
  PetscCall(VecRestoreArrayRead(mech_.Dilatation(), &a));
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::Equilibrate(double t, const double *u_eq)
{
  std::vector<double> sp, u_prev;
  PetscFunctionBeginUser;
  PetscCall(HygralInput(&sp));
  const PetscInt n = dom_.n_owned;
  if (u_eq) u_prev.assign(u_eq, u_eq + 3 * n);
  else PetscCall(LocalDisplacement(&u_prev));
  PetscCall(mech_.SetHygralInput(sp.data()));
  PetscInt   passes = 0;
  PetscInt64 nb     = 0;
  // A stop signal ends the relaxation at its current iterate (checked collectively every ADR
  // iteration), so the run can checkpoint within mpirun's grace time instead of being killed.
  mech_.SetInterrupt([] { return g_stop_signal != 0; });
  PetscCall(mech_.RelaxAndBreak(&passes, &nb));
  mech_.SetInterrupt(nullptr);
  adr_its_ = adr_its_restart_ + (PetscInt)mech_.ForceSweeps(); // every sweep counts, across restarts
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
    for (PetscInt l = 0; l < n; ++l) theta_dot_[l] = (th_now[l] - th_prev[l]) / (t - t_eq_);
    PetscCall(mech_.SetDisplacement(u_now.data()));
    PetscCall(flow_.SetDilatationRate(theta_dot_.data()));
  }
  sp_eq_ = sp;
  t_eq_  = t;
  if (fopt_.crack_flow == CRACK_FLOW_CUBIC) PetscCall(UpdateCrackFlow());
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::UpdateCrackFlow()
{
  std::vector<uint8_t> broken;
  std::vector<double>  f;
  PetscFunctionBeginUser;
  PetscCall(BrokenDomainBonds(&broken));
  // Ghost displacements and h are current: the last operation on the state was a SetDisplacement
  // or SetHygralInput (both update ghosts).
  CubicLawFactors(dom_, broken.data(), mech_.State(), mat_.paste.k, &f);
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
    P = flow_.Pressure();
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
      PetscCall(PetscPrintf(comm_, "fixed-stress t %.6g s pass %" PetscInt_FMT ": max|dP| %.6e MPa (rel %.3e), ratio to the previous pass %.4f, water-balance miss %.3e of the interval's loss\n", t, j + 1,
                            change, pmax > 0 ? change / pmax : 0.0, j > 0 && prev > 0 ? change / prev : 0.0, imbalance));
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

PetscErrorCode Simulation::BrokenDomainBonds(std::vector<uint8_t> *broken) const
{
  PetscFunctionBeginUser;
  broken->assign(dom_.bond_partner.size(), 0);
  if (topt_.coupling != COUPLING_FLOW_ONLY) mech_.BrokenDomainBonds(broken->data());
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::BrokenPairs(std::vector<int64_t> *pairs) const
{
  std::vector<uint8_t> broken;
  PetscFunctionBeginUser;
  PetscCall(BrokenDomainBonds(&broken));
  pairs->clear();
  for (PetscInt l = 0; l < dom_.n_owned; ++l)
    for (int32_t b = dom_.bond_start[l]; b < dom_.bond_start[l + 1]; ++b) {
      if (!broken[b]) continue;
      const int64_t a = dom_.natural[l], c = dom_.natural[dom_.bond_partner[b]];
      if (a < c) {
        pairs->push_back(a);
        pairs->push_back(c);
      }
    }
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::LocalDisplacement(std::vector<double> *u) const
{
  PetscFunctionBeginUser;
  const PetscInt nloc = dom_.n_owned + dom_.n_ghost;
  u->assign(3 * nloc, 0.0);
  if (topt_.coupling == COUPLING_FLOW_ONLY) PetscFunctionReturn(0);
  const double *st = mech_.State();
  for (PetscInt l = 0; l < nloc; ++l)
    for (int a = 0; a < 3; ++a) (*u)[3 * l + a] = st[4 * l + a];
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::WriteOutput(double t)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogStagePush(g_log.stage_output));
  const PetscInt      n    = dom_.n_owned;
  const PetscInt      nloc = n + dom_.n_ghost;
  std::vector<double> u, buf(n);
  std::vector<uint8_t> broken;
  PetscCall(LocalDisplacement(&u));
  PetscCall(BrokenDomainBonds(&broken));
  CrackReport rep;
  if (topt_.coupling != COUPLING_FLOW_ONLY) {
    std::vector<double> a(nloc);
    const double       *st = mech_.State();
    for (PetscInt l = 0; l < nloc; ++l) a[l] = 2 * st[4 * l + 3];
    PetscCall(MeasureCracks(dom_, broken.data(), u.data(), a.data(), &rep));
    PetscCall(PrintCracks(comm_, t, rep));
  }
  reports_.push_back(rep);
  out_times_.push_back(t);
  out_water_loss_.push_back(flow_.WaterLoss());
  if (oopt_.enable) {
    PetscCall(out_.BeginStep(t));
    PetscCall(out_.WriteStepField("P", flow_.Pressure(), 1, false));
    PetscCall(out_.WriteStepField("S", flow_.Saturation(), 1, false));
    if (topt_.coupling != COUPLING_FLOW_ONLY) {
      PetscCall(out_.WriteStepField("u", u.data(), 3, false));
      PetscCall(mech_.ComputeDamage());
      PetscCall(mech_.ComputeDilatation());
      const PetscScalar *a;
      PetscCall(VecGetArrayRead(mech_.Damage(), &a));
      for (PetscInt l = 0; l < n; ++l) buf[l] = a[l];
      PetscCall(VecRestoreArrayRead(mech_.Damage(), &a));
      PetscCall(out_.WriteStepField("damage", buf.data(), 1, false));
      PetscCall(VecGetArrayRead(mech_.Dilatation(), &a));
      for (PetscInt l = 0; l < n; ++l) buf[l] = a[l];
      PetscCall(VecRestoreArrayRead(mech_.Dilatation(), &a));
      PetscCall(out_.WriteStepField("theta", buf.data(), 1, false));
      std::vector<int64_t> pairs;
      PetscCall(BrokenPairs(&pairs));
      PetscCall(out_.WriteStepPairs("broken_pairs", pairs));
    }
    PetscCall(out_.EndStep());
    if (csv_) {
      const CrackMeasure &m = rep.region[CRACK_TOTAL];
      std::fprintf(csv_, "%.10g,%.8g,%.8g,%.8g,%.8g,%.8g,%lld,%lld", t, m.length, m.area, m.volume, m.width, m.length * m.width, (long long)m.bonds, (long long)rep.damaged_points);
      for (int r = 0; r < 3; ++r) std::fprintf(csv_, ",%.8g,%.8g,%.8g", rep.region[r].length, rep.region[r].volume, rep.region[r].width);
      std::fprintf(csv_, ",%.10g\n", flow_.WaterLoss());
      std::fflush(csv_);
    }
  }
  PetscCall(PetscLogStagePop());
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::Progress(double t, bool force)
{
  PetscLogDouble now;
  PetscFunctionBeginUser;
  PetscCall(PetscTime(&now));
  if (progress_t0_ <= 0 && t > t_start_) progress_t0_ = t, progress_wall0_ = now; // the run's first step
  double dt_wall = now - last_progress_;
  PetscCallMPI(MPI_Bcast(&dt_wall, 1, MPI_DOUBLE, 0, comm_)); // one decision for all ranks
  if (!force && dt_wall < topt_.progress_interval) PetscFunctionReturn(0);
  last_progress_     = now;
  const double t_end = topt_.outputs.back(), elapsed = now - wall_start_;
  // Time left. Drying slows down like a diffusion, so the coupling intervals and flow steps grow
  // roughly geometrically: the rate is the wall time per unit of log t since this run's first
  // step (the last window alone swings by orders of magnitude, since the cost comes in
  // equilibria). Each output time still ahead forces an equilibrium, so the estimate is at least
  // that many of this run's mean equilibria. Unknown (-1) until either is measurable.
  double left = -1;
  if (t < t_end && t > t_start_) {
    if (t > 1.5 * progress_t0_) left = (now - progress_wall0_) / std::log(t / progress_t0_) * std::log(t_end / t);
    const PetscInt eq = n_equilibria_ - n_equilibria_run0_;
    if (eq > 0) left = std::max(left, (double)((PetscInt)topt_.outputs.size() - next_output_) * elapsed / eq);
  } else if (t >= t_end) left = 0;
  char left_s[32] = "?";
  if (left >= 0) std::snprintf(left_s, sizeof left_s, "~%.0f s", left);
  const PetscInt64 nb = topt_.coupling == COUPLING_FLOW_ONLY ? 0 : mech_.NumBrokenPairs();
  PetscCall(PetscPrintf(comm_, "t %9.4g s (%5.1f %%)  flow dt %8.3g s  steps %" PetscInt_FMT "  flow its %" PetscInt_FMT "/%" PetscInt_FMT "  equilibria %" PetscInt_FMT "  force sweeps %" PetscInt_FMT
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
  if (fs || g[0] > topt_.mech_dsp || at_out) {
    PetscCall(PetscLogStagePush(g_log.stage_mech));
    PetscCall(Equilibrate(t, fs ? u_eq->data() : nullptr));
    PetscCall(PetscLogStagePop());
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::Run()
{
  PetscFunctionBeginUser;
  const bool mech = topt_.coupling != COUPLING_FLOW_ONLY;
  const bool fs   = mech && topt_.coupling == COUPLING_TWO_WAY && topt_.fixed_stress_its > 0;
  double     t    = flow_.Time();
  t_start_        = t;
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
      PetscCall(Equilibrate(t, u_prev_eq_.data()));
      PetscCall(PetscLogStagePop());
    } else {
      at_out              = t + interval_ >= t_out * (1 - 1e-12);
      const double t_next = at_out ? t_out : t + interval_;
      PetscCall(PetscLogStagePush(g_log.stage_flow));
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
      PetscCall(PetscPrintf(comm_, "pdshrink: stopped by a signal during the equilibrium at t = %g s; resume with -time_restart %s/%s_checkpoint.h5 (it finishes that equilibrium first)\n", t, oopt_.dir,
                            oopt_.prefix));
      break;
    }
    if (at_out) {
      PetscCall(WriteOutput(t));
      ++next_output_;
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
    PetscCall(PetscPrintf(comm_, "Fixed-stress split: %" PetscInt_FMT " intervals, %" PetscInt_FMT " passes after the first (%.2f per interval), %" PetscInt_FMT " stopped at -time_fixed_stress_its %" PetscInt_FMT
                                 " above rtol; largest final relative P change %.3e, largest ratio of successive P changes %.4f, largest water-balance miss of a final pass %.3e of its loss\n",
                          fs_.intervals, fs_.passes, fs_.intervals ? (double)fs_.passes / fs_.intervals : 0.0, fs_.unconverged, topt_.fixed_stress_its, fs_.max_rel_change, fs_.max_ratio, fs_.max_imbalance));
  if (csv_) std::fclose(csv_);
  csv_ = nullptr;
  if (oopt_.enable) PetscCall(out_.Close());
  PetscCall(PrintRunSummary());
  PetscFunctionReturn(0);
}

} // namespace pdshrink

namespace pdshrink {

namespace {
herr_t WriteScalarAttr(hid_t obj, const char *name, double v)
{
  hid_t  sp  = H5Screate(H5S_SCALAR);
  hid_t  att = H5Acreate2(obj, name, H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, H5P_DEFAULT);
  herr_t st  = H5Awrite(att, H5T_NATIVE_DOUBLE, &v);
  H5Aclose(att);
  H5Sclose(sp);
  return st;
}
double ReadScalarAttr(hid_t obj, const char *name)
{
  double v   = NAN;
  hid_t  att = H5Aopen(obj, name, H5P_DEFAULT);
  if (att >= 0) {
    H5Aread(att, H5T_NATIVE_DOUBLE, &v);
    H5Aclose(att);
  }
  return v;
}
} // namespace

PetscErrorCode Simulation::WriteCheckpoint(double t)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.checkpoint, 0, 0, 0, 0));
  const std::string path = std::string(oopt_.dir) + "/" + oopt_.prefix + "_checkpoint.h5", tmp = path + ".tmp";
  PetscCall(out_.Attach(dom_));
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_mpio(fapl, comm_, MPI_INFO_NULL);
  hid_t file = H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
  H5Pclose(fapl);
  int ok = file >= 0, all = 0;
  PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, comm_));
  PetscCheck(all, comm_, PETSC_ERR_FILE_OPEN, "cannot create checkpoint %s", tmp.c_str());
  hid_t g = H5Gcreate2(file, "/state", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  FlowHistory hist;
  PetscCall(flow_.GetHistory(&hist));
  WriteScalarAttr(g, "time", t);
  WriteScalarAttr(g, "t_eq", t_eq_);
  WriteScalarAttr(g, "interval", interval_);
  WriteScalarAttr(g, "next_output", (double)next_output_);
  WriteScalarAttr(g, "n_equilibria", (double)n_equilibria_);
  WriteScalarAttr(g, "adr_its", (double)adr_its_);
  WriteScalarAttr(g, "n_global", (double)dom_.n_global);
  WriteScalarAttr(g, "coupling", (double)topt_.coupling);
  WriteScalarAttr(g, "flow_dt_next", hist.dt_next);
  WriteScalarAttr(g, "flow_dt_prev", hist.dt_prev);
  WriteScalarAttr(g, "flow_have_prev", hist.have_prev ? 1.0 : 0.0);
  WriteScalarAttr(g, "flow_loss", hist.loss);
  WriteScalarAttr(g, "n_particles", have_meso_ ? (double)meso_.particles.size() : 0.0);
  WriteScalarAttr(g, "pending_equilibrium", pending_eq_ ? 1.0 : 0.0);
  H5Gclose(g);
  PetscCall(out_.WriteNatural(file, "/state/P", hist.P.data(), 1, false));
  PetscCall(out_.WriteNatural(file, "/state/P_prev", hist.P_prev.data(), 1, false));
  PetscCall(out_.WriteNatural(file, "/state/sp_eq", sp_eq_.data(), 1, false));
  PetscCall(out_.WriteNatural(file, "/state/sp_check", sp_check_.data(), 1, false));
  PetscCall(out_.WriteNatural(file, "/state/theta_dot", theta_dot_.data(), 1, false));
  std::vector<double> u;
  PetscCall(LocalDisplacement(&u));
  PetscCall(out_.WriteNatural(file, "/state/u", u.data(), 3, false));
  if (pending_eq_) PetscCall(out_.WriteNatural(file, "/state/u_last_equilibrium", u_prev_eq_.data(), 3, false));
  // Broken bonds as pairs of natural ids (each pair once), so any rank count can read them.
  std::vector<int64_t> pairs;
  PetscCall(BrokenPairs(&pairs));
  PetscCall(out_.WritePairs(file, "/state/broken_pairs", pairs));
  if (have_meso_) PetscCall(MesoWriteHDF5(file, meso_));
  PetscCall(out_.WriteOptionsAttribute(file));
  H5Fclose(file);
  PetscCallMPI(MPI_Barrier(comm_));
  if (!dom_.rank) PetscCheck(std::rename(tmp.c_str(), path.c_str()) == 0, PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot rename %s", tmp.c_str());
  PetscCallMPI(MPI_Barrier(comm_));
  // The restarted run rebuilds the flow preconditioner; so does this run, so both continue alike.
  PetscCall(flow_.ResetPreconditioner());
  PetscCall(PetscLogEventEnd(g_log.checkpoint, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::ReadCheckpoint(const char *path)
{
  PetscFunctionBeginUser;
  PetscCall(out_.Attach(dom_));
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_mpio(fapl, comm_, MPI_INFO_NULL);
  hid_t file = H5Fopen(path, H5F_ACC_RDONLY, fapl);
  H5Pclose(fapl);
  int ok = file >= 0, all = 0;
  PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, comm_));
  PetscCheck(all, comm_, PETSC_ERR_FILE_OPEN, "cannot open checkpoint %s as HDF5", path);
  hid_t g = H5Gopen2(file, "/state", H5P_DEFAULT);
  PetscCheck(g >= 0, comm_, PETSC_ERR_FILE_UNEXPECTED, "%s is not a pdshrink checkpoint (no /state)", path);
  const double t = ReadScalarAttr(g, "time");
  PetscCheck(ReadScalarAttr(g, "n_global") == (double)dom_.n_global, comm_, PETSC_ERR_USER_INPUT, "checkpoint %s holds %g points, this scene %" PetscInt_FMT ": use the options it was written with", path,
             ReadScalarAttr(g, "n_global"), dom_.n_global);
  PetscCheck(ReadScalarAttr(g, "coupling") == (double)topt_.coupling, comm_, PETSC_ERR_USER_INPUT, "checkpoint %s was written with another -time_coupling", path);
  PetscCheck(ReadScalarAttr(g, "n_particles") == (have_meso_ ? (double)meso_.particles.size() : 0.0), comm_, PETSC_ERR_USER_INPUT, "checkpoint %s was written with another meso-structure", path);
  t_eq_          = ReadScalarAttr(g, "t_eq");
  interval_      = ReadScalarAttr(g, "interval");
  next_output_   = (PetscInt)ReadScalarAttr(g, "next_output");
  n_equilibria_  = (PetscInt)ReadScalarAttr(g, "n_equilibria");
  n_equilibria_run0_ = n_equilibria_;
  adr_its_       = (PetscInt)ReadScalarAttr(g, "adr_its");
  adr_its_restart_ = adr_its_ - (PetscInt)mech_.ForceSweeps();
  FlowHistory hist;
  hist.t         = t;
  last_checkpoint_sim_ = t; // the checkpoint cadence continues as in the run that wrote it
  hist.dt_next   = ReadScalarAttr(g, "flow_dt_next");
  hist.dt_prev   = ReadScalarAttr(g, "flow_dt_prev");
  hist.have_prev = ReadScalarAttr(g, "flow_have_prev") != 0;
  hist.loss      = ReadScalarAttr(g, "flow_loss");
  pending_eq_    = ReadScalarAttr(g, "pending_equilibrium") == 1.0; // absent (NaN) in older files: no
  H5Gclose(g);
  const PetscInt n = dom_.n_owned;
  hist.P.resize(n);
  hist.P_prev.resize(n);
  PetscCall(out_.ReadNatural(file, "/state/P", 1, hist.P.data()));
  PetscCall(out_.ReadNatural(file, "/state/P_prev", 1, hist.P_prev.data()));
  PetscCall(out_.ReadNatural(file, "/state/sp_eq", 1, sp_eq_.data()));
  sp_check_.resize(n);
  PetscCall(out_.ReadNatural(file, "/state/sp_check", 1, sp_check_.data()));
  PetscCall(out_.ReadNatural(file, "/state/theta_dot", 1, theta_dot_.data()));
  std::vector<double> u(3 * n);
  PetscCall(out_.ReadNatural(file, "/state/u", 3, u.data()));
  if (pending_eq_) {
    u_prev_eq_.resize(3 * n);
    PetscCall(out_.ReadNatural(file, "/state/u_last_equilibrium", 3, u_prev_eq_.data()));
  }
  std::unordered_set<int64_t> broken;
  {
    hid_t   ds = H5Dopen2(file, "/state/broken_pairs", H5P_DEFAULT);
    hid_t   fs = H5Dget_space(ds);
    hsize_t dims[2];
    H5Sget_simple_extent_dims(fs, dims, nullptr);
    std::vector<int64_t> pairs(2 * dims[0] + 2);
    hid_t                xfer = H5Pcreate(H5P_DATASET_XFER);
    H5Pset_dxpl_mpio(xfer, H5FD_MPIO_COLLECTIVE);
    if (dims[0]) H5Dread(ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, xfer, pairs.data());
    H5Pclose(xfer);
    H5Sclose(fs);
    H5Dclose(ds);
    const int64_t N = dom_.n_global;
    for (hsize_t p = 0; p < dims[0]; ++p) broken.insert(pairs[2 * p] * N + pairs[2 * p + 1]);
  }
  H5Fclose(file);
  PetscCall(flow_.SetHistory(hist));
  if (topt_.coupling == COUPLING_TWO_WAY) PetscCall(flow_.SetDilatationRate(theta_dot_.data()));
  if (topt_.coupling != COUPLING_FLOW_ONLY) {
    const Lattice &lat = dom_.lattice;
    const int64_t  N   = dom_.n_global;
    PetscInt64     nb  = 0;
    PetscCall(mech_.BreakBondsIf(
      [&](const double *xi, const double *xj) {
        int a[3], b[3];
        lat.CellOf(xi, &a[0], &a[1], &a[2]);
        lat.CellOf(xj, &b[0], &b[1], &b[2]);
        int64_t p = lat.NaturalId(a[0], a[1], a[2]), q = lat.NaturalId(b[0], b[1], b[2]);
        if (p > q) std::swap(p, q);
        return broken.count(p * N + q) > 0;
      },
      &nb));
    PetscCall(mech_.SetDisplacement(u.data()));
    // s* of the last equilibrium, so outputs written before the next equilibrium are consistent.
    PetscCall(mech_.SetHygralInput(sp_eq_.data()));
    if (fopt_.crack_flow == CRACK_FLOW_CUBIC) PetscCall(UpdateCrackFlow()); // the factors of the last equilibrium
  }
  PetscCall(PetscPrintf(comm_, "Restart from %s at t = %g s: %zu broken bond pairs, next output %" PetscInt_FMT "%s\n", path, t, broken.size(), next_output_,
                        pending_eq_ ? "; the equilibrium at this time was interrupted and runs first" : ""));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
