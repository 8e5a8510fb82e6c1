#pragma once
/// Tables written with the output: the crack CSV (<dir>/<prefix>_cracks.csv, one row per output
/// time; rank 0 writes, every failure is an error on every rank) and the meso-structure's
/// particle table /mesostructure in an HDF5 file (MesoWriteHDF5, declared in mesostructure.h):
/// per particle i (n rows) shape (ShapeKinds code), center (n x 3) [mm], rotation (n x 3 x 3, body
/// -> specimen frame), scale, volume [mm^3], sphericity, and vertex_offset (n + 1): rows
/// vertex_offset[i] .. vertex_offset[i + 1] - 1 of vertices (m x 3) [mm] are particle i's hull
/// vertices in the specimen frame, center + scale R v (none for a sphere: its radius is
/// (3 volume / (4 pi))^(1/3)).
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
