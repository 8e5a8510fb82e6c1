#include "pdshrink/checkpoint.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>

#include "pdshrink/coupling.h"
#include "pdshrink/h5id.h"
#include "pdshrink/log.h"

namespace pdshrink {

namespace {
/// HDF5's own error stack off while a checked call runs (the caller reports the failure).
struct H5Quiet {
  H5E_auto2_t func = nullptr;
  void       *data = nullptr;
  H5Quiet()
  {
    H5Eget_auto2(H5E_DEFAULT, &func, &data);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~H5Quiet() { H5Eset_auto2(H5E_DEFAULT, func, data); }
};

hid_t Collective()
{
  hid_t x = H5Pcreate(H5P_DATASET_XFER);
  if (x >= 0) H5Pset_dxpl_mpio(x, H5FD_MPIO_COLLECTIVE);
  return x;
}

uint64_t Mix(uint64_t z)
{
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
} // namespace

PetscErrorCode CheckAll(MPI_Comm comm, bool cond, PetscErrorCode code, const char *fmt, ...)
{
  int ok = cond, all = 0;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, comm));
  if (all) PetscFunctionReturn(0);
  char    msg[1024];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(msg, sizeof msg, fmt, ap);
  va_end(ap);
  SETERRQ(comm, code, "%s", msg);
}

H5Checked::~H5Checked()
{
  if (file_ >= 0) {
    H5Quiet q;
    H5Fclose(file_);
  }
}

PetscErrorCode H5Checked::Check(bool ok, const char *what, const char *object) { return CheckAll(comm_, ok, PETSC_ERR_FILE_OPEN, "checkpoint %s: %s %s failed", path_.c_str(), what, object); }

PetscErrorCode H5Checked::OpenFile(MPI_Comm comm, const std::string &path, bool create)
{
  H5Quiet q;
  PetscFunctionBeginUser;
  comm_ = comm, path_ = path;
  H5Id       fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  const bool ok = fapl.id >= 0 && H5Pset_fapl_mpio(fapl.id, comm, MPI_INFO_NULL) >= 0;
  if (ok) file_ = create ? H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.id) : H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.id);
  if (create) PetscCall(CheckAll(comm_, file_ >= 0, PETSC_ERR_FILE_OPEN, "cannot create checkpoint %s", path.c_str()));
  else PetscCall(CheckAll(comm_, file_ >= 0, PETSC_ERR_USER_INPUT, "-time_restart %s is not a readable HDF5 file", path.c_str()));
  PetscFunctionReturn(0);
}

void H5Checked::Abandon()
{
  if (file_ < 0) return;
  H5Quiet     q;
  PetscMPIInt rank = 0;
  // A failed write (full disk) also fails the metadata flush of the close, and HDF5 then keeps the
  // file open (and crashes closing it at MPI_Finalize): empty the file first so the flush fits.
  MPI_Barrier(comm_);
  MPI_Comm_rank(comm_, &rank);
  if (!rank && truncate(path_.c_str(), 0)) {
  }
  MPI_Barrier(comm_);
  for (int k = 0; k < 3 && H5Iis_valid(file_) > 0; ++k) H5Fclose(file_);
  file_ = -1;
}

PetscErrorCode H5Checked::Close()
{
  H5Quiet q;
  PetscFunctionBeginUser;
  herr_t st = 0;
  if (file_ >= 0) st = H5Fclose(file_);
  file_ = -1;
  PetscCall(Check(st >= 0, "closing (flushing)", "the file"));
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::CreateGroup(const char *group)
{
  H5Quiet q;
  PetscFunctionBeginUser;
  H5Id g(H5Gcreate2(file_, group, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  PetscCall(Check(g.id >= 0, "creating group", group));
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::RequireGroup(const char *group, const char *what)
{
  H5Quiet q;
  PetscFunctionBeginUser;
  const htri_t e = H5Lexists(file_, group, H5P_DEFAULT);
  PetscCall(CheckAll(comm_, e > 0, PETSC_ERR_USER_INPUT, "checkpoint %s has no %s: %s", path_.c_str(), group, what));
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::WriteAttr(const char *group, const char *name, double v)
{
  H5Quiet q;
  PetscFunctionBeginUser;
  H5Id              sp(H5Screate(H5S_SCALAR), H5Sclose);
  H5Id              att(sp.id >= 0 ? H5Acreate_by_name(file_, group, name, H5T_NATIVE_DOUBLE, sp.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT) : -1, H5Aclose);
  herr_t            st  = att.id >= 0 ? H5Awrite(att.id, H5T_NATIVE_DOUBLE, &v) : -1;
  const std::string obj = std::string(group) + " attribute " + name;
  PetscCall(Check(st >= 0, "writing", obj.c_str()));
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::HasAttr(const char *group, const char *name, bool *has)
{
  H5Quiet q;
  PetscFunctionBeginUser;
  const htri_t e   = H5Aexists_by_name(file_, group, name, H5P_DEFAULT);
  int          loc = e > 0, all = 0;
  PetscCallMPI(MPI_Allreduce(&loc, &all, 1, MPI_INT, MPI_MIN, comm_));
  *has = all != 0;
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::ReadAttr(const char *group, const char *name, double lo, double hi, bool lo_open, bool integer, double *v)
{
  H5Quiet q;
  PetscFunctionBeginUser;
  bool has;
  PetscCall(HasAttr(group, name, &has));
  PetscCall(CheckAll(comm_, has, PETSC_ERR_USER_INPUT, "checkpoint %s: attribute %s/%s is missing", path_.c_str(), group, name));
  H5Id       att(H5Aopen_by_name(file_, group, name, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  H5Id       type(att.id >= 0 ? H5Aget_type(att.id) : -1, H5Tclose);
  H5Id       sp(att.id >= 0 ? H5Aget_space(att.id) : -1, H5Sclose);
  const auto cls = type.id >= 0 ? H5Tget_class(type.id) : H5T_NO_CLASS;
  const bool ok  = (cls == H5T_FLOAT || cls == H5T_INTEGER) && sp.id >= 0 && H5Sget_simple_extent_npoints(sp.id) == 1;
  PetscCall(CheckAll(comm_, ok, PETSC_ERR_USER_INPUT, "checkpoint %s: attribute %s/%s is not one number", path_.c_str(), group, name));
  double x = NAN;
  PetscCall(Check(H5Aread(att.id, H5T_NATIVE_DOUBLE, &x) >= 0, "reading attribute", name));
  const bool in = std::isfinite(x) && (lo_open ? x > lo : x >= lo) && x <= hi && (!integer || x == std::floor(x));
  PetscCall(CheckAll(comm_, in, PETSC_ERR_USER_INPUT, "checkpoint %s: attribute %s/%s = %g is out of range, %s%g, %g]%s", path_.c_str(), group, name, x, lo_open ? "(" : "[", lo, hi,
                     integer ? " (an integer)" : ""));
  *v = x;
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::WriteNatural(const Domain &d, const char *path, const double *owned, PetscInt ncomp)
{
  NaturalScatter ns;
  PetscFunctionBeginUser;
  PetscCall(ns.Build(d, ncomp, owned)); // a view of owned, no copy
  PetscCall(VecScatterBegin(ns.sc, ns.from, ns.to, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterEnd(ns.sc, ns.from, ns.to, INSERT_VALUES, SCATTER_FORWARD));
  H5Quiet       q;
  const int     rk      = ncomp == 1 ? 1 : 2;
  const hsize_t dims[2] = {(hsize_t)d.n_global, (hsize_t)ncomp}, start[2] = {(hsize_t)ns.lo, 0}, count[2] = {(hsize_t)(ns.hi - ns.lo), (hsize_t)ncomp};
  H5Id          fs(H5Screate_simple(rk, dims, nullptr), H5Sclose);
  H5Id          ds(fs.id >= 0 ? H5Dcreate2(file_, path, H5T_NATIVE_DOUBLE, fs.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT) : -1, H5Dclose);
  PetscCall(Check(ds.id >= 0, "creating dataset", path));
  H5Id ms(H5Screate_simple(rk, count, nullptr), H5Sclose), xfer(Collective(), H5Pclose);
  if (count[0] == 0) H5Sselect_none(fs.id), H5Sselect_none(ms.id);
  else H5Sselect_hyperslab(fs.id, H5S_SELECT_SET, start, nullptr, count, nullptr);
  const PetscScalar *b;
  PetscCall(VecGetArrayRead(ns.to, &b));
  const herr_t st = H5Dwrite(ds.id, H5T_NATIVE_DOUBLE, ms.id, fs.id, xfer.id, b);
  PetscCall(VecRestoreArrayRead(ns.to, &b));
  PetscCall(Check(st >= 0, "writing dataset", path));
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::ReadNatural(const Domain &d, const char *path, PetscInt ncomp, double *owned)
{
  NaturalScatter ns;
  PetscFunctionBeginUser;
  PetscCall(ns.Build(d, ncomp, owned)); // the reverse scatter lands in owned itself, after the checks
  H5Quiet q;
  {
    const htri_t e = H5Lexists(file_, path, H5P_DEFAULT);
    PetscCall(CheckAll(comm_, e > 0, PETSC_ERR_USER_INPUT, "checkpoint %s: dataset %s is missing", path_.c_str(), path));
  }
  H5Id       ds(H5Dopen2(file_, path, H5P_DEFAULT), H5Dclose);
  H5Id       fs(ds.id >= 0 ? H5Dget_space(ds.id) : -1, H5Sclose);
  H5Id       type(ds.id >= 0 ? H5Dget_type(ds.id) : -1, H5Tclose);
  const int  nd      = fs.id >= 0 ? H5Sget_simple_extent_ndims(fs.id) : -1;
  hsize_t    dims[2] = {0, 1};
  const bool shaped  = nd >= 1 && nd <= 2 && H5Sget_simple_extent_dims(fs.id, dims, nullptr) >= 0 && dims[0] == (hsize_t)d.n_global && (nd == 1 ? 1 : (PetscInt)dims[1]) == ncomp;
  PetscCall(CheckAll(comm_, shaped && type.id >= 0 && H5Tget_class(type.id) == H5T_FLOAT, PETSC_ERR_USER_INPUT,
                     "checkpoint %s: dataset %s is not %" PetscInt_FMT " x %" PetscInt_FMT " floating-point values", path_.c_str(), path, d.n_global, ncomp));
  const int     rk       = ncomp == 1 ? 1 : 2;
  const hsize_t start[2] = {(hsize_t)ns.lo, 0}, count[2] = {(hsize_t)(ns.hi - ns.lo), (hsize_t)ncomp};
  H5Id          ms(H5Screate_simple(rk, count, nullptr), H5Sclose), xfer(Collective(), H5Pclose);
  if (count[0] == 0) H5Sselect_none(fs.id), H5Sselect_none(ms.id);
  else H5Sselect_hyperslab(fs.id, H5S_SELECT_SET, start, nullptr, count, nullptr);
  PetscScalar *b;
  PetscCall(VecGetArray(ns.to, &b));
  const herr_t st     = H5Dread(ds.id, H5T_NATIVE_DOUBLE, ms.id, fs.id, xfer.id, b);
  bool         finite = true;
  for (PetscInt i = 0; i < (ns.hi - ns.lo) * ncomp; ++i) finite = finite && std::isfinite(PetscRealPart(b[i]));
  PetscCall(VecRestoreArray(ns.to, &b));
  PetscCall(Check(st >= 0, "reading dataset", path));
  PetscCall(CheckAll(comm_, finite, PETSC_ERR_USER_INPUT, "checkpoint %s: dataset %s holds a NaN or an infinity", path_.c_str(), path));
  PetscCall(VecScatterBegin(ns.sc, ns.to, ns.from, INSERT_VALUES, SCATTER_REVERSE));
  PetscCall(VecScatterEnd(ns.sc, ns.to, ns.from, INSERT_VALUES, SCATTER_REVERSE));
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::WritePairs(const char *path, PairRows &rows, size_t chunk)
{
  H5Quiet q;
  int     ok;
  PetscFunctionBeginUser;
  PetscCall(WritePairRows(comm_, file_, path, rows, &ok, chunk));
  PetscCall(Check(ok, "writing dataset", path));
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::ReadPairKeys(const char *path, int64_t N, std::vector<int64_t> *keys, size_t chunk)
{
  H5Quiet q;
  PetscFunctionBeginUser;
  {
    const htri_t e = H5Lexists(file_, path, H5P_DEFAULT);
    PetscCall(CheckAll(comm_, e > 0, PETSC_ERR_USER_INPUT, "checkpoint %s: dataset %s is missing", path_.c_str(), path));
  }
  H5Id       ds(H5Dopen2(file_, path, H5P_DEFAULT), H5Dclose);
  H5Id       fs(ds.id >= 0 ? H5Dget_space(ds.id) : -1, H5Sclose);
  H5Id       type(ds.id >= 0 ? H5Dget_type(ds.id) : -1, H5Tclose);
  hsize_t    dims[2] = {0, 0};
  const bool shaped  = fs.id >= 0 && H5Sget_simple_extent_ndims(fs.id) == 2 && H5Sget_simple_extent_dims(fs.id, dims, nullptr) >= 0 && dims[1] == 2;
  PetscCall(CheckAll(comm_, shaped && type.id >= 0 && H5Tget_class(type.id) == H5T_INTEGER, PETSC_ERR_USER_INPUT, "checkpoint %s: dataset %s is not n x 2 integers", path_.c_str(), path));
  // Every rank reads every row, chunk rows at a time (the same collective reads on every
  // rank), into one key a N + b per row: 8 B a pair, where the rows and a hash set were 72.
  std::vector<int64_t>().swap(*keys);
  keys->reserve(dims[0]);
  PetscCheck(chunk > 0, PETSC_COMM_SELF, PETSC_ERR_ARG_OUTOFRANGE, "ReadPairKeys: chunk must be > 0");
  std::vector<int64_t> buf(2 * std::min<hsize_t>(chunk, std::max<hsize_t>(dims[0], 1)));
  H5Id                 xfer(Collective(), H5Pclose);
  bool                 read = xfer.id >= 0, valid = true;
  for (hsize_t first = 0; first < dims[0]; first += chunk) {
    const hsize_t start[2] = {first, 0}, count[2] = {std::min<hsize_t>(chunk, dims[0] - first), 2};
    H5Id          ms(H5Screate_simple(2, count, nullptr), H5Sclose);
    read = read && ms.id >= 0 && H5Sselect_hyperslab(fs.id, H5S_SELECT_SET, start, nullptr, count, nullptr) >= 0 && H5Dread(ds.id, H5T_NATIVE_INT64, ms.id, fs.id, xfer.id, buf.data()) >= 0;
    for (hsize_t p = 0; p < count[0] && read; ++p) {
      const int64_t a = buf[2 * p], b = buf[2 * p + 1];
      valid = valid && a >= 0 && a < b && b < N;
      keys->push_back(a * N + b);
    }
  }
  PetscCall(Check(read, "reading dataset", path));
  PetscCall(CheckAll(comm_, valid, PETSC_ERR_USER_INPUT, "checkpoint %s: dataset %s holds a pair outside 0 <= a < b < %lld", path_.c_str(), path, (long long)N));
  std::sort(keys->begin(), keys->end());
  PetscCall(CheckAll(comm_, std::adjacent_find(keys->begin(), keys->end()) == keys->end(), PETSC_ERR_USER_INPUT, "checkpoint %s: dataset %s holds a pair twice", path_.c_str(), path));
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::WriteString(const char *group, const char *name, const std::string &v)
{
  H5Quiet q;
  PetscFunctionBeginUser;
  H5Id              type(H5Tcopy(H5T_C_S1), H5Tclose);
  const bool        sized = type.id >= 0 && H5Tset_size(type.id, v.size() + 1) >= 0;
  H5Id              sp(H5Screate(H5S_SCALAR), H5Sclose);
  H5Id              att(sized && sp.id >= 0 ? H5Acreate_by_name(file_, group, name, type.id, sp.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT) : -1, H5Aclose);
  const bool        ok  = att.id >= 0 && H5Awrite(att.id, type.id, v.c_str()) >= 0;
  const std::string obj = std::string(group) + " attribute " + name;
  PetscCall(Check(ok, "writing", obj.c_str()));
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::ReadString(const char *group, const char *name, std::string *v)
{
  H5Quiet q;
  PetscFunctionBeginUser;
  bool has;
  PetscCall(HasAttr(group, name, &has));
  PetscCall(CheckAll(comm_, has, PETSC_ERR_USER_INPUT, "checkpoint %s: attribute %s/%s is missing", path_.c_str(), group, name));
  H5Id       att(H5Aopen_by_name(file_, group, name, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  H5Id       type(att.id >= 0 ? H5Aget_type(att.id) : -1, H5Tclose);
  const bool ok = type.id >= 0 && H5Tget_class(type.id) == H5T_STRING && !H5Tis_variable_str(type.id);
  PetscCall(CheckAll(comm_, ok, PETSC_ERR_USER_INPUT, "checkpoint %s: attribute %s/%s is not a fixed-length string", path_.c_str(), group, name));
  std::vector<char> buf(H5Tget_size(type.id) + 1, 0);
  PetscCall(Check(H5Aread(att.id, type.id, buf.data()) >= 0, "reading attribute", name));
  v->assign(buf.data());
  PetscFunctionReturn(0);
}

PetscErrorCode H5Checked::WriteOptions()
{
  char *copts = nullptr;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsGetAll(nullptr, &copts));
  const std::string all = copts ? copts : "";
  PetscCall(PetscFree(copts));
  PetscCall(WriteString("/", "options", all));
  PetscFunctionReturn(0);
}

PetscErrorCode ProblemRecordOf(const Domain &d, const MesoOptions *meso, size_t n_particles, const Materials &mat, const FlowOptions &flow, const MechOptions &mech, const TimeOptions &time,
                               ProblemRecord *rec)
{
  PetscFunctionBeginUser;
  rec->clear();
  auto               add = [&](const char *name, double v) { rec->push_back({name, v}); };
  const GeomOptions &g   = d.geom;
  add("geom_type", g.specimen.type), add("geom_diameter", g.specimen.diameter), add("geom_height", g.specimen.height);
  add("geom_lx", g.specimen.lx), add("geom_ly", g.specimen.ly), add("geom_lz", g.specimen.lz), add("geom_dry_faces", g.specimen.drying_faces);
  add("geom_dx", g.dx), add("geom_m", g.m), add("geom_shell_layers", (double)g.shell_layers), add("geom_volume", g.volume), add("geom_calibrate", g.calibrate),
    add("geom_surface_correction", g.surface_corr);
  add("meso", meso ? 1 : 0);
  if (meso) {
    add("meso_seed", (double)meso->seed), add("meso_fraction", meso->fraction), add("meso_diameter", meso->diameter);
    add("meso_gap_particles", meso->gap_particles), add("meso_gap_surface", meso->gap_surface), add("meso_shapes", (double)meso->shapes.size());
    for (size_t s = 0; s < meso->shapes.size(); ++s) {
      const std::string k = "meso_shape_" + std::to_string(s);
      add(k.c_str(), meso->shapes[s]);
    }
  }
  add("meso_particles", (double)n_particles);
  const PasteParams &p = mat.paste;
  add("paste_E", p.E), add("paste_nu", p.nu), add("paste_G0", p.G0), add("paste_rho", p.rho), add("paste_phi", p.phi), add("paste_alpha", p.alpha), add("paste_mu", p.mu), add("paste_k", p.k);
  add("paste_Kf", p.Kf), add("paste_Ks", p.Ks), add("paste_gamma_factor", p.gamma_factor), add("paste_hygral_pressure", p.hygral);
  add("agg_E", mat.agg.E), add("agg_nu", mat.agg.nu), add("agg_G0", mat.agg.G0), add("agg_rho", mat.agg.rho);
  add("itz_stiffness_factor", mat.itz.stiffness_factor), add("itz_strength_factor", mat.itz.strength_factor);
  add("flow_rh", flow.rh), add("flow_temperature", flow.temperature), add("flow_kr_average", flow.kr_average), add("flow_linear", flow.linear), add("flow_storage", flow.storage);
  add("flow_crack_flow", flow.crack_flow), add("flow_vg_eps", flow.retention.eps), add("flow_vg_n", flow.retention.n), add("flow_vg_m", flow.retention.m);
  add("time_coupling", time.coupling);
  auto solver = [&](const char *name, double v) { rec->push_back({name, v, true}); };
  solver("flow_scheme", flow.scheme), solver("flow_nonlinear", flow.nonlinear), solver("flow_kr_slope_cap", flow.kr_slope_cap), solver("flow_dt_explicit", flow.dt_explicit);
  solver("flow_dS_max", flow.dS_max), solver("flow_dt_max", flow.dt_max), solver("flow_atol", flow.atol), solver("flow_max_it", (double)flow.max_it), solver("flow_extrapolate", flow.extrapolate);
  solver("flow_lag_preconditioner", (double)flow.pc_lag);
  solver("mech_rtol", mech.rtol), solver("mech_sf", mech.sf), solver("mech_break_fraction", mech.break_fraction), solver("mech_break_max", (double)mech.break_max),
    solver("mech_break_mode", mech.break_mode);
  solver("mech_break_rtol", mech.break_rtol), solver("mech_break_interval", (double)mech.break_interval), solver("mech_break_fused", mech.break_fused), solver("mech_remove_rigid", mech.remove_rigid);
  solver("mech_kernel", mech.kernel), solver("mech_max_passes", (double)mech.max_passes), solver("mech_adr_stiffness_damping", mech.adr_stiffness_damping);
  solver("mech_adr_mass", mech.adr_mass), solver("mech_adr_local", (double)mech.adr_local), solver("mech_adr_remass", mech.adr_remass);
  solver("time_mech_dsp", time.mech_dsp), solver("time_interval_max", time.interval_max), solver("time_mech_rtol_between", time.mech_rtol_between);
  solver("time_fixed_stress_its", (double)time.fixed_stress_its), solver("time_fixed_stress_rtol", time.fixed_stress_rtol), solver("time_fixed_stress_K", time.fixed_stress_K);
  // The lattice itself: extent and an exact, order-free hash of every point (rank-count independent).
  const Lattice &lat = d.lattice;
  add("lattice_i0", lat.I0()), add("lattice_j0", lat.J0()), add("lattice_k0", lat.K0()), add("lattice_ni", lat.NI()), add("lattice_nj", lat.NJ()), add("lattice_nk", lat.NK());
  add("lattice_points", (double)d.n_global);
  uint64_t h[2] = {0, 0};
  for (PetscInt l = 0; l < d.n_owned; ++l) {
    const uint64_t nb = (uint64_t)(d.bond_start[l + 1] - d.bond_start[l]);
    h[0] += Mix((uint64_t)d.natural[l] ^ ((uint64_t)d.phase[l] << 48) ^ (nb << 52));
    h[1] += Mix(((uint64_t)d.natural[l] << 20) ^ (uint64_t)(int64_t)(d.particle[l] + 1));
  }
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, h, 2, MPI_UINT64_T, MPI_SUM, d.comm));
  add("lattice_hash_points", (double)(h[0] >> 11)); // 53 bits: exact in a double
  add("lattice_hash_particles", (double)(h[1] >> 11));
  PetscFunctionReturn(0);
}

PetscErrorCode WriteProblem(H5Checked &f, const ProblemRecord &rec)
{
  PetscFunctionBeginUser;
  PetscCall(f.CreateGroup("/problem"));
  for (const ProblemEntry &e : rec) PetscCall(f.WriteAttr("/problem", e.name.c_str(), e.value));
  PetscFunctionReturn(0);
}

PetscErrorCode CheckProblem(H5Checked &f, const ProblemRecord &rec)
{
  PetscFunctionBeginUser;
  PetscCall(f.RequireGroup("/problem", "it was not written by this version of pdshrink (format 2), or is not a checkpoint"));
  for (const ProblemEntry &e : rec) {
    bool has;
    PetscCall(f.HasAttr("/problem", e.name.c_str(), &has));
    double v = NAN;
    if (has) PetscCall(f.ReadAttr("/problem", e.name.c_str(), -1e300, 1e300, false, false, &v));
    if (has && v == e.value) continue;
    if (e.solver) {
      if (has) PetscCall(PetscPrintf(f.Comm(), "Restart with another solver setting: %s %.10g (the checkpoint's %.10g)\n", e.name.c_str(), e.value, v));
      continue;
    }
    PetscCheck(has, f.Comm(), PETSC_ERR_USER_INPUT, "checkpoint %s belongs to another problem: it does not record %s (this run: %g)", f.Path().c_str(), e.name.c_str(), e.value);
    SETERRQ(f.Comm(), PETSC_ERR_USER_INPUT, "checkpoint %s belongs to another problem: %s is %.10g there, %.10g here (restart with the options it was written with)", f.Path().c_str(), e.name.c_str(),
            v, e.value);
  }
  PetscFunctionReturn(0);
}

// The Simulation's checkpoint (coupling.h).

PetscErrorCode Simulation::WriteCheckpointTo(H5Checked &f, const std::string &path, double t)
{
  PetscFunctionBeginUser;
  // Each transient (the broken bits, the flow's history, u) lives only for its own writes: the
  // checkpoint follows an output and is the run's memory peak at paper scale.
  FlowHistory hist;
  PetscCall(flow_.GetHistory(&hist));
  PetscCall(f.Create(comm_, path));
  PetscCall(WriteProblem(f, problem_));
  PetscCall(f.CreateGroup("/state"));
  const struct {
    const char *name;
    double      v;
  } attrs[] = {{"format", 2},
               {"time", t},
               {"t_eq", t_eq_},
               {"interval", interval_},
               {"next_output", (double)next_output_},
               {"last_output_time", last_output_t_},
               {"n_equilibria", (double)n_equilibria_},
               {"adr_its", (double)adr_its_},
               {"flow_dt_next", hist.dt_next},
               {"flow_dt_prev", hist.dt_prev},
               {"flow_have_prev", hist.have_prev ? 1.0 : 0.0},
               {"flow_loss", hist.loss},
               {"flow_pc_dt", hist.pc_dt},
               {"flow_pc_age", (double)hist.pc_age},
               {"pending_equilibrium", pending_eq_ ? 1.0 : 0.0}};
  for (const auto &a : attrs) PetscCall(f.WriteAttr("/state", a.name, a.v));
  PetscCall(f.WriteString("/state", "csv_rows", csv_rows_));
  {
    // Broken bonds as pairs of natural ids (each pair once), so any rank count can read them.
    BondBits broken;
    PetscCall(BrokenDomainBonds(&broken));
    BrokenPairRows pairs(dom_, broken);
    PetscCall(f.WritePairs("/state/broken_pairs", pairs));
  }
  PetscCall(f.WriteNatural(dom_, "/state/P", hist.P.data(), 1));
  PetscCall(f.WriteNatural(dom_, "/state/P_prev", hist.P_prev.data(), 1));
  PetscCall(f.WriteNatural(dom_, "/state/pc_diag", hist.pc_diag.data(), 1));
  hist = FlowHistory{};
  PetscCall(f.WriteNatural(dom_, "/state/sp_eq", sp_eq_.data(), 1));
  PetscCall(f.WriteNatural(dom_, "/state/sp_check", sp_check_.data(), 1));
  PetscCall(f.WriteNatural(dom_, "/state/theta_dot", theta_dot_.data(), 1));
  PetscCall(f.WriteNatural(dom_, "/state/theta_owed", theta_owed_.data(), 1));
  {
    std::vector<double> u;
    PetscCall(LocalDisplacement(&u));
    PetscCall(f.WriteNatural(dom_, "/state/u", u.data(), 3));
  }
  if (pending_eq_) PetscCall(f.WriteNatural(dom_, "/state/u_last_equilibrium", u_prev_eq_.data(), 3));
  {
    // -time_mech_extrapolate linear: the last two equilibria it extrapolates from, so a restart
    // starts each equilibrium where the uninterrupted run does.
    PetscCall(f.WriteAttr("/state", "mech_extrapolation_count", (double)x_count_));
    if (x_count_ >= 1) PetscCall(f.WriteNatural(dom_, "/state/x_u_last", xu_last_.data(), 3));
    if (x_count_ >= 2) {
      PetscCall(f.WriteNatural(dom_, "/state/x_u_older", xu_older_.data(), 3));
      PetscCall(f.WriteNatural(dom_, "/state/x_sp_older", xsp_older_.data(), 1));
    }
  }
  if (have_meso_) PetscCall(MesoWriteHDF5(f.Id(), meso_));
  PetscCall(f.WriteOptions());
  PetscCall(f.Close());
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::WriteCheckpoint(double t)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.checkpoint, 0, 0, 0, 0));
  const std::string path = std::string(oopt_.dir) + "/" + oopt_.prefix + "_checkpoint.h5", tmp = path + ".tmp";
  PetscErrorCode    ierr;
  {
    H5Checked f;
    ierr = WriteCheckpointTo(f, tmp, t);
    if (ierr) f.Abandon();
  } // the file is closed on every path
  if (ierr) {
    // The previous checkpoint stays as it was; the partial one goes.
    if (!dom_.rank) unlink(tmp.c_str());
    PetscCall(ierr);
  }
  int ok = 1;
  if (!dom_.rank) ok = std::rename(tmp.c_str(), path.c_str()) == 0;
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, comm_));
  PetscCall(CheckAll(comm_, ok, PETSC_ERR_FILE_OPEN, "cannot rename checkpoint %s to %s", tmp.c_str(), path.c_str()));
  // No solver state is reset here: the checkpoint holds what the next step needs (the flow's step
  // history and preconditioner), so the results do not depend on when checkpoints are written.
  PetscCall(MemoryPhase(comm_, "checkpoint write"));
  PetscCall(PetscLogEventEnd(g_log.checkpoint, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode Simulation::ReadCheckpoint(const char *path)
{
  PetscFunctionBeginUser;
  H5Checked f;
  PetscCall(f.Open(comm_, path));
  PetscCall(f.RequireGroup("/state", "not a pdshrink checkpoint"));
  PetscCall(CheckProblem(f, problem_));
  const char *S = "/state";
  double      t, v;
  PetscCall(f.ReadAttr(S, "format", 2, 2, false, true, &v));
  PetscCall(f.ReadAttr(S, "time", 0, 1e300, false, false, &t));
  PetscCall(f.ReadAttr(S, "t_eq", 0, t, false, false, &t_eq_));
  PetscCall(f.ReadAttr(S, "interval", 0, 1e300, true, false, &interval_));
  interval_ = std::min(interval_, topt_.interval_max);              // -time_interval_max may have changed
  PetscCall(f.ReadAttr(S, "next_output", 0, 1e9, false, true, &v)); // the stored list's counter: checked, not used
  PetscCall(f.ReadAttr(S, "last_output_time", -1, t, false, false, &last_output_t_));
  PetscCall(f.ReadAttr(S, "n_equilibria", 0, 1e15, false, true, &v));
  n_equilibria_ = n_equilibria_run0_ = (PetscInt)v;
  PetscCall(f.ReadAttr(S, "adr_its", 0, 1e15, false, true, &v));
  adr_its_         = (PetscInt)v;
  adr_its_restart_ = adr_its_ - (PetscInt)mech_.OperatorApplications();
  FlowHistory hist;
  hist.t               = t;
  last_checkpoint_sim_ = t; // the checkpoint cadence continues as in the run that wrote it
  PetscCall(f.ReadAttr(S, "flow_dt_next", 0, 1e300, true, false, &hist.dt_next));
  PetscCall(f.ReadAttr(S, "flow_dt_prev", 0, 1e300, false, false, &hist.dt_prev));
  PetscCall(f.ReadAttr(S, "flow_have_prev", 0, 1, false, true, &v));
  hist.have_prev = v != 0;
  PetscCall(CheckAll(comm_, !hist.have_prev || hist.dt_prev > 0, PETSC_ERR_USER_INPUT, "checkpoint %s: flow_have_prev = 1 needs flow_dt_prev > 0", path));
  PetscCall(f.ReadAttr(S, "flow_loss", -1e300, 1e300, false, false, &hist.loss));
  PetscCall(f.ReadAttr(S, "flow_pc_dt", 0, 1e300, false, false, &hist.pc_dt));
  PetscCall(f.ReadAttr(S, "flow_pc_age", 0, 1e15, false, true, &v));
  hist.pc_age = (PetscInt)v;
  PetscCall(f.ReadAttr(S, "pending_equilibrium", 0, 1, false, true, &v));
  pending_eq_ = v != 0;
  PetscCall(f.ReadString(S, "csv_rows", &csv_rows_));
  const PetscInt n = dom_.n_owned;
  hist.P.resize(n), hist.P_prev.resize(n), hist.pc_diag.resize(n);
  sp_eq_.resize(n), sp_check_.resize(n), theta_dot_.resize(n), theta_owed_.resize(n);
  PetscCall(f.ReadNatural(dom_, "/state/P", 1, hist.P.data()));
  PetscCall(f.ReadNatural(dom_, "/state/P_prev", 1, hist.P_prev.data()));
  PetscCall(f.ReadNatural(dom_, "/state/pc_diag", 1, hist.pc_diag.data()));
  PetscCall(f.ReadNatural(dom_, "/state/sp_eq", 1, sp_eq_.data()));
  PetscCall(f.ReadNatural(dom_, "/state/sp_check", 1, sp_check_.data()));
  PetscCall(f.ReadNatural(dom_, "/state/theta_dot", 1, theta_dot_.data()));
  PetscCall(f.ReadNatural(dom_, "/state/theta_owed", 1, theta_owed_.data()));
  std::vector<double> u(3 * n);
  PetscCall(f.ReadNatural(dom_, "/state/u", 3, u.data()));
  if (pending_eq_) {
    u_prev_eq_.resize(3 * n);
    PetscCall(f.ReadNatural(dom_, "/state/u_last_equilibrium", 3, u_prev_eq_.data()));
  }
  {
    // Written since the extrapolated start was checkpointed; an older checkpoint has none.
    bool has = false;
    PetscCall(f.HasAttr(S, "mech_extrapolation_count", &has));
    x_count_ = 0;
    if (has) {
      PetscCall(f.ReadAttr(S, "mech_extrapolation_count", 0, 2, false, true, &v));
      x_count_ = (PetscInt)v;
    }
    if (x_count_ >= 1) {
      xu_last_.resize(3 * n);
      PetscCall(f.ReadNatural(dom_, "/state/x_u_last", 3, xu_last_.data()));
    }
    if (x_count_ >= 2) {
      xu_older_.resize(3 * n), xsp_older_.resize(n);
      PetscCall(f.ReadNatural(dom_, "/state/x_u_older", 3, xu_older_.data()));
      PetscCall(f.ReadNatural(dom_, "/state/x_sp_older", 1, xsp_older_.data()));
    }
  }
  std::vector<int64_t> broken; // a N + b per pair, sorted
  PetscCall(f.ReadPairKeys("/state/broken_pairs", dom_.n_global, &broken));
  PetscCall(f.Close());
  const int64_t N = dom_.n_global;

  // Outputs are taken by time: those at or before the last one written are done, as are those
  // before the checkpoint; an output at the checkpoint time is still due when its equilibrium
  // was interrupted (or when the list gained it).
  next_output_ = 0;
  while (next_output_ < (PetscInt)topt_.outputs.size() && (topt_.outputs[next_output_] <= last_output_t_ * (1 + 1e-12) || topt_.outputs[next_output_] < t * (1 - 1e-12))) ++next_output_;

  PetscCall(flow_.SetHistory(hist));
  PetscCall(flow_.RestorePreconditioner(hist));
  if (topt_.coupling == COUPLING_TWO_WAY) PetscCall(flow_.SetDilatationRate(theta_dot_.data()));
  if (topt_.coupling != COUPLING_FLOW_ONLY) {
    const Lattice &lat = dom_.lattice;
    PetscInt64     nb  = 0;
    PetscCall(mech_.BreakBondsIf(
      [&](const double *xi, const double *xj) {
        int a[3], b[3];
        lat.CellOf(xi, &a[0], &a[1], &a[2]);
        lat.CellOf(xj, &b[0], &b[1], &b[2]);
        int64_t p = lat.NaturalId(a[0], a[1], a[2]), q = lat.NaturalId(b[0], b[1], b[2]);
        if (p > q) std::swap(p, q);
        return std::binary_search(broken.begin(), broken.end(), p * N + q);
      },
      &nb));
    PetscCall(CheckAll(comm_, (size_t)nb == broken.size(), PETSC_ERR_USER_INPUT, "checkpoint %s: %zu broken pairs stored, %lld of them are bonds of this lattice", path, broken.size(), (long long)nb));
    PetscCall(mech_.SetDisplacement(u.data()));
    // s* of the last equilibrium, so outputs written before the next equilibrium are consistent.
    PetscCall(mech_.SetHygralInput(sp_eq_.data()));
    if (fopt_.crack_flow == CRACK_FLOW_CUBIC) PetscCall(UpdateCrackFlow()); // the factors of the last equilibrium
  }
  PetscCall(PetscPrintf(comm_, "Restart from %s at t = %g s: %zu broken bond pairs, %" PetscInt_FMT " of %zu output times done%s\n", path, t, broken.size(), next_output_, topt_.outputs.size(),
                        pending_eq_ ? "; the equilibrium at this time was interrupted and runs first" : ""));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
