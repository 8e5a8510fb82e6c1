#include "pdshrink/io.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "pdshrink/log.h"

namespace pdshrink {

namespace {
/// mkdir -p; returns 0 on success.
int MakeDirs(const char *path)
{
  char buf[PETSC_MAX_PATH_LEN];
  std::snprintf(buf, sizeof buf, "%s", path);
  for (char *p = buf + 1; *p; ++p)
    if (*p == '/') {
      *p = 0;
      if (mkdir(buf, 0755) && errno != EEXIST) return -1;
      *p = '/';
    }
  if (mkdir(buf, 0755) && errno != EEXIST) return -1;
  return 0;
}
/// Select rows [start, start + count) of a file space for this rank (none when count is 0) and
/// return the matching memory space. Not collective.
hid_t SelectRows(hid_t fs, int rank, const hsize_t start[2], const hsize_t count[2])
{
  hid_t ms = H5Screate_simple(rank, count, nullptr);
  if (count[0] == 0) {
    H5Sselect_none(fs);
    H5Sselect_none(ms);
  } else H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, nullptr, count, nullptr);
  return ms;
}

/// A transfer property list for collective MPI-IO.
hid_t CollectiveTransfer()
{
  hid_t xfer = H5Pcreate(H5P_DATASET_XFER);
  H5Pset_dxpl_mpio(xfer, H5FD_MPIO_COLLECTIVE);
  return xfer;
}
} // namespace

PetscErrorCode OutputProcessOptions(MPI_Comm comm, OutputOptions *opt)
{
  PetscMPIInt rank;
  PetscFunctionBeginUser;
  PetscOptionsBegin(comm, "out_", "Output (HDF5 + XDMF for ParaView)", "");
  PetscCall(PetscOptionsString("-dir", "Output folder (created if missing)", "", opt->dir, opt->dir, sizeof opt->dir, nullptr));
  PetscCall(PetscOptionsString("-prefix", "Base name of the .h5 and .xmf files", "", opt->prefix, opt->prefix, sizeof opt->prefix, nullptr));
  PetscCall(PetscOptionsBool("-enable", "Write output files", "", opt->enable, &opt->enable, nullptr));
  PetscOptionsEnd();
  PetscCheck(std::strlen(opt->prefix) > 0 && !std::strchr(opt->prefix, '/'), comm, PETSC_ERR_USER_INPUT, "-out_prefix must be a plain file name, got '%s'", opt->prefix);
  PetscBool help = PETSC_FALSE;
  PetscCall(PetscOptionsHasHelp(nullptr, &help));
  if (!opt->enable || help) PetscFunctionReturn(0); // -help writes nothing
  // Rank 0 creates the folder and probes it with a file; every rank learns the verdict.
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  int ok = 1;
  if (!rank) {
    if (MakeDirs(opt->dir)) ok = 0;
    else {
      char probe[PETSC_MAX_PATH_LEN + 32];
      std::snprintf(probe, sizeof probe, "%s/.pdshrink_probe", opt->dir);
      FILE *f = std::fopen(probe, "w");
      if (!f) ok = 0;
      else {
        std::fclose(f);
        std::remove(probe);
      }
    }
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm));
  PetscCheck(ok, comm, PETSC_ERR_USER_INPUT, "-out_dir '%s' cannot be created or written", opt->dir);
  PetscFunctionReturn(0);
}

Output::~Output()
{
  if (file_ >= 0) H5Fclose(file_);
  for (int c = 0; c < 4; ++c) {
    if (sc_[c]) VecScatterDestroy(&sc_[c]);
    if (from_[c]) VecDestroy(&from_[c]);
    if (to_[c]) VecDestroy(&to_[c]);
  }
}

PetscErrorCode Output::ScatterFor(PetscInt ncomp, Vec *from, Vec *to, VecScatter *sc)
{
  PetscFunctionBeginUser;
  PetscCheck(ncomp >= 1 && ncomp <= 3, PETSC_COMM_SELF, PETSC_ERR_ARG_OUTOFRANGE, "fields have 1 to 3 components");
  if (!sc_[ncomp]) {
    const Domain &d = *dom_;
    PetscCall(VecCreateMPI(d.comm, ncomp * d.n_owned, PETSC_DETERMINE, &from_[ncomp]));
    PetscCall(VecSetBlockSize(from_[ncomp], ncomp));
    // Whole points per rank: split the point count, not the value count.
    PetscInt nat = PETSC_DECIDE, N = d.n_global;
    PetscCall(PetscSplitOwnership(d.comm, &nat, &N));
    PetscCall(VecCreateMPI(d.comm, ncomp * nat, ncomp * d.n_global, &to_[ncomp]));
    std::vector<PetscInt> ifrom(d.n_owned), ito(d.n_owned);
    for (PetscInt l = 0; l < d.n_owned; ++l) {
      ifrom[l] = d.rstart + l;
      ito[l]   = (PetscInt)d.natural[l];
    }
    IS isf, ist;
    PetscCall(ISCreateBlock(d.comm, ncomp, d.n_owned, ifrom.data(), PETSC_COPY_VALUES, &isf));
    PetscCall(ISCreateBlock(d.comm, ncomp, d.n_owned, ito.data(), PETSC_COPY_VALUES, &ist));
    PetscCall(VecScatterCreate(from_[ncomp], isf, to_[ncomp], ist, &sc_[ncomp]));
    PetscCall(ISDestroy(&isf));
    PetscCall(ISDestroy(&ist));
  }
  *from = from_[ncomp];
  *to   = to_[ncomp];
  *sc   = sc_[ncomp];
  PetscFunctionReturn(0);
}

PetscErrorCode Output::Attach(const Domain &dom)
{
  PetscFunctionBeginUser;
  dom_ = &dom;
  PetscFunctionReturn(0);
}

PetscErrorCode Output::Open(const Domain &dom, const OutputOptions &opt)
{
  PetscFunctionBeginUser;
  dom_       = &dom;
  h5_name_   = std::string(opt.prefix) + ".h5";
  h5_path_   = std::string(opt.dir) + "/" + h5_name_;
  xdmf_path_ = std::string(opt.dir) + "/" + opt.prefix + ".xmf";
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  PetscCheck(fapl >= 0, dom.comm, PETSC_ERR_LIB, "H5Pcreate failed");
  PetscCheck(H5Pset_fapl_mpio(fapl, dom.comm, MPI_INFO_NULL) >= 0, dom.comm, PETSC_ERR_LIB, "H5Pset_fapl_mpio failed");
  file_ = H5Fcreate(h5_path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
  H5Pclose(fapl);
  int ok = file_ >= 0, all = 0;
  PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, dom.comm));
  PetscCheck(all, dom.comm, PETSC_ERR_FILE_OPEN, "cannot create HDF5 file %s", h5_path_.c_str());
  PetscCall(WriteOptionsAttribute(file_));
  hid_t g = H5Gcreate2(file_, "/lattice", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Gclose(g);
  g = H5Gcreate2(file_, "/steps", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Gclose(g);

  const PetscInt      n = dom.n_owned;
  std::vector<double> buf(3 * n);
  for (PetscInt l = 0; l < 3 * n; ++l) buf[l] = dom.x[l];
  PetscCall(WriteStatic("coordinates", buf.data(), 3, false));
  for (PetscInt l = 0; l < n; ++l) buf[l] = dom.phase[l];
  PetscCall(WriteStatic("phase", buf.data(), 1, true));
  for (PetscInt l = 0; l < n; ++l) buf[l] = dom.particle[l];
  PetscCall(WriteStatic("particle_id", buf.data(), 1, true));
  for (PetscInt l = 0; l < n; ++l) buf[l] = dom.rank;
  PetscCall(WriteStatic("owner_rank", buf.data(), 1, true));
  for (PetscInt l = 0; l < n; ++l) buf[l] = dom.bond_start[l + 1] - dom.bond_start[l];
  PetscCall(WriteStatic("neighbours", buf.data(), 1, true));
  PetscCall(WriteXdmf());
  PetscFunctionReturn(0);
}

PetscErrorCode Output::Reopen(const Domain &dom, const OutputOptions &opt, double keep_until, bool *created)
{
  PetscFunctionBeginUser;
  dom_       = &dom;
  h5_name_   = std::string(opt.prefix) + ".h5";
  h5_path_   = std::string(opt.dir) + "/" + h5_name_;
  xdmf_path_ = std::string(opt.dir) + "/" + opt.prefix + ".xmf";
  int exists = !dom.rank && access(h5_path_.c_str(), F_OK) == 0;
  PetscCallMPI(MPI_Bcast(&exists, 1, MPI_INT, 0, dom.comm));
  *created = !exists;
  if (!exists) {
    PetscCall(Open(dom, opt));
    PetscFunctionReturn(0);
  }
  H5E_auto2_t efunc;
  void       *edata;
  H5Eget_auto2(H5E_DEFAULT, &efunc, &edata);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_mpio(fapl, dom.comm, MPI_INFO_NULL);
  file_ = H5Fopen(h5_path_.c_str(), H5F_ACC_RDWR, fapl);
  H5Pclose(fapl);
  int ok = file_ >= 0;
  if (ok) { // the same lattice
    hid_t   ds = H5Dopen2(file_, "/lattice/coordinates", H5P_DEFAULT), fs = ds >= 0 ? H5Dget_space(ds) : -1;
    hsize_t dims[2] = {0, 0};
    ok = fs >= 0 && H5Sget_simple_extent_dims(fs, dims, nullptr) == 2 && dims[0] == (hsize_t)dom.n_global && H5Lexists(file_, "/steps", H5P_DEFAULT) > 0;
    if (fs >= 0) H5Sclose(fs);
    if (ds >= 0) H5Dclose(ds);
  }
  static_.clear(), steps_.clear();
  for (const char *name : {"phase", "particle_id", "owner_rank", "neighbours"}) static_.push_back({name, std::string("/lattice/") + name, 1, true});
  bool keep = true;
  for (int i = 0; ok; ++i) {
    char grp[64];
    std::snprintf(grp, sizeof grp, "/steps/%06d", i);
    if (H5Lexists(file_, grp, H5P_DEFAULT) <= 0) break;
    double time = NAN;
    hid_t  att  = H5Aopen_by_name(file_, grp, "time", H5P_DEFAULT, H5P_DEFAULT);
    ok          = att >= 0 && H5Aread(att, H5T_NATIVE_DOUBLE, &time) >= 0;
    if (att >= 0) H5Aclose(att);
    keep = keep && ok && time <= keep_until * (1 + 1e-12);
    if (!keep) { // written after the checkpoint: recomputed
      ok = ok && H5Ldelete(file_, grp, H5P_DEFAULT) >= 0;
      continue;
    }
    StepRecord rec{time, grp, {}};
    hid_t      g = H5Gopen2(file_, grp, H5P_DEFAULT);
    ok           = g >= 0;
    auto visit   = [](hid_t loc, const char *name, const H5L_info_t *, void *data) -> herr_t {
      auto *r = static_cast<StepRecord *>(data);
      if (!std::strcmp(name, "broken_pairs")) return 0;
      hid_t   ds = H5Dopen2(loc, name, H5P_DEFAULT), fs = ds >= 0 ? H5Dget_space(ds) : -1, ty = ds >= 0 ? H5Dget_type(ds) : -1;
      hsize_t dims[2] = {0, 1};
      int     nd = fs >= 0 ? H5Sget_simple_extent_dims(fs, dims, nullptr) : -1;
      bool    is_int = ty >= 0 && H5Tget_class(ty) == H5T_INTEGER;
      if (ty >= 0) H5Tclose(ty);
      if (fs >= 0) H5Sclose(fs);
      if (ds >= 0) H5Dclose(ds);
      if (nd < 1) return -1;
      r->fields.push_back({name, r->group + "/" + name, nd == 1 ? 1 : (PetscInt)dims[1], is_int});
      return 0;
    };
    if (ok) ok = H5Literate(g, H5_INDEX_NAME, H5_ITER_INC, nullptr, visit, &rec) >= 0;
    if (g >= 0) H5Gclose(g);
    steps_.push_back(rec);
  }
  H5Eset_auto2(H5E_DEFAULT, efunc, edata);
  int all = 0;
  PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, dom.comm));
  PetscCheck(all, dom.comm, PETSC_ERR_FILE_OPEN, "cannot continue %s: it is not readable or holds another lattice (restart into another -out_dir)", h5_path_.c_str());
  PetscCall(WriteXdmf());
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteNatural(hid_t file, const std::string &path, const double *owned, PetscInt ncomp, bool as_int)
{
  Vec        from, to;
  VecScatter sc;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.output_write, 0, 0, 0, 0));
  PetscCall(ScatterFor(ncomp, &from, &to, &sc));
  PetscScalar *a;
  PetscCall(VecGetArray(from, &a));
  for (PetscInt i = 0; i < ncomp * dom_->n_owned; ++i) a[i] = owned[i];
  PetscCall(VecRestoreArray(from, &a));
  PetscCall(VecScatterBegin(sc, from, to, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterEnd(sc, from, to, INSERT_VALUES, SCATTER_FORWARD));
  PetscInt lo, hi;
  PetscCall(VecGetOwnershipRange(to, &lo, &hi));
  PetscCheck(lo % ncomp == 0 && hi % ncomp == 0, PETSC_COMM_SELF, PETSC_ERR_PLIB, "natural layout splits a point");

  const hsize_t      N = (hsize_t)dom_->n_global, nc = (hsize_t)ncomp;
  const hsize_t      dims[2] = {N, nc}, start[2] = {(hsize_t)(lo / ncomp), 0}, count[2] = {(hsize_t)((hi - lo) / ncomp), nc};
  const int          rankd = ncomp == 1 ? 1 : 2;
  const hid_t        type  = as_int ? H5T_NATIVE_INT32 : H5T_NATIVE_DOUBLE;
  hid_t              fs    = H5Screate_simple(rankd, dims, nullptr);
  hid_t              ds    = H5Dcreate2(file, path.c_str(), type, fs, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  PetscCheck(ds >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "H5Dcreate2 failed for %s", path.c_str());
  hid_t              ms    = SelectRows(fs, rankd, start, count);
  hid_t              xfer  = CollectiveTransfer();
  const PetscScalar *b;
  PetscCall(VecGetArrayRead(to, &b));
  herr_t st;
  if (as_int) {
    std::vector<int32_t> ib(hi - lo);
    for (PetscInt i = 0; i < hi - lo; ++i) ib[i] = (int32_t)b[i];
    st = H5Dwrite(ds, type, ms, fs, xfer, ib.data());
  } else st = H5Dwrite(ds, type, ms, fs, xfer, b);
  PetscCall(VecRestoreArrayRead(to, &b));
  H5Pclose(xfer);
  H5Sclose(ms);
  H5Sclose(fs);
  H5Dclose(ds);
  PetscCheck(st >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "H5Dwrite failed for %s", path.c_str());
  PetscCall(PetscLogEventEnd(g_log.output_write, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode Output::ReadNatural(hid_t file, const std::string &path, PetscInt ncomp, double *owned)
{
  Vec        from, to;
  VecScatter sc;
  PetscFunctionBeginUser;
  PetscCall(ScatterFor(ncomp, &from, &to, &sc));
  PetscInt lo, hi;
  PetscCall(VecGetOwnershipRange(to, &lo, &hi));
  hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  int   ok = ds >= 0, all = 0;
  if (ok) {
    hid_t         fs = H5Dget_space(ds);
    const int     nd = H5Sget_simple_extent_ndims(fs);
    hsize_t       dims[2] = {0, 1};
    H5Sget_simple_extent_dims(fs, dims, nullptr);
    ok = (hsize_t)dom_->n_global == dims[0] && (nd == 1 ? 1 : (PetscInt)dims[1]) == ncomp;
    H5Sclose(fs);
  }
  PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, dom_->comm));
  if (ds >= 0 && !all) H5Dclose(ds);
  PetscCheck(all, dom_->comm, PETSC_ERR_FILE_UNEXPECTED, "dataset %s is missing or was written for another lattice (%" PetscInt_FMT " points expected)", path.c_str(), dom_->n_global);
  const hsize_t nc = (hsize_t)ncomp, start[2] = {(hsize_t)(lo / ncomp), 0}, count[2] = {(hsize_t)((hi - lo) / ncomp), nc};
  const int     rankd = ncomp == 1 ? 1 : 2;
  hid_t         fs = H5Dget_space(ds), ms = SelectRows(fs, rankd, start, count), xfer = CollectiveTransfer();
  PetscScalar  *b;
  PetscCall(VecGetArray(to, &b));
  const herr_t st = H5Dread(ds, H5T_NATIVE_DOUBLE, ms, fs, xfer, b);
  PetscCall(VecRestoreArray(to, &b));
  H5Pclose(xfer);
  H5Sclose(ms);
  H5Sclose(fs);
  H5Dclose(ds);
  PetscCheck(st >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_READ, "H5Dread failed for %s", path.c_str());
  PetscCall(VecScatterBegin(sc, to, from, INSERT_VALUES, SCATTER_REVERSE));
  PetscCall(VecScatterEnd(sc, to, from, INSERT_VALUES, SCATTER_REVERSE));
  const PetscScalar *a;
  PetscCall(VecGetArrayRead(from, &a));
  for (PetscInt i = 0; i < ncomp * dom_->n_owned; ++i) owned[i] = a[i];
  PetscCall(VecRestoreArrayRead(from, &a));
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteStatic(const char *name, const double *owned, PetscInt ncomp, bool as_int)
{
  PetscFunctionBeginUser;
  const std::string path = std::string("/lattice/") + name;
  PetscCall(Write(path, owned, ncomp, as_int));
  if (std::strcmp(name, "coordinates")) static_.push_back({name, path, ncomp, as_int});
  PetscFunctionReturn(0);
}

PetscErrorCode Output::BeginStep(double time)
{
  PetscFunctionBeginUser;
  char grp[64];
  std::snprintf(grp, sizeof grp, "/steps/%06d", (int)steps_.size());
  hid_t g   = H5Gcreate2(file_, grp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  hid_t sp  = H5Screate(H5S_SCALAR);
  hid_t att = H5Acreate2(g, "time", H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(att, H5T_NATIVE_DOUBLE, &time); // collective metadata write: every rank passes the same value
  H5Aclose(att);
  H5Sclose(sp);
  H5Gclose(g);
  steps_.push_back({time, grp, {}});
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteStepField(const char *name, const double *owned, PetscInt ncomp, bool as_int)
{
  PetscFunctionBeginUser;
  PetscCheck(!steps_.empty(), PETSC_COMM_SELF, PETSC_ERR_ORDER, "WriteStepField before BeginStep");
  const std::string path = steps_.back().group + "/" + name;
  PetscCall(Write(path, owned, ncomp, as_int));
  steps_.back().fields.push_back({name, path, ncomp, as_int});
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteStepPairs(const char *name, const std::vector<int64_t> &pairs)
{
  PetscFunctionBeginUser;
  PetscCheck(!steps_.empty(), PETSC_COMM_SELF, PETSC_ERR_ORDER, "WriteStepPairs before BeginStep");
  PetscCall(WritePairs(file_, steps_.back().group + "/" + name, pairs));
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WritePairs(hid_t file, const std::string &path, const std::vector<int64_t> &pairs)
{
  PetscFunctionBeginUser;
  int64_t nloc = (int64_t)pairs.size() / 2, off = 0, ntot = 0;
  PetscCallMPI(MPI_Exscan(&nloc, &off, 1, MPI_INT64_T, MPI_SUM, dom_->comm));
  if (!dom_->rank) off = 0;
  PetscCallMPI(MPI_Allreduce(&nloc, &ntot, 1, MPI_INT64_T, MPI_SUM, dom_->comm));
  const hsize_t dims[2] = {(hsize_t)ntot, 2}, start[2] = {(hsize_t)off, 0}, count[2] = {(hsize_t)nloc, 2};
  hid_t         fs = H5Screate_simple(2, dims, nullptr);
  hid_t         ds = H5Dcreate2(file, path.c_str(), H5T_NATIVE_INT64, fs, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  PetscCheck(ds >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "H5Dcreate2 failed for %s", path.c_str());
  if (ntot == 0) { // an empty dataset: nothing to write
    H5Sclose(fs);
    H5Dclose(ds);
    PetscFunctionReturn(0);
  }
  hid_t        ms = SelectRows(fs, 2, start, count), xfer = CollectiveTransfer();
  int64_t      dummy[2] = {0, 0};
  const herr_t st       = H5Dwrite(ds, H5T_NATIVE_INT64, ms, fs, xfer, nloc ? pairs.data() : dummy);
  H5Pclose(xfer);
  H5Sclose(ms);
  H5Sclose(fs);
  H5Dclose(ds);
  PetscCheck(st >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "H5Dwrite failed for %s", path.c_str());
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteOptionsAttribute(hid_t file)
{
  char *copts = nullptr;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsGetAll(nullptr, &copts));
  const char *all = copts ? copts : "";
  hid_t       type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, std::strlen(all) + 1);
  hid_t sp  = H5Screate(H5S_SCALAR);
  hid_t att = H5Acreate2(file, "options", type, sp, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(att, type, all);
  H5Aclose(att);
  H5Sclose(sp);
  H5Tclose(type);
  PetscCall(PetscFree(copts));
  PetscFunctionReturn(0);
}

PetscErrorCode Output::EndStep()
{
  PetscFunctionBeginUser;
  H5Fflush(file_, H5F_SCOPE_GLOBAL);
  PetscCall(WriteXdmf());
  PetscFunctionReturn(0);
}

PetscErrorCode Output::Close()
{
  PetscFunctionBeginUser;
  if (file_ < 0) PetscFunctionReturn(0);
  PetscCall(WriteXdmf());
  H5Fclose(file_);
  file_ = -1;
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteXdmf()
{
  PetscFunctionBeginUser;
  if (dom_->rank != 0) PetscFunctionReturn(0);
  const long long N   = (long long)dom_->n_global;
  std::string     tmp = xdmf_path_ + ".tmp";
  FILE           *f   = std::fopen(tmp.c_str(), "w");
  PetscCheck(f, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "cannot write %s", tmp.c_str());
  auto item = [&](const FieldRecord &r) {
    std::fprintf(f, "      <Attribute Name=\"%s\" AttributeType=\"%s\" Center=\"Node\">\n", r.name.c_str(), r.ncomp == 3 ? "Vector" : "Scalar");
    std::fprintf(f, "        <DataItem Dimensions=\"%lld%s\" NumberType=\"%s\" Precision=\"%d\" Format=\"HDF\">%s:%s</DataItem>\n", N, r.ncomp == 3 ? " 3" : "", r.as_int ? "Int" : "Float",
                 r.as_int ? 4 : 8, h5_name_.c_str(), r.path.c_str());
    std::fprintf(f, "      </Attribute>\n");
  };
  auto grid_head = [&](const char *name) {
    std::fprintf(f, "    <Grid Name=\"%s\" GridType=\"Uniform\">\n", name);
    std::fprintf(f, "      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"%lld\" NodesPerElement=\"1\"/>\n", N);
    std::fprintf(f, "      <Geometry GeometryType=\"XYZ\">\n");
    std::fprintf(f, "        <DataItem Dimensions=\"%lld 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/lattice/coordinates</DataItem>\n", N, h5_name_.c_str());
    std::fprintf(f, "      </Geometry>\n");
  };
  std::fprintf(f, "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n  <Domain>\n");
  if (steps_.empty()) {
    grid_head("lattice");
    for (const auto &r : static_) item(r);
    std::fprintf(f, "    </Grid>\n");
  } else {
    std::fprintf(f, "    <Grid Name=\"time series\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
    for (const auto &s : steps_) {
      grid_head(s.group.c_str());
      std::fprintf(f, "      <Time Value=\"%.17g\"/>\n", s.time);
      for (const auto &r : static_) item(r);
      for (const auto &r : s.fields) item(r);
      std::fprintf(f, "    </Grid>\n");
    }
    std::fprintf(f, "    </Grid>\n");
  }
  std::fprintf(f, "  </Domain>\n</Xdmf>\n");
  std::fclose(f);
  PetscCheck(std::rename(tmp.c_str(), xdmf_path_.c_str()) == 0, PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot rename %s", tmp.c_str());
  PetscFunctionReturn(0);
}

} // namespace pdshrink
