// Speed against error of the flow time integrators: adaptive backward Euler at several -dS_max
// against forward Euler at the paper's fixed 0.1 s, on the paper's cylinder (9 x 18 mm, dx 0.2,
// all faces drying) by default. Reference: a fine implicit run (-bench_ref_dS_max). The explicit
// run is timed over -bench_explicit_t seconds of drying and its wall time extrapolated linearly to
// the full interval (its cost per step is constant); its error is taken at that time.
//
//   mpiexec -n 2 ./bench_flow                                     (paper cylinder, 18000 s)
//   ./bench_flow -geom_diameter 4 -geom_height 1.4 -geom_dry_faces lateral -bench_t_end 1800
#include <petscsys.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "pdshrink/log.h"
#include "pdshrink/reference/radial_drying.h"

using namespace pdshrink;

static const char help[] = "Flow benchmark: implicit adaptive vs explicit 0.1 s, wall time and error against a fine implicit run.\n"
                           "Options: -geom_* (specimen), -flow_* (flow), -bench_t_end [s], -bench_explicit_t [s], -bench_ref_dS_max [-], -bench_dS_list a,b,c\n";

namespace {

using Result = reference::FlowRun; // loss: water lost [mm^3] at the output times

PetscErrorCode RunOne(const Domain &d, const Materials &mat, const FlowOptions &fo, const std::vector<double> &times, Result *res)
{
  PetscFunctionBeginUser;
  Flow f;
  PetscCall(f.Setup(d, mat, fo));
  PetscCall(reference::TimedAdvance(f, times, 1.0, d.comm, res));
  PetscFunctionReturn(0);
}

} // namespace

int main(int argc, char **argv)
{
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  PetscCall(LogRegister());
  GeomOptions      g;
  PartitionOptions p;
  Materials        mat;
  FlowOptions      fo;
  PetscCall(GeomProcessOptions(PETSC_COMM_WORLD, &g));
  PetscCall(PartitionProcessOptions(PETSC_COMM_WORLD, &p));
  PetscCall(MaterialsProcessOptions(PETSC_COMM_WORLD, &mat));
  PetscCall(FlowProcessOptions(PETSC_COMM_WORLD, &fo));
  // The paper's output times (docs/model.md §5.3); the explicit run is timed over the first 20 s.
  PetscReal t_end = 18000, t_expl = 20, ref_dS = 0.002, dS_list[8] = {0.05, 0.02, 0.005};
  PetscInt  n_dS = 8;
  PetscBool set_list;
  PetscOptionsBegin(PETSC_COMM_WORLD, "bench_", "Flow benchmark", "");
  PetscCall(PetscOptionsReal("-t_end", "Drying time [s], > 0", "", t_end, &t_end, nullptr));
  PetscCall(PetscOptionsReal("-explicit_t", "Drying time over which the explicit run is timed [s], (0, t_end]", "", t_expl, &t_expl, nullptr));
  PetscCall(PetscOptionsReal("-ref_dS_max", "dS_max of the implicit reference run [-], (0, 1]", "", ref_dS, &ref_dS, nullptr));
  PetscCall(PetscOptionsRealArray("-dS_list", "dS_max values of the timed implicit runs [-]", "", dS_list, &n_dS, &set_list));
  PetscOptionsEnd();
  if (!set_list) n_dS = 3;
  PetscCheck(t_end > 0 && t_expl > 0 && t_expl <= t_end, PETSC_COMM_WORLD, PETSC_ERR_USER_INPUT, "-bench_explicit_t, %g s, is out of range, (0, -bench_t_end = %g s]", t_expl, t_end);

  Domain d;
  PetscCall(d.Build(PETSC_COMM_WORLD, g, p, nullptr));
  PetscCall(d.PrintSummary());
  std::vector<double> times;
  for (double t : {1800.0, 3600.0, 18000.0})
    if (t < t_end) times.push_back(t);
  times.push_back(t_end);
  const std::vector<double> times_expl = {t_expl};

  // Reference: fine implicit, at the output times and at the explicit interval.
  FlowOptions fr = fo;
  fr.scheme = FLOW_IMPLICIT, fr.dS_max = ref_dS;
  Result              ref, ref_e;
  std::vector<double> times_ref = times;
  times_ref.insert(times_ref.begin(), t_expl);
  {
    Result r;
    PetscCall(RunOne(d, mat, fr, times_ref, &r));
    ref_e.loss = {r.loss[0]};
    ref.loss.assign(r.loss.begin() + 1, r.loss.end());
    ref.wall = r.wall, ref.steps = r.steps, ref.nits = r.nits, ref.lits = r.lits, ref.closure = r.closure;
  }
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\n%-34s %9s %7s %8s %8s %10s %10s", "run", "wall [s]", "steps", "Newton", "KSP", "max clos.", "t_err [s]"));
  for (double t : times) PetscCall(PetscPrintf(PETSC_COMM_WORLD, " err@%-6.0f", t));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\n"));
  auto row = [&](const char *name, const Result &r, const std::vector<double> &tt, const std::vector<double> &rl) -> PetscErrorCode {
    PetscFunctionBeginUser;
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%-34s %9.2f %7" PetscInt_FMT " %8" PetscInt_FMT " %8" PetscInt_FMT " %10.2e %10.0f", name, r.wall, r.steps, r.nits, r.lits, r.closure, tt.back()));
    for (size_t k = 0; k < rl.size(); ++k) PetscCall(PetscPrintf(PETSC_COMM_WORLD, " %+10.2e", r.loss[k] / rl[k] - 1));
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\n"));
    PetscFunctionReturn(0);
  };
  char name[64];
  snprintf(name, sizeof name, "implicit dS_max %g (reference)", (double)ref_dS);
  PetscCall(row(name, ref, times, ref.loss));
  for (PetscInt i = 0; i < n_dS; ++i) {
    FlowOptions fi = fo;
    fi.scheme = FLOW_IMPLICIT, fi.dS_max = dS_list[i];
    Result r;
    PetscCall(RunOne(d, mat, fi, times, &r));
    snprintf(name, sizeof name, "implicit dS_max %g", (double)dS_list[i]);
    PetscCall(row(name, r, times, ref.loss));
  }
  {
    FlowOptions fe = fo;
    fe.scheme      = FLOW_EXPLICIT;
    Result r;
    PetscCall(RunOne(d, mat, fe, times_expl, &r));
    snprintf(name, sizeof name, "explicit dt %g s (timed)", fe.dt_explicit);
    PetscCall(row(name, r, times_expl, ref_e.loss));
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "explicit extrapolated to %g s: %.0f s wall (%.0f steps at %.3f s per step); stability limit %.4f s\n", (double)t_end, r.wall * t_end / t_expl,
                          t_end / fe.dt_explicit, r.wall / (double)r.steps, r.dt_stable));
  }
  PetscCall(PetscFinalize());
  return 0;
}
