#pragma once
/// The consolidation bar of tests/mpi/test_coupled_consolidation.cpp (where the problem and its
/// equivalence to Terzaghi's are explained), shared with tools/bench_verify_grid.cpp: a free paste
/// bar 1 x 1 x 8 mm at dx 0.2, saturated at P = 0, its end faces held at the ambient pressure Pb
/// (RH 0.999, linear flow, surface boundary, -flow_dS_max 0.005) from t = 0; coupled two-way
/// (lagged theta-dot) it is linear diffusion with the storage C_eff = C + alpha^2/K.
#include <cmath>
#include <vector>

#include <petscsys.h>

#include "pdshrink/coupling.h"
#include "pdshrink/log.h"
#include "pdshrink/materials.h"
#include "pdshrink/reference/consolidation.h"

namespace pdshrink::reference::consolidation_bar {

constexpr double kW = 1.0, kL = 8.0, kDx = 0.2, kRh = 0.999;

struct BarRun {
  double     loss         = 0; // water loss [mm^3]
  double     centre       = 0; // mean P over the layer at the bar's mid-length (Terzaghi's sealed end) [MPa]
  double     Pb           = 0; // ambient pressure [MPa]
  double     theta_ratio  = 0; // flow only: sum theta P / sum 3 alpha gamma P^2 of the relaxed state
  double     wall         = 0; // wall time of the run (set-up excluded) [s]
  PetscInt64 applications = 0; // operator applications of the mechanics
};

/// C_eff = C(0) + alpha^2/K of the paste at S = 1 [1/MPa], and the consolidation coefficient D [mm^2/s].
inline double StorageEff(const Materials &mat) { return (mat.paste.alpha - mat.paste.phi) / mat.paste.Ks + mat.paste.phi / mat.paste.Kf + 3 * mat.paste.alpha * mat.paste.alpha * mat.paste.Gamma(); }
inline double Diffusivity(const Materials &mat) { return mat.paste.k / mat.paste.mu / StorageEff(mat); }

/// Terzaghi's water loss [mm^3] and centre pressure [MPa] of the bar at t for the ambient pressure Pb.
inline void Terzaghi(const Materials &mat, double Pb, double t, double *loss, double *centre)
{
  Consolidation1D ref;
  ref.L = kL, ref.D = Diffusivity(mat), ref.Pb = Pb;
  *loss   = -StorageEff(mat) * kW * kW * kL * ref.MeanPressure(t);
  *centre = ref.Pressure(0.5 * kL, t);
}

/// One run to t_end: kind COUPLING_FLOW_ONLY with the given storage (the flow-only reference, whose
/// relaxed free bar then gives theta_ratio), or COUPLING_TWO_WAY at -time_mech_dsp dsp [MPa] with the
/// mechanics options mo. Collective.
inline PetscErrorCode RunBar(MPI_Comm comm, double dsp, CouplingKind kind, double storage, double t_end, MechOptions mo, BarRun *r)
{
  PetscFunctionBeginUser;
  PetscCall(LogRegister());
  GeomOptions g;
  g.specimen.type         = SPECIMEN_BOX;
  g.specimen.lx           = kW;
  g.specimen.ly           = kW;
  g.specimen.lz           = kL;
  g.specimen.drying_faces = FACE_ZMIN | FACE_ZMAX;
  g.dx                    = kDx;
  PartitionOptions part;
  Materials        mat;
  FlowOptions      fo;
  fo.linear   = PETSC_TRUE;
  fo.rh       = kRh; // Pb = -0.135 MPa: a linear problem; small enough that no bond breaks
  fo.boundary = FLOW_BOUNDARY_SURFACE;
  fo.storage  = storage;
  fo.dS_max   = 0.005; // backward-Euler error of the loss about 0.02 % (0.07 % at 0.02, measured)
  TimeOptions to;
  to.outputs           = {t_end};
  to.mech_dsp          = dsp;
  to.interval_initial  = 1.0; // the default
  to.coupling          = kind;
  to.checkpoint_wall   = 0;
  to.progress_interval = 1e9;
  OutputOptions oo;
  oo.enable = PETSC_FALSE;
  Simulation sim;
  PetscCall(sim.Setup(comm, g, part, mat, nullptr, fo, mo, to, oo));
  PetscCallMPI(MPI_Barrier(comm));
  const double t0 = MPI_Wtime();
  PetscCall(sim.Run());
  PetscCallMPI(MPI_Barrier(comm));
  r->wall              = MPI_Wtime() - t0;
  r->applications      = sim.OperatorApplications();
  const Domain &d      = sim.GetDomain();
  const Flow   &f      = sim.GetFlow();
  double        loc[2] = {0, 0}, glob[2];
  for (PetscInt i = 0; i < d.n_owned; ++i)
    if (d.phase[i] == PHASE_PASTE && std::fabs(d.x[3 * i + 2] - 0.5 * kL) < 0.51 * kDx) loc[0] += f.Pressure()[i], loc[1] += 1;
  PetscCallMPI(MPI_Allreduce(loc, glob, 2, MPI_DOUBLE, MPI_SUM, d.comm));
  r->Pb     = f.EnvironmentPressure();
  r->centre = glob[0] / glob[1];
  r->loss   = f.WaterLoss();
  if (kind == COUPLING_FLOW_ONLY) {
    // The equivalence's premise: the relaxed free bar under the final pressure has theta = 3 alpha gamma P.
    Mechanics m;
    mo.rtol = 1e-9;
    PetscCall(m.Setup(d, mat, mo));
    std::vector<double> sp(d.n_owned);
    for (PetscInt i = 0; i < d.n_owned; ++i) sp[i] = d.phase[i] == PHASE_PASTE ? f.Pressure()[i] : 0;
    PetscCall(m.SetHygralInput(sp.data()));
    PetscCall(m.Relax());
    PetscCall(m.ComputeDilatation());
    const PetscScalar *th;
    double             s[2] = {0, 0}, gs[2];
    const double       ag   = 3 * mat.paste.alpha * mat.paste.Gamma();
    PetscCall(VecGetArrayRead(m.Dilatation(), &th));
    for (PetscInt i = 0; i < d.n_owned; ++i)
      if (d.phase[i] == PHASE_PASTE) s[0] += PetscRealPart(th[i]) * sp[i], s[1] += ag * sp[i] * sp[i];
    PetscCall(VecRestoreArrayRead(m.Dilatation(), &th));
    PetscCallMPI(MPI_Allreduce(s, gs, 2, MPI_DOUBLE, MPI_SUM, d.comm));
    r->theta_ratio = gs[0] / gs[1];
  }
  PetscFunctionReturn(0);
}

} // namespace pdshrink::reference::consolidation_bar
