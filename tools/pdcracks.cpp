static const char help[] = "pdcracks: crack measures (docs/model.md §7) of every time step of a pdshrink output file.\n"
                           "  mpirun -n 2 pdcracks -file results/x/pdshrink.h5 [-csv cracks.csv]\n"
                           "  -file FILE   a pdshrink output (.h5) with u, P, S and broken_pairs at every step\n"
                           "  -csv FILE    also write the crack table (one row per step, the columns of pdshrink's _cracks.csv\n"
                           "               without water_loss_mm3)\n"
                           "  -help, -h    this text\n"
                           "Rebuilds the lattice and bonds from the options stored in the file, takes the phases from\n"
                           "its /lattice/particle_id field and u, P, S and the broken bonds of each step, and prints\n"
                           "the same measures pdshrink prints at its output times.\n";

#include <hdf5.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <unordered_set>
#include <vector>

#include "pdshrink/config.h"
#include "pdshrink/cracks.h"
#include "pdshrink/flow.h"
#include "pdshrink/io.h"
#include "pdshrink/log.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

namespace {
/// Phases from the file: particle id per natural id (read whole on every rank: 4 bytes a point).
struct FilePhases : PhaseFunction {
  const Lattice       *lat = nullptr;
  std::vector<int32_t> pid;
  int                  ParticleAt(const double x[3]) const override
  {
    int i, j, k;
    lat->CellOf(x, &i, &j, &k);
    const int64_t n = lat->NaturalId(i, j, k);
    return n >= 0 ? pid[n] : -1;
  }
};

PetscErrorCode ReadAll(hid_t file, const char *name, const char *path, hid_t type, void *buf, hsize_t n)
{
  PetscFunctionBeginUser;
  hid_t ds = H5Dopen2(file, path, H5P_DEFAULT);
  PetscCheck(ds >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_UNEXPECTED, "%s has no %s: not a pdshrink output", name, path);
  hid_t   sp = H5Dget_space(ds);
  hsize_t np = (hsize_t)H5Sget_simple_extent_npoints(sp);
  H5Sclose(sp);
  PetscCheck(np == n, PETSC_COMM_SELF, PETSC_ERR_FILE_UNEXPECTED, "%s: %s holds %llu points, the lattice rebuilt from its options %llu (written by another pdshrink version's defaults?)", name, path,
             (unsigned long long)np, (unsigned long long)n);
  PetscCheck(H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_READ, "cannot read %s", path);
  H5Dclose(ds);
  PetscFunctionReturn(0);
}
} // namespace

/// Every rank sees the same options and files: the checks below fail alike on all of them.
static PetscErrorCode Run()
{
  char      file_name[PETSC_MAX_PATH_LEN] = "", csv_name[PETSC_MAX_PATH_LEN] = "";
  PetscBool has_file = PETSC_FALSE, has_csv = PETSC_FALSE;
  PetscFunctionBeginUser;
  PetscCall(LogRegister());
  {
    // The user's options only (the file's options are inserted below): anything unknown is an error.
    static const char *const known[] = {"file", "csv", "log_view", "log_view_memory", "options_left", "malloc_debug", "malloc_dump", "memory_view", nullptr};
    PetscInt                 N;
    char                   **names, **values, bad[128] = "", empty[128] = "";
    PetscCall(PetscOptionsLeftGet(nullptr, &N, &names, &values));
    for (PetscInt i = 0; i < N; ++i) {
      bool ok = false;
      for (int k = 0; known[k]; ++k) ok = ok || !std::strcmp(names[i], known[k]);
      if (!ok && !bad[0]) std::snprintf(bad, sizeof bad, "%s", names[i]);
      if ((!std::strcmp(names[i], "file") || !std::strcmp(names[i], "csv")) && (!values[i] || !values[i][0])) std::snprintf(empty, sizeof empty, "%s", names[i]);
    }
    PetscCall(PetscOptionsLeftRestore(nullptr, &N, &names, &values));
    PetscCheck(!bad[0], PETSC_COMM_WORLD, PETSC_ERR_USER_INPUT, "unknown option -%s ('pdcracks -help' lists the options)", bad);
    PetscCheck(!empty[0], PETSC_COMM_WORLD, PETSC_ERR_USER_INPUT, "-%s needs a file name", empty);
  }
  PetscCall(PetscOptionsGetString(nullptr, nullptr, "-file", file_name, sizeof file_name, &has_file));
  PetscCall(PetscOptionsGetString(nullptr, nullptr, "-csv", csv_name, sizeof csv_name, &has_csv));
  PetscCheck(file_name[0], PETSC_COMM_WORLD, PETSC_ERR_USER_INPUT, "pdcracks needs -file FILE.h5 (pdcracks -help for usage)");
  PetscCheck(!access(file_name, R_OK), PETSC_COMM_WORLD, PETSC_ERR_FILE_OPEN, "-file '%s' cannot be read", file_name);
  PetscCheck(H5Fis_hdf5(file_name) > 0, PETSC_COMM_WORLD, PETSC_ERR_FILE_UNEXPECTED, "-file '%s' is not an HDF5 file", file_name);
  // Every rank reads metadata and small whole arrays with the serial driver.
  hid_t file = H5Fopen(file_name, H5F_ACC_RDONLY, H5P_DEFAULT);
  PetscCheck(file >= 0, PETSC_COMM_WORLD, PETSC_ERR_FILE_OPEN, "cannot open %s", file_name);
  std::string opts;
  {
    hid_t att = H5Aopen(file, "options", H5P_DEFAULT);
    PetscCheck(att >= 0, PETSC_COMM_WORLD, PETSC_ERR_FILE_UNEXPECTED, "%s has no options attribute: not a pdshrink output", file_name);
    hid_t type = H5Aget_type(att);
    opts.resize(H5Tget_size(type));
    H5Aread(att, type, &opts[0]);
    H5Tclose(type);
    H5Aclose(att);
  }
  PetscCall(PetscOptionsInsertString(nullptr, opts.c_str()));
  GeomOptions      geom;
  PartitionOptions part;
  Materials        mat;
  MesoOptions      meso;
  TimeOptions      time;
  SetSceneDefaults(&geom, &meso, &mat, &time); // the same defaults as pdshrink's
  PetscCall(GeomProcessOptions(PETSC_COMM_WORLD, &geom));
  PetscCall(PartitionProcessOptions(PETSC_COMM_WORLD, &part));
  PetscCall(MaterialsProcessOptions(PETSC_COMM_WORLD, &mat));
  FlowOptions fopt; // the retention curve of -paste_hygral_pressure coussy
  PetscCall(FlowProcessOptions(PETSC_COMM_WORLD, &fopt));
  const WaterContent wc(fopt.retention);
  FilePhases         ph;
  Lattice            lat;
  PetscCall(lat.Build(geom));
  ph.lat = &lat;
  ph.pid.resize(lat.NumPoints());
  PetscCall(ReadAll(file, file_name, "/lattice/particle_id", H5T_NATIVE_INT32, ph.pid.data(), (hsize_t)lat.NumPoints()));
  Domain dom;
  PetscCall(dom.Build(PETSC_COMM_WORLD, geom, part, &ph));
  ph.lat = &dom.lattice;
  Output io;
  PetscCall(io.Attach(dom));
  hsize_t nsteps = 0;
  PetscCheck(H5Lexists(file, "/steps", H5P_DEFAULT) > 0, PETSC_COMM_WORLD, PETSC_ERR_FILE_UNEXPECTED, "%s has no /steps: a -run_mode lattice or meso output has no cracks", file_name);
  hid_t steps = H5Gopen2(file, "/steps", H5P_DEFAULT);
  H5Gget_num_objs(steps, &nsteps);
  H5Gclose(steps);
  H5Fclose(file);
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_mpio(fapl, PETSC_COMM_WORLD, MPI_INFO_NULL);
  file = H5Fopen(file_name, H5F_ACC_RDONLY, fapl);
  H5Pclose(fapl);
  const PetscInt n = dom.n_owned, nloc = n + dom.n_ghost;
  FILE          *csv = nullptr;
  if (has_csv) {
    PetscMPIInt rank;
    int         ok = 1;
    PetscCallMPI(MPI_Comm_rank(PETSC_COMM_WORLD, &rank));
    if (!rank) {
      csv = std::fopen(csv_name, "w");
      ok  = csv != nullptr;
      if (csv) {
        std::fprintf(csv, "time_s,length_mm,area_mm2,volume_mm3,width_mm,L_times_w_mm2,broken_bonds,damaged_points");
        for (int r = 0; r < 3; ++r) std::fprintf(csv, ",%s_length_mm,%s_volume_mm3,%s_width_mm", CrackRegionNames[r], CrackRegionNames[r], CrackRegionNames[r]);
        std::fprintf(csv, "\n");
      }
    }
    PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, PETSC_COMM_WORLD));
    PetscCheck(ok, PETSC_COMM_WORLD, PETSC_ERR_FILE_OPEN, "-csv '%s' cannot be written", csv_name);
  }
  for (hsize_t s = 0; s < nsteps; ++s) {
    char grp[64];
    std::snprintf(grp, sizeof grp, "/steps/%06d", (int)s);
    hid_t  g = H5Gopen2(file, grp, H5P_DEFAULT);
    double t = 0;
    hid_t  a = H5Aopen(g, "time", H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_DOUBLE, &t);
    H5Aclose(a);
    const bool has_u = H5Lexists(g, "u", H5P_DEFAULT) > 0, has_pairs = H5Lexists(g, "broken_pairs", H5P_DEFAULT) > 0;
    H5Gclose(g);
    PetscCheck(has_u, PETSC_COMM_WORLD, PETSC_ERR_FILE_UNEXPECTED, "%s: step %s (t = %g s) has no displacement u (a -time_coupling flow_only run has no cracks)", file_name, grp, t);
    PetscCheck(has_pairs, PETSC_COMM_WORLD, PETSC_ERR_FILE_UNEXPECTED, "%s: step %s (t = %g s) has no broken_pairs: the broken bonds are unknown", file_name, grp, t);
    std::vector<double> u3(3 * n), P(n), S(n);
    PetscCall(io.ReadNatural(file, std::string(grp) + "/u", 3, u3.data()));
    PetscCall(io.ReadNatural(file, std::string(grp) + "/P", 1, P.data()));
    PetscCall(io.ReadNatural(file, std::string(grp) + "/S", 1, S.data()));
    // u and h of ghosts through the ghost exchange; h from the hygral law of the run's options.
    Vec v;
    PetscCall(dom.CreateGhostVec(4, &v));
    PetscScalar *va;
    PetscCall(VecGetArray(v, &va));
    for (PetscInt l = 0; l < n; ++l) {
      for (int c = 0; c < 3; ++c) va[4 * l + c] = u3[3 * l + c];
      va[4 * l + 3] = dom.phase[l] == PHASE_PASTE ? HalfFreeStretch(mat.paste, HygralPressureOf(mat.paste, wc, P[l], S[l])) : 0.0;
    }
    PetscCall(VecRestoreArray(v, &va));
    PetscCall(VecGhostUpdateBegin(v, INSERT_VALUES, SCATTER_FORWARD));
    PetscCall(VecGhostUpdateEnd(v, INSERT_VALUES, SCATTER_FORWARD));
    Vec lv;
    PetscCall(VecGhostGetLocalForm(v, &lv));
    const PetscScalar *la;
    PetscCall(VecGetArrayRead(lv, &la));
    std::vector<double> u(3 * nloc), sh(nloc);
    for (PetscInt l = 0; l < nloc; ++l) {
      for (int c = 0; c < 3; ++c) u[3 * l + c] = la[4 * l + c];
      sh[l] = la[4 * l + 3];
    }
    PetscCall(VecRestoreArrayRead(lv, &la));
    PetscCall(VecGhostRestoreLocalForm(v, &lv));
    PetscCall(VecDestroy(&v));
    // Broken pairs (natural ids) -> per Domain bond.
    std::unordered_set<int64_t> pairs;
    {
      const std::string path = std::string(grp) + "/broken_pairs";
      hid_t             ds   = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
      if (ds >= 0) {
        hid_t   fs      = H5Dget_space(ds);
        hsize_t dims[2] = {0, 2};
        H5Sget_simple_extent_dims(fs, dims, nullptr);
        std::vector<int64_t> buf(2 * dims[0] + 2);
        if (dims[0]) H5Dread(ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data());
        for (hsize_t p = 0; p < dims[0]; ++p) pairs.insert(buf[2 * p] * dom.n_global + buf[2 * p + 1]);
        H5Sclose(fs);
        H5Dclose(ds);
      }
    }
    BondBits             broken(dom.NumBonds());
    for (PetscInt l = 0; l < n; ++l)
      for (int32_t b = dom.bond_start[l]; b < dom.bond_start[l + 1]; ++b) {
        int64_t p = dom.natural[l], q = dom.natural[dom.Partner(l, b)];
        if (p > q) std::swap(p, q);
        if (pairs.count(p * dom.n_global + q)) broken.Set(b);
      }
    CrackReport rep;
    PetscCall(MeasureCracks(dom, &broken, u.data(), sh.data(), &rep));
    PetscCall(PrintCracks(PETSC_COMM_WORLD, t, rep));
    if (csv) {
      const CrackMeasure &m = rep.region[CRACK_TOTAL];
      std::fprintf(csv, "%.10g,%.8g,%.8g,%.8g,%.8g,%.8g,%lld,%lld", t, m.length, m.area, m.volume, m.width, m.length * m.width, (long long)m.bonds, (long long)rep.damaged_points);
      for (int r = 0; r < 3; ++r) std::fprintf(csv, ",%.8g,%.8g,%.8g", rep.region[r].length, rep.region[r].volume, rep.region[r].width);
      std::fprintf(csv, "\n");
    }
  }
  H5Fclose(file);
  if (csv) {
    const bool ok = std::fclose(csv) == 0;
    PetscCheck(ok, PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot write %s", csv_name);
    PetscCall(PetscPrintf(PETSC_COMM_WORLD, "Crack table: %s\n", csv_name));
  }
  PetscFunctionReturn(0);
}

/// pdshrink's one-line errors: "pdcracks: error: ..." on rank 0 (every check above is collective).
static PetscErrorCode ErrorLine(MPI_Comm, int, const char *fun, const char *, PetscErrorCode n, PetscErrorType p, const char *mess, void *)
{
  if (p != PETSC_ERROR_INITIAL) return n;
  PetscMPIInt rank = 0;
  MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
  if (!rank) {
    if (n == PETSC_ERR_USER_INPUT || n == PETSC_ERR_FILE_OPEN || n == PETSC_ERR_FILE_UNEXPECTED) std::fprintf(stderr, "pdcracks: error: %s\n", mess);
    else std::fprintf(stderr, "pdcracks: error: %s (in %s, PETSc error %d)\n", mess, fun ? fun : "?", (int)n);
    std::fflush(stderr);
  }
  return n;
}

int main(int argc, char **argv)
{
  bool usage = argc == 1;
  for (int i = 1; i < argc; ++i) usage = usage || !std::strcmp(argv[i], "-h") || !std::strcmp(argv[i], "-help") || !std::strcmp(argv[i], "--help");
  if (usage) {
    const char *r = std::getenv("OMPI_COMM_WORLD_RANK");
    if (!r || !std::strcmp(r, "0")) std::fputs(help, argc == 1 ? stderr : stdout);
    if (argc == 1 && (!r || !std::strcmp(r, "0"))) std::fputs("pdcracks: error: no -file given\n", stderr);
    return argc == 1 ? 1 : 0;
  }
  if (PetscInitialize(&argc, &argv, nullptr, help)) return 1;
  PetscPushErrorHandler(ErrorLine, nullptr);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); // no HDF5-DIAG stacks: every call is checked
  const PetscErrorCode ierr = Run();           // objects are destroyed before PetscFinalize
  const PetscErrorCode fin  = PetscFinalize();
  return ierr || fin ? 1 : 0;
}
