#include "pdshrink/lattice.h"

#include <algorithm>
#include <cmath>

#include "pdshrink/config.h"

namespace pdshrink {

const char *const SpecimenTypeNames[] = {"cylinder", "box", "SpecimenType", "SPECIMEN_", nullptr};
const char *const PartialVolumes[]    = {"linear", "full", "linear_extended", "PartialVolume", "PV_", nullptr};

namespace {
enum DryFace { DRY_ALL, DRY_NONE, DRY_BOTTOM, DRY_TOP, DRY_LATERAL, DRY_XMIN, DRY_XMAX, DRY_YMIN, DRY_YMAX };
const char *const DryFaces[]    = {"all", "none", "bottom", "top", "lateral", "xmin", "xmax", "ymin", "ymax", "DryFace", "DRY_", nullptr};
const unsigned    DryFaceBits[] = {FACE_ALL, 0u, FACE_ZMIN, FACE_ZMAX, FACE_LATERAL, FACE_XMIN, FACE_XMAX, FACE_YMIN, FACE_YMAX};
} // namespace

PetscErrorCode GeomProcessOptions(MPI_Comm comm, GeomOptions *opt)
{
  Specimen &s = opt->specimen;
  PetscEnum faces[16];
  PetscInt  nfaces    = 16;
  PetscBool help      = PETSC_FALSE;
  PetscBool set_faces = PETSC_FALSE;

  PetscFunctionBeginUser;
  // -help prints the first nfaces entries as the current value: show the default only.
  PetscCall(PetscOptionsHasHelp(nullptr, &help));
  for (PetscInt f = 0; f < 16; ++f) faces[f] = (PetscEnum)DRY_ALL;
  if (help) nfaces = 1;
  PetscOptionsBegin(comm, "geom_", "Specimen and lattice", "");
  // Default: the paper's cylinder, 9 mm x 18 mm.
  PetscCall(PetscOptionsEnum("-type", "Specimen kind", "", SpecimenTypeNames, (PetscEnum)s.type, (PetscEnum *)&s.type, nullptr));
  PetscCall(PetscOptionsReal("-diameter", "Cylinder diameter [mm], > 2 horizons", "", s.diameter, &s.diameter, nullptr));
  PetscCall(PetscOptionsReal("-height", "Cylinder height along z [mm], > 2 horizons", "", s.height, &s.height, nullptr));
  PetscCall(PetscOptionsReal("-lx", "Box edge along x [mm], > 2 horizons", "", s.lx, &s.lx, nullptr));
  PetscCall(PetscOptionsReal("-ly", "Box edge along y [mm], > 2 horizons", "", s.ly, &s.ly, nullptr));
  PetscCall(PetscOptionsReal("-lz", "Box edge along z [mm], > 2 horizons", "", s.lz, &s.lz, nullptr));
  PetscCall(PetscOptionsEnumArray("-dry_faces", "Drying faces, comma list of all|none|bottom|top|lateral (box also xmin..ymax)", "", DryFaces, faces, &nfaces, &set_faces));
  PetscCall(PetscOptionsReal("-dx", "Lattice spacing [mm], (0, inf)", "", opt->dx, &opt->dx, nullptr));
  PetscCall(PetscOptionsReal("-m", "Horizon over spacing delta/dx [-], [1, 10], and at most 256 bonds per point: m < 4.123 (3.623 with -geom_volume linear_extended)", "", opt->m, &opt->m, nullptr));
  PetscCall(PetscOptionsInt("-shell_layers", "Drying-shell layers outside drying faces [-], [0, 20]", "", opt->shell_layers, &opt->shell_layers, nullptr));
  PetscCall(PetscOptionsEnum("-volume", "Partial-volume factor of boundary bonds", "", PartialVolumes, (PetscEnum)opt->volume, (PetscEnum *)&opt->volume, nullptr));
  PetscCall(PetscOptionsBool("-calibrate", "Scale micromoduli by pi delta^4 / discrete bulk sum (lattice calibration)", "", opt->calibrate, &opt->calibrate, nullptr));
  PetscCall(PetscOptionsBool("-surface_correction", "Energy-method surface correction of bonds (mechanics and flow)", "", opt->surface_corr, &opt->surface_corr, nullptr));
  PetscOptionsEnd();

  if (set_faces) {
    s.drying_faces = 0;
    for (PetscInt f = 0; f < nfaces; ++f) {
      PetscCheck(s.type == SPECIMEN_BOX || (int)faces[f] < (int)DRY_XMIN, comm, PETSC_ERR_USER_INPUT, "-geom_dry_faces %s applies to a box only; a cylinder has bottom, top, lateral",
                 DryFaces[faces[f]]);
      s.drying_faces |= DryFaceBits[faces[f]];
    }
  }
  for (int f = 0; !set_faces && f < (int)(sizeof DryFaceBits / sizeof DryFaceBits[0]); ++f) // the default as its name
    if (DryFaceBits[f] == s.drying_faces) {
      RecordOption("geom_", "dry_faces", DryFaces[f]);
      break;
    }
  PetscCall(CheckRange(comm, "-geom_dx", opt->dx, "(0, inf)", "mm"));
  PetscCall(CheckRange(comm, "-geom_m", opt->m, "[1, 10]", "", "-geom_m is the horizon over dx; a horizon below dx has no bonds"));
  PetscCall(CheckRange(comm, "-geom_shell_layers", (double)opt->shell_layers, "[0, 20]"));
  const double delta = opt->Delta();
  if (s.type == SPECIMEN_CYLINDER) {
    PetscCheck(s.diameter > 2 * delta && s.height > 2 * delta, comm, PETSC_ERR_USER_INPUT, "cylinder %g x %g mm (-geom_diameter x -geom_height) must exceed twice the horizon %g mm in each direction",
               (double)s.diameter, (double)s.height, delta);
  } else {
    PetscCheck(s.lx > 2 * delta && s.ly > 2 * delta && s.lz > 2 * delta, comm, PETSC_ERR_USER_INPUT,
               "box %g x %g x %g mm (-geom_lx, -geom_ly, -geom_lz) must exceed twice the horizon %g mm in each direction", (double)s.lx, (double)s.ly, (double)s.lz, delta);
  }
  // A bond's stencil entry is one byte (the Domain's bond storage, the mechanics' tables).
  const size_t ns = Stencil::Build(*opt).entries.size();
  PetscCheck(ns <= 256, comm, PETSC_ERR_USER_INPUT,
             "-geom_m %g gives %zu bonds per point, above the 256 a bond's one-byte stencil entry holds: use -geom_m below 4.123 (3.623 with -geom_volume linear_extended)", (double)opt->m, ns);
  const double n_est = s.Volume() / (opt->dx * opt->dx * opt->dx);
  PetscCheck(n_est < 2.0e9, comm, PETSC_ERR_USER_INPUT, "-geom_dx %g gives %.3g points: above the 2e9 limit of 32-bit local indices", (double)opt->dx, n_est);
  PetscFunctionReturn(0);
}

Stencil Stencil::Build(const GeomOptions &opt)
{
  Stencil      st;
  const double dx = opt.dx, delta = opt.Delta(), reach = opt.BondReach();
  const double tol = 1e-9 * dx;
  const int    n   = (int)std::floor(reach / dx + 1e-9);
  st.reach_cells   = n;
  for (int a = -n; a <= n; ++a)
    for (int b = -n; b <= n; ++b)
      for (int c = -n; c <= n; ++c) {
        if (!a && !b && !c) continue;
        const double L = dx * std::sqrt((double)(a * a + b * b + c * c));
        if (L > reach + tol) continue;
        double beta = 1.0;
        if (opt.volume != PV_FULL && L > delta - 0.5 * dx + tol) beta = (delta + 0.5 * dx - L) / dx;
        st.entries.push_back({{a, b, c}, L, beta});
      }
  // Lexicographic (k, j, i) order of offsets; the mirror of entry s is entry size-1-s.
  std::sort(st.entries.begin(), st.entries.end(), [](const StencilEntry &p, const StencilEntry &q) {
    if (p.d[2] != q.d[2]) return p.d[2] < q.d[2];
    if (p.d[1] != q.d[1]) return p.d[1] < q.d[1];
    return p.d[0] < q.d[0];
  });
  const size_t ns = st.entries.size();
  st.opposite.resize(ns);
  for (size_t s = 0; s < ns; ++s) st.opposite[s] = (int)(ns - 1 - s);
  const double V = dx * dx * dx;
  for (const auto &e : st.entries) st.bulk_sum_xi += e.beta * e.length * V;
  return st;
}

bool Lattice::InShell(const double x[3]) const
{
  if (spec_.Contains(x, 1e-9 * dx_)) return false;
  const unsigned f   = spec_.drying_faces;
  const double   tol = 1e-9 * dx_;
  const double   zlo = (f & FACE_ZMIN) ? -shell_ : 0.0, zhi = spec_.ZLength() + ((f & FACE_ZMAX) ? shell_ : 0.0);
  if (!(x[2] > zlo - tol && x[2] < zhi + tol)) return false;
  if (spec_.type == SPECIMEN_CYLINDER) {
    const double R = spec_.Radius() + ((f & FACE_LATERAL) ? shell_ : 0.0) + tol;
    return x[0] * x[0] + x[1] * x[1] <= R * R;
  }
  const double xlo = (f & FACE_XMIN) ? -shell_ : 0.0, xhi = spec_.lx + ((f & FACE_XMAX) ? shell_ : 0.0);
  const double ylo = (f & FACE_YMIN) ? -shell_ : 0.0, yhi = spec_.ly + ((f & FACE_YMAX) ? shell_ : 0.0);
  return x[0] > xlo - tol && x[0] < xhi + tol && x[1] > ylo - tol && x[1] < yhi + tol;
}

bool Lattice::BeyondDryingFacesOnly(int i, int j, int k) const
{
  double x[3];
  Coordinates(i, j, k, x);
  if (spec_.Contains(x, 1e-9 * dx_)) return false;
  const unsigned f = spec_.drying_faces;
  if (x[2] <= 0 && !(f & FACE_ZMIN)) return false;
  if (x[2] >= spec_.ZLength() && !(f & FACE_ZMAX)) return false;
  if (spec_.type == SPECIMEN_CYLINDER) {
    const double R = spec_.Radius();
    if (x[0] * x[0] + x[1] * x[1] > R * R && !(f & FACE_LATERAL)) return false;
    return true;
  }
  if (x[0] <= 0 && !(f & FACE_XMIN)) return false;
  if (x[0] >= spec_.lx && !(f & FACE_XMAX)) return false;
  if (x[1] <= 0 && !(f & FACE_YMIN)) return false;
  if (x[1] >= spec_.ly && !(f & FACE_YMAX)) return false;
  return true;
}

bool Lattice::IsSpecimen(int i, int j, int k) const
{
  if (NaturalId(i, j, k) < 0) return false;
  double x[3];
  Coordinates(i, j, k, x);
  return spec_.Contains(x, 1e-9 * dx_);
}

PetscErrorCode Lattice::Build(const GeomOptions &opt)
{
  PetscFunctionBeginUser;
  spec_  = opt.specimen;
  dx_    = opt.dx;
  shell_ = opt.shell_layers * opt.dx;
  if (spec_.type == SPECIMEN_CYLINDER) {
    off_[0] = off_[1] = 0.0;
    off_[2]           = 0.5;
  } else {
    off_[0] = off_[1] = off_[2] = 0.5;
  }
  // Bounding cell range of specimen + shell, one cell of slack on each side.
  double lo[3], hi[3];
  if (spec_.type == SPECIMEN_CYLINDER) {
    lo[0] = lo[1] = -spec_.Radius() - shell_;
    hi[0] = hi[1] = spec_.Radius() + shell_;
  } else {
    lo[0] = lo[1] = -shell_;
    hi[0]         = spec_.lx + shell_;
    hi[1]         = spec_.ly + shell_;
  }
  lo[2] = -shell_;
  hi[2] = spec_.ZLength() + shell_;
  int cl[3], ch[3];
  for (int a = 0; a < 3; ++a) {
    cl[a] = (int)std::floor(lo[a] / dx_ - off_[a]) - 1;
    ch[a] = (int)std::ceil(hi[a] / dx_ - off_[a]) + 1;
  }
  i0_ = cl[0];
  j0_ = cl[1];
  k0_ = cl[2];
  ni_ = ch[0] - cl[0] + 1;
  nj_ = ch[1] - cl[1] + 1;
  nk_ = ch[2] - cl[2] + 1;
  rows_.assign((size_t)nj_ * nk_, Row{});
  n_points_   = 0;
  n_specimen_ = 0;
  for (int k = k0_; k < k0_ + nk_; ++k)
    for (int j = j0_; j < j0_ + nj_; ++j) {
      Row &r    = rows_[(size_t)(k - k0_) * nj_ + (j - j0_)];
      r.offset  = n_points_;
      bool open = false, closed = false;
      for (int i = i0_; i < i0_ + ni_; ++i) {
        double x[3];
        Coordinates(i, j, k, x);
        const bool spec = spec_.Contains(x, 1e-9 * dx_);
        const bool act  = spec || InShell(x);
        if (spec) ++n_specimen_;
        if (act) {
          PetscCheck(!closed, PETSC_COMM_SELF, PETSC_ERR_PLIB, "lattice row (j=%d,k=%d) is not one interval", j, k);
          if (!open) r.lo = i;
          r.hi = i;
          open = true;
        } else if (open) closed = true;
      }
      if (open) n_points_ += r.hi - r.lo + 1;
    }
  PetscFunctionReturn(0);
}

void Lattice::Cell(int64_t id, int *i, int *j, int *k) const
{
  // Rows are in natural order with non-decreasing offsets: find the last row with offset <= id that is non-empty.
  size_t lo = 0, hi = rows_.size();
  while (hi - lo > 1) {
    const size_t mid = (lo + hi) / 2;
    if (rows_[mid].offset <= id) lo = mid;
    else hi = mid;
  }
  while (rows_[lo].hi < rows_[lo].lo || id >= rows_[lo].offset + (rows_[lo].hi - rows_[lo].lo + 1)) --lo; // skip empty rows
  *k = k0_ + (int)(lo / nj_);
  *j = j0_ + (int)(lo % nj_);
  *i = rows_[lo].lo + (int)(id - rows_[lo].offset);
}

} // namespace pdshrink
