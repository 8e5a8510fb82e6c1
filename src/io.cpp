#include "pdshrink/io.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "pdshrink/h5id.h"
#include "pdshrink/log.h"
#include "pdshrink/option_registry.h"
#include "pdshrink_version.h"

namespace pdshrink {

namespace {
/// mkdir -p; returns 0 on success.
int MakeDirs(const char *path)
{
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  return !ec && std::filesystem::is_directory(path, ec) ? 0 : -1;
}

/// Units and meaning of every field the output writes (README "Viewing the results").
struct FieldInfo {
  const char *name, *units, *description;
};
const FieldInfo kFields[] = {
  {"coordinates", "mm", "reference position x y z; cylinder axis at x = y = 0, bottom face z = 0"},
  {"connectivity", "1", "Polyvertex connectivity: cell i is point i"},
  {"phase", "1", "phase code: 0 cement paste, 1 aggregate, 2 drying shell (boundary points, not material); -1 off the lattice"},
  {"specimen", "1", "1 specimen (material) point, 0 drying-shell point or off the lattice"},
  {"particle_id", "1", "aggregate index into /mesostructure, -1 for paste and shell"},
  {"owner_rank", "1", "MPI rank that owned the point in the run that wrote the file"},
  {"neighbours", "1", "number of stored bonds of the point"},
  {"P", "MPa", "liquid pressure relative to atmospheric; negative = capillary suction (p_c = -P), shell: environment's Kelvin pressure"},
  {"S", "1", "liquid saturation (1 saturated)"},
  {"u", "mm", "displacement x y z"},
  {"damage", "1", "1 - (intact / all bonds of the point, partial-volume weighted): 0 intact, 1 every bond broken"},
  {"theta", "1", "nonlocal dilatation (volumetric strain, intact bonds); negative = contraction (shrinkage)"},
  {"broken_pairs", "1", "broken bonds as pairs of natural point ids (row = one bond, lower id first)"},
};
const FieldInfo *Info(const std::string &name)
{
  for (const auto &f : kFields)
    if (name == f.name) return &f;
  return nullptr;
}

/// Write a scalar string attribute; returns < 0 on failure. Not collective by itself (the same
/// value on every rank makes it a collective metadata write).
herr_t StringAttr(hid_t obj, const char *name, const std::string &v)
{
  hid_t type = H5Tcopy(H5T_C_S1);
  if (type < 0) return -1;
  herr_t st = H5Tset_size(type, v.size() + 1);
  hid_t  sp = H5Screate(H5S_SCALAR);
  if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
  hid_t att = st < 0 || sp < 0 ? -1 : H5Acreate2(obj, name, type, sp, H5P_DEFAULT, H5P_DEFAULT);
  st        = att < 0 ? -1 : H5Awrite(att, type, v.c_str());
  if (att >= 0) H5Aclose(att);
  if (sp >= 0) H5Sclose(sp);
  H5Tclose(type);
  return st;
}
herr_t DoubleAttr(hid_t obj, const char *name, const double *v, hsize_t n)
{
  hid_t sp = n == 1 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr);
  if (sp < 0) return -1;
  if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
  hid_t  att = H5Acreate2(obj, name, H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, H5P_DEFAULT);
  herr_t st  = att < 0 ? -1 : H5Awrite(att, H5T_NATIVE_DOUBLE, v);
  if (att >= 0) H5Aclose(att);
  H5Sclose(sp);
  return st;
}
/// "units" and "description" of a dataset named after its last path component.
herr_t DescribeDataset(hid_t file, const std::string &path)
{
  const FieldInfo *fi = Info(path.substr(path.rfind('/') + 1));
  if (!fi) return 0;
  hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  if (ds < 0) return -1;
  herr_t st = StringAttr(ds, "units", fi->units);
  if (st >= 0) st = StringAttr(ds, "description", fi->description);
  H5Dclose(ds);
  return st;
}
/// Select rows [start, start + count) of a file space for this rank (none when count is 0) and
/// return the matching memory space. Not collective.
hid_t SelectRows(hid_t fs, int rank, const hsize_t *start, const hsize_t *count)
{
  hid_t ms = H5Screate_simple(rank, count, nullptr);
  if (ms < 0) return ms;
  if (count[0] == 0) {
    H5Sselect_none(fs);
    H5Sselect_none(ms);
  } else if (H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, nullptr, count, nullptr) < 0) {
    H5Sclose(ms);
    return -1;
  }
  return ms;
}

/// A transfer property list for collective MPI-IO.
hid_t CollectiveTransfer()
{
  hid_t xfer = H5Pcreate(H5P_DATASET_XFER);
  if (xfer >= 0) H5Pset_dxpl_mpio(xfer, H5FD_MPIO_COLLECTIVE);
  return xfer;
}
} // namespace

// No HDF5 clean-up at exit: after an error one rank may exit while another is still in a
// collective call, and closing an MPI-IO file at exit is collective (it hangs). Files are closed
// explicitly on every normal path. Runs before main, so before any other HDF5 call.
static const herr_t kNoHdf5Atexit = H5dont_atexit();

const char *ProgramVersion() { return PDSHRINK_VERSION_STRING; }
const char *ProgramCommit() { return PDSHRINK_GIT_COMMIT; }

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
}

PetscErrorCode Output::Collective(int ok, const char *what, const std::string &path)
{
  int all = 0;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, dom_->comm));
  // A failed write leaves HDF5's collective state unknown (one rank may have left a collective
  // call early): the file is abandoned, not closed, so no rank waits in a flush that the others
  // never join. What the last complete step flushed stays on disk; the XDMF files index it.
  if (!all) file_ = -1;
  PetscCheck(all, dom_->comm, PETSC_ERR_FILE_WRITE, "%s %s failed (disk full or not writable?); the files hold the steps up to the last complete one", what, path.c_str());
  PetscFunctionReturn(0);
}

OwnedScatter::~OwnedScatter()
{
  VecScatterDestroy(&sc);
  VecDestroy(&from);
  VecDestroy(&to);
}

PetscErrorCode OwnedScatter::Create(const Domain &d, PetscInt nc, const double *owned, Vec target, const std::vector<PetscInt> &points, const std::vector<PetscInt> &targets)
{
  PetscFunctionBeginUser;
  PetscCheck(!sc, PETSC_COMM_SELF, PETSC_ERR_ORDER, "a scatter built twice");
  to = target;
  PetscCall(VecCreateMPIWithArray(d.comm, 1, nc * d.n_owned, PETSC_DETERMINE, owned, &from)); // a view of the caller's values
  PetscInt flo, fhi;
  PetscCall(VecGetOwnershipRange(from, &flo, &fhi));
  std::vector<PetscInt> ifrom(points.size());
  for (size_t k = 0; k < points.size(); ++k) ifrom[k] = flo / nc + points[k];
  IS ix, iy;
  PetscCall(ISCreateBlock(PETSC_COMM_SELF, nc, (PetscInt)ifrom.size(), ifrom.data(), PETSC_COPY_VALUES, &ix));
  PetscCall(ISCreateBlock(PETSC_COMM_SELF, nc, (PetscInt)targets.size(), targets.data(), PETSC_COPY_VALUES, &iy));
  PetscCall(VecScatterCreate(from, ix, to, iy, &sc));
  PetscCall(ISDestroy(&ix));
  PetscCall(ISDestroy(&iy));
  PetscFunctionReturn(0);
}

PetscErrorCode NaturalScatter::Build(const Domain &d, PetscInt nc, const double *owned)
{
  PetscFunctionBeginUser;
  PetscInt n = PETSC_DECIDE, N = d.n_global;
  Vec      target;
  PetscCall(PetscSplitOwnership(d.comm, &n, &N)); // whole points per rank: split the point count
  PetscCall(VecCreateMPI(d.comm, nc * n, nc * N, &target));
  PetscCall(VecGetOwnershipRange(target, &lo, &hi));
  lo /= nc, hi /= nc;
  std::vector<PetscInt> points(d.n_owned), natural(d.n_owned);
  for (PetscInt l = 0; l < d.n_owned; ++l) points[l] = l, natural[l] = (PetscInt)d.natural[l];
  PetscCall(Create(d, nc, owned, target, points, natural));
  PetscFunctionReturn(0);
}

namespace {
/// Owned values -> the structured box (whole k planes per rank); specimen_only leaves the shell's
/// cells at the fill value. Collective.
struct GridScatter : OwnedScatter {
  PetscErrorCode Build(const Domain &d, PetscInt nc, bool specimen_only, const double *owned)
  {
    PetscFunctionBeginUser;
    const Lattice &lat   = d.lattice;
    const PetscInt plane = (PetscInt)lat.NI() * lat.NJ();
    PetscInt       nkl = PETSC_DECIDE, NK = lat.NK();
    Vec            target;
    PetscCall(PetscSplitOwnership(d.comm, &nkl, &NK));
    PetscCall(VecCreateMPI(d.comm, nc * nkl * plane, nc * NK * plane, &target));
    std::vector<PetscInt> points, cells;
    for (PetscInt l = 0; l < d.n_owned; ++l) {
      if (specimen_only && d.phase[l] == PHASE_SHELL) continue;
      int i, j, k;
      lat.CellOf(&d.x[3 * l], &i, &j, &k);
      points.push_back(l);
      cells.push_back(((PetscInt)(k - lat.K0()) * lat.NJ() + (j - lat.J0())) * lat.NI() + (i - lat.I0()));
    }
    PetscCall(Create(d, nc, owned, target, points, cells));
    PetscFunctionReturn(0);
  }
};

} // namespace

PetscErrorCode Output::Attach(const Domain &dom)
{
  PetscFunctionBeginUser;
  dom_ = &dom;
  PetscFunctionReturn(0);
}

PetscErrorCode Output::Open(const Domain &dom, const OutputOptions &opt, bool append, double keep_until, PetscInt steps_done)
{
  PetscFunctionBeginUser;
  dom_            = &dom;
  dir_            = opt.dir;
  h5_name_        = std::string(opt.prefix) + ".h5";
  h5_path_        = dir_ + "/" + h5_name_;
  xdmf_path_      = dir_ + "/" + opt.prefix + ".xmf";
  grid_xdmf_path_ = dir_ + "/" + opt.prefix + "_grid.xmf";
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); // failures are reported as one line, not an HDF5 stack
  int exists = 0;
  if (append && !dom.rank) {
    std::error_code ec;
    exists = std::filesystem::exists(h5_path_, ec) ? 1 : 0;
  }
  PetscCallMPI(MPI_Bcast(&exists, 1, MPI_INT, 0, dom.comm));
  {
    H5Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    int  ok = fapl.ok() && H5Pset_fapl_mpio(fapl, dom.comm, MPI_INFO_NULL) >= 0;
    if (ok && exists) {
      // A run killed before the file's first flush leaves no HDF5 signature. With no output time
      // done before the checkpoint, nothing in it is kept: write it anew.
      file_      = H5Fopen(h5_path_.c_str(), H5F_ACC_RDWR, fapl);
      int opened = file_ >= 0, all_opened = 0;
      PetscCallMPI(MPI_Allreduce(&opened, &all_opened, 1, MPI_INT, MPI_MIN, dom.comm));
      if (!all_opened) {
        if (file_ >= 0) H5Fclose(file_);
        file_ = -1;
        PetscCheck(steps_done == 0, dom.comm, PETSC_ERR_FILE_OPEN, "cannot reopen %s to append to it (not a readable HDF5 file), and the checkpoint counts %" PetscInt_FMT " output time(s) in it: restart into another -out_dir or rerun from the start",
                   h5_path_.c_str(), steps_done);
        PetscCall(PetscPrintf(dom.comm, "Output: %s is not a readable HDF5 file (a run killed before its first output); the checkpoint counts no output time in it, so it is written anew\n", h5_path_.c_str()));
        exists = 0;
      }
    }
    if (ok && !exists) file_ = H5Fcreate(h5_path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
    int all = 0;
    ok      = ok && file_ >= 0;
    PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, dom.comm));
    PetscCheck(all, dom.comm, PETSC_ERR_FILE_OPEN, "cannot %s HDF5 file %s", exists ? "reopen (to append to it) the" : "create", h5_path_.c_str());
  }
  appended_ = exists != 0;
  if (exists) {
    int ok = H5Lexists(file_, "/lattice", H5P_DEFAULT) > 0 && H5Lexists(file_, "/lattice/coordinates", H5P_DEFAULT) > 0 && H5Lexists(file_, "/steps", H5P_DEFAULT) > 0;
    if (ok) {
      H5Id    ds(H5Dopen2(file_, "/lattice/coordinates", H5P_DEFAULT), H5Dclose);
      H5Id    fs(ds.ok() ? H5Dget_space(ds) : -1, H5Sclose);
      hsize_t dims[2] = {0, 0};
      ok              = fs.ok() && H5Sget_simple_extent_dims(fs, dims, nullptr) == 2 && dims[0] == (hsize_t)dom.n_global;
    }
    int all = 0;
    PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, dom.comm));
    PetscCheck(all, dom.comm, PETSC_ERR_FILE_UNEXPECTED, "cannot append to %s: it is not a pdshrink output of this lattice (%" PetscInt_FMT " points)", h5_path_.c_str(), dom.n_global);
    PetscCall(ReadBackSteps(keep_until));
  } else {
    H5Id g1(H5Gcreate2(file_, "/lattice", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    H5Id g2(H5Gcreate2(file_, "/steps", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    H5Id g3(H5Gcreate2(file_, "/grid", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    PetscCall(Collective(g1.ok() && g2.ok() && g3.ok(), "creating the groups of", h5_path_));
  }
  // Self-description: program, version, commit, options, codes, the structured box.
  {
    const Lattice &lat = dom.lattice;
    double         x0[3], shape[3] = {(double)lat.NK(), (double)lat.NJ(), (double)lat.NI()}, dx = lat.Dx();
    lat.Coordinates(lat.I0(), lat.J0(), lat.K0(), x0);
    int ok = StringAttr(file_, "program", "pdshrink") >= 0 && StringAttr(file_, "version", ProgramVersion()) >= 0 && StringAttr(file_, "git_commit", ProgramCommit()) >= 0;
    ok     = ok && StringAttr(file_, "units", "mm, s, N, MPa (stress and pressure), tonne/mm^3") >= 0;
    ok     = ok && StringAttr(file_, "phase_codes", "0 paste, 1 aggregate, 2 drying shell, -1 off the lattice (grid only)") >= 0;
    ok     = ok && StringAttr(file_, "particle_codes", "particle_id >= 0: row of /mesostructure (shape code in /mesostructure/shape); -1: paste or shell") >= 0;
    ok     = ok && DoubleAttr(file_, "grid_shape", shape, 3) >= 0 && DoubleAttr(file_, "grid_origin", x0, 3) >= 0 && DoubleAttr(file_, "grid_spacing", &dx, 1) >= 0;
    PetscCall(Collective(ok, "writing the attributes of", h5_path_));
    PetscCall(WriteOptionsAttribute(file_));
  }
  PetscCall(WriteStaticFields());
  if (!dom.rank) {
    std::error_code ec;
    last_size_ = std::filesystem::file_size(h5_path_, ec);
  }
  PetscCall(WriteXdmf());
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteStaticFields()
{
  PetscFunctionBeginUser;
  const Domain       &dom = *dom_;
  const PetscInt      n   = dom.n_owned;
  std::vector<double> buf(3 * n);
  static_.clear();
  // Fields a file already holds (append) stay as they are.
  auto have = [&](const char *path) { return H5Lexists(file_, path, H5P_DEFAULT) > 0; };
  if (!have("/lattice/coordinates")) {
    for (PetscInt l = 0; l < 3 * n; ++l) buf[l] = dom.x[l];
    PetscCall(WriteStatic("coordinates", buf.data(), 3, false));
  }
  struct Static {
    const char *name;
    double (*value)(const Domain &, PetscInt);
  };
  const Static fields[] = {
    {"connectivity", [](const Domain &d, PetscInt l) { return (double)d.natural[l]; }},
    {"phase", [](const Domain &d, PetscInt l) { return (double)d.phase[l]; }},
    {"specimen", [](const Domain &d, PetscInt l) { return d.phase[l] == PHASE_SHELL ? 0.0 : 1.0; }},
    {"particle_id", [](const Domain &d, PetscInt l) { return (double)d.particle[l]; }},
    {"owner_rank", [](const Domain &d, PetscInt) { return (double)d.rank; }},
    {"neighbours", [](const Domain &d, PetscInt l) { return (double)(d.bond_start[l + 1] - d.bond_start[l]); }},
  };
  for (const auto &s : fields) {
    const std::string path = std::string("/lattice/") + s.name;
    for (PetscInt l = 0; l < n; ++l) buf[l] = s.value(dom, l);
    if (!have(path.c_str())) PetscCall(WriteStatic(s.name, buf.data(), 1, true));
    else if (std::strcmp(s.name, "connectivity")) static_.push_back({s.name, path, 1, true});
    const bool grid = !std::strcmp(s.name, "phase") || !std::strcmp(s.name, "specimen");
    if (grid && !have(("/grid/" + std::string(s.name)).c_str())) {
      if (!have("/grid")) {
        H5Id g(H5Gcreate2(file_, "/grid", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
        PetscCall(Collective(g.ok(), "creating /grid in", h5_path_));
      }
      PetscCall(WriteGrid("/grid/" + std::string(s.name), buf.data(), 1, false, s.name[0] == 'p' ? -1.0 : 0.0, s.name));
    }
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Output::ReadBackSteps(double keep_until)
{
  PetscFunctionBeginUser;
  steps_.clear();
  H5G_info_t info;
  int        ok = H5Gget_info_by_name(file_, "/steps", &info, H5P_DEFAULT) >= 0;
  PetscCall(Collective(ok, "reading the steps of", h5_path_));
  // Step groups are named by their index, so name order is step order; the first step that is
  // incomplete (no "complete" attribute) or later than keep_until ends the kept run.
  bool dropping = false;
  for (hsize_t s = 0; s < info.nlinks; ++s) {
    char grp[64];
    std::snprintf(grp, sizeof grp, "/steps/%06d", (int)s);
    StepRecord rec{0.0, grp, {}};
    bool       keep = !dropping && H5Lexists(file_, grp, H5P_DEFAULT) > 0;
    if (keep) {
      H5Id g(H5Gopen2(file_, grp, H5P_DEFAULT), H5Gclose);
      keep = g.ok() && H5Aexists(g, "complete") > 0 && H5Aexists(g, "time") > 0;
      if (keep) {
        H5Id att(H5Aopen(g, "time", H5P_DEFAULT), H5Aclose);
        keep = att.ok() && H5Aread(att, H5T_NATIVE_DOUBLE, &rec.time) >= 0 && rec.time <= keep_until * (1 + 1e-12);
      }
      for (const char *name : {"P", "S", "u", "damage", "theta"}) {
        const std::string path = rec.group + "/" + name;
        if (!keep || H5Lexists(file_, path.c_str(), H5P_DEFAULT) <= 0) continue;
        H5Id      ds(H5Dopen2(file_, path.c_str(), H5P_DEFAULT), H5Dclose);
        H5Id      fs(ds.ok() ? H5Dget_space(ds) : -1, H5Sclose);
        hsize_t   dims[2] = {0, 1};
        const int nd      = fs.ok() ? H5Sget_simple_extent_dims(fs, dims, nullptr) : -1;
        keep              = nd >= 1 && dims[0] == (hsize_t)dom_->n_global;
        rec.fields.push_back({name, path, nd == 2 ? (PetscInt)dims[1] : 1, false});
      }
    }
    if (keep) steps_.push_back(rec);
    else {
      dropping = true;
      if (H5Lexists(file_, grp, H5P_DEFAULT) > 0) ok = ok && H5Ldelete(file_, grp, H5P_DEFAULT) >= 0;
    }
  }
  PetscCall(Collective(ok, "dropping the steps after the restart time from", h5_path_));
  PetscCall(PetscPrintf(dom_->comm, "Output: appending to %s after its %zu step(s) up to t = %g s\n", h5_path_.c_str(), steps_.size(), steps_.empty() ? 0.0 : steps_.back().time));
  PetscFunctionReturn(0);
}

std::vector<double> Output::StepTimes() const
{
  std::vector<double> t;
  for (const auto &s : steps_) t.push_back(s.time);
  return t;
}

PetscErrorCode Output::WriteNatural(hid_t file, const std::string &path, const double *owned, PetscInt ncomp, bool as_int)
{
  PetscFunctionBeginUser;
  PetscCheck(ncomp >= 1 && ncomp <= 3, PETSC_COMM_SELF, PETSC_ERR_ARG_OUTOFRANGE, "fields have 1 to 3 components");
  PetscCall(PetscLogEventBegin(g_log.output_write, 0, 0, 0, 0));
  NaturalScatter ns;
  PetscCall(ns.Build(*dom_, ncomp, owned));
  PetscCall(VecScatterBegin(ns.sc, ns.from, ns.to, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterEnd(ns.sc, ns.from, ns.to, INSERT_VALUES, SCATTER_FORWARD));
  const PetscInt lo = ns.lo * ncomp, hi = ns.hi * ncomp; // value range of this rank

  const hsize_t N = (hsize_t)dom_->n_global, nc = (hsize_t)ncomp;
  const hsize_t dims[2] = {N, nc}, start[2] = {(hsize_t)(lo / ncomp), 0}, count[2] = {(hsize_t)((hi - lo) / ncomp), nc};
  const int     rankd = ncomp == 1 ? 1 : 2;
  const hid_t   type  = as_int ? H5T_NATIVE_INT32 : H5T_NATIVE_DOUBLE;
  H5Id          fs(H5Screate_simple(rankd, dims, nullptr), H5Sclose);
  H5Id          ds(fs.ok() ? H5Dcreate2(file, path.c_str(), type, fs, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT) : -1, H5Dclose);
  PetscCall(Collective(ds.ok(), "creating dataset", path));
  H5Id ms(SelectRows(fs, rankd, start, count), H5Sclose);
  H5Id xfer(CollectiveTransfer(), H5Pclose);
  PetscCall(Collective(ms.ok() && xfer.ok(), "selecting the rows of", path));
  const PetscScalar *b;
  PetscCall(VecGetArrayRead(ns.to, &b));
  herr_t st;
  if (as_int) {
    std::vector<int32_t> ib(hi - lo);
    for (PetscInt i = 0; i < hi - lo; ++i) ib[i] = (int32_t)b[i];
    st = H5Dwrite(ds, type, ms, fs, xfer, ib.data());
  } else st = H5Dwrite(ds, type, ms, fs, xfer, b);
  PetscCall(VecRestoreArrayRead(ns.to, &b));
  PetscCall(Collective(st >= 0, "writing", path));
  PetscCall(PetscLogEventEnd(g_log.output_write, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteGrid(const std::string &path, const double *owned, PetscInt ncomp, bool specimen_only, double fill, const char *name)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.output_write, 0, 0, 0, 0));
  GridScatter gs;
  PetscCall(gs.Build(*dom_, ncomp, specimen_only, owned));
  PetscInt     lo, hi;
  PetscScalar *a;
  PetscCall(VecGetOwnershipRange(gs.to, &lo, &hi));
  PetscCall(VecGetArray(gs.to, &a));
  for (PetscInt i = 0; i < hi - lo; ++i) a[i] = fill; // off the lattice (and the shell): fill
  PetscCall(VecRestoreArray(gs.to, &a));
  PetscCall(VecScatterBegin(gs.sc, gs.from, gs.to, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterEnd(gs.sc, gs.from, gs.to, INSERT_VALUES, SCATTER_FORWARD));
  const Lattice &lat      = dom_->lattice;
  const hsize_t  plane    = (hsize_t)lat.NI() * lat.NJ() * ncomp;
  const hsize_t  dims[4]  = {(hsize_t)lat.NK(), (hsize_t)lat.NJ(), (hsize_t)lat.NI(), (hsize_t)ncomp};
  const hsize_t  start[4] = {(hsize_t)lo / plane, 0, 0, 0}, count[4] = {(hsize_t)(hi - lo) / plane, dims[1], dims[2], dims[3]};
  const int      rankd = ncomp == 1 ? 3 : 4;
  H5Id           fs(H5Screate_simple(rankd, dims, nullptr), H5Sclose);
  // Single precision on the box: a view for the eye (the point fields keep double precision).
  H5Id ds(fs.ok() ? H5Dcreate2(file_, path.c_str(), H5T_IEEE_F32LE, fs, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT) : -1, H5Dclose);
  PetscCall(Collective(ds.ok(), "creating dataset", path));
  H5Id ms(SelectRows(fs, rankd, start, count), H5Sclose);
  H5Id xfer(CollectiveTransfer(), H5Pclose);
  PetscCall(Collective(ms.ok() && xfer.ok(), "selecting the planes of", path));
  const PetscScalar *b;
  PetscCall(VecGetArrayRead(gs.to, &b));
  const herr_t st = H5Dwrite(ds, H5T_NATIVE_DOUBLE, ms, fs, xfer, b);
  PetscCall(VecRestoreArrayRead(gs.to, &b));
  PetscCall(Collective(st >= 0, "writing", path));
  const FieldInfo *fi = Info(name);
  int              ok = !fi || (StringAttr(ds, "units", fi->units) >= 0 && StringAttr(ds, "description", fi->description) >= 0);
  PetscCall(Collective(ok, "describing", path));
  PetscCall(PetscLogEventEnd(g_log.output_write, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}
PetscErrorCode Output::ReadNatural(hid_t file, const std::string &path, PetscInt ncomp, double *owned)
{
  PetscFunctionBeginUser;
  PetscCheck(ncomp >= 1 && ncomp <= 3, PETSC_COMM_SELF, PETSC_ERR_ARG_OUTOFRANGE, "fields have 1 to 3 components");
  NaturalScatter ns;
  PetscCall(ns.Build(*dom_, ncomp, owned)); // the reverse scatter lands in owned itself
  const PetscInt lo = ns.lo * ncomp, hi = ns.hi * ncomp; // value range of this rank
  hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  int   ok = ds >= 0, all = 0;
  if (ok) {
    hid_t     fs      = H5Dget_space(ds);
    const int nd      = H5Sget_simple_extent_ndims(fs);
    hsize_t   dims[2] = {0, 1};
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
  PetscCall(VecGetArray(ns.to, &b));
  const herr_t st = H5Dread(ds, H5T_NATIVE_DOUBLE, ms, fs, xfer, b);
  PetscCall(VecRestoreArray(ns.to, &b));
  H5Pclose(xfer);
  H5Sclose(ms);
  H5Sclose(fs);
  H5Dclose(ds);
  PetscCheck(st >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_READ, "H5Dread failed for %s", path.c_str());
  PetscCall(VecScatterBegin(ns.sc, ns.to, ns.from, INSERT_VALUES, SCATTER_REVERSE));
  PetscCall(VecScatterEnd(ns.sc, ns.to, ns.from, INSERT_VALUES, SCATTER_REVERSE));
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteStatic(const char *name, const double *owned, PetscInt ncomp, bool as_int)
{
  PetscFunctionBeginUser;
  const std::string path = std::string("/lattice/") + name;
  PetscCall(Write(path, owned, ncomp, as_int));
  PetscCall(Collective(DescribeDataset(file_, path) >= 0, "describing", path));
  if (std::strcmp(name, "coordinates") && std::strcmp(name, "connectivity")) static_.push_back({name, path, ncomp, as_int});
  PetscFunctionReturn(0);
}

PetscErrorCode Output::BeginStep(double time)
{
  PetscFunctionBeginUser;
  // Room for the step? An estimate (the last step's growth, or the field sizes for the first)
  // checked before anything is written, so a full disk leaves the files as they are.
  const Lattice &lat = dom_->lattice;
  const double   need =
    1.25 * (step_bytes_ > 0 ? step_bytes_ : 8.0 * 7 * dom_->n_global + 4.0 * 7 * lat.NI() * lat.NJ() * lat.NK()) + 65536; // 7 values per point (P S u damage theta), doubles; the box in floats
  double avail = 1e300;
  if (!dom_->rank) {
    std::error_code ec;
    const auto      sp = std::filesystem::space(dir_, ec);
    if (!ec) avail = (double)sp.available;
  }
  PetscCallMPI(MPI_Bcast(&avail, 1, MPI_DOUBLE, 0, dom_->comm));
  if (avail < need) { // close the file while it is whole (collective), then the error
    H5Fclose(file_);
    file_ = -1;
  }
  PetscCheck(avail >= need, dom_->comm, PETSC_ERR_FILE_WRITE, "no room in %s for the output at t = %g s: about %.0f kB needed, %.0f kB free; %s holds the %zu earlier step(s)", dir_.c_str(), time,
             need / 1024, avail / 1024, h5_path_.c_str(), steps_.size());
  char grp[64];
  std::snprintf(grp, sizeof grp, "/steps/%06d", (int)steps_.size());
  H5Id g(H5Gcreate2(file_, grp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  int  ok = g.ok() && DoubleAttr(g, "time", &time, 1) >= 0 && StringAttr(g, "time_units", "s") >= 0; // the same value on every rank: a collective metadata write
  if (ok) {
    H5Id gg(H5Gcreate2(g, "grid", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    ok = gg.ok();
  }
  PetscCall(Collective(ok, "creating step group", std::string(grp)));
  steps_.push_back({time, grp, {}});
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteStepField(const char *name, const double *owned, PetscInt ncomp, bool as_int)
{
  PetscFunctionBeginUser;
  PetscCheck(!steps_.empty(), PETSC_COMM_SELF, PETSC_ERR_ORDER, "WriteStepField before BeginStep");
  const std::string path = steps_.back().group + "/" + name;
  PetscCall(Write(path, owned, ncomp, as_int));
  PetscCall(Collective(DescribeDataset(file_, path) >= 0, "describing", path));
  PetscCall(WriteGrid(steps_.back().group + "/grid/" + name, owned, ncomp, true, NAN, name));
  steps_.back().fields.push_back({name, path, ncomp, as_int});
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteStepPairs(const char *name, PairRows &rows)
{
  PetscFunctionBeginUser;
  PetscCheck(!steps_.empty(), PETSC_COMM_SELF, PETSC_ERR_ORDER, "WriteStepPairs before BeginStep");
  const std::string path = steps_.back().group + "/" + name;
  PetscCall(WritePairs(file_, path, rows));
  PetscCall(Collective(DescribeDataset(file_, path) >= 0, "describing", path));
  PetscFunctionReturn(0);
}

PetscErrorCode WritePairRows(MPI_Comm comm, hid_t file, const char *path, PairRows &rows, int *ok, size_t chunk)
{
  PetscMPIInt rank;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  const int64_t nloc = rows.Count();
  int64_t       off = 0, ntot = 0, nmax = 0;
  PetscCallMPI(MPI_Exscan(&nloc, &off, 1, MPI_INT64_T, MPI_SUM, comm));
  if (!rank) off = 0;
  PetscCallMPI(MPI_Allreduce(&nloc, &ntot, 1, MPI_INT64_T, MPI_SUM, comm));
  PetscCallMPI(MPI_Allreduce(&nloc, &nmax, 1, MPI_INT64_T, MPI_MAX, comm));
  const hsize_t dims[2] = {(hsize_t)ntot, 2};
  H5Id          fs(H5Screate_simple(2, dims, nullptr), H5Sclose);
  H5Id          ds(fs.ok() ? H5Dcreate2(file, path, H5T_NATIVE_INT64, fs, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT) : -1, H5Dclose);
  H5Id          xfer(CollectiveTransfer(), H5Pclose);
  int           created = ds.ok() && xfer.ok();
  PetscCallMPI(MPI_Allreduce(&created, ok, 1, MPI_INT, MPI_MIN, comm));
  if (!*ok) PetscFunctionReturn(0);
  // The same number of collective writes on every rank: the largest count's chunks.
  PetscCheck(chunk > 0, PETSC_COMM_SELF, PETSC_ERR_ARG_OUTOFRANGE, "WritePairRows: chunk must be > 0");
  std::vector<int64_t> buf(2 * std::min<size_t>(chunk, (size_t)std::max<int64_t>(nloc, 1)));
  int                  wrote = 1;
  for (int64_t done = 0, first = 0; first < nmax; first += (int64_t)chunk) {
    const size_t  m        = done < nloc ? rows.Next(buf.data(), std::min<size_t>(chunk, (size_t)(nloc - done))) : 0;
    const hsize_t start[2] = {(hsize_t)(off + done), 0}, count[2] = {(hsize_t)m, 2};
    H5Id          ms(SelectRows(fs, 2, start, count), H5Sclose);
    wrote = wrote && ms.ok() && H5Dwrite(ds, H5T_NATIVE_INT64, ms, fs, xfer, buf.data()) >= 0;
    done += (int64_t)m;
  }
  *ok = wrote;
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WritePairs(hid_t file, const std::string &path, PairRows &rows)
{
  int ok;
  PetscFunctionBeginUser;
  PetscCall(WritePairRows(dom_->comm, file, path.c_str(), rows, &ok));
  PetscCall(Collective(ok, "writing", path));
  PetscFunctionReturn(0);
}

PetscErrorCode Output::WriteOptionsAttribute(hid_t file)
{
  char *copts = nullptr;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsGetAll(nullptr, &copts));
  int ok = StringAttr(file, "options", copts ? copts : "") >= 0;
  PetscCall(PetscFree(copts));
  PetscCall(Collective(ok, "writing the options attribute of", h5_path_));
  // Every option as the run resolved it (defaults included): one string attribute per option
  // name (no leading '-') on /options, rank 0's values on every rank (a collective write).
  std::vector<RecordedOptionValue> all;
  PetscCall(RecordedOptionsOfRank0(dom_->comm, &all));
  if (H5Lexists(file, "/options", H5P_DEFAULT) > 0) ok = H5Ldelete(file, "/options", H5P_DEFAULT) >= 0; // append: this run's options
  H5Id g(ok ? H5Gcreate2(file, "/options", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT) : -1, H5Gclose);
  ok = g.ok();
  for (const RecordedOptionValue &r : all) ok = ok && StringAttr(g, r.name.c_str(), r.value) >= 0;
  PetscCall(Collective(ok, "writing /options of", h5_path_));
  PetscFunctionReturn(0);
}

PetscErrorCode Output::EndStep()
{
  PetscFunctionBeginUser;
  PetscCheck(!steps_.empty(), PETSC_COMM_SELF, PETSC_ERR_ORDER, "EndStep before BeginStep");
  int ok;
  {
    H5Id         g(H5Gopen2(file_, steps_.back().group.c_str(), H5P_DEFAULT), H5Gclose);
    const double one = 1;
    ok               = g.ok() && DoubleAttr(g, "complete", &one, 1) >= 0;
  }
  ok = ok && H5Fflush(file_, H5F_SCOPE_GLOBAL) >= 0;
  PetscCall(Collective(ok, "flushing", h5_path_));
  if (!dom_->rank) { // the growth of this step, for the next room check
    std::error_code ec;
    const uintmax_t size = std::filesystem::file_size(h5_path_, ec);
    if (!ec) {
      step_bytes_ = size > last_size_ ? (double)(size - last_size_) : step_bytes_;
      last_size_  = size;
    }
  }
  PetscCallMPI(MPI_Bcast(&step_bytes_, 1, MPI_DOUBLE, 0, dom_->comm));
  PetscCall(WriteXdmf());
  PetscFunctionReturn(0);
}

PetscErrorCode Output::Flush()
{
  PetscFunctionBeginUser;
  PetscCall(Collective(file_ >= 0 && H5Fflush(file_, H5F_SCOPE_GLOBAL) >= 0, "flushing", h5_path_));
  PetscFunctionReturn(0);
}

PetscErrorCode Output::Close()
{
  PetscFunctionBeginUser;
  if (file_ < 0) PetscFunctionReturn(0);
  PetscCall(WriteXdmf());
  const herr_t st = H5Fclose(file_);
  file_           = -1;
  PetscCall(Collective(st >= 0, "closing", h5_path_));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
