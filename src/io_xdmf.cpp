// The XDMF indexes of the output (Output::WriteXdmf): points with one Polyvertex cell each, and
// the structured lattice box as a 3DCoRectMesh. See include/pdshrink/io.h.
#include <cstdio>
#include <string>

#include "pdshrink/io.h"

namespace pdshrink {

namespace {
/// Write text to path through a temporary file and a rename; false (old file untouched) on any failure.
bool WriteFileAtomically(const std::string &path, const std::string &text)
{
  const std::string tmp = path + ".tmp";
  FILE             *f   = std::fopen(tmp.c_str(), "w");
  if (!f) return false;
  bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  ok      = std::fflush(f) == 0 && ok;
  ok      = std::fclose(f) == 0 && ok;
  if (ok) ok = std::rename(tmp.c_str(), path.c_str()) == 0;
  if (!ok) std::remove(tmp.c_str());
  return ok;
}
} // namespace

PetscErrorCode Output::WriteXdmf()
{
  PetscFunctionBeginUser;
  int ok = 1;
  if (!dom_->rank) {
    ok = WriteFileAtomically(xdmf_path_, XdmfText(false)) && WriteFileAtomically(grid_xdmf_path_, XdmfText(true));
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, dom_->comm));
  PetscCall(Collective(ok, "writing", xdmf_path_ + " / " + grid_xdmf_path_));
  PetscFunctionReturn(0);
}

std::string Output::XdmfText(bool grid) const
{
  const Lattice  &lat = dom_->lattice;
  const long long N   = (long long)dom_->n_global;
  char            box[64], line[1024];
  std::snprintf(box, sizeof box, "%d %d %d", lat.NK(), lat.NJ(), lat.NI());
  std::string out;
  auto        put = [&](const char *fmt, auto... args) {
    std::snprintf(line, sizeof line, fmt, args...);
    out += line;
  };
  auto item = [&](const std::string &name, const std::string &path, PetscInt ncomp, bool as_int) {
    put("      <Attribute Name=\"%s\" AttributeType=\"%s\" Center=\"Node\">\n", name.c_str(), ncomp == 3 ? "Vector" : "Scalar");
    if (grid) put("        <DataItem Dimensions=\"%s%s\" NumberType=\"Float\" Precision=\"4\" Format=\"HDF\">%s:%s</DataItem>\n", box, ncomp == 3 ? " 3" : "", h5_name_.c_str(), path.c_str());
    else
      put("        <DataItem Dimensions=\"%lld%s\" NumberType=\"%s\" Precision=\"%d\" Format=\"HDF\">%s:%s</DataItem>\n", N, ncomp == 3 ? " 3" : "", as_int ? "Int" : "Float", as_int ? 4 : 8,
          h5_name_.c_str(), path.c_str());
    put("      </Attribute>\n");
  };
  auto grid_head = [&](const char *name) {
    put("    <Grid Name=\"%s\" GridType=\"Uniform\">\n", name);
    if (grid) {
      double x0[3];
      lat.Coordinates(lat.I0(), lat.J0(), lat.K0(), x0);
      put("      <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"%s\"/>\n", box);
      put("      <Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n");
      put("        <DataItem Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">%.17g %.17g %.17g</DataItem>\n", x0[2], x0[1], x0[0]);
      put("        <DataItem Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">%.17g %.17g %.17g</DataItem>\n", lat.Dx(), lat.Dx(), lat.Dx());
      put("      </Geometry>\n");
      return;
    }
    put("      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"%lld\" NodesPerElement=\"1\">\n", N);
    put("        <DataItem Dimensions=\"%lld\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">%s:/lattice/connectivity</DataItem>\n", N, h5_name_.c_str());
    put("      </Topology>\n");
    put("      <Geometry GeometryType=\"XYZ\">\n");
    put("        <DataItem Dimensions=\"%lld 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/lattice/coordinates</DataItem>\n", N, h5_name_.c_str());
    put("      </Geometry>\n");
  };
  auto statics = [&]() {
    if (grid)
      for (const char *s : {"phase", "specimen"}) item(s, std::string("/grid/") + s, 1, false);
    else
      for (const auto &r : static_) item(r.name, r.path, r.ncomp, r.as_int);
  };
  put("<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n  <Domain>\n");
  if (steps_.empty()) {
    grid_head("lattice");
    statics();
    put("    </Grid>\n");
  } else {
    put("    <Grid Name=\"time series\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
    for (const auto &s : steps_) {
      grid_head(s.group.c_str());
      put("      <Time Value=\"%.17g\"/>\n", s.time);
      statics();
      for (const auto &r : s.fields) item(r.name, grid ? s.group + "/grid/" + r.name : r.path, r.ncomp, r.as_int);
      put("    </Grid>\n");
    }
    put("    </Grid>\n");
  }
  put("  </Domain>\n</Xdmf>\n");
  return out;
}

} // namespace pdshrink
