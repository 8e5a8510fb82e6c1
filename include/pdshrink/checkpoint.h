#pragma once
/// Checkpoint files (parallel HDF5) and the checked HDF5 calls they are written and read with.
///
/// Layout of <dir>/<prefix>_checkpoint.h5 (format 2):
///   /problem   one double attribute per value that defines the problem (geometry, dx, horizon,
///              meso-structure, materials, flow and coupling model) and two exact hashes of the
///              lattice points (natural id, phase, particle, bond count); a restart is refused with
///              the first value that differs (ProblemRecordOf, CheckProblem). Solver settings are
///              recorded too; a restart may change them (reported).
///   /state     attributes: time, t_eq, interval, n_equilibria, adr_its, flow_* (step controller
///              and preconditioner schedule), pending_equilibrium, last_output_time,
///              mech_extrapolation_count (0-2, the equilibria -time_mech_extrapolate linear has
///              stored; absent in older files: 0); per-point datasets in natural lattice order (P,
///              P_prev, pc_diag, sp_eq, sp_check, theta_dot, u, u_last_equilibrium when pending,
///              x_u_last with one stored equilibrium, x_u_older and x_sp_older with two) and
///              broken_pairs (natural ids, each pair once), so any rank count reads it.
///   /mesostructure (the particle table), attribute "options" (the options database).
///
/// Every HDF5 call is checked; a failure on any rank is an error on every rank (no deadlock) that
/// names the file and the object. The file is written under a temporary name and renamed when
/// complete, so a failed or killed write leaves the previous checkpoint as it was.
#include <hdf5.h>
#include <petscsys.h>

#include <string>
#include <vector>

#include "pdshrink/domain.h"
#include "pdshrink/io.h"

namespace pdshrink {

/// Values that define a problem, in a fixed order (the first mismatch is reported). solver: a
/// solver setting (tolerances, step control, breaking schedule), which a restart may change: the
/// change is reported, not refused.
struct ProblemEntry {
  std::string name;
  double      value;
  bool        solver = false;
};
using ProblemRecord = std::vector<ProblemEntry>;

/// Collective check: if cond is false on any rank, every rank returns the error code with the
/// message (printed once). Use for every check whose outcome may differ between ranks.
PetscErrorCode CheckAll(MPI_Comm comm, bool cond, PetscErrorCode code, const char *fmt, ...) PETSC_ATTRIBUTE_FORMAT(4, 5);

/// An open parallel HDF5 file with checked, collective helpers. Closes on destruction (every path).
class H5Checked {
public:
  H5Checked()                             = default;
  H5Checked(const H5Checked &)            = delete;
  H5Checked &operator=(const H5Checked &) = delete;
  ~H5Checked();
  /// Create (truncate) or open read-only, with MPI-IO on comm. Collective.
  PetscErrorCode Create(MPI_Comm comm, const std::string &path) { return OpenFile(comm, path, true); }
  PetscErrorCode Open(MPI_Comm comm, const std::string &path) { return OpenFile(comm, path, false); }
  /// Close and check that everything reached the file. Collective.
  PetscErrorCode Close();
  /// After a failed write: close without caring what reaches the file (collective, no error).
  void               Abandon();
  hid_t              Id() const { return file_; }
  const std::string &Path() const { return path_; }
  MPI_Comm           Comm() const { return comm_; }

  PetscErrorCode CreateGroup(const char *group);
  PetscErrorCode RequireGroup(const char *group, const char *what);
  PetscErrorCode WriteAttr(const char *group, const char *name, double v);
  PetscErrorCode HasAttr(const char *group, const char *name, bool *has);
  /// Read a scalar numeric attribute and check it lies in [lo, hi] (lo excluded when lo_open),
  /// is finite, and is an integer when integer. Collective.
  PetscErrorCode ReadAttr(const char *group, const char *name, double lo, double hi, bool lo_open, bool integer, double *v);
  /// Per-point field in natural order (ncomp per point) from owned values (Domain order). Collective.
  PetscErrorCode WriteNatural(const Domain &d, const char *path, const double *owned, PetscInt ncomp);
  /// Read such a field after checking presence, shape (N x ncomp), type (float) and finiteness.
  PetscErrorCode ReadNatural(const Domain &d, const char *path, PetscInt ncomp, double *owned);
  /// Rows of int64 pairs from every rank, in rank order. Collective.
  PetscErrorCode WritePairs(const char *path, PairRows &rows, size_t chunk = kPairChunk);
  /// All rows (a, b) of a pair dataset on every rank as sorted keys a N + b, checked: present,
  /// (n x 2), integer, 0 <= a < b < N, no pair twice. Collective.
  PetscErrorCode ReadPairKeys(const char *path, int64_t N, std::vector<int64_t> *keys, size_t chunk = kPairChunk);
  /// The string attribute "options" of the file (the options database). Collective.
  PetscErrorCode WriteOptions();
  /// A string attribute of a group. Read: checked present and a string. Collective.
  PetscErrorCode WriteString(const char *group, const char *name, const std::string &v);
  PetscErrorCode ReadString(const char *group, const char *name, std::string *v);

private:
  PetscErrorCode OpenFile(MPI_Comm comm, const std::string &path, bool create);
  PetscErrorCode Check(bool ok, const char *what, const char *object);
  MPI_Comm       comm_ = MPI_COMM_NULL;
  std::string    path_;
  hid_t          file_ = -1;
};

/// The record of the problem the run solves (collective: the lattice hashes are reduced).
struct MesoOptions;
struct Materials;
struct FlowOptions;
struct MechOptions;
struct TimeOptions;
PetscErrorCode ProblemRecordOf(const Domain &d, const MesoOptions *meso, size_t n_particles, const Materials &mat, const FlowOptions &flow, const MechOptions &mech, const TimeOptions &time,
                               ProblemRecord *rec);
PetscErrorCode WriteProblem(H5Checked &f, const ProblemRecord &rec);
/// Refuse a checkpoint of another problem, naming the first value that differs; report changed
/// solver settings. Collective.
PetscErrorCode CheckProblem(H5Checked &f, const ProblemRecord &rec);

} // namespace pdshrink
