// Water-loss error against dx of the drying-boundary treatments (-flow_boundary shell, surface,
// surface_mean) on the paper's radial drying problem: a homogeneous paste cylinder of diameter
// -geom_diameter (9 mm) drying through its lateral face with sealed ends, so the answer does not
// depend on z and a short cylinder (-bench_layers lattice layers, H = layers dx) is the same 1D
// radial problem as the 9 x 18 mm specimen with sealed ends. Reference: the independent
// axisymmetric finite-volume solution (include/pdshrink/reference/radial_drying.h, fd_reference.h, -bench_fd_cells graded cells,
// dt_rel = dS_max = -bench_fd_dt; with -bench_richardson also at half of that, extrapolated).
// Loss per unit volume: PD water loss / (paste points dx^3), FD W0 - mean W.
//
//   mpiexec -n 2 ./bench_flow_boundary                                 (dx 0.4, 0.3, 0.2; 1800, 3600, 18000 s)
//   ./bench_flow_boundary -bench_dx_list 0.3,0.2 -bench_times 600 -geom_diameter 3 -flow_dS_max 0.01
#include <petscsys.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "pdshrink/reference/radial_drying.h"
#include "pdshrink/log.h"

using namespace pdshrink;

static const char help[] = "Drying-boundary treatments of the flow: water-loss error against dx vs the axisymmetric FD reference.\n"
                           "Options: -geom_diameter [mm], -flow_* (flow), -bench_dx_list a,b,c [mm], -bench_times t1,t2 [s], -bench_layers n,\n"
                           "  -bench_boundaries shell,surface,surface_mean, -bench_fd_cells N, -bench_fd_dt f, -bench_richardson\n";

using reference::radial::FdReferenceLoss;
using reference::radial::Run;
using reference::radial::RunPd;

int main(int argc, char **argv)
{
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  PetscCall(LogRegister());
  Materials   mat;
  FlowOptions fo;
  PetscCall(MaterialsProcessOptions(PETSC_COMM_WORLD, &mat));
  PetscCall(FlowProcessOptions(PETSC_COMM_WORLD, &fo));
  PetscReal diameter = 9, dx_list[8] = {0.4, 0.3, 0.2}, times_a[8] = {1800, 3600, 18000}, fd_dt = 0.005;
  PetscInt  n_dx = 8, n_t = 8, layers = 7, fd_cells = 1000, n_b = 3;
  PetscEnum bnd[3] = {(PetscEnum)FLOW_BOUNDARY_SHELL, (PetscEnum)FLOW_BOUNDARY_SURFACE, (PetscEnum)FLOW_BOUNDARY_SURFACE_MEAN};
  PetscBool set_dx, set_t, set_b, richardson = PETSC_FALSE;
  PetscOptionsBegin(PETSC_COMM_WORLD, "", "Boundary benchmark", "");
  PetscCall(PetscOptionsReal("-geom_diameter", "Cylinder diameter [mm], > 0", "", diameter, &diameter, nullptr));
  PetscCall(PetscOptionsRealArray("-bench_dx_list", "Lattice spacings [mm]", "", dx_list, &n_dx, &set_dx));
  PetscCall(PetscOptionsRealArray("-bench_times", "Output times [s], increasing", "", times_a, &n_t, &set_t));
  PetscCall(PetscOptionsInt("-bench_layers", "Lattice layers along z (sealed ends), H = layers dx, >= 7 at m = 3.015", "", layers, &layers, nullptr));
  PetscCall(PetscOptionsEnumArray("-bench_boundaries", "Boundary treatments to compare", "", FlowBoundaries, bnd, &n_b, &set_b));
  PetscCall(PetscOptionsInt("-bench_fd_cells", "Cells of the FD reference, >= 2", "", fd_cells, &fd_cells, nullptr));
  PetscCall(PetscOptionsReal("-bench_fd_dt", "FD reference step control dt_rel = dS_max, (0, 0.1]", "", fd_dt, &fd_dt, nullptr));
  PetscCall(PetscOptionsBool("-bench_richardson", "FD reference also at half the step control, extrapolated (first order in time)", "", richardson, &richardson, nullptr));
  PetscOptionsEnd();
  if (!set_dx) n_dx = 3;
  if (!set_t) n_t = 3;
  if (!set_b) n_b = 3;
  PetscCheck(diameter > 0 && n_dx > 0 && n_t > 0 && fd_cells >= 2 && fd_dt > 0 && fd_dt <= 0.1, PETSC_COMM_WORLD, PETSC_ERR_USER_INPUT,
             "bench_flow_boundary: need -geom_diameter > 0, dx and times, -bench_fd_cells >= 2, -bench_fd_dt in (0, 0.1]");
  std::vector<double> times(times_a, times_a + n_t);

  // Reference (serial arithmetic, the same on every rank).
  bool                ok  = true;
  const std::vector<double> ref = FdReferenceLoss(0.5 * diameter, fo, (int)fd_cells, fd_dt, richardson, times, &ok);
  PetscCheck(ok, PETSC_COMM_WORLD, PETSC_ERR_CONV_FAILED, "the FD reference did not converge");
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "Cylinder D %g mm, lateral drying, sealed ends, RH %g, -flow_dS_max %g; FD %d cells, dt_rel %g%s\n", (double)diameter, fo.rh, fo.dS_max, (int)fd_cells,
                        (double)fd_dt, richardson ? " (Richardson)" : ""));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "FD loss:"));
  for (size_t k = 0; k < times.size(); ++k) PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  %g s %.7f", times[k], ref[k]));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\n\n%-13s %6s %8s %6s %7s %7s %9s %9s", "boundary", "dx", "points", "steps", "Newton", "KSP", "closure", "wall [s]"));
  for (double t : times) PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  err@%-7.0f", t));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\n"));

  std::vector<std::vector<double>> err((size_t)n_b * n_dx);
  for (PetscInt b = 0; b < n_b; ++b)
    for (PetscInt i = 0; i < n_dx; ++i) {
      Run r;
      PetscCall(RunPd(PETSC_COMM_WORLD, diameter, dx_list[i], layers, (FlowBoundary)bnd[b], fo, times, &r));
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%-13s %6.3f %8" PetscInt_FMT " %6" PetscInt_FMT " %7" PetscInt_FMT " %7" PetscInt_FMT " %9.1e %9.1f", FlowBoundaries[bnd[b]], (double)dx_list[i],
                            r.points, r.steps, r.nits, r.lits, r.closure, r.wall));
      for (size_t k = 0; k < times.size(); ++k) {
        err[b * n_dx + i].push_back(r.loss[k] / ref[k] - 1);
        PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  %+11.4e", r.loss[k] / ref[k] - 1));
      }
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\n"));
    }
  // Observed order between successive spacings, log(|e1|/|e2|)/log(dx1/dx2).
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\nobserved order in dx of |error| (successive spacings)\n"));
  for (PetscInt b = 0; b < n_b; ++b)
    for (PetscInt i = 0; i + 1 < n_dx; ++i) {
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "%-13s %5.3f->%5.3f      ", FlowBoundaries[bnd[b]], (double)dx_list[i], (double)dx_list[i + 1]));
      for (size_t k = 0; k < times.size(); ++k) {
        const double e1 = std::fabs(err[b * n_dx + i][k]), e2 = std::fabs(err[b * n_dx + i + 1][k]);
        PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  %11.2f", std::log(e1 / e2) / std::log(dx_list[i] / dx_list[i + 1])));
      }
      PetscCall(PetscPrintf(PETSC_COMM_WORLD, "\n"));
    }
  PetscCall(PetscFinalize());
  return 0;
}
