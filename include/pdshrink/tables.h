#pragma once
/// Tables written with the output: the crack CSV (<dir>/<prefix>_cracks.csv, one row per output
/// time; rank 0 writes, every failure is an error on every rank) and the meso-structure's
/// particle table /mesostructure in an HDF5 file (MesoWriteHDF5, declared in mesostructure.h).
///
/// Restart: the checkpoint records the rows written up to it, and the CSV is rewritten from them
/// (temporary name, then rename) before the run appends, so a restart into the same folder keeps
/// every earlier row, and rows written after the checkpoint (a run killed between an output and
/// its checkpoint) are dropped because they are recomputed.
#include <cstdio>
#include <string>

#include "pdshrink/cracks.h"

namespace pdshrink {

/// The CSV header line (newline included).
std::string CrackCsvHeader();
/// One data row (newline included): time, total measures, per-region measures, water loss.
std::string CrackCsvRow(double t, const CrackReport &rep, double water_loss);

class CrackCsv {
public:
  CrackCsv()                            = default;
  CrackCsv(const CrackCsv &)            = delete;
  CrackCsv &operator=(const CrackCsv &) = delete;
  ~CrackCsv();
  /// Write the header and the earlier rows (empty for a new run) to path and keep it open for
  /// appending. Collective.
  PetscErrorCode Open(MPI_Comm comm, const std::string &path, const std::string &rows);
  /// Append a row and flush. Collective.
  PetscErrorCode Append(const std::string &row);
  PetscErrorCode Close();

private:
  MPI_Comm    comm_ = MPI_COMM_NULL;
  std::string path_;
  FILE       *f_ = nullptr;
};

} // namespace pdshrink
