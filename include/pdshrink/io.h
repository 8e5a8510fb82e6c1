#pragma once
/// Output (options prefix -out_): parallel HDF5 written collectively in natural lattice order,
/// with an XDMF file (Polyvertex topology) that ParaView opens.
///
/// Layout of <dir>/<prefix>.h5 (every dataset carries the string attributes "units" and
/// "description"; the file carries "program", "version", "git_commit", "options", "units",
/// "phase_codes", "particle_codes" and the lattice box "grid_shape" (nk nj ni), "grid_origin"
/// (x y z of box point 0) [mm], "grid_spacing" [mm]; step groups carry "time" [s] and "complete"):
///   /lattice/coordinates (N x 3), /lattice/connectivity (0..N-1), /lattice/phase,
///   /lattice/specimen (1 specimen, 0 drying shell), /lattice/particle_id, /lattice/owner_rank,
///   /lattice/neighbours         static point fields, written once
///   /grid/phase, /grid/specimen  the same on the structured lattice box (nk x nj x ni; -1 / 0 off the lattice)
///   /steps/000000/<field>        time series; attribute "time" [s] on each step group
///   /steps/000000/grid/<field>   the step's fields on the box, NaN off the specimen
///   /options                     one string attribute per option (name without '-') with the value the
///                                run used, defaults included (lists comma-separated: time_outputs "60,300")
/// Two XDMF files index it: <prefix>.xmf (points, one Polyvertex cell per point) and
/// <prefix>_grid.xmf (3DCoRectMesh of the box, for Slice, Contour and volume rendering).
/// Each rank scatters its owned values to a contiguous natural-order slab (whole k planes for the
/// box) and writes that slab. Every HDF5 call is checked and every failure is a collective error.
/// The XDMF files are rewritten (temporary name, then rename) after every complete step, so a
/// failed or killed run leaves them indexing the steps up to its last complete one.
///
/// Append (restart): Open(dom, opt, true, t) reopens an existing .h5 written for the same lattice,
/// keeps its steps with time <= t (later ones, written after the checkpoint, are unlinked) and
/// continues the numbering; the XDMF files are rebuilt from the steps found in the .h5. A file
/// that does not open (killed before its first flush) is created anew when the checkpoint counts
/// no output time done: nothing in it was kept.
#include <hdf5.h>

#include <cstdint>
#include <string>
#include <vector>

#include "pdshrink/domain.h"

namespace pdshrink {

struct OutputOptions {
  char      dir[PETSC_MAX_PATH_LEN] = "pdshrink_out";
  char      prefix[256]             = "pdshrink";
  PetscBool enable                  = PETSC_TRUE;
};

/// Program version and git commit compiled in (CMake generates them at build time).
const char *ProgramVersion();
const char *ProgramCommit();

/// Read -out_* options; create the folder and check that it is writable. Collective.
PetscErrorCode OutputProcessOptions(MPI_Comm comm, OutputOptions *opt);

/// A scatter from the owned values to another layout, with its two vectors: `from` is a view of the
/// caller's array (nc values per owned point, alive while the scatter is), `to` the target. Built
/// for one read or write and freed with it.
struct OwnedScatter {
  Vec        from = nullptr, to = nullptr;
  VecScatter sc = nullptr;
  OwnedScatter() = default;
  OwnedScatter(const OwnedScatter &) = delete;
  OwnedScatter &operator=(const OwnedScatter &) = delete;
  ~OwnedScatter();

protected:
  /// `from` over owned, `to` as given; then the scatter of the block index sets (a point's nc
  /// values move as one unit: one entry per point). Collective.
  PetscErrorCode Create(const Domain &d, PetscInt nc, const double *owned, Vec target, const std::vector<PetscInt> &points, const std::vector<PetscInt> &targets);
};

/// Owned values (Domain order) <-> a natural-order Vec split into whole points (natural rows lo ..
/// hi-1 on this rank). Collective.
struct NaturalScatter : OwnedScatter {
  PetscInt       lo = 0, hi = 0;
  PetscErrorCode Build(const Domain &d, PetscInt nc, const double *owned);
};

/// This rank's rows of an (n x 2) int64 dataset, given chunk by chunk, so that no array of all of
/// them is held (late in a paper run the broken pairs are 1.5 M rows, 24 MB, at the output's and
/// the checkpoint's peak).
class PairRows {
public:
  virtual ~PairRows() = default;
  /// Rows of this rank. Not collective.
  virtual int64_t Count() const = 0;
  /// The next at most max rows (2 values each) into rows, in order; returns how many. Not collective.
  virtual size_t Next(int64_t *rows, size_t max) = 0;
};

/// Create the (n_total x 2) int64 dataset path of file and write every rank's rows, concatenated
/// in rank order, chunk rows at a time. *ok: 1 on every rank when the create succeeded on every
/// rank and the writes on this one (a failed create stops every rank before the writes; after a
/// failed write every rank still makes the same collective writes). Collective.
constexpr size_t kPairChunk = 1 << 16;
PetscErrorCode   WritePairRows(MPI_Comm comm, hid_t file, const char *path, PairRows &rows, int *ok, size_t chunk = kPairChunk);

class Output {
public:
  ~Output();
  /// Bind to a Domain without creating a file (for checkpoint reading/writing). Collective.
  PetscErrorCode Attach(const Domain &dom);
  /// Create the file and write the static lattice fields. Collective.
  /// append: reopen the existing .h5 of this prefix instead (it must hold the same lattice), keep
  /// its steps with time <= keep_until (later steps are unlinked) and append after them; no file
  /// yet means a fresh one. steps_done: the output times the checkpoint counts as written; when it
  /// is 0 an unreadable file (a run killed before its first flush) is written anew, otherwise it is
  /// a collective error that says what is lost. Collective.
  PetscErrorCode Open(const Domain &dom, const OutputOptions &opt, bool append = false, double keep_until = 1e300, PetscInt steps_done = 0);
  /// Flush the file to disk (a run killed after this finds a readable file). Collective.
  PetscErrorCode Flush();
  /// Write a per-point field to any open parallel HDF5 file, in natural order. Collective.
  PetscErrorCode WriteNatural(hid_t file, const std::string &path, const double *owned, PetscInt ncomp, bool as_int);
  /// Write rows of int64 pairs from every rank, concatenated in rank order. Collective.
  PetscErrorCode WritePairs(hid_t file, const std::string &path, PairRows &rows);
  /// Store the options given (the string attribute "options" of the file) and every resolved
  /// option (group /options, from the registry of pdshrink/option_registry.h). Collective.
  PetscErrorCode WriteOptionsAttribute(hid_t file);
  /// Read a per-point field written by WriteNatural (any rank count) into owned values. Collective.
  PetscErrorCode ReadNatural(hid_t file, const std::string &path, PetscInt ncomp, double *owned);
  /// Write a static per-point field (owned values in local order, ncomp per point). Collective.
  PetscErrorCode WriteStatic(const char *name, const double *owned, PetscInt ncomp, bool as_int);
  /// Start a time step group. Collective.
  PetscErrorCode BeginStep(double time);
  /// Write a field of the current step. Collective.
  PetscErrorCode WriteStepField(const char *name, const double *owned, PetscInt ncomp, bool as_int);
  /// Write per-rank rows of int64 pairs (e.g. broken bonds as natural ids) into the current step,
  /// concatenated in rank order. Collective.
  PetscErrorCode WriteStepPairs(const char *name, PairRows &rows);
  /// Flush the file and rewrite the XDMF index. Collective.
  PetscErrorCode EndStep();
  /// Write the XDMF index and close the file. Collective.
  PetscErrorCode Close();
  hid_t          File() const { return file_; }
  /// Output times of the steps in the file (including steps kept from an appended run).
  std::vector<double> StepTimes() const;
  std::string         GridXdmfPath() const { return grid_xdmf_path_; }
  /// True when Open reopened an existing file (append); its /mesostructure is already there.
  bool        Appended() const { return appended_; }
  std::string H5Path() const { return h5_path_; }
  std::string XdmfPath() const { return xdmf_path_; }

private:
  struct FieldRecord {
    std::string name, path;
    PetscInt    ncomp;
    bool        as_int;
  };
  struct StepRecord {
    double                   time;
    std::string              group;
    std::vector<FieldRecord> fields;
  };
  PetscErrorCode Write(const std::string &path, const double *owned, PetscInt ncomp, bool as_int) { return WriteNatural(file_, path, owned, ncomp, as_int); }
  PetscErrorCode WriteXdmf();
  std::string    XdmfText(bool grid) const;
  PetscErrorCode WriteGrid(const std::string &path, const double *owned, PetscInt ncomp, bool specimen_only, double fill, const char *name);
  PetscErrorCode WriteStaticFields();
  PetscErrorCode ReadBackSteps(double keep_until);
  /// Every rank's ok flag reduced; a failure on any rank is an error on all. Collective.
  PetscErrorCode Collective(int ok, const char *what, const std::string &path);

  const Domain            *dom_  = nullptr;
  hid_t                    file_ = -1;
  std::string              dir_, h5_path_, h5_name_, xdmf_path_, grid_xdmf_path_;
  double                   step_bytes_ = 0; // file growth of the last step [bytes]
  bool                     appended_   = false;
  uintmax_t                last_size_  = 0;
  std::vector<FieldRecord> static_;
  std::vector<StepRecord>  steps_;
};

} // namespace pdshrink
