static const char help[] = "pdcracks: crack measures (MODEL.md) of every time step of a pdshrink output file.\n"
                           "  mpirun -n 2 pdcracks -file results/x/pdshrink.h5\n"
                           "Rebuilds the lattice and bonds from the options stored in the file, takes the phases from\n"
                           "its /lattice/particle_id field and u, P, S and the broken bonds of each step, and prints\n"
                           "the same measures pdshrink prints at its output times.\n";

#include <hdf5.h>

#include <cmath>
#include <string>
#include <unordered_set>
#include <vector>

#include "pdshrink/config.h"
#include "pdshrink/cracks.h"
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

PetscErrorCode ReadAll(hid_t file, const char *path, hid_t type, void *buf)
{
  PetscFunctionBeginUser;
  hid_t ds = H5Dopen2(file, path, H5P_DEFAULT);
  PetscCheck(ds >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_UNEXPECTED, "%s missing", path);
  PetscCheck(H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_READ, "cannot read %s", path);
  H5Dclose(ds);
  PetscFunctionReturn(0);
}
} // namespace

static PetscErrorCode Run()
{
  char file_name[PETSC_MAX_PATH_LEN] = "";
  PetscFunctionBeginUser;
  PetscCall(LogRegister());
  PetscCall(PetscOptionsGetString(nullptr, nullptr, "-file", file_name, sizeof file_name, nullptr));
  PetscCheck(file_name[0], PETSC_COMM_WORLD, PETSC_ERR_USER_INPUT, "pdcracks needs -file FILE.h5");
  // Every rank reads metadata and small whole arrays with the serial driver.
  hid_t file = H5Fopen(file_name, H5F_ACC_RDONLY, H5P_DEFAULT);
  PetscCheck(file >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "cannot open %s", file_name);
  std::string opts;
  {
    hid_t att = H5Aopen(file, "options", H5P_DEFAULT);
    PetscCheck(att >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_UNEXPECTED, "%s has no options attribute", file_name);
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
  FilePhases ph;
  Lattice    lat;
  PetscCall(lat.Build(geom));
  ph.lat = &lat;
  ph.pid.resize(lat.NumPoints());
  PetscCall(ReadAll(file, "/lattice/particle_id", H5T_NATIVE_INT32, ph.pid.data()));
  Domain dom;
  PetscCall(dom.Build(PETSC_COMM_WORLD, geom, part, &ph));
  ph.lat = &dom.lattice;
  Output io;
  PetscCall(io.Attach(dom));
  const double ag = mat.paste.alpha * mat.paste.Gamma();
  hsize_t      nsteps = 0;
  hid_t        steps  = H5Gopen2(file, "/steps", H5P_DEFAULT);
  H5Gget_num_objs(steps, &nsteps);
  H5Gclose(steps);
  H5Fclose(file);
  hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_fapl_mpio(fapl, PETSC_COMM_WORLD, MPI_INFO_NULL);
  file = H5Fopen(file_name, H5F_ACC_RDONLY, fapl);
  H5Pclose(fapl);
  const PetscInt n = dom.n_owned, nloc = n + dom.n_ghost;
  for (hsize_t s = 0; s < nsteps; ++s) {
    char grp[64];
    std::snprintf(grp, sizeof grp, "/steps/%06d", (int)s);
    hid_t  g = H5Gopen2(file, grp, H5P_DEFAULT);
    double t = 0;
    hid_t  a = H5Aopen(g, "time", H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_DOUBLE, &t);
    H5Aclose(a);
    const bool has_u = H5Lexists(g, "u", H5P_DEFAULT) > 0;
    H5Gclose(g);
    if (!has_u) continue;
    std::vector<double> u3(3 * n), P(n), S(n);
    PetscCall(io.ReadNatural(file, std::string(grp) + "/u", 3, u3.data()));
    PetscCall(io.ReadNatural(file, std::string(grp) + "/P", 1, P.data()));
    PetscCall(io.ReadNatural(file, std::string(grp) + "/S", 1, S.data()));
    // u and s* of ghosts through the ghost exchange.
    Vec v;
    PetscCall(dom.CreateGhostVec(4, &v));
    PetscScalar *va;
    PetscCall(VecGetArray(v, &va));
    for (PetscInt l = 0; l < n; ++l) {
      for (int c = 0; c < 3; ++c) va[4 * l + c] = u3[3 * l + c];
      va[4 * l + 3] = dom.phase[l] == PHASE_PASTE ? ag * S[l] * P[l] : 0.0;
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
        hid_t   fs = H5Dget_space(ds);
        hsize_t dims[2] = {0, 2};
        H5Sget_simple_extent_dims(fs, dims, nullptr);
        std::vector<int64_t> buf(2 * dims[0] + 2);
        if (dims[0]) H5Dread(ds, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data());
        for (hsize_t p = 0; p < dims[0]; ++p) pairs.insert(buf[2 * p] * dom.n_global + buf[2 * p + 1]);
        H5Sclose(fs);
        H5Dclose(ds);
      }
    }
    std::vector<uint8_t> broken(dom.bond_partner.size(), 0);
    for (PetscInt l = 0; l < n; ++l)
      for (int32_t b = dom.bond_start[l]; b < dom.bond_start[l + 1]; ++b) {
        int64_t p = dom.natural[l], q = dom.natural[dom.bond_partner[b]];
        if (p > q) std::swap(p, q);
        broken[b] = pairs.count(p * dom.n_global + q) ? 1 : 0;
      }
    CrackReport rep;
    PetscCall(MeasureCracks(dom, broken.data(), u.data(), sh.data(), &rep));
    PetscCall(PrintCracks(PETSC_COMM_WORLD, t, rep));
  }
  H5Fclose(file);
  PetscFunctionReturn(0);
}

int main(int argc, char **argv)
{
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  PetscCall(Run()); // objects are destroyed before PetscFinalize
  PetscCall(PetscFinalize());
  return 0;
}
