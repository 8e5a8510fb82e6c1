#include "pdshrink/config.h"

#include <unistd.h>

#include <cerrno>
#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "pdshrink/kernels_flow.h"

namespace pdshrink {

const char *const kDefaultScene = "-geom_diameter 6 -geom_height 6 -geom_dx 0.3 -meso_shape sphere -meso_fraction 0.4 -meso_diameter 2 -meso_seed 1 "
                                  "-meso_gap_particles 0.1 -meso_gap_surface 0.1 -paste_gamma_factor 3 -time_outputs 60,300 -out_dir pdshrink_out";

void SetSceneDefaults(GeomOptions *geom, MesoOptions *meso, Materials *mat, TimeOptions *time)
{
  geom->specimen.type     = SPECIMEN_CYLINDER;
  geom->specimen.diameter = 6;
  geom->specimen.height   = 6;
  geom->dx                = 0.3;
  meso->shapes            = {SHAPE_SPHERE};
  meso->fraction          = 0.4;
  meso->diameter          = 2;
  meso->seed              = 1;
  meso->gap_particles     = 0.1;
  meso->gap_surface       = 0.1;
  mat->paste.gamma_factor = 3;
  time->outputs           = {60, 300};
}

namespace {
// Boolean options of pdshrink: the only ones that may appear without a value.
const char *const kFlags[] = {"time_fixed_stress_monitor",
                              "flow_linear",
                              "flow_extrapolate",
                              "flow_monitor",
                              "flow_reproducible",
                              "out_enable",
                              "geom_calibrate",
                              "geom_surface_correction",
                              "mech_monitor",
                              "mech_converged_reason",
                              "mech_error_if_not_converged",
                              "mech_break_fused",
                              "mech_remove_rigid",
                              "mech_point_groups",
                              "mech_skip_empty_entries",
                              "meso_none",
                              "part_contiguous",
                              nullptr};
// Integer options of pdshrink (PetscInt: 32 bits).
const char *const kIntegers[] = {"time_fixed_stress_its", "flow_max_it",    "flow_lag_preconditioner", "geom_shell_layers", "mech_max_it", "mech_monitor_interval",
                                 "mech_max_passes",       "mech_break_max", "mech_break_interval",     "meso_seed",         "part_block",  "part_seed",
                                 "part_ufactor",          nullptr};
// Families of pdshrink's options (the flow solver's PETSc options excepted).
const char *const kFamilies[] = {"geom_", "part_", "out_", "paste_", "agg_", "itz_", "meso_", "flow_", "mech_", "time_", "run_", nullptr};

bool InList(const char *name, const char *const *list)
{
  for (int k = 0; list[k]; ++k)
    if (!std::strcmp(name, list[k])) return true;
  return false;
}

} // namespace

bool IsSolverOption(const char *name)
{
  static const char *const pre[] = {"flow_ksp_", "flow_pc_", "flow_mg_", "mech_newton_ksp_", "mech_newton_pc_", "mech_newton_mg_", nullptr};
  for (int k = 0; pre[k]; ++k)
    if (!std::strncmp(name, pre[k], std::strlen(pre[k]))) return true;
  return false;
}

namespace {

bool IsPdshrinkOption(const char *name)
{
  if (IsSolverOption(name)) return false;
  if (!std::strcmp(name, "restart")) return true;
  for (int k = 0; kFamilies[k]; ++k)
    if (!std::strncmp(name, kFamilies[k], std::strlen(kFamilies[k]))) return true;
  return false;
}

// Parse an integer as PETSc would take a real: decimal or 0x hexadecimal, optional sign, nothing
// after it. false when it is not an integer or does not fit [INT_MIN, INT_MAX].
bool ParseInt(const char *s, long long *v, bool *overflow)
{
  *overflow     = false;
  const char *p = s;
  while (*p == ' ') ++p;
  const bool  neg  = *p == '-';
  const char *q    = (*p == '-' || *p == '+') ? p + 1 : p;
  const int   base = (q[0] == '0' && (q[1] == 'x' || q[1] == 'X')) ? 16 : 10;
  if (!*q || *q == ' ') return false;
  errno                  = 0;
  char              *end = nullptr;
  unsigned long long u   = std::strtoull(q, &end, base);
  if (end == q) return false;
  while (*end == ' ') ++end;
  if (*end) return false;
  if (errno == ERANGE || u > (unsigned long long)INT_MAX + (neg ? 1ull : 0ull)) {
    *overflow = true;
    return false;
  }
  *v = neg ? -(long long)u : (long long)u;
  return true;
}

bool ParseInterval(const char *iv, bool *lo_open, double *lo, double *hi, bool *hi_open)
{
  char a = 0, b = 0, slo[32] = "", shi[32] = "";
  if (std::sscanf(iv, " %c %31[^,], %31[^])] %c", &a, slo, shi, &b) != 4) return false;
  *lo_open = a == '(';
  *hi_open = b == ')';
  *lo      = std::strstr(slo, "inf") ? (slo[0] == '-' ? -INFINITY : INFINITY) : std::atof(slo);
  *hi      = std::strstr(shi, "inf") ? (shi[0] == '-' ? -INFINITY : INFINITY) : std::atof(shi);
  return true;
}
} // namespace

PetscErrorCode CheckRange(MPI_Comm comm, const char *name, double v, const char *interval, const char *unit, const char *why)
{
  bool   lo_open = false, hi_open = false;
  double lo = 0, hi = 0;
  PetscFunctionBeginUser;
  PetscCheck(ParseInterval(interval, &lo_open, &lo, &hi, &hi_open), PETSC_COMM_SELF, PETSC_ERR_PLIB, "CheckRange: bad interval '%s'", interval);
  const bool ok = !std::isnan(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi) && (std::isfinite(v) || std::isinf(lo) || std::isinf(hi));
  if (ok) PetscFunctionReturn(0);
  const char *sp = unit && unit[0] ? " " : "";
  char        what[128];
  if (std::isinf(hi) && !std::isinf(lo)) std::snprintf(what, sizeof what, "be %s %g%s%s", lo_open ? ">" : ">=", lo, sp, unit ? unit : "");
  else if (std::isinf(lo) && !std::isinf(hi)) std::snprintf(what, sizeof what, "be %s %g%s%s", hi_open ? "<" : "<=", hi, sp, unit ? unit : "");
  else std::snprintf(what, sizeof what, "lie in %c%g, %g%c%s%s", lo_open ? '(' : '[', lo, hi, hi_open ? ')' : ']', sp, unit ? unit : "");
  SETERRQ(comm, PETSC_ERR_USER_INPUT, "%s must %s, got %g%s%s", name, what, v, why ? ": " : "", why ? why : "");
}

PetscErrorCode CheckOptionValues(MPI_Comm comm)
{
  PetscInt N;
  char   **names, **values;
  char     msg[512] = "";
  PetscFunctionBeginUser;
  // Nothing has been read yet: every option given is "left".
  PetscCall(PetscOptionsLeftGet(nullptr, &N, &names, &values));
  for (PetscInt i = 0; i < N && !msg[0]; ++i) {
    const char *n = names[i], *v = values[i];
    if (!IsPdshrinkOption(n)) continue;
    const bool empty = !v || !v[0];
    if (empty) {
      if (!InList(n, kFlags)) std::snprintf(msg, sizeof msg, "-%s needs a value (given without one%s)", n, InList(n, kIntegers) ? "" : "; the last occurrence counts");
      continue;
    }
    if (InList(n, kIntegers)) {
      long long x = 0;
      bool      overflow;
      if (!ParseInt(v, &x, &overflow)) {
        if (overflow) std::snprintf(msg, sizeof msg, "-%s %.40s does not fit an integer option: it must lie in [%d, %d]", n, v, INT_MIN, INT_MAX);
        else std::snprintf(msg, sizeof msg, "-%s takes an integer, got '%.40s'", n, v);
        continue;
      }
      char dec[32];
      std::snprintf(dec, sizeof dec, "%lld", x);
      if (std::strcmp(dec, v)) {
        std::string key = std::string("-") + n;
        PetscCall(PetscOptionsSetValue(nullptr, key.c_str(), dec));
      }
    }
    if (!std::strcmp(n, "out_prefix") && std::strlen(v) > 200) std::snprintf(msg, sizeof msg, "-out_prefix is %zu characters long: at most 200", std::strlen(v));
    if ((!std::strcmp(n, "out_dir") || !std::strcmp(n, "time_restart") || !std::strcmp(n, "restart") || !std::strcmp(n, "meso_vertex_file")) && std::strlen(v) > PETSC_MAX_PATH_LEN - 64)
      std::snprintf(msg, sizeof msg, "-%s is %zu characters long: at most %d", n, std::strlen(v), PETSC_MAX_PATH_LEN - 64);
    if (!std::strcmp(n, "time_outputs")) {
      int count = 1;
      for (const char *p = v; *p; ++p) count += *p == ',';
      if (count > kMaxOutputTimes) std::snprintf(msg, sizeof msg, "-time_outputs lists %d times: at most %d", count, kMaxOutputTimes);
    }
  }
  PetscCall(PetscOptionsLeftRestore(nullptr, &N, &names, &values));
  PetscCheck(!msg[0], comm, PETSC_ERR_USER_INPUT, "%s", msg);
  PetscFunctionReturn(0);
}

PetscErrorCode TimeProcessOptions(MPI_Comm comm, TimeOptions *opt)
{
  std::vector<PetscReal> outs(kMaxOutputTimes + 1, 0.0);
  PetscInt               nout = kMaxOutputTimes + 1; // one more than allowed: a longer list is an error, not cut
  PetscBool              set = PETSC_FALSE, help = PETSC_FALSE;
  PetscFunctionBeginUser;
  for (size_t i = 0; i < opt->outputs.size(); ++i) outs[i] = opt->outputs[i];
  PetscCall(PetscOptionsHasHelp(nullptr, &help));
  if (help) { // -help prints the first nout entries read: the whole list, given or default
    const char *raw   = nullptr;
    PetscBool   found = PETSC_FALSE;
    PetscCall(PetscOptionsFindPair(nullptr, nullptr, "-time_outputs", &raw, &found));
    nout = (PetscInt)opt->outputs.size();
    if (found && raw) {
      nout = 1;
      for (const char *c = raw; *c; ++c) nout += *c == ',';
      nout = std::min<PetscInt>(nout, kMaxOutputTimes);
    }
  }
  PetscOptionsBegin(comm, "time_", "Coupled time loop, output and checkpoints", "");
  std::string text = "Output times, comma list, increasing [s], each > 0, at most 1000 (default";
  for (size_t i = 0; i < opt->outputs.size(); ++i) text += (i ? "," : " ") + std::to_string((long long)opt->outputs[i]);
  text += ")";
  PetscCall(PetscOptionsRealArray("-outputs", text.c_str(), "", outs.data(), &nout, &set));
  PetscCall(PetscOptionsReal("-mech_dsp", "Re-equilibrate the mechanics when max |Delta(S P)| since the last equilibrium exceeds this [MPa], > 0", "", opt->mech_dsp, &opt->mech_dsp, nullptr));
  PetscCall(PetscOptionsReal("-mech_rtol_between",
                             "Relative residual of the mechanical equilibria between output times (the equilibria at output times keep -mech_rtol) [-], 0 or [1e-12, 1e-2] (0: -mech_rtol)", "",
                             opt->mech_rtol_between, &opt->mech_rtol_between, nullptr));
  PetscCall(PetscOptionsReal("-interval_initial", "First coupling interval [s], > 0", "", opt->interval_initial, &opt->interval_initial, nullptr));
  PetscCall(PetscOptionsReal("-interval_max", "Largest coupling interval [s], > 0", "", opt->interval_max, &opt->interval_max, nullptr));
  PetscCall(PetscOptionsEnum("-coupling", "two_way (flow <-> mechanics), one_way (flow -> mechanics), flow_only", "", CouplingKinds, (PetscEnum)opt->coupling, (PetscEnum *)&opt->coupling, nullptr));
  PetscCall(PetscOptionsReal("-checkpoint_interval", "Checkpoint every this many wall seconds [s], >= 0 (0: off)", "", opt->checkpoint_wall, &opt->checkpoint_wall, nullptr));
  PetscCall(PetscOptionsReal("-checkpoint_sim_interval", "Checkpoint every this much simulated time [s], >= 0 (0: off)", "", opt->checkpoint_sim, &opt->checkpoint_sim, nullptr));
  PetscCall(PetscOptionsReal("-progress_interval", "Progress line every this many wall seconds [s], >= 0", "", opt->progress_interval, &opt->progress_interval, nullptr));
  PetscCall(PetscOptionsReal("-stop_after", "Checkpoint and stop after this wall time [s], >= 0 (0: off)", "", opt->stop_after_wall, &opt->stop_after_wall, nullptr));
  PetscCall(PetscOptionsString("-restart", "Resume from this checkpoint file", "", opt->restart, opt->restart, sizeof opt->restart, nullptr));
  PetscCall(PetscOptionsInt("-fixed_stress_its", "Fixed-stress passes per coupling interval [-], [0, 1000] (0: lagged split; > 0: every interval ends with an equilibrium)", "", opt->fixed_stress_its,
                            &opt->fixed_stress_its, nullptr));
  PetscCall(
    PetscOptionsReal("-fixed_stress_rtol", "Fixed-stress stop: max|P^{j+1} - P^j| <= rtol max|P| at the interval end [-], (0, 1)", "", opt->fixed_stress_rtol, &opt->fixed_stress_rtol, nullptr));
  PetscCall(PetscOptionsReal("-fixed_stress_K", "Modulus K of the fixed-stress term (alpha^2 S^2/K)(P^{j+1} - P^j)/dt [MPa], >= 0 (0: paste E/(3(1 - 2 nu)), 10000 MPa at defaults)", "",
                             opt->fixed_stress_K, &opt->fixed_stress_K, nullptr));
  PetscCall(PetscOptionsEnum("-mech_extrapolate",
                             "Start of each equilibrium: none (the last equilibrium's u) or linear (u extrapolated from the last two equilibria, linearly in S P: u_n + a (u_n - u_{n-1}), a the "
                             "least-squares ratio of the S P change since equilibrium n to the change from n-1 to n, in [0, 4])",
                             "", MechExtrapolates, (PetscEnum)opt->mech_extrapolate, (PetscEnum *)&opt->mech_extrapolate, nullptr));
  PetscCall(PetscOptionsBool("-fixed_stress_monitor", "Print the pressure change of every fixed-stress pass", "", opt->fixed_stress_monitor, &opt->fixed_stress_monitor, nullptr));
  PetscOptionsEnd();
  {
    char      alias[PETSC_MAX_PATH_LEN] = "";
    PetscBool aset                      = PETSC_FALSE;
    PetscOptionsBegin(comm, nullptr, "Restart", "");
    PetscCall(PetscOptionsString("-restart", "Resume from this checkpoint file (the same as -time_restart)", "", alias, alias, sizeof alias, &aset));
    PetscOptionsEnd();
    if (aset) {
      PetscCheck(!opt->restart[0] || std::strcmp(opt->restart, alias) == 0, comm, PETSC_ERR_USER_INPUT, "-restart '%s' and -time_restart '%s' name different checkpoints: give one", alias,
                 opt->restart);
      std::snprintf(opt->restart, sizeof opt->restart, "%s", alias);
    }
  }
  if (set) {
    PetscCheck(nout > 0, comm, PETSC_ERR_USER_INPUT, "-time_outputs needs at least one time");
    PetscCheck(nout <= kMaxOutputTimes, comm, PETSC_ERR_USER_INPUT, "-time_outputs lists more than %d times", kMaxOutputTimes);
    opt->outputs.assign(outs.begin(), outs.begin() + nout);
  }
  for (size_t i = 0; i < opt->outputs.size(); ++i) {
    PetscCall(CheckRange(comm, "-time_outputs", opt->outputs[i], "(0, inf)", "s"));
    PetscCheck(std::isfinite(opt->outputs[i]), comm, PETSC_ERR_USER_INPUT, "-time_outputs must be finite, got %g", opt->outputs[i]);
    PetscCheck(i == 0 || opt->outputs[i] > opt->outputs[i - 1], comm, PETSC_ERR_USER_INPUT, "-time_outputs must increase, got %g after %g", opt->outputs[i], opt->outputs[i - 1]);
  }
  RecordOption("time_", "outputs", OptionListText(opt->outputs.data(), opt->outputs.size())); // the whole list, given or default
  RecordOption("time_", "restart", opt->restart);                                             // -time_restart or its alias -restart
  PetscCall(CheckRange(comm, "-time_mech_dsp", opt->mech_dsp, "(0, inf)", "MPa"));
  if (opt->mech_rtol_between != 0) PetscCall(CheckRange(comm, "-time_mech_rtol_between", opt->mech_rtol_between, "[1e-12, 1e-2]", "", "or 0 to use -mech_rtol everywhere"));
  PetscCall(CheckRange(comm, "-time_interval_initial", opt->interval_initial, "(0, inf)", "s"));
  PetscCall(CheckRange(comm, "-time_interval_max", opt->interval_max, "[0, inf)", "s"));
  PetscCheck(opt->interval_max >= opt->interval_initial, comm, PETSC_ERR_USER_INPUT, "-time_interval_max must be >= -time_interval_initial %g s, got %g", opt->interval_initial, opt->interval_max);
  PetscCall(CheckRange(comm, "-time_checkpoint_interval", opt->checkpoint_wall, "[0, inf)", "s"));
  PetscCall(CheckRange(comm, "-time_checkpoint_sim_interval", opt->checkpoint_sim, "[0, inf)", "s"));
  PetscCall(CheckRange(comm, "-time_progress_interval", opt->progress_interval, "[0, inf)", "s"));
  PetscCall(CheckRange(comm, "-time_stop_after", opt->stop_after_wall, "[0, inf)", "s"));
  PetscCall(CheckRange(comm, "-time_fixed_stress_its", (double)opt->fixed_stress_its, "[0, 1000]"));
  PetscCall(CheckRange(comm, "-time_fixed_stress_rtol", opt->fixed_stress_rtol, "(0, 1)"));
  PetscCall(CheckRange(comm, "-time_fixed_stress_K", opt->fixed_stress_K, "[0, inf)", "MPa"));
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

double EstimateMemory(const Configuration &c, double *n_points, double *n_bonds)
{
  const GeomOptions &g = c.geom;
  const Specimen    &s = g.specimen;
  const double       t = (double)g.shell_layers * g.dx, dx3 = g.dx * g.dx * g.dx;
  const double       outer   = s.type == SPECIMEN_CYLINDER ? M_PI * 0.25 * (s.diameter + 2 * t) * (s.diameter + 2 * t) * (s.height + 2 * t) : (s.lx + 2 * t) * (s.ly + 2 * t) * (s.lz + 2 * t);
  const double       m       = g.BondReach() / g.dx;
  const double       stencil = 4.0 / 3.0 * M_PI * m * m * m; // bonds per bulk point
  *n_points                  = outer / dx3;
  *n_bonds                   = s.Volume() / dx3 * stencil; // directed bonds of the specimen points
  // Measured on the default scene (13,754 points, 643,244 directed mechanical bonds, 108 MB on
  // one rank, of which about 45 MB are the MPI/PETSc/HDF5 libraries): 100 bytes per directed
  // bond (bond data of mechanics and flow, the flow matrix) and 300 bytes per point.
  return 100.0 * *n_bonds + 300.0 * *n_points;
}

PetscErrorCode VerifyConfiguration(MPI_Comm comm, const Configuration &c)
{
  const FlowOptions &flow = c.flow;
  const TimeOptions &time = c.time;
  PetscFunctionBeginUser;
  // Couplings and schemes.
  PetscCheck(flow.crack_flow == CRACK_FLOW_NONE || time.coupling == COUPLING_TWO_WAY, comm, PETSC_ERR_USER_INPUT,
             "-flow_crack_flow cubic feeds the crack openings back to the flow: it needs -time_coupling two_way");
  PetscCheck(flow.crack_flow == CRACK_FLOW_NONE || flow.scheme == FLOW_IMPLICIT, comm, PETSC_ERR_USER_INPUT,
             "-flow_crack_flow cubic needs -flow_scheme implicit: the crack conductance w^3/(12 dx) has no forward-Euler step bound");
  PetscCheck(time.fixed_stress_its == 0 || time.coupling == COUPLING_TWO_WAY, comm, PETSC_ERR_USER_INPUT,
             "-time_fixed_stress_its %" PetscInt_FMT " iterates the two-way split: it needs -time_coupling two_way", time.fixed_stress_its);
  PetscCheck(time.fixed_stress_its == 0 || flow.scheme == FLOW_IMPLICIT, comm, PETSC_ERR_USER_INPUT, "-time_fixed_stress_its %" PetscInt_FMT " needs -flow_scheme implicit", time.fixed_stress_its);
  // The meso-structure fits the specimen (particle count, inscribed spheres within the gaps).
  if (!c.meso.none) PetscCall(MesoCheckOptions(comm, c.meso, c.geom.specimen));

  // Memory: refuse before allocating what the machine does not have.
  double       np = 0, nb = 0;
  const double need = EstimateMemory(c, &np, &nb);
  {
    MPI_Comm node;
    int      node_rank = 0, size = 1;
    PetscCallMPI(MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node));
    PetscCallMPI(MPI_Comm_rank(node, &node_rank));
    PetscCallMPI(MPI_Comm_free(&node));
    PetscCallMPI(MPI_Comm_size(comm, &size));
    double avail = 0, total = 0, mine[2] = {0, 0}, all[2] = {0, 0};
    if (!node_rank) {
      const long page = sysconf(_SC_PAGESIZE);
      mine[0]         = (double)sysconf(_SC_AVPHYS_PAGES) * (double)page;
      mine[1]         = (double)sysconf(_SC_PHYS_PAGES) * (double)page;
      if (FILE *f = std::fopen("/proc/meminfo", "r")) { // MemAvailable counts the reclaimable page cache
        char   key[64];
        double kb;
        while (std::fscanf(f, "%63s %lf kB\n", key, &kb) == 2)
          if (!std::strcmp(key, "MemAvailable:")) mine[0] = kb * 1024.0;
        std::fclose(f);
      }
    }
    PetscCallMPI(MPI_Allreduce(mine, all, 2, MPI_DOUBLE, MPI_SUM, comm));
    avail = all[0], total = all[1];
    const double libs = 45e6 * size; // per rank: MPI, PETSc, HDF5
    PetscCheck(need + libs <= avail, comm, PETSC_ERR_MEM,
               "the scene needs about %.3g GB (%.3g points, %.3g bonds at -geom_dx %g mm) but the machine has %.3g GB available of %.3g GB: use a coarser -geom_dx or a smaller specimen",
               (need + libs) / 1e9, np, nb, c.geom.dx, avail / 1e9, total / 1e9);
  }
  if (!c.simulate) PetscFunctionReturn(0);

  // Runs that cannot finish.
  const double t_end = time.outputs.back();
  const double steps = t_end / std::fmin(flow.scheme == FLOW_IMPLICIT ? flow.dt_max : flow.dt_explicit, time.interval_max);
  PetscCheck(steps <= 1e7, comm, PETSC_ERR_USER_INPUT,
             "-time_outputs ends at %g s: at least %.3g flow steps of -flow_dt_max %g s or coupling intervals of -time_interval_max %g s (at most 1e7); give an earlier end", t_end, steps,
             flow.scheme == FLOW_IMPLICIT ? flow.dt_max : flow.dt_explicit, time.interval_max);
  for (size_t i = 1; i < time.outputs.size(); ++i)
    PetscCheck(time.outputs[i] - time.outputs[i - 1] >= 1e-9 * time.outputs[i], comm, PETSC_ERR_USER_INPUT,
               "-time_outputs %.17g and %.17g are closer than 1e-9 of their value: no step can fall between them", time.outputs[i - 1], time.outputs[i]);
  const double P_env = KelvinPressure(flow.rh, flow.temperature);
  // -geom_dry_faces none and -flow_rh 1 are valid: no load, every equilibrium is reached at once
  // (the mechanics' exact zero-load test), so such a run finishes in a few flow steps
  // (regression.zero_load).
  if (time.coupling != COUPLING_FLOW_ONLY) {
    const double n_eq = std::fabs(P_env) / time.mech_dsp; // equilibria the S P change alone requires
    PetscCheck(n_eq <= 1e5, comm, PETSC_ERR_USER_INPUT, "-time_mech_dsp %g MPa: the environment's |P_env| = %.4g MPa needs at least %.3g equilibria (at most 1e5); give a larger -time_mech_dsp",
               time.mech_dsp, std::fabs(P_env), n_eq);
  }

  // Options the scene ignores: one warning line each.
  struct Irrelevant {
    const char *name;
    bool        ignored;
    const char *why;
  };
  const bool       box = c.geom.specimen.type == SPECIMEN_BOX, mech = time.coupling != COUPLING_FLOW_ONLY;
  const Irrelevant list[] = {
    {"-geom_diameter", box, "the specimen is a box"},
    {"-geom_height", box, "the specimen is a box"},
    {"-geom_lx", !box, "the specimen is a cylinder"},
    {"-geom_ly", !box, "the specimen is a cylinder"},
    {"-geom_lz", !box, "the specimen is a cylinder"},
    {"-flow_dt_explicit", flow.scheme == FLOW_IMPLICIT, "-flow_scheme is implicit"},
    {"-flow_nonlinear", flow.scheme == FLOW_EXPLICIT, "-flow_scheme is explicit"},
    {"-flow_dS_max", flow.scheme == FLOW_EXPLICIT, "-flow_scheme is explicit"},
    {"-flow_storage", !flow.linear, "it applies to -flow_linear only"},
    {"-time_fixed_stress_rtol", time.fixed_stress_its == 0, "-time_fixed_stress_its is 0"},
    {"-time_fixed_stress_K", time.fixed_stress_its == 0, "-time_fixed_stress_its is 0"},
    {"-mech_break_rtol", c.mech.break_mode == MECH_BREAK_PASSES, "-mech_break_mode is passes"},
    {"-mech_break_interval", c.mech.break_mode == MECH_BREAK_PASSES, "-mech_break_mode is passes"},
    {"-mech_rtol", !mech, "-time_coupling flow_only has no mechanics"},
    {"-mech_max_it", !mech, "-time_coupling flow_only has no mechanics"},
    {"-time_mech_dsp", !mech, "-time_coupling flow_only has no mechanics"},
    {"-meso_shape", c.meso.none, "-meso_none is set"},
    {"-meso_fraction", c.meso.none, "-meso_none is set"},
    {"-meso_diameter", c.meso.none, "-meso_none is set"},
    {"-meso_seed", c.meso.none, "-meso_none is set"},
  };
  for (const Irrelevant &x : list) {
    PetscBool set = PETSC_FALSE;
    PetscCall(PetscOptionsHasName(nullptr, nullptr, x.name, &set));
    if (set && x.ignored) PetscCall(PetscPrintf(comm, "pdshrink: warning: %s is ignored: %s\n", x.name, x.why));
  }
  PetscFunctionReturn(0);
}

} // namespace pdshrink
