#pragma once
/// The run's configuration, checked before any work: the built-in default scene as the option
/// defaults, the raw options database (missing values, integers that do not fit, lengths), one
/// range-check helper with one message form, and VerifyConfiguration (every cross-option check,
/// the memory estimate, runs that cannot finish, options the scene ignores).
#include "pdshrink/coupling.h"
#include "pdshrink/flow.h"
#include "pdshrink/io.h"
#include "pdshrink/lattice.h"
#include "pdshrink/materials.h"
#include "pdshrink/mechanics.h"
#include "pdshrink/mesostructure.h"
#include "pdshrink/option_registry.h"
#include "pdshrink/partition.h"

namespace pdshrink {

/// The options of the built-in default scene (inputs/default.opts). SetSceneDefaults makes them
/// the option defaults; the string is what the banner and the README show.
extern const char *const kDefaultScene;

/// Set the defaults of every option that differs between the library's structs (the paper's
/// 9 x 18 mm cylinder at dx 0.2, gamma factor 1) and the built-in default scene: cylinder
/// 6 x 6 mm, dx 0.3, 40 % spheres of 2 mm, gaps 0.1 mm, gamma factor 3, outputs 60, 300 s.
/// Call before the *ProcessOptions functions (which take the struct values as defaults).
void SetSceneDefaults(GeomOptions *geom, MesoOptions *meso, Materials *mat, TimeOptions *time);

/// Upper limit of -time_outputs entries.
constexpr int kMaxOutputTimes = 1000;

/// Check the raw options database before any option is read: a pdshrink option given without a
/// value (the last occurrence counts, also from options files), an integer option whose value
/// does not fit a PetscInt (or is not an integer; hexadecimal 0x.. is accepted as for reals and
/// rewritten in decimal), strings longer than the buffers they go to, more than kMaxOutputTimes
/// output times. Collective; fails on all ranks with one message.
PetscErrorCode CheckOptionValues(MPI_Comm comm);

/// The one form of every range error: "-NAME must lie in [lo, hi] UNIT, got V" or, for a
/// half-open range with an infinite end, "-NAME must be > lo UNIT, got V". interval is written
/// as in the -help text: "(0, 1]", "[1, inf)", "(-inf, 0)". NaN is always out of range.
/// Collective on comm (all ranks hold the same value). why (may be null) is appended.
/// Options of the solvers PETSc reads when they are created (prefixes flow_ksp_, flow_pc_, flow_mg_,
/// mech_newton_ksp_, mech_newton_pc_, mech_newton_mg_). Not collective.
bool           IsSolverOption(const char *name);
PetscErrorCode CheckRange(MPI_Comm comm, const char *name, double value, const char *interval, const char *unit = "", const char *why = nullptr);

/// All option structs of a run, read.
struct Configuration {
  GeomOptions      geom;
  PartitionOptions part;
  OutputOptions    out;
  Materials        mat;
  MesoOptions      meso;
  FlowOptions      flow;
  MechOptions      mech;
  TimeOptions      time;
  bool             simulate = true; // -run_mode simulate (else meso or lattice only)
};

/// Every check that needs more than one option, run right after the options are read and before
/// any meso-structure, lattice or bond is built: coupling/scheme combinations, the meso-structure
/// fitting the specimen, the memory estimate against the machine's memory, runs that cannot
/// finish (output times, -time_mech_dsp), zero-load runs; and a warning line for each option
/// set but irrelevant to the scene. Collective.
PetscErrorCode VerifyConfiguration(MPI_Comm comm, const Configuration &c);

/// Estimated memory of the run [bytes], all ranks together, from the lattice point count
/// (specimen and shell) and the bond stencil.
double EstimateMemory(const Configuration &c, double *n_points, double *n_bonds);

} // namespace pdshrink
