#pragma once
/// The paper's radial drying problem, shared by tools/bench_flow_boundary.cpp (the drying-boundary
/// treatments against dx) and tools/bench_verify_grid.cpp (speed against error of the flow's
/// settings): a homogeneous paste cylinder of diameter D drying through its lateral face with
/// sealed ends, so the answer does not depend on z and a short cylinder (layers lattice layers,
/// H = layers dx) is the same 1D radial problem as the 9 x 18 mm specimen with sealed ends.
/// Reference: the independent axisymmetric finite-volume solution (fd_reference.h). Loss per unit
/// volume: PD water loss / (paste points dx^3), FD W0 - mean W.
#include <vector>

#include <petscsys.h>

#include "pdshrink/domain.h"
#include "pdshrink/flow.h"
#include "pdshrink/materials.h"
#include "pdshrink/reference/fd_reference.h"

namespace pdshrink::reference {

/// A timed flow run: the water loss at each time and the solver's totals.
struct FlowRun {
  std::vector<double> loss; // water lost at each time / the volume given to TimedAdvance
  double              wall = 0, volume = 0;
  PetscInt            steps = 0, nits = 0, lits = 0, points = 0;
  double              closure = 0, dt_stable = 0;
};

/// Advances f to each of times, recording WaterLoss()/volume and the wall time of the advance
/// alone (set-up excluded), then the totals. Collective.
inline PetscErrorCode TimedAdvance(Flow &f, const std::vector<double> &times, double volume, MPI_Comm comm, FlowRun *res)
{
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Barrier(comm));
  const double t0 = MPI_Wtime();
  for (double t : times) {
    PetscCall(f.Advance(t));
    res->loss.push_back(f.WaterLoss() / volume);
  }
  PetscCallMPI(MPI_Barrier(comm));
  res->wall      = MPI_Wtime() - t0;
  res->steps     = f.Totals().steps;
  res->nits      = f.Totals().nonlinear_its;
  res->lits      = f.Totals().linear_its;
  res->closure   = f.Totals().max_closure_rel;
  res->dt_stable = f.ExplicitStableDt();
  PetscFunctionReturn(0);
}

} // namespace pdshrink::reference

namespace pdshrink::reference::radial {

using Run = FlowRun; // loss per unit paste volume [-]

/// PD flow of the radial problem at spacing dx with the flow options fo (boundary bnd), advanced
/// to each of times; wall time of the advance alone. Collective.
inline PetscErrorCode RunPd(MPI_Comm comm, double diameter, double dx, PetscInt layers, FlowBoundary bnd, const FlowOptions &fo0, const std::vector<double> &times, Run *res)
{
  PetscFunctionBeginUser;
  GeomOptions g;
  g.specimen.type         = SPECIMEN_CYLINDER;
  g.specimen.diameter     = diameter;
  g.specimen.height       = layers * dx;
  g.specimen.drying_faces = FACE_LATERAL;
  g.dx                    = dx;
  PartitionOptions p;
  Materials        mat;
  Domain           d;
  PetscCall(d.Build(comm, g, p, nullptr));
  FlowOptions fo = fo0;
  fo.boundary    = bnd;
  Flow f;
  PetscCall(f.Setup(d, mat, fo));
  res->points = f.NumPasteGlobal();
  res->volume = (double)res->points * d.volume;
  PetscCall(TimedAdvance(f, times, res->volume, d.comm, res));
  PetscFunctionReturn(0);
}

/// FD water loss per unit volume of a cylinder of radius R at each of times (cells graded cells,
/// step control dt_rel = dS_max); *ok false if a step failed. Serial arithmetic: the same on every rank.
inline std::vector<double> FdLoss(double R, const FlowOptions &fo, int cells, double dt_rel, const std::vector<double> &times, bool *ok)
{
  fdref::FdOptions o;
  o.geometry   = fdref::FD_CYLINDER;
  o.length     = R;
  o.cells      = cells;
  o.dt_rel     = dt_rel;
  o.dS_max     = dt_rel;
  o.P_env      = KelvinPressure(fo.rh, fo.temperature);
  o.retention  = fo.retention;
  o.kr_average = fo.kr_average;
  fdref::FdReference  fd(o);
  std::vector<double> loss;
  for (double t : times) {
    if (!fd.AdvanceTo(t)) *ok = false;
    loss.push_back(fd.MassLoss());
  }
  return loss;
}

/// FD loss as above, and with richardson also at half the step control, extrapolated (first order in time).
inline std::vector<double> FdReferenceLoss(double R, const FlowOptions &fo, int cells, double dt_rel, bool richardson, const std::vector<double> &times, bool *ok)
{
  std::vector<double> ref = FdLoss(R, fo, cells, dt_rel, times, ok);
  if (richardson) {
    const std::vector<double> half = FdLoss(R, fo, cells, 0.5 * dt_rel, times, ok);
    for (size_t k = 0; k < ref.size(); ++k) ref[k] = 2 * half[k] - ref[k];
  }
  return ref;
}

} // namespace pdshrink::reference::radial
