#pragma once
/// Output (options prefix -out_): parallel HDF5 written collectively in natural lattice order,
/// with an XDMF file (Polyvertex topology) that ParaView opens.
///
/// Layout of <dir>/<prefix>.h5:
///   /lattice/coordinates (N x 3), /lattice/phase, /lattice/particle_id, /lattice/owner_rank,
///   /lattice/neighbours       static fields, written once
///   /steps/000000/<field>      time series; attribute "time" [s] on each step group
/// Each rank scatters its owned values to a contiguous natural-order slab and writes that slab.
/// The XDMF file is rewritten (temporary name, then rename) after every step, so a killed run
/// leaves a readable time series up to its last completed step.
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

/// Read -out_* options; create the folder and check that it is writable. Collective.
PetscErrorCode OutputProcessOptions(MPI_Comm comm, OutputOptions *opt);

class Output {
public:
  ~Output();
  /// Bind to a Domain without creating a file (for checkpoint reading/writing). Collective.
  PetscErrorCode Attach(const Domain &dom);
  /// Create the file and write the static lattice fields. Collective.
  PetscErrorCode Open(const Domain &dom, const OutputOptions &opt);
  /// A restart: continue the time series of an existing file, keeping its steps at or before
  /// keep_until [s] and removing later ones; without a file, Open (*created = true). Collective.
  PetscErrorCode Reopen(const Domain &dom, const OutputOptions &opt, double keep_until, bool *created);
  /// Write a per-point field to any open parallel HDF5 file, in natural order. Collective.
  PetscErrorCode WriteNatural(hid_t file, const std::string &path, const double *owned, PetscInt ncomp, bool as_int);
  /// Write rows of int64 pairs from every rank, concatenated in rank order. Collective.
  PetscErrorCode WritePairs(hid_t file, const std::string &path, const std::vector<int64_t> &pairs);
  /// Store the options database as the string attribute "options" of the file. Collective.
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
  PetscErrorCode WriteStepPairs(const char *name, const std::vector<int64_t> &pairs);
  /// Flush the file and rewrite the XDMF index. Collective.
  PetscErrorCode EndStep();
  /// Write the XDMF index and close the file. Collective.
  PetscErrorCode Close();
  hid_t          File() const { return file_; }
  std::string    H5Path() const { return h5_path_; }
  std::string    XdmfPath() const { return xdmf_path_; }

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
  PetscErrorCode ScatterFor(PetscInt ncomp, Vec *from, Vec *to, VecScatter *sc);

  const Domain            *dom_ = nullptr;
  hid_t                    file_ = -1;
  std::string              h5_path_, h5_name_, xdmf_path_;
  std::vector<FieldRecord> static_;
  std::vector<StepRecord>  steps_;
  // Natural-order scatter per component count (index = ncomp).
  Vec        from_[4] = {nullptr, nullptr, nullptr, nullptr}, to_[4] = {nullptr, nullptr, nullptr, nullptr};
  VecScatter sc_[4]   = {nullptr, nullptr, nullptr, nullptr};
};

} // namespace pdshrink
