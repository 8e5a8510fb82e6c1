#pragma once
/// The coupled drying simulation (options prefix -time_): flow steps at their own adaptive step;
/// the mechanics is re-equilibrated (relax, break, re-relax) whenever the largest change of S P
/// since the last equilibrium exceeds -time_mech_dsp, and at every output time; the lagged
/// dilatation rate theta_dot = [theta(u^k; psi^k) - theta(u^{k-1}; psi^k)]/(t_k - t_{k-1}) enters
/// the following flow steps as -alpha S theta_dot (MODEL.md "Coupling in time").
///
/// Checkpoints (HDF5, temporary name then rename) hold every field in natural lattice order and
/// the broken bonds as pairs of natural ids, so a restart may use another number of ranks.
/// After writing a checkpoint the run drops its solver history (flow step extrapolation,
/// preconditioner), exactly as a restart from that checkpoint does, so a killed and restarted
/// run gives bitwise the same fields on the same rank count.
#include <string>
#include <vector>

#include "pdshrink/cracks.h"
#include "pdshrink/flow.h"
#include "pdshrink/io.h"
#include "pdshrink/mechanics.h"
#include "pdshrink/mesostructure.h"

namespace pdshrink {

/// The meso-structure as the Domain's phase function (aggregate particle id or -1 for paste).
struct MesoPhases : PhaseFunction {
  explicit MesoPhases(const Mesostructure &m) : meso(m) {}
  int                  ParticleAt(const double x[3]) const override { return meso.Locate(x); }
  const Mesostructure &meso;
};

enum CouplingKind { COUPLING_TWO_WAY, COUPLING_ONE_WAY, COUPLING_FLOW_ONLY };
extern const char *const CouplingKinds[];

struct TimeOptions {
  std::vector<double> outputs = {1800, 3600, 18000}; // output times [s]
  double       mech_dsp            = 2.0;  // re-equilibrate when max |Delta(S P)| exceeds this [MPa]
  double       interval_initial    = 1.0;  // first coupling interval [s]
  double       interval_max        = 600;  // largest coupling interval [s]
  CouplingKind coupling            = COUPLING_TWO_WAY;
  double       checkpoint_wall     = 600;  // checkpoint every this many wall seconds, 0 = off [s]
  double       checkpoint_sim      = 0;    // and every this much simulated time, 0 = off [s]
  double       progress_interval   = 5;    // progress line every this many wall seconds [s]
  char         restart[PETSC_MAX_PATH_LEN] = "";
  double       stop_after_wall     = 0;    // write a checkpoint and stop after this wall time, 0 = off [s]
};

PetscErrorCode TimeProcessOptions(MPI_Comm comm, TimeOptions *opt);

/// Install SIGTERM/SIGINT handlers that request a checkpoint and a clean stop. Not collective.
void InstallStopHandlers();

class Simulation {
public:
  /// Everything the run needs, set up from the options database. Collective.
  PetscErrorCode Setup(MPI_Comm comm, const GeomOptions &geom, const PartitionOptions &part, const Materials &mat, const MesoOptions *meso, const FlowOptions &flow,
                       const MechOptions &mech, const TimeOptions &time, const OutputOptions &out);
  /// Run from t = 0 (or the restart time) to the last output time. Collective.
  PetscErrorCode Run();

  const Domain &GetDomain() const { return dom_; }
  const std::vector<CrackReport> &Reports() const { return reports_; }

private:
  PetscErrorCode Equilibrate(double t);
  PetscErrorCode HygralInput(std::vector<double> *sp) const;
  PetscErrorCode WriteOutput(double t);
  PetscErrorCode WriteCheckpoint(double t);
  PetscErrorCode ReadCheckpoint(const char *path);
  PetscErrorCode Progress(double t, bool force);
  PetscErrorCode BrokenDomainBonds(std::vector<uint8_t> *broken) const;
  PetscErrorCode LocalDisplacement(std::vector<double> *u) const;
  PetscErrorCode BrokenPairs(std::vector<int64_t> *pairs) const;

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

  std::vector<double> sp_eq_;     // S P at the last equilibrium, per owned point [MPa]
  std::vector<double> theta_eq_;  // theta at the last equilibrium, per owned point
  std::vector<double> theta_dot_; // lagged dilatation rate [1/s]
  std::vector<double> sp_check_;  // S P at the last coupling check, per owned point [MPa]
  double              t_eq_ = 0, interval_ = 1;
  PetscInt            next_output_ = 0, n_equilibria_ = 0, adr_its_ = 0, flow_steps_ = 0;
  PetscLogDouble      wall_start_ = 0, last_progress_ = 0, last_checkpoint_ = 0;
  double              t_start_ = 0, last_checkpoint_sim_ = 0, last_progress_t_ = 0;
  PetscLogDouble      last_progress_wall_ = 0;
  std::vector<CrackReport> reports_;
  FILE               *csv_ = nullptr;
};

} // namespace pdshrink
