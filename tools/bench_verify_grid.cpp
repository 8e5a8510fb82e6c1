// Speed against error on the verification problems with analytic or independent answers (issue 14,
// part (a) of the speed-against-error report; part (b), the coupled scene, is tools/speed_error_grid.sh).
// A grid of settings x lattice spacings on each problem, one row per run in a CSV:
//   shrink  free hygral shrinkage of a box with a stiff sphere (3 x 2 x 2 mm): the exact field
//           u = s* (x - centroid) (test_mech_hygral); error max|u - u_exact| / max|u_exact|, the
//           solver's error alone (the lattice represents it exactly);
//   lame    the Lame problem (include/pdshrink/reference/lame.h): error the larger deviation of the
//           two fitted interface pressures from the closed form (the monopole, which converges with
//           dx); the pointwise rms of the matrix field (with the lattice's cubic part) is error2;
//   flow    the paper's radial drying (include/pdshrink/reference/radial_drying.h, RH 50 %, 9 mm,
//           the paper files' -flow_boundary surface unless a setting says otherwise): error the
//           water loss at -bench_flow_time against the FD reference (Richardson in time), error2
//           the same signed;
//   notched the single-edge-notched bar under fixed grips (notched_study.h): error the peak load
//           against the same lattice's breaking in passes at rtol 1e-8; error2 against LEFM (Tada, signed),
//           which the PD approaches only as dx -> 0 (tools/bench_notched.cpp);
//   consolidation  the free paste bar drained at both ends, coupled two-way (consolidation_bar.h):
//           error the water loss at T_v = 0.1 against Terzaghi's series; error2 against the flow
//           alone with C_eff, the coupling's own error (signed).
// Mechanics settings: the spec's ADR at rtol 1e-3 ... 1e-8, the stiffness-damped ADR (beta 0.1, the
// paper files', and 0.25), the fictitious mass of the stability bound (-mech_adr_mass bound), the Newton-Krylov path (CG + GAMG on the near-neighbour matrix). Flow
// settings: implicit adaptive at -flow_dS_max 0.05 ... 0.005, the shell boundary, explicit Euler at
// 0.1 s. Coupling settings (consolidation): -time_mech_dsp. Breaking settings (notched): passes or during, the gate -mech_break_rtol, rtol. Each run's wall time is its solve alone (set-up excluded); applications are force sweeps +
// Krylov products with a bond operator (mechanics), Newton + Krylov iterations (implicit flow) or
// steps (explicit flow). tools/speed_error_verify.py turns the CSV into a table, the Pareto front
// per problem (wall time against error) and a plot.
//
//   mpirun -n 2 build/bench_verify_grid [-bench_problems shrink,lame,flow,notched,consolidation] [-bench_csv FILE]
//      [-bench_lame_dx 0.25,0.1875,0.15,0.125] [-bench_shrink_dx 0.1] [-bench_flow_dx 0.4,0.3,0.2] [-bench_flow_time 1800]
//      [-bench_flow_explicit_dx 0.4] [-bench_notched_dx 0.3,0.15]
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include <petscsys.h>

#include "pdshrink/log.h"
#include "pdshrink/reference/consolidation_bar.h"
#include "pdshrink/reference/free_shrinkage.h"
#include "pdshrink/reference/lame.h"
#include "pdshrink/reference/notched_study.h"
#include "pdshrink/reference/radial_drying.h"

using namespace pdshrink;

static const char help[] =
  "Speed against error of the solver settings on the verification problems (free shrinkage, Lame, radial drying, notched bar, coupled consolidation).\n"
  "Run:  mpirun -n 2 ./bench_verify_grid [options]\n"
  "  -bench_problems shrink,lame,flow,notched,consolidation   problems to run (default all five)\n"
  "  -bench_csv FILE                    CSV of the runs, rewritten after each run (default verify_grid.csv)\n"
  "  -bench_shrink_dx a,b               lattice spacings of the shrinking box [mm] (default 0.1)\n"
  "  -bench_lame_dx a,b,c               lattice spacings of the Lame problem [mm] (default 0.25,0.1875,0.15,0.125: a/dx 6 to 12)\n"
  "  -bench_flow_dx a,b,c               lattice spacings of the radial drying [mm] (default 0.4,0.3,0.2)\n"
  "  -bench_flow_time t                 time of the water-loss comparison [s], > 0 (default 1800)\n"
  "  -bench_notched_dx a,b             lattice spacings of the notched bar [mm] (default 0.3,0.15)\n"
  "  -bench_flow_explicit_dx a,b        spacings at which the explicit 0.1 s flow runs too [mm] (default 0.4: 18,000 steps to 1800 s)\n";

namespace {

enum Problem { PROB_SHRINK, PROB_LAME, PROB_FLOW, PROB_NOTCHED, PROB_CONSOLIDATION };
const char *const Problems[] = {"shrink", "lame", "flow", "notched", "consolidation", "Problem", "PROB_", nullptr};

struct Row {
  std::string problem, setting, reference = "analytic"; // what error is against: "analytic" (or an independent solution) or "lattice" (a tight run on the same lattice)
  double      dx = 0, wall = 0, error = 0, error2 = 0;
  PetscInt64  points = 0, applications = 0, iterations = 0;
};

/// A labelled change of the options O (MechOptions, FlowOptions) from their defaults.
template <class O> struct Setting {
  const char                *label;
  std::function<void(O *)>   apply;
};
using MechSetting = Setting<MechOptions>;
using FlowSetting = Setting<FlowOptions>;

const std::vector<MechSetting> &MechSettings()
{
  static const std::vector<MechSetting> s = {
    {"ADR rtol 1e-3", [](MechOptions *o) { o->rtol = 1e-3; }},
    {"ADR rtol 1e-4", [](MechOptions *o) { o->rtol = 1e-4; }},
    {"ADR rtol 1e-5", [](MechOptions *o) { o->rtol = 1e-5; }},
    {"ADR rtol 1e-6 (spec)", [](MechOptions *o) { o->rtol = 1e-6; }},
    {"ADR rtol 1e-8", [](MechOptions *o) { o->rtol = 1e-8; }},
    {"ADR rtol 1e-6, beta 0.1 (paper files)", [](MechOptions *o) { o->rtol = 1e-6, o->adr_stiffness_damping = 0.1; }},
    {"ADR rtol 1e-6, beta 0.25", [](MechOptions *o) { o->rtol = 1e-6, o->adr_stiffness_damping = 0.25; }},
    {"ADR rtol 1e-6, mass bound", [](MechOptions *o) { o->rtol = 1e-6, o->adr_mass = MECH_ADR_MASS_BOUND; }},
    {"ADR rtol 1e-6, beta 0.1, mass bound", [](MechOptions *o) { o->rtol = 1e-6, o->adr_stiffness_damping = 0.1, o->adr_mass = MECH_ADR_MASS_BOUND; }},
    {"Newton-CG GAMG, rtol 1e-6", [](MechOptions *o) { o->rtol = 1e-6, o->solver = MECH_SOLVER_NEWTON, o->newton_pmat = MECH_PMAT_NEAR; }},
  };
  return s;
}

/// Free shrinkage of the 3 x 2 x 2 mm box with a stiff sphere (no shell, surface correction): ADR
/// (or Newton) from u = 0 against the exact homogeneous contraction about the centroid.
PetscErrorCode RunShrink(MPI_Comm comm, double dx, const MechOptions &opt, Row *row)
{
  PetscFunctionBeginUser;
  const double          s_star = -1e-3;
  reference::SpherePhase sph;
  sph.c[0] = 1.5, sph.c[1] = 1.0, sph.c[2] = 1.0, sph.a = 0.65;
  Domain d;
  PetscCall(reference::BuildBox(comm, 3.0, 2.0, 2.0, dx, 0, true, &sph, &d));
  Materials mat;
  Mechanics mech;
  PetscCall(mech.Setup(d, mat, opt));
  PetscCall(mech.SetFreeStretch(s_star));
  PetscCallMPI(MPI_Barrier(comm));
  const double t0 = MPI_Wtime();
  PetscCall(mech.Relax());
  PetscCallMPI(MPI_Barrier(comm));
  row->wall = MPI_Wtime() - t0;
  PetscCall(reference::ContractionError(d, mech, s_star, &row->error));
  row->points       = (PetscInt64)d.n_specimen_points;
  row->applications = mech.OperatorApplications();
  row->iterations   = mech.Iterations();
  PetscFunctionReturn(0);
}

PetscErrorCode RunLame(MPI_Comm comm, double dx, const MechOptions &opt, Row *row)
{
  PetscFunctionBeginUser;
  reference::lame::Fit f;
  PetscCall(reference::lame::Solve(comm, dx, opt, &f));
  row->wall         = f.seconds;
  row->error        = std::max(std::fabs(f.p_incl / f.p_exact - 1), std::fabs(f.p_shear / f.p_exact - 1));
  row->error2       = f.rms_m;
  row->points       = f.points;
  row->applications = f.applications;
  row->iterations   = f.its;
  PetscFunctionReturn(0);
}

const std::vector<FlowSetting> &FlowSettings()
{
  static const std::vector<FlowSetting> s = {
    {"implicit dS_max 0.05", [](FlowOptions *o) { o->dS_max = 0.05; }},
    {"implicit dS_max 0.02 (default)", [](FlowOptions *o) { o->dS_max = 0.02; }},
    {"implicit dS_max 0.01", [](FlowOptions *o) { o->dS_max = 0.01; }},
    {"implicit dS_max 0.005", [](FlowOptions *o) { o->dS_max = 0.005; }},
    {"implicit dS_max 0.02, shell boundary", [](FlowOptions *o) { o->dS_max = 0.02, o->boundary = FLOW_BOUNDARY_SHELL; }},
    {"explicit 0.1 s", [](FlowOptions *o) { o->scheme = FLOW_EXPLICIT, o->dt_explicit = 0.1; }},
  };
  return s;
}

const std::vector<MechSetting> &NotchedSettings()
{
  static const std::vector<MechSetting> s = {
    {"passes, rtol 1e-8 (reference)", [](MechOptions *o) { o->rtol = 1e-8, o->break_mode = MECH_BREAK_PASSES; }},
    {"passes, rtol 1e-6", [](MechOptions *o) { o->rtol = 1e-6, o->break_mode = MECH_BREAK_PASSES; }},
    {"during, rtol 1e-6, gate 1e-2 (default)", [](MechOptions *o) { o->rtol = 1e-6; }},
    {"during, rtol 1e-6, gate 1e-3", [](MechOptions *o) { o->rtol = 1e-6, o->break_rtol = 1e-3; }},
    {"during, rtol 1e-6, gate 1e-1", [](MechOptions *o) { o->rtol = 1e-6, o->break_rtol = 1e-1; }},
    {"during, rtol 1e-4", [](MechOptions *o) { o->rtol = 1e-4; }},
    {"during, rtol 1e-6, beta 0.1 (paper files)", [](MechOptions *o) { o->rtol = 1e-6, o->adr_stiffness_damping = 0.1; }},
    {"during, rtol 1e-6, mass bound", [](MechOptions *o) { o->rtol = 1e-6, o->adr_mass = MECH_ADR_MASS_BOUND; }},
    {"during, rtol 1e-6, beta 0.1, mass bound", [](MechOptions *o) { o->rtol = 1e-6, o->adr_stiffness_damping = 0.1, o->adr_mass = MECH_ADR_MASS_BOUND; }},
  };
  return s;
}

/// The single-edge-notched bar (notched_study.h) without the compliance solves: the peak load.
PetscErrorCode RunNotched(MPI_Comm comm, double dx, const MechOptions &opt, notched::Result *res)
{
  PetscFunctionBeginUser;
  notched::Study st;
  st.mech       = opt;
  st.compliance = false;
  PetscCall(notched::Run(comm, st, dx, res));
  PetscFunctionReturn(0);
}

/// The coupled consolidation bar (consolidation_bar.h) to T_v = 0.1 (70 % consolidated): the flow
/// alone with C_eff (the uncoupled equivalent), then the two-way coupling at -time_mech_dsp f |Pb|.
struct CouplingSetting : MechSetting {
  double dsp_over_Pb; // 0: the flow-only equivalent
  CouplingSetting(const char *l, double f, std::function<void(MechOptions *)> a) : MechSetting{l, std::move(a)}, dsp_over_Pb(f) {}
};

const std::vector<CouplingSetting> &CouplingSettings()
{
  static const std::vector<CouplingSetting> s = {
    {"flow alone with C_eff (the uncoupled equivalent)", 0, [](MechOptions *) {}},
    {"two-way, dsp 0.08 |Pb|", 0.08, [](MechOptions *) {}},
    {"two-way, dsp 0.04 |Pb|", 0.04, [](MechOptions *) {}},
    {"two-way, dsp 0.02 |Pb|", 0.02, [](MechOptions *) {}},
    {"two-way, dsp 0.01 |Pb|", 0.01, [](MechOptions *) {}},
    {"two-way, dsp 0.02 |Pb|, rtol 1e-4", 0.02, [](MechOptions *o) { o->rtol = 1e-4; }},
    {"two-way, dsp 0.02 |Pb|, beta 0.1", 0.02, [](MechOptions *o) { o->adr_stiffness_damping = 0.1; }},
    {"two-way, dsp 0.02 |Pb|, mass bound", 0.02, [](MechOptions *o) { o->adr_mass = MECH_ADR_MASS_BOUND; }},
  };
  return s;
}

PetscErrorCode WriteCsv(MPI_Comm comm, const char *path, const std::vector<Row> &rows)
{
  PetscFunctionBeginUser;
  PetscMPIInt rank;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  int ok = 1;
  if (rank == 0) {
    FILE *fp = std::fopen(path, "w");
    if (!fp) ok = 0;
    else {
      std::fprintf(fp, "problem,setting,dx_mm,points,applications,iterations,wall_s,error,error2,reference\n");
      for (const Row &r : rows)
        std::fprintf(fp, "%s,\"%s\",%g,%lld,%lld,%lld,%.4f,%.6e,%.6e,%s\n", r.problem.c_str(), r.setting.c_str(), r.dx, (long long)r.points, (long long)r.applications, (long long)r.iterations, r.wall,
                     r.error, r.error2, r.reference.c_str());
      if (std::fclose(fp) != 0) ok = 0;
    }
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm));
  PetscCheck(ok, comm, PETSC_ERR_FILE_WRITE, "bench_verify_grid: cannot write %s", path);
  PetscFunctionReturn(0);
}

PetscErrorCode Report(MPI_Comm comm, const Row &r)
{
  PetscFunctionBeginUser;
  PetscCall(PetscPrintf(comm, "%-7s %-40s dx %6.4f  points %8lld  applications %7lld  iterations %7lld  wall %8.3f s  error %.3e  error2 %.3e\n", r.problem.c_str(), r.setting.c_str(), r.dx,
                        (long long)r.points, (long long)r.applications, (long long)r.iterations, r.wall, r.error, r.error2));
  PetscFunctionReturn(0);
}

} // namespace

int main(int argc, char **argv)
{
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  PetscCall(LogRegister());
  MPI_Comm  comm = PETSC_COMM_WORLD;
  PetscEnum probs[5] = {(PetscEnum)PROB_SHRINK, (PetscEnum)PROB_LAME, (PetscEnum)PROB_FLOW, (PetscEnum)PROB_NOTCHED, (PetscEnum)PROB_CONSOLIDATION};
  PetscInt  nprob    = 5;
  PetscReal shrink_dx[8] = {0.1}, lame_dx[8] = {0.25, 0.1875, 0.15, 0.125}, flow_dx[8] = {0.4, 0.3, 0.2}, t_flow = 1800;
  PetscReal expl_dx[8] = {0.4}, notched_dx[8] = {0.3, 0.15};
  PetscInt  n_sdx = 8, n_ldx = 8, n_fdx = 8, n_edx = 8, n_ndx = 8;
  char      csv[PETSC_MAX_PATH_LEN] = "verify_grid.csv";
  PetscBool set_p, set_s, set_l, set_f, set_e, set_n;
  PetscOptionsBegin(comm, "", "Speed against error on the verification problems", "");
  PetscCall(PetscOptionsEnumArray("-bench_problems", "Problems to run", "", Problems, probs, &nprob, &set_p));
  PetscCall(PetscOptionsString("-bench_csv", "CSV of the runs", "", csv, csv, sizeof(csv), nullptr));
  PetscCall(PetscOptionsRealArray("-bench_shrink_dx", "Lattice spacings of the shrinking box [mm], > 0", "", shrink_dx, &n_sdx, &set_s));
  PetscCall(PetscOptionsRealArray("-bench_lame_dx", "Lattice spacings of the Lame problem [mm], > 0", "", lame_dx, &n_ldx, &set_l));
  PetscCall(PetscOptionsRealArray("-bench_flow_dx", "Lattice spacings of the radial drying [mm], > 0", "", flow_dx, &n_fdx, &set_f));
  PetscCall(PetscOptionsRealArray("-bench_flow_explicit_dx", "Spacings at which the explicit 0.1 s flow runs too [mm]", "", expl_dx, &n_edx, &set_e));
  PetscCall(PetscOptionsRealArray("-bench_notched_dx", "Lattice spacings of the notched bar [mm]: L/dx even, w/dx and a/dx whole", "", notched_dx, &n_ndx, &set_n));
  PetscCall(PetscOptionsReal("-bench_flow_time", "Time of the water-loss comparison [s], > 0", "", t_flow, &t_flow, nullptr));
  PetscOptionsEnd();
  if (!set_p) nprob = 5;
  if (!set_s) n_sdx = 1;
  if (!set_l) n_ldx = 4;
  if (!set_f) n_fdx = 3;
  if (!set_e) n_edx = 1;
  if (!set_n) n_ndx = 2;
  bool good = t_flow > 0 && n_sdx > 0 && n_ldx > 0 && n_fdx > 0 && n_ndx > 0;
  for (PetscInt k = 0; k < n_ndx; ++k) good = good && notched_dx[k] > 0;
  for (PetscInt k = 0; k < n_sdx; ++k) good = good && shrink_dx[k] > 0;
  for (PetscInt k = 0; k < n_ldx; ++k) good = good && lame_dx[k] > 0;
  for (PetscInt k = 0; k < n_fdx; ++k) good = good && flow_dx[k] > 0;
  PetscCheck(good, comm, PETSC_ERR_USER_INPUT, "bench_verify_grid: lattice spacings must be > 0 and -bench_flow_time > 0");

  std::vector<Row> rows;
  auto             emit = [&](const Row &r) -> PetscErrorCode { // print the run, then rewrite the CSV with it
    PetscFunctionBeginUser;
    PetscCall(Report(comm, r));
    rows.push_back(r);
    PetscCall(WriteCsv(comm, csv, rows));
    PetscFunctionReturn(0);
  };
  for (PetscInt q = 0; q < nprob; ++q) {
    const Problem p = (Problem)probs[q];
    if (p == PROB_SHRINK || p == PROB_LAME) {
      const PetscReal *dxs = p == PROB_SHRINK ? shrink_dx : lame_dx;
      const PetscInt   ndx = p == PROB_SHRINK ? n_sdx : n_ldx;
      for (PetscInt k = 0; k < ndx; ++k)
        for (const MechSetting &s : MechSettings()) {
          MechOptions opt;
          s.apply(&opt);
          Row r;
          r.problem = Problems[p], r.setting = s.label, r.dx = dxs[k];
          PetscCall(p == PROB_SHRINK ? RunShrink(comm, dxs[k], opt, &r) : RunLame(comm, dxs[k], opt, &r));
          PetscCall(emit(r));
        }
    } else if (p == PROB_CONSOLIDATION) {
      // error: the water loss against Terzaghi's series; error2: against the flow alone with C_eff
      // (signed), which carries the same PD flow error (+2.1 % at dx 0.2), so error2 is the coupling's own.
      namespace cb = reference::consolidation_bar;
      Materials    mat;
      const double t    = 0.1 * cb::kL * cb::kL / cb::Diffusivity(mat);
      const double Pb   = KelvinPressure(cb::kRh, FlowOptions().temperature);
      double       loss_flow = 0, loss_ref = 0, centre_ref = 0;
      for (const CouplingSetting &s : CouplingSettings()) {
        MechOptions mo;
        s.apply(&mo);
        cb::BarRun run;
        if (s.dsp_over_Pb == 0) { // the first setting: the references of the others
          PetscCall(cb::RunBar(comm, 1.0, COUPLING_FLOW_ONLY, cb::StorageEff(mat), t, mo, &run));
          loss_flow = run.loss;
          cb::Terzaghi(mat, run.Pb, t, &loss_ref, &centre_ref);
        } else PetscCall(cb::RunBar(comm, s.dsp_over_Pb * std::fabs(Pb), COUPLING_TWO_WAY, 0, t, mo, &run));
        Row r;
        r.problem = "consolidation", r.setting = s.label, r.dx = cb::kDx;
        r.wall = run.wall, r.points = (PetscInt64)std::llround(cb::kW * cb::kW * cb::kL / std::pow(cb::kDx, 3)), r.applications = run.applications, r.iterations = run.applications;
        r.error  = std::fabs(run.loss / loss_ref - 1);
        r.error2 = run.loss / loss_flow - 1;
        PetscCall(emit(r));
      }
    } else if (p == PROB_NOTCHED) {
      // error: the peak against the same lattice's passes at rtol 1e-8 (the first setting); error2:
      // against LEFM (Tada's SENT factor, plane strain), which the PD approaches only as dx -> 0.
      notched::Study     st0;
      const PasteParams &pp   = st0.mat.paste;
      const double       sig  = std::sqrt(pp.E / (1 - pp.nu * pp.nu) * pp.G0) / (std::sqrt(M_PI * st0.a) * notched::TadaSENT(st0.a / st0.w));
      const double       P_lefm = sig * st0.w * st0.w; // LEFM breaking load of the bar (Tada, plane strain) [N]
      for (PetscInt k = 0; k < n_ndx; ++k) {
        double peak_ref = 0;
        for (const MechSetting &s : NotchedSettings()) {
          MechOptions opt;
          s.apply(&opt);
          notched::Result res;
          PetscCall(RunNotched(comm, notched_dx[k], opt, &res));
          if (peak_ref == 0) peak_ref = res.peak;
          Row r;
          r.problem = "notched", r.setting = s.label, r.dx = notched_dx[k], r.reference = "lattice";
          r.wall = res.seconds_peak, r.points = res.points, r.applications = res.sweeps, r.iterations = res.steps;
          r.error  = std::fabs(res.peak / peak_ref - 1);
          r.error2 = res.peak / P_lefm - 1; // signed
          PetscCall(emit(r));
        }
      }
    } else {
      FlowOptions fo0;
      fo0.boundary = FLOW_BOUNDARY_SURFACE;
      const double              diameter = 9;
      const std::vector<double> times    = {t_flow};
      bool                      ok       = true;
      // FD: 1000 graded cells, dt_rel 0.005 and its half, extrapolated (bench_flow_boundary's reference).
      const std::vector<double> ref = reference::radial::FdReferenceLoss(0.5 * diameter, fo0, 1000, 0.005, true, times, &ok);
      PetscCheck(ok, comm, PETSC_ERR_CONV_FAILED, "bench_verify_grid: the FD reference did not converge");
      PetscCall(PetscPrintf(comm, "flow    FD reference: water loss %.7f per unit volume at %g s\n", ref[0], t_flow));
      for (PetscInt k = 0; k < n_fdx; ++k)
        for (const FlowSetting &s : FlowSettings()) {
          FlowOptions fo = fo0;
          s.apply(&fo);
          bool listed = false;
          for (PetscInt e = 0; e < n_edx; ++e) listed = listed || std::fabs(expl_dx[e] - flow_dx[k]) <= 1e-9 * flow_dx[k];
          if (fo.scheme == FLOW_EXPLICIT && !listed) continue;
          reference::radial::Run run;
          PetscCall(reference::radial::RunPd(comm, diameter, flow_dx[k], 7, fo.boundary, fo, times, &run));
          Row r;
          r.problem = "flow", r.setting = s.label, r.dx = flow_dx[k];
          r.wall = run.wall, r.points = run.points, r.iterations = run.steps;
          r.applications = fo.scheme == FLOW_EXPLICIT ? run.steps : run.nits + run.lits;
          r.error2       = run.loss[0] / ref[0] - 1; // signed: the time and the space errors can cancel
          r.error        = std::fabs(r.error2);
          PetscCall(emit(r));
        }
    }
  }
  PetscCall(PetscPrintf(comm, "bench_verify_grid: %zu runs in %s\n", rows.size(), csv));
  PetscCall(PetscFinalize());
  return 0;
}
