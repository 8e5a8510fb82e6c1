#include "pdshrink/tables.h"

#include <unistd.h>

#include <cstring>

#include "pdshrink/checkpoint.h"
#include "pdshrink/mesostructure.h"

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
  int k = std::snprintf(buf, sizeof buf, "%.10g,%.8g,%.8g,%.8g,%.8g,%.8g,%lld,%lld", t, m.length, m.area, m.volume, m.width, m.length * m.width, (long long)m.bonds, (long long)rep.damaged_points);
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
    FILE             *t = std::fopen(tmp.c_str(), "w");
    ok                  = t != nullptr;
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

namespace {

herr_t WriteDataset(hid_t group, const char *name, hid_t type, int rank, const hsize_t *dims, const void *data, bool writer, hid_t dxpl)
{
  const hid_t filespace = H5Screate_simple(rank, dims, nullptr);
  const hid_t memspace  = H5Screate_simple(rank, dims, nullptr);
  const hid_t dset      = H5Dcreate2(group, name, type, filespace, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  herr_t      err       = (filespace < 0 || memspace < 0 || dset < 0) ? -1 : 0;
  if (!err && !writer) err = H5Sselect_none(filespace) < 0 || H5Sselect_none(memspace) < 0 ? -1 : 0;
  // An empty table (no polyhedron vertices) is created and not written: the same on every rank.
  if (!err && H5Sget_simple_extent_npoints(filespace) > 0) err = H5Dwrite(dset, type, memspace, filespace, dxpl, data);
  if (dset >= 0) H5Dclose(dset);
  if (memspace >= 0) H5Sclose(memspace);
  if (filespace >= 0) H5Sclose(filespace);
  return err;
}

} // namespace

PetscErrorCode MesoWriteHDF5(hid_t file, const Mesostructure &meso)
{
  MPI_Comm    comm     = MPI_COMM_SELF;
  MPI_Info    info     = MPI_INFO_NULL;
  PetscMPIInt rank     = 0;
  bool        parallel = false;

  PetscFunctionBeginUser;
  const hid_t fapl = H5Fget_access_plist(file);
  PetscCheck(fapl >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "MesoWriteHDF5: not an open HDF5 file");
  if (H5Pget_driver(fapl) == H5FD_MPIO) {
    PetscCheck(H5Pget_fapl_mpio(fapl, &comm, &info) >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "H5Pget_fapl_mpio failed");
    PetscCallMPI(MPI_Comm_rank(comm, &rank));
    parallel = true;
  }
  H5Pclose(fapl);
  const hid_t dxpl = H5Pcreate(H5P_DATASET_XFER);
  if (parallel) H5Pset_dxpl_mpio(dxpl, H5FD_MPIO_COLLECTIVE);
  const std::size_t   n = meso.particles.size();
  std::vector<int>    shape(n);
  std::vector<double> center(3 * n), rotation(9 * n), scale(n), volume(n), sphericity(n);
  for (std::size_t i = 0; i < n; i++) {
    const MesoParticle &p = meso.particles[i];
    shape[i]              = (int)p.kind;
    for (int a = 0; a < 3; a++) {
      center[3 * i + a] = p.geometry.center[a];
      for (int b = 0; b < 3; b++) rotation[9 * i + 3 * a + b] = p.geometry.rotation(a, b);
    }
    scale[i]      = p.geometry.scale;
    volume[i]     = p.volume;
    sphericity[i] = p.sphericity;
  }
  // Each polyhedron's hull vertices in the specimen frame [mm] (rotated, scaled, translated:
  // x = center + scale R v); spheres have none. Particle i owns rows vertex_offset[i] ..
  // vertex_offset[i + 1] - 1 of vertices.
  std::vector<int64_t> vertex_offset(n + 1, 0);
  std::vector<double>  vertices;
  for (std::size_t i = 0; i < n; i++) {
    const Particle &g = meso.particles[i].geometry;
    if (!g.body->IsSphere())
      for (const Vec3 &v : g.WorldVertices())
        for (int a = 0; a < 3; a++) vertices.push_back(v[a]);
    vertex_offset[i + 1] = (int64_t)(vertices.size() / 3);
  }
  double        none  = 0;
  const hid_t   group = H5Gcreate2(file, "/mesostructure", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  const hsize_t d1[1] = {n}, d2[2] = {n, 3}, d3[3] = {n, 3, 3}, dof[1] = {n + 1}, dv[2] = {vertices.size() / 3, 3};
  const bool    writer = rank == 0;
  herr_t        err    = group < 0 ? -1 : 0;
  if (!err) err = WriteDataset(group, "shape", H5T_NATIVE_INT32, 1, d1, shape.data(), writer, dxpl);
  if (!err) err = WriteDataset(group, "center", H5T_NATIVE_DOUBLE, 2, d2, center.data(), writer, dxpl);
  if (!err) err = WriteDataset(group, "rotation", H5T_NATIVE_DOUBLE, 3, d3, rotation.data(), writer, dxpl);
  if (!err) err = WriteDataset(group, "scale", H5T_NATIVE_DOUBLE, 1, d1, scale.data(), writer, dxpl);
  if (!err) err = WriteDataset(group, "volume", H5T_NATIVE_DOUBLE, 1, d1, volume.data(), writer, dxpl);
  if (!err) err = WriteDataset(group, "sphericity", H5T_NATIVE_DOUBLE, 1, d1, sphericity.data(), writer, dxpl);
  if (!err) err = WriteDataset(group, "vertex_offset", H5T_NATIVE_INT64, 1, dof, vertex_offset.data(), writer, dxpl);
  if (!err) err = WriteDataset(group, "vertices", H5T_NATIVE_DOUBLE, 2, dv, vertices.empty() ? &none : vertices.data(), writer, dxpl);
  if (group >= 0) H5Gclose(group);
  H5Pclose(dxpl);
  // One outcome on every rank of the file's communicator (rank 0 writes the data).
  int ok = err >= 0, all = ok;
  if (parallel) PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, comm));
  char name[PETSC_MAX_PATH_LEN] = "(unnamed)";
  if (!all) H5Fget_name(file, name, sizeof name);
  if (parallel) {
    PetscCallMPI(MPI_Comm_free(&comm));
    if (info != MPI_INFO_NULL) PetscCallMPI(MPI_Info_free(&info));
  }
  PetscCheck(all, parallel ? PETSC_COMM_WORLD : PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "cannot write the particle table /mesostructure to %s", name);
  PetscFunctionReturn(0);
}

} // namespace pdshrink
