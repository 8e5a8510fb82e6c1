#include "pdshrink/tables.h"

#include <unistd.h>

#include <cstring>

#include "pdshrink/checkpoint.h"

namespace pdshrink {

std::string CrackCsvHeader()
{
  std::string h = "time_s,length_mm,area_mm2,volume_mm3,width_mm,L_times_w_mm2,broken_bonds,damaged_points";
  for (int r = 0; r < 3; ++r) h += std::string(",") + CrackRegionNames[r] + "_length_mm," + CrackRegionNames[r] + "_volume_mm3," + CrackRegionNames[r] + "_width_mm";
  return h + ",water_loss_mm3\n";
}

std::string CrackCsvRow(double t, const CrackReport &rep, double water_loss)
{
  char                buf[512];
  const CrackMeasure &m = rep.region[CRACK_TOTAL];
  int                 k = std::snprintf(buf, sizeof buf, "%.10g,%.8g,%.8g,%.8g,%.8g,%.8g,%lld,%lld", t, m.length, m.area, m.volume, m.width, m.length * m.width, (long long)m.bonds, (long long)rep.damaged_points);
  for (int r = 0; r < 3; ++r) k += std::snprintf(buf + k, sizeof buf - k, ",%.8g,%.8g,%.8g", rep.region[r].length, rep.region[r].volume, rep.region[r].width);
  std::snprintf(buf + k, sizeof buf - k, ",%.10g\n", water_loss);
  return buf;
}

CrackCsv::~CrackCsv()
{
  if (f_) std::fclose(f_);
}

PetscErrorCode CrackCsv::Open(MPI_Comm comm, const std::string &path, const std::string &rows)
{
  PetscMPIInt rank;
  PetscFunctionBeginUser;
  comm_ = comm, path_ = path;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  int ok = 1;
  if (!rank) {
    const std::string tmp = path + ".tmp", head = CrackCsvHeader();
    FILE             *t   = std::fopen(tmp.c_str(), "w");
    ok                    = t != nullptr;
    if (ok) ok = std::fwrite(head.data(), 1, head.size(), t) == head.size() && std::fwrite(rows.data(), 1, rows.size(), t) == rows.size();
    if (t) ok = std::fclose(t) == 0 && ok;
    if (ok) ok = std::rename(tmp.c_str(), path.c_str()) == 0;
    else unlink(tmp.c_str());
    if (ok) ok = (f_ = std::fopen(path.c_str(), "a")) != nullptr;
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm));
  PetscCall(CheckAll(comm, ok, PETSC_ERR_FILE_OPEN, "cannot write %s", path.c_str()));
  PetscFunctionReturn(0);
}

PetscErrorCode CrackCsv::Append(const std::string &row)
{
  PetscMPIInt rank;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm_, &rank));
  int ok = 1;
  if (!rank) ok = f_ && std::fwrite(row.data(), 1, row.size(), f_) == row.size() && std::fflush(f_) == 0;
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm_));
  PetscCall(CheckAll(comm_, ok, PETSC_ERR_FILE_OPEN, "cannot append a row to %s", path_.c_str()));
  PetscFunctionReturn(0);
}

PetscErrorCode CrackCsv::Close()
{
  PetscFunctionBeginUser;
  int ok = 1;
  if (f_) ok = std::fclose(f_) == 0;
  f_ = nullptr;
  if (comm_ != MPI_COMM_NULL) {
    PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm_));
    PetscCall(CheckAll(comm_, ok, PETSC_ERR_FILE_OPEN, "cannot close %s", path_.c_str()));
  }
  comm_ = MPI_COMM_NULL;
  PetscFunctionReturn(0);
}

} // namespace pdshrink
