#include "pdshrink/mechanics.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "pdshrink/config.h"
#include "pdshrink/kernels_mech.h"
#include "pdshrink/log.h"

namespace pdshrink {

const char *const MechBreakModes[] = {"passes", "during", "MechBreakMode", "MECH_BREAK_", nullptr};
const char *const MechKernels[] = {"both_ends", "pair_once", "both_ends_portable", "MechKernel", "MECH_KERNEL_", nullptr};

const char *MechConvergedReasonName(MechConvergedReason r)
{
  switch (r) {
  case MECH_CONVERGED_ITERATING: return "CONVERGED_ITERATING";
  case MECH_CONVERGED_RTOL: return "CONVERGED_RTOL";
  case MECH_CONVERGED_ZERO_LOAD: return "CONVERGED_ZERO_LOAD";
  case MECH_DIVERGED_MAX_IT: return "DIVERGED_MAX_IT";
  case MECH_DIVERGED_NANORINF: return "DIVERGED_NANORINF";
  case MECH_INTERRUPTED: return "INTERRUPTED";
  }
  return "UNKNOWN";
}

PetscErrorCode MechProcessOptions(MPI_Comm comm, MechOptions *o)
{
  PetscFunctionBeginUser;
  PetscOptionsBegin(comm, "mech_", "Mechanics: bond-based PD with hygral free stretch, adaptive dynamic relaxation", "");
  // Default 1e-6: relative to the max-norm of the load at u = 0.
  PetscCall(PetscOptionsReal("-rtol", "ADR relative residual, max norm of the force density over the load's, met at two successive iterates [-], [1e-12, 1)", "", o->rtol, &o->rtol, nullptr));
  // Default 200000: a 9 x 18 mm cylinder at dx 0.2 needs a few thousand.
  PetscCall(PetscOptionsInt("-max_it", "ADR iterations per relaxation [-], >= 1", "", o->max_it, &o->max_it, nullptr));
  // Default 1.1 (MODEL.md): the Gershgorin bound of a bulk point is 1.02.
  PetscCall(PetscOptionsReal("-sf", "Fictitious-mass safety factor SF in lambda = SF/4 sum c g beta V/|xi| [-], [1.02, 100]", "", o->sf, &o->sf, nullptr));
  PetscCall(PetscOptionsBool("-monitor", "Print the ADR residual norm (max norm) [N/mm^3] and damping [-]", "", o->monitor, &o->monitor, nullptr));
  PetscCall(PetscOptionsInt("-monitor_interval", "Print every n-th ADR iteration [-], >= 1", "", o->monitor_every, &o->monitor_every, nullptr));
  PetscCall(PetscOptionsBool("-converged_reason", "Print why each relaxation stopped", "", o->converged_reason, &o->converged_reason, nullptr));
  PetscCall(PetscOptionsBool("-error_if_not_converged", "Stop with an error when max_it is reached", "", o->error_if_not_converged, &o->error_if_not_converged, nullptr));
  // Default 100 relax/break passes per equilibrium.
  PetscCall(PetscOptionsInt("-max_passes", "Relax/break passes per RelaxAndBreak [-], >= 1", "", o->max_passes, &o->max_passes, nullptr));
  // Default 1: break every over-stretched bond found at equilibrium.
  PetscCall(PetscOptionsReal("-break_fraction", "Fraction of the over-stretched bond pairs broken per pass, most over-stretched first [-], (0, 1]", "", o->break_fraction, &o->break_fraction, nullptr));
  PetscCall(PetscOptionsInt("-break_max", "At most this many bond pairs broken per pass, 0 = no limit [-], >= 0", "", o->break_max, &o->break_max, nullptr));
  PetscCall(PetscOptionsEnum("-break_mode", "When bonds break: after each relaxation to rtol (passes), or on the ADR iterate as it relaxes (during)", "", MechBreakModes, (PetscEnum)o->break_mode, (PetscEnum *)&o->break_mode, nullptr));
  // Default 1e-2: the iterate is within 1 % of the load of equilibrium, past the dynamic overshoot.
  PetscCall(PetscOptionsReal("-break_rtol", "break_mode during: check bonds only once the residual is below this x the load [-], [rtol, 1]", "", o->break_rtol, &o->break_rtol, nullptr));
  PetscCall(PetscOptionsInt("-break_interval", "break_mode during: ADR iterations between bond checks [-], >= 1", "", o->break_interval, &o->break_interval, nullptr));
  PetscCall(PetscOptionsBool("-break_fused", "break_mode during: test bonds inside the force sweep of a check iteration instead of a separate check and re-evaluation (not with -mech_break_fraction < 1, -mech_break_max or -mech_kernel pair_once)", "", o->break_fused, &o->break_fused, nullptr));
  PetscCall(PetscOptionsBool("-remove_rigid", "Remove rigid translation and rotation when no displacement is prescribed (free specimen)", "", o->remove_rigid, &o->remove_rigid, nullptr));
  PetscCall(PetscOptionsBool("-point_groups", "both_ends with AVX-512: sweep groups of 8 points consecutive along x, rows padded to the full stencil, with contiguous loads instead of gathers (bitwise the same forces)", "", o->point_groups, &o->point_groups, nullptr));
  PetscCall(PetscOptionsEnum("-kernel", "Force sweep: each bond from both ends (partition-independent bits; AVX-512 when built for it), the same with the portable C kernel always, or each owned pair once", "", MechKernels, (PetscEnum)o->kernel, (PetscEnum *)&o->kernel, nullptr));
  PetscOptionsEnd();
  PetscCall(CheckRange(comm, "-mech_rtol", o->rtol, "[1e-12, 1)", "", "below 1e-12 the residual cannot fall under its round-off"));
  PetscCall(CheckRange(comm, "-mech_max_it", (double)o->max_it, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_sf", o->sf, "[1.02, 100]", "", "below 1.02 ADR is unstable"));
  PetscCall(CheckRange(comm, "-mech_monitor_interval", (double)o->monitor_every, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_max_passes", (double)o->max_passes, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_break_fraction", o->break_fraction, "(0, 1]"));
  {
    char iv[64];
    std::snprintf(iv, sizeof iv, "[%.17g, 1]", o->rtol);
    PetscCall(CheckRange(comm, "-mech_break_rtol", o->break_rtol, iv, "", "the range starts at -mech_rtol"));
  }
  PetscCall(CheckRange(comm, "-mech_break_interval", (double)o->break_interval, "[1, inf)"));
  PetscCall(CheckRange(comm, "-mech_break_max", (double)o->break_max, "[0, inf)"));
  PetscFunctionReturn(0);
}

namespace {
// MPI reduction of double-double pairs: the rounded sum does not depend on the reduction order.
MPI_Datatype g_dd_type = MPI_DATATYPE_NULL;
MPI_Op       g_dd_op   = MPI_OP_NULL;

void DDReduce(void *in, void *inout, int *len, MPI_Datatype *)
{
  const double *a = (const double *)in;
  double       *b = (double *)inout;
  for (int i = 0; i < *len; ++i) DDCombine(&b[2 * i], &b[2 * i + 1], a[2 * i], a[2 * i + 1]);
}

// One ADR iteration's global reductions packed in one message: kAdrPairs double-double sums
// (u K u, u u, directed bonds broken by the fused sweep, interrupt requests: exact integers) and
// one max (the residual norm).
constexpr int kAdrPairs = 4, kAdrLen = 2 * kAdrPairs + 1;
MPI_Datatype  g_adr_type = MPI_DATATYPE_NULL;
MPI_Op        g_adr_op   = MPI_OP_NULL;

void AdrReduce(void *in, void *inout, int *len, MPI_Datatype *)
{
  for (int e = 0; e < *len; ++e) {
    const double *a = (const double *)in + e * kAdrLen;
    double       *b = (double *)inout + e * kAdrLen;
    for (int i = 0; i < kAdrPairs; ++i) DDCombine(&b[2 * i], &b[2 * i + 1], a[2 * i], a[2 * i + 1]);
    const double x = a[2 * kAdrPairs], y = b[2 * kAdrPairs];
    b[2 * kAdrPairs] = (x > y || std::isnan(x)) ? x : y; // NaN propagates (the caller maps it to Inf anyway)
  }
}

PetscErrorCode DDSetup()
{
  PetscFunctionBeginUser;
  if (g_dd_op != MPI_OP_NULL) PetscFunctionReturn(0);
  PetscCallMPI(MPI_Type_contiguous(2, MPI_DOUBLE, &g_dd_type));
  PetscCallMPI(MPI_Type_commit(&g_dd_type));
  PetscCallMPI(MPI_Op_create(DDReduce, 1, &g_dd_op));
  PetscCallMPI(MPI_Type_contiguous(kAdrLen, MPI_DOUBLE, &g_adr_type));
  PetscCallMPI(MPI_Type_commit(&g_adr_type));
  PetscCallMPI(MPI_Op_create(AdrReduce, 1, &g_adr_op));
  PetscFunctionReturn(0);
}

/// In-place global double-double sum of n (hi, lo) pairs; on return pairs[2i] holds the rounded sum.
PetscErrorCode DDAllreduce(MPI_Comm comm, double *pairs, int n)
{
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, pairs, n, g_dd_type, g_dd_op, comm));
  for (int i = 0; i < n; ++i) pairs[2 * i] += pairs[2 * i + 1], pairs[2 * i + 1] = 0;
  PetscFunctionReturn(0);
}

bool Invert3(const double a[9], double inv[9])
{
  const double c0 = a[4] * a[8] - a[5] * a[7], c1 = a[5] * a[6] - a[3] * a[8], c2 = a[3] * a[7] - a[4] * a[6];
  const double det = a[0] * c0 + a[1] * c1 + a[2] * c2;
  const double scale = std::fabs(a[0]) + std::fabs(a[4]) + std::fabs(a[8]);
  if (!(std::fabs(det) > 1e-12 * scale * scale * scale)) return false;
  const double id = 1.0 / det;
  inv[0] = c0 * id, inv[1] = (a[2] * a[7] - a[1] * a[8]) * id, inv[2] = (a[1] * a[5] - a[2] * a[4]) * id;
  inv[3] = c1 * id, inv[4] = (a[0] * a[8] - a[2] * a[6]) * id, inv[5] = (a[2] * a[3] - a[0] * a[5]) * id;
  inv[6] = c2 * id, inv[7] = (a[1] * a[6] - a[0] * a[7]) * id, inv[8] = (a[0] * a[4] - a[1] * a[3]) * id;
  return true;
}

constexpr double kFlopsPerBond = 22; // y (6), r^2 (5), sqrt, t (4), f (3), lane sums (3)
} // namespace

Mechanics::~Mechanics()
{
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (finalized) return;
  VecDestroy(&state_);
  VecDestroy(&damage_);
  VecDestroy(&theta_);
}

PetscErrorCode Mechanics::Setup(const Domain &dom, const Materials &mat, const MechOptions &opt, const std::function<bool(const double *x)> &keep)
{
  PetscFunctionBeginUser;
  PetscCall(DDSetup());
  dom_     = &dom;
  mat_     = &mat;
  opt_     = opt;
  comm_    = dom.comm;
  bc_      = mat.Constants(dom.delta, dom.calibration);
  n_       = dom.n_owned;
  n_local_ = dom.n_owned + dom.n_ghost;
  const double V  = dom.volume;
  const auto  &st = dom.stencil.entries;
  PetscCheck(st.size() <= 256, comm_, PETSC_ERR_SUP, "the stencil has %zu entries; the mechanics stores a one-byte stencil index per bond", st.size());
  tab_.resize(4 * st.size());
  for (size_t s = 0; s < st.size(); ++s) {
    for (int a = 0; a < 3; ++a) tab_[4 * s + a] = st[s].d[a] * dom.dx;
    tab_[4 * s + 3] = 1.0 / st[s].length;
  }

  // Points taking part (all local points, ghosts included) and, for a cut body, its own g.
  std::vector<uint8_t> kept(n_local_, 1);
  std::vector<double>  gkept;
  if (keep) {
    for (PetscInt l = 0; l < n_local_; ++l) kept[l] = dom.phase[l] != PHASE_SHELL && keep(&dom.x[3 * l]);
    if (dom.geom.surface_corr) PetscCall(KeptSurfaceCorrection(kept, &gkept));
  }

  // Mechanical CSR: MECH bonds only (flow-only bonds to shell points drop out).
  start_.assign(n_ + 1, 0);
  partner_.clear(), stencil_.clear(), cls_.clear(), broken_.clear(), k_.clear(), g_.clear(), domain_bond_.clear();
  lambda_.assign(n_, 0.0);
  active_.assign(n_, 0);
  int32_t max_row = 0;
  for (PetscInt i = 0; i < n_; ++i) {
    double lam = 0;
    for (int32_t b = dom.bond_start[i]; b < dom.bond_start[i + 1]; ++b) {
      const uint8_t fl = dom.bond_flags[b];
      if (!(fl & BOND_MECH) || !kept[i] || !kept[dom.bond_partner[b]]) continue;
      const int     s   = dom.bond_stencil[b];
      const uint8_t cls = fl & BOND_CLASS_MASK;
      const bool    brk = fl & BOND_BROKEN;
      const double  g   = gkept.empty() ? (double)dom.g_mech[b] : gkept[b];
      partner_.push_back(dom.bond_partner[b]);
      stencil_.push_back((uint8_t)s);
      cls_.push_back(cls);
      broken_.push_back(brk ? 1 : 0);
      g_.push_back((float)g);
      k_.push_back(BondCoefficient(bc_.c[cls], g, V, st[s].beta, !brk));
      domain_bond_.push_back(b);
      lam += FictitiousMassTerm(bc_.c[cls], g, V, st[s].beta, st[s].length);
    }
    start_[i + 1] = (int32_t)partner_.size();
    max_row       = std::max(max_row, start_[i + 1] - start_[i]);
    lambda_[i]    = 0.25 * opt_.sf * lam;
    active_[i]    = dom.phase[i] != PHASE_SHELL && start_[i + 1] > start_[i];
  }
  scratch_.assign(3 * (size_t)((max_row + kMechLanes - 1) / kMechLanes * kMechLanes + kMechLanes), 0.0);
  // Full rows (every stencil entry present) in stencil order read the table contiguously.
  {
    const int32_t ns = (int32_t)st.size(), np = (ns + kMechLanes - 1) / kMechLanes * kMechLanes;
    bool          ordered = true;
    for (PetscInt i = 0; i < n_ && ordered; ++i)
      if (start_[i + 1] - start_[i] == ns)
        for (int32_t q = 0; q < ns; ++q) ordered = ordered && stencil_[start_[i] + q] == q;
    rowtab_.assign(4 * (size_t)np, 0.0);
    for (int32_t q = 0; q < np; ++q)
      for (int a = 0; a < 4; ++a) rowtab_[(size_t)a * np + q] = tab_[4 * (q < ns ? q : 0) + a];
    rowtab_n_ = ordered ? ns : -1;
    // Surface rows in stencil order sum in the padded order of the point groups (MechStencilOctets).
    bool increasing = ordered;
    for (PetscInt i = 0; i < n_ && increasing; ++i)
      for (int32_t b = start_[i] + 1; b < start_[i + 1] && increasing; ++b) increasing = stencil_[b] > stencil_[b - 1];
    oct_.clear();
    if (increasing) MechStencilOctets((int32_t)n_, ns, start_.data(), stencil_.data(), &oct_);
    scratch_.assign(3 * (size_t)((std::max<int32_t>(max_row, np) + kMechLanes - 1) / kMechLanes * kMechLanes + kMechLanes), 0.0);
  }
  if (opt_.kernel == MECH_KERNEL_PAIR_ONCE) RebuildHalf();
  BuildPointGroups();

  u4_.assign(4 * (size_t)n_local_, 0.0);
  f_.assign(3 * (size_t)n_, 0.0);
  f_prev_.assign(3 * (size_t)n_, 0.0);
  v_.assign(3 * (size_t)n_, 0.0);
  body_.assign(3 * (size_t)n_, 0.0);
  u_bc_.assign(3 * (size_t)n_, 0.0);
  u_save_.assign(3 * (size_t)n_, 0.0);
  fixed_.assign(3 * (size_t)n_, 0);
  for (PetscInt i = 0; i < n_; ++i)
    if (!active_[i]) fixed_[3 * i] = fixed_[3 * i + 1] = fixed_[3 * i + 2] = 1;
  if (opt_.kernel == MECH_KERNEL_PAIR_ONCE) f_local_.assign(3 * (size_t)n_local_, 0.0);
  has_bc_ = false;

  PetscCall(VecDestroy(&state_));
  PetscCall(VecDestroy(&damage_));
  PetscCall(VecDestroy(&theta_));
  PetscCall(VecCreateGhostBlockWithArray(comm_, 4, 4 * n_, PETSC_DECIDE, dom.n_ghost, dom.ghosts.data(), u4_.data(), &state_));
  PetscCall(VecCreateMPI(comm_, n_, PETSC_DETERMINE, &damage_));
  PetscCall(VecDuplicate(damage_, &theta_));
  PetscCall(PetscObjectSetName((PetscObject)damage_, "damage"));
  PetscCall(PetscObjectSetName((PetscObject)theta_, "dilatation"));

  // Rigid modes: centroid and inertia-like matrix J = sum (|r|^2 I - r r^T) of the active points.
  double acc[2 * 10] = {0};
  for (PetscInt i = 0; i < n_; ++i) {
    if (!active_[i]) continue;
    for (int a = 0; a < 3; ++a) DDAdd(&acc[2 * a], &acc[2 * a + 1], dom.x[3 * i + a]);
    DDAdd(&acc[6], &acc[7], 1.0);
  }
  PetscCall(DDAllreduce(comm_, acc, 4));
  n_active_ = (PetscInt64)std::llround(acc[6]);
  for (int a = 0; a < 3; ++a) xbar_[a] = n_active_ ? acc[2 * a] / acc[6] : 0.0;
  std::fill(acc, acc + 20, 0.0);
  for (PetscInt i = 0; i < n_; ++i) {
    if (!active_[i]) continue;
    const double r[3] = {dom.x[3 * i] - xbar_[0], dom.x[3 * i + 1] - xbar_[1], dom.x[3 * i + 2] - xbar_[2]};
    const double r2   = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    int          e    = 0;
    for (int a = 0; a < 3; ++a)
      for (int c = a; c < 3; ++c, ++e) DDAdd(&acc[2 * e], &acc[2 * e + 1], (a == c ? r2 : 0.0) - r[a] * r[c]);
  }
  PetscCall(DDAllreduce(comm_, acc, 6));
  const double J[9] = {acc[0], acc[2], acc[4], acc[2], acc[6], acc[8], acc[4], acc[8], acc[10]};
  if (!Invert3(J, jinv_)) std::fill(jinv_, jinv_ + 9, 0.0);

  PetscInt64 loc[2] = {(PetscInt64)partner_.size(), 0}, glob[2];
  for (uint8_t b : broken_) loc[1] += b;
  PetscCallMPI(MPI_Allreduce(loc, glob, 2, MPIU_INT64, MPI_SUM, comm_));
  n_pairs_        = glob[0] / 2;
  n_broken_total_ = glob[1] / 2;
  broken_energy_[0] = broken_energy_[1] = 0;
  iterations_ = 0, reason_ = MECH_CONVERGED_ITERATING, sweeps_ = 0;
  PetscCall(GhostUpdate());
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::KeptSurfaceCorrection(const std::vector<uint8_t> &kept, std::vector<double> *g) const
{
  PetscFunctionBeginUser;
  // Energy method (Madenci & Oterkus) under u = eps x_a e_a, bond energy ~ beta V xi_a^4/|xi|^3,
  // over the kept bonds; reference = the same sum of a bulk point.
  const Domain &d  = *dom_;
  const auto   &st = d.stencil.entries;
  double        bulk[3] = {0, 0, 0};
  for (const auto &e : st)
    for (int a = 0; a < 3; ++a) bulk[a] += e.beta * d.volume * std::pow(e.d[a] * d.dx, 4) / std::pow(e.length, 3);
  Vec gv, lv;
  PetscCall(d.CreateGhostVec(3, &gv));
  PetscScalar *ga;
  PetscCall(VecGetArray(gv, &ga));
  for (PetscInt i = 0; i < n_; ++i) {
    double sm[3] = {0, 0, 0};
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      if (!(d.bond_flags[b] & BOND_MECH) || !kept[i] || !kept[d.bond_partner[b]]) continue;
      const auto &e = st[d.bond_stencil[b]];
      for (int a = 0; a < 3; ++a) sm[a] += e.beta * d.volume * std::pow(e.d[a] * d.dx, 4) / std::pow(e.length, 3);
    }
    for (int a = 0; a < 3; ++a) ga[3 * i + a] = sm[a] > 0 ? bulk[a] / sm[a] : 1.0;
  }
  PetscCall(VecRestoreArray(gv, &ga));
  PetscCall(VecGhostUpdateBegin(gv, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(gv, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostGetLocalForm(gv, &lv));
  const PetscScalar *la;
  PetscCall(VecGetArrayRead(lv, &la));
  g->assign(d.bond_partner.size(), 1.0);
  for (PetscInt i = 0; i < n_; ++i)
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      const int32_t q = d.bond_partner[b];
      const auto   &e = st[d.bond_stencil[b]];
      double        s = 0;
      for (int a = 0; a < 3; ++a) {
        const double n = e.d[a] * d.dx / e.length, gb = 0.5 * (la[3 * i + a] + la[3 * q + a]);
        s += (n / gb) * (n / gb);
      }
      (*g)[b] = (float)(1.0 / std::sqrt(s)); // rounded like Domain::g_mech
    }
  PetscCall(VecRestoreArrayRead(lv, &la));
  PetscCall(VecGhostRestoreLocalForm(gv, &lv));
  PetscCall(VecDestroy(&gv));
  PetscFunctionReturn(0);
}

void Mechanics::RebuildHalf()
{
  hstart_.assign(n_ + 1, 0);
  hpartner_.clear(), hstencil_.clear(), hk_.clear(), hbond_.clear();
  for (PetscInt i = 0; i < n_; ++i) {
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b)
      if (partner_[b] > i) {
        hpartner_.push_back(partner_[b]);
        hstencil_.push_back(stencil_[b]);
        hk_.push_back(k_[b]);
        hbond_.push_back(b);
      }
    hstart_[i + 1] = (int32_t)hpartner_.size();
  }
}

PetscErrorCode Mechanics::GhostUpdate()
{
  PetscFunctionBeginUser;
  PetscCall(VecGhostUpdateBegin(state_, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(state_, INSERT_VALUES, SCATTER_FORWARD));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::SetHygralInput(const double *sp)
{
  PetscFunctionBeginUser;
  // s*_ij = alpha gamma (S_i P_i + S_j P_j)/2 = h_i + h_j, h = alpha gamma S P/2; S P = 0 at aggregates.
  const double scale = 0.5 * mat_->paste.alpha * mat_->paste.Gamma();
  int          bad = 0, bad_all = 0;
  for (PetscInt i = 0; i < n_; ++i) {
    if (!std::isfinite(sp[i])) bad = 1;
    u4_[4 * i + 3] = dom_->phase[i] == PHASE_PASTE ? scale * sp[i] : 0.0;
  }
  PetscCallMPI(MPI_Allreduce(&bad, &bad_all, 1, MPI_INT, MPI_MAX, comm_));
  PetscCheck(!bad_all, comm_, PETSC_ERR_FP, "Mechanics::SetHygralInput: the hygral input S P contains NaN or Inf");
  PetscCall(GhostUpdate());
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::SetFreeStretch(const double *s_star)
{
  PetscFunctionBeginUser;
  int bad = 0, bad_all = 0;
  for (PetscInt i = 0; i < n_; ++i) {
    if (!std::isfinite(s_star[i])) bad = 1;
    u4_[4 * i + 3] = 0.5 * s_star[i];
  }
  PetscCallMPI(MPI_Allreduce(&bad, &bad_all, 1, MPI_INT, MPI_MAX, comm_));
  PetscCheck(!bad_all, comm_, PETSC_ERR_FP, "Mechanics::SetFreeStretch: the free stretch contains NaN or Inf");
  PetscCall(GhostUpdate());
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::SetFreeStretch(double s_star, const std::function<bool(const double *x, int phase)> &select)
{
  PetscFunctionBeginUser;
  std::vector<double> s(n_);
  for (PetscInt i = 0; i < n_; ++i) s[i] = (!select || select(&dom_->x[3 * i], dom_->phase[i])) ? s_star : 0.0;
  PetscCall(SetFreeStretch(s.data()));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::AddDisplacementBC(const MechRegion &region, unsigned components, const double value[3])
{
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < n_; ++i) {
    if (!active_[i] || !region.Contains(&dom_->x[3 * i])) continue;
    for (int a = 0; a < 3; ++a)
      if (components & (1u << a)) {
        fixed_[3 * i + a] = 2;
        u_bc_[3 * i + a]  = value[a];
      }
  }
  has_bc_ = true;
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::AddBodyForce(const MechRegion &region, const double b[3])
{
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < n_; ++i)
    if (active_[i] && region.Contains(&dom_->x[3 * i]))
      for (int a = 0; a < 3; ++a) body_[3 * i + a] += b[a];
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::ClearLoads()
{
  PetscFunctionBeginUser;
  std::fill(body_.begin(), body_.end(), 0.0);
  std::fill(u_bc_.begin(), u_bc_.end(), 0.0);
  for (PetscInt i = 0; i < n_; ++i)
    for (int a = 0; a < 3; ++a) fixed_[3 * i + a] = active_[i] ? 0 : 1;
  has_bc_ = false;
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::CountPoints(const MechRegion &region, PetscInt64 *n) const
{
  PetscFunctionBeginUser;
  PetscInt64 loc = 0;
  for (PetscInt i = 0; i < n_; ++i) loc += active_[i] && region.Contains(&dom_->x[3 * i]);
  PetscCallMPI(MPI_Allreduce(&loc, n, 1, MPIU_INT64, MPI_SUM, comm_));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::SetDisplacement(const double *u3)
{
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < n_; ++i)
    for (int a = 0; a < 3; ++a) u4_[4 * i + a] = (u3 && active_[i]) ? u3[3 * i + a] : 0.0;
  PetscCall(GhostUpdate());
  PetscFunctionReturn(0);
}

void Mechanics::BuildPointGroups()
{
  auto clear = [&] {
    lex_pos_.clear(), soa_.clear(), grp_rows_.clear(), grp_self_.clear(), grp_base_.clear(), rest_rows_.clear(), grp_k_.clear(), grp_cls_.clear(), row_group_.clear();
    soa_n_ = 0, grp_bonds_ = 0;
  };
  clear();
  if (!(kMechHaveAvx512 && opt_.kernel == MECH_KERNEL_BOTH_ENDS && opt_.point_groups && rowtab_n_ > 0)) return;
  const int32_t ns = rowtab_n_;
  if (oct_.empty()) return; // rows not in stencil order: no groups
  // The state copy in lattice order: one stretch of slots per lattice line (j, k) of the local
  // points, from 7 cells before its first local point to 7 after its last (so the 8 partner slots of
  // any lane block overlapping the line stay in it), holes zero; then 8 zero slots.
  constexpr int        kPad = kMechLanes - 1;
  const Lattice       &lat  = dom_->lattice;
  auto                 line_key = [](int j, int k) { return (((int64_t)k + (1 << 20)) << 21) | ((int64_t)j + (1 << 20)); };
  std::vector<int64_t> line(n_local_);
  std::vector<int>     ci(n_local_);
  for (PetscInt l = 0; l < n_local_; ++l) {
    int i, j, k;
    lat.CellOf(&dom_->x[3 * l], &i, &j, &k);
    line[l] = line_key(j, k);
    ci[l]   = i;
  }
  std::vector<int32_t> lex_perm(n_local_); // lattice order of the local points (build only)
  for (PetscInt l = 0; l < n_local_; ++l) lex_perm[l] = (int32_t)l;
  std::sort(lex_perm.begin(), lex_perm.end(), [&](int32_t a, int32_t b) { return line[a] != line[b] ? line[a] < line[b] : ci[a] < ci[b]; });
  struct Line {
    int64_t key;
    int     lo, hi; // padded cell range
    int32_t off;    // slot of cell lo
  };
  std::vector<Line> lines;
  int32_t           nslot = 0;
  for (PetscInt p = 0; p < n_local_;) {
    PetscInt q = p;
    while (q < n_local_ && line[lex_perm[q]] == line[lex_perm[p]]) ++q;
    Line L{line[lex_perm[p]], ci[lex_perm[p]] - kPad, ci[lex_perm[q - 1]] + kPad, nslot};
    nslot += L.hi - L.lo + 1;
    lines.push_back(L);
    p = q;
  }
  const int32_t zero_slot = nslot;
  soa_n_                  = (size_t)nslot + kMechLanes;
  lex_pos_.resize(n_local_);
  auto find_line = [&](int64_t key) -> const Line * {
    auto it = std::lower_bound(lines.begin(), lines.end(), key, [](const Line &L, int64_t k) { return L.key < k; });
    return it != lines.end() && it->key == key ? &*it : nullptr;
  };
  for (PetscInt l = 0; l < n_local_; ++l) {
    const Line *L = find_line(line[l]);
    lex_pos_[l]   = L->off + (ci[l] - L->lo);
  }
  // Groups: along each line, blocks of 8 cells starting at an owned point not yet covered. Lane l
  // is the owned point in cell x0 + l (its row padded to all ns stencil entries, k = 0 where the
  // bond is absent) or a dummy (row -1, k = 0) for a hole, a ghost or a non-local cell.
  row_group_.assign(n_, -1);
  const std::vector<StencilEntry> &st = dom_->stencil.entries;
  std::vector<int32_t>             cursor(kMechLanes);
  bool                             ok = true;
  for (const Line &L : lines) {
    std::vector<int32_t> cell(L.hi - L.lo + 1, -1); // owned local index per cell of the line
    const int            j = (int)((L.key & ((1 << 21) - 1)) - (1 << 20)), k = (int)((L.key >> 21) - (1 << 20));
    auto it = std::lower_bound(lex_perm.begin(), lex_perm.end(), L.key, [&](int32_t a, int64_t key) { return line[a] < key; });
    for (; it != lex_perm.end() && line[*it] == L.key; ++it)
      if (*it < n_ && start_[*it + 1] > start_[*it]) cell[ci[*it] - L.lo] = *it; // owned, with bonds
    for (int x = L.lo; x <= L.hi; ++x) {
      if (cell[x - L.lo] < 0 || row_group_[cell[x - L.lo]] >= 0) continue;
      const int32_t g = (int32_t)grp_self_.size();
      grp_self_.push_back(L.off + (x - L.lo));
      for (int l = 0; l < kMechLanes; ++l) {
        const int32_t r = x + l <= L.hi ? cell[x + l - L.lo] : -1;
        grp_rows_.push_back(r);
        if (r >= 0) row_group_[r] = kMechLanes * g + l;
        cursor[l] = r >= 0 ? start_[r] : 0;
      }
      for (int32_t q = 0; q < ns; ++q) {
        const Line   *P    = find_line(line_key(j + st[q].d[1], k + st[q].d[2]));
        const int     px   = x + st[q].d[0];
        const int32_t base = P && px >= P->lo && px + kPad <= P->hi ? P->off + (px - P->lo) : zero_slot;
        grp_base_.push_back(base);
        for (int l = 0; l < kMechLanes; ++l) {
          const int32_t r = grp_rows_[(size_t)kMechLanes * g + l];
          int32_t       b = -1;
          if (r >= 0 && cursor[l] < start_[r + 1] && stencil_[cursor[l]] == q) b = cursor[l]++;
          if (b >= 0 && lex_pos_[partner_[b]] != base + l) ok = false;
          grp_k_.push_back(b >= 0 ? k_[b] : 0.0f);
          grp_bonds_ += b >= 0;
          grp_cls_.push_back(b >= 0 ? cls_[b] : 0);
        }
      }
    }
  }
  for (PetscInt i = 0; i < n_; ++i)
    if (row_group_[i] < 0) rest_rows_.push_back((int32_t)i);
  if (!ok || grp_self_.empty()) {
    // A partner slot off its lane (not expected on a lattice): keep the row kernel.
    clear();
    return;
  }
  soa_.assign(4 * soa_n_, 0.0);
}

void Mechanics::FillGroupState()
{
  double *ux = soa_.data(), *uy = ux + soa_n_, *uz = uy + soa_n_, *h = uz + soa_n_;
  for (PetscInt l = 0; l < n_local_; ++l) {
    const double *u = &u4_[4 * (size_t)l];
    const int32_t p = lex_pos_[l];
    ux[p] = u[0], uy[p] = u[1], uz[p] = u[2], h[p] = u[3];
  }
}

void Mechanics::ZeroBond(PetscInt i, int32_t b)
{
  k_[b] = 0.0f;
  if (!row_group_.empty() && row_group_[i] >= 0) {
    const int32_t gl = row_group_[i], g = gl / kMechLanes, l = gl % kMechLanes, q = stencil_[b];
    grp_k_[((size_t)g * rowtab_n_ + q) * kMechLanes + l] = 0.0f;
  }
}

void Mechanics::ForceSweep(const MechBreakSink *sink)
{
  double *sx = scratch_.data(), *sy = sx + scratch_.size() / 3, *sz = sy + scratch_.size() / 3;
  if (opt_.kernel == MECH_KERNEL_PAIR_ONCE) {
    std::fill(f_local_.begin(), f_local_.end(), 0.0);
    MechForcePairOnce(0, (int32_t)n_, hstart_.data(), hpartner_.data(), hstencil_.data(), hk_.data(), tab_.data(), u4_.data(), f_local_.data(), sx, sy, sz);
    std::copy(f_local_.begin(), f_local_.begin() + 3 * n_, f_.begin());
  } else {
    const size_t np = rowtab_.size() / 4;
    MechRowTable rt;
    rt.x = rowtab_.data(), rt.y = rt.x + np, rt.z = rt.y + np, rt.inv_len = rt.z + np, rt.n = rowtab_n_;
#ifdef __AVX512F__
    if (opt_.kernel == MECH_KERNEL_BOTH_ENDS && rowtab_n_ > 0) {
      if (soa_n_) {
        FillGroupState();
        MechPointGroups G;
        G.n = (int32_t)grp_self_.size(), G.ns = rowtab_n_, G.rows = grp_rows_.data(), G.self = grp_self_.data(), G.base = grp_base_.data(), G.k = grp_k_.data(), G.cls = grp_cls_.data();
        G.start = start_.data(), G.stencil = stencil_.data(), G.ux = soa_.data(), G.uy = G.ux + soa_n_, G.uz = G.uy + soa_n_, G.h = G.uz + soa_n_;
        if (sink) MechForceGroupsAvx512T<true>(G, rt, f_.data(), sink);
        else MechForceGroupsAvx512T<false>(G, rt, f_.data(), nullptr);
        MechForceBothEndsAvx512(0, (int32_t)rest_rows_.size(), start_.data(), partner_.data(), stencil_.data(), k_.data(), rt, u4_.data(), f_.data(), sink, rest_rows_.data(), oct());
      } else MechForceBothEndsAvx512(0, (int32_t)n_, start_.data(), partner_.data(), stencil_.data(), k_.data(), rt, u4_.data(), f_.data(), sink, nullptr, oct());
      ++sweeps_;
      return;
    }
#endif
    MechForceBothEndsRows(0, (int32_t)n_, start_.data(), partner_.data(), stencil_.data(), k_.data(), tab_.data(), rt, u4_.data(), f_.data(), sx, sy, sz, sink);
  }
  ++sweeps_;
}

bool Mechanics::SweepUsesAvx512() const { return kMechHaveAvx512 && opt_.kernel == MECH_KERNEL_BOTH_ENDS && rowtab_n_ > 0; }

PetscErrorCode Mechanics::AdrAllreduce(double *red) const
{
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, red, 1, g_adr_type, g_adr_op, comm_));
  for (int i = 0; i < kAdrPairs; ++i) red[2 * i] += red[2 * i + 1], red[2 * i + 1] = 0;
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::EvaluateForce() { return EvaluateForceSink(nullptr); }

PetscErrorCode Mechanics::EvaluateForceSink(const MechBreakSink *sink)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.mech_force, 0, 0, 0, 0));
  ForceSweep(sink);
  for (size_t k = 0; k < f_.size(); ++k) f_[k] += body_[k];
  PetscCall(PetscLogFlops(kFlopsPerBond * (opt_.kernel == MECH_KERNEL_PAIR_ONCE ? hpartner_.size() : partner_.size())));
  PetscCall(PetscLogEventEnd(g_log.mech_force, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

bool Mechanics::FusedBreaking() const
{
  return opt_.break_mode == MECH_BREAK_DURING && opt_.break_fused && opt_.break_fraction >= 1 && opt_.break_max == 0 && opt_.kernel != MECH_KERNEL_PAIR_ONCE;
}

PetscErrorCode Mechanics::EvaluateForceBreaking(PetscInt64 *n_dir)
{
  PetscFunctionBeginUser;
  PetscCheck(opt_.kernel != MECH_KERNEL_PAIR_ONCE, PETSC_COMM_SELF, PETSC_ERR_SUP, "Fused breaking needs a both_ends kernel");
  MechBreakSink sink;
  sink.cls = cls_.data();
  for (int c = 0; c < 3; ++c) sink.s0[c] = bc_.s0[c];
  for (int c = 3; c < 8; ++c) sink.s0[c] = INFINITY;
  newly_broken_.clear();
  sink.out = &newly_broken_;
  PetscCall(EvaluateForceSink(&sink));
  for (const int32_t b : newly_broken_) MarkBroken(b);
  *n_dir = (PetscInt64)newly_broken_.size();
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::EvaluateForceAndBreak(PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscInt64 n_dir = 0;
  PetscCall(EvaluateForceBreaking(&n_dir));
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &n_dir, 1, MPIU_INT64, MPI_SUM, comm_));
  PetscCheck(n_dir % 2 == 0, comm_, PETSC_ERR_PLIB, "Fused breaking broke %" PetscInt64_FMT " directed bonds: the two ends of a bond disagreed", n_dir);
  *n_broken = n_dir / 2;
  n_broken_total_ += n_dir / 2;
  PetscFunctionReturn(0);
}

double Mechanics::LocalMaxNorm(const double *f, bool *bad) const
{
  double m = 0;
  bool   b = false;
  for (size_t k = 0; k < f_.size(); ++k) {
    if (fixed_[k]) continue;
    const double a = std::fabs(f[k]);
    if (!(a < INFINITY)) b = true;
    else if (a > m) m = a;
  }
  *bad = b;
  return m;
}

PetscErrorCode Mechanics::ProjectRigid(double *v) const
{
  PetscFunctionBeginUser;
  // Translation t = mean(v), rotation omega = J^-1 sum r x v (linearised), v -= t + omega x r.
  double acc[12] = {0};
  for (PetscInt i = 0; i < n_; ++i) {
    if (!active_[i]) continue;
    const double *w = &v[3 * i];
    const double  r[3] = {dom_->x[3 * i] - xbar_[0], dom_->x[3 * i + 1] - xbar_[1], dom_->x[3 * i + 2] - xbar_[2]};
    const double  m[3] = {r[1] * w[2] - r[2] * w[1], r[2] * w[0] - r[0] * w[2], r[0] * w[1] - r[1] * w[0]};
    for (int a = 0; a < 3; ++a) {
      DDAdd(&acc[2 * a], &acc[2 * a + 1], w[a]);
      DDAdd(&acc[6 + 2 * a], &acc[7 + 2 * a], m[a]);
    }
  }
  PetscCall(DDAllreduce(comm_, acc, 6));
  if (!n_active_) PetscFunctionReturn(0);
  const double t[3] = {acc[0] / n_active_, acc[2] / n_active_, acc[4] / n_active_};
  const double M[3] = {acc[6], acc[8], acc[10]};
  double       om[3];
  for (int a = 0; a < 3; ++a) om[a] = jinv_[3 * a] * M[0] + jinv_[3 * a + 1] * M[1] + jinv_[3 * a + 2] * M[2];
  for (PetscInt i = 0; i < n_; ++i) {
    if (!active_[i]) continue;
    const double r[3] = {dom_->x[3 * i] - xbar_[0], dom_->x[3 * i + 1] - xbar_[1], dom_->x[3 * i + 2] - xbar_[2]};
    v[3 * i] -= t[0] + om[1] * r[2] - om[2] * r[1];
    v[3 * i + 1] -= t[1] + om[2] * r[0] - om[0] * r[2];
    v[3 * i + 2] -= t[2] + om[0] * r[1] - om[1] * r[0];
  }
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::ReferenceLoadNorm(double *norm)
{
  PetscFunctionBeginUser;
  // The load at u_ref: prescribed values on constrained dofs, zero elsewhere.
  for (PetscInt i = 0; i < n_; ++i)
    for (int a = 0; a < 3; ++a) u4_[4 * i + a] = fixed_[3 * i + a] ? u_bc_[3 * i + a] : 0.0;
  PetscCall(GhostUpdate());
  PetscCall(EvaluateForce());
  bool   bad;
  double m = LocalMaxNorm(f_.data(), &bad);
  if (bad) m = INFINITY;
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &m, 1, MPI_DOUBLE, MPI_MAX, comm_));
  for (PetscInt i = 0; i < n_; ++i)
    for (int a = 0; a < 3; ++a) u4_[4 * i + a] = u_save_[3 * i + a];
  PetscCall(GhostUpdate());
  *norm = m;
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::Relax() { return RelaxBreaking(false, nullptr); }

PetscErrorCode Mechanics::RelaxBreaking(bool breaking, PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscInt64 broken_here = 0;
  PetscCheck(dom_, PETSC_COMM_SELF, PETSC_ERR_ORDER, "Mechanics::Setup() must come before Relax()");
  PetscCall(PetscLogEventBegin(g_log.mech_relax, 0, 0, 0, 0));
  const bool rigid = opt_.remove_rigid && !has_bc_;
  const size_t nd = 3 * (size_t)n_;
  for (size_t k = 0; k < nd; ++k) {
    const size_t i = k / 3, a = k % 3;
    if (fixed_[k]) u4_[4 * i + a] = u_bc_[k];
    u_save_[k] = u4_[4 * i + a];
  }
  fmask_.resize(3 * ((size_t)n_ / kAdrLanes + 1)), amask_.resize((size_t)n_ / kAdrLanes + 1);
  AdrLaneMasks((int32_t)n_, fixed_.data(), active_.data(), fmask_.data(), amask_.data());
  if (rigid) {
    PetscCall(ProjectRigid(u_save_.data()));
    for (size_t k = 0; k < nd; ++k) u4_[4 * (k / 3) + k % 3] = u_save_[k];
  }
  PetscCall(ReferenceLoadNorm(&load_norm_));
  PetscCheck(std::isfinite(load_norm_), comm_, PETSC_ERR_FP, "Mechanics::Relax: the load at u = 0 is not finite (NaN or Inf in the free stretch or body force)");
  iterations_ = 0;
  reason_     = MECH_CONVERGED_ITERATING;
  if (load_norm_ == 0) {
    // No load: the equilibrium is u_ref.
    for (PetscInt i = 0; i < n_; ++i)
      for (int a = 0; a < 3; ++a) u4_[4 * i + a] = fixed_[3 * i + a] ? u_bc_[3 * i + a] : 0.0;
    PetscCall(GhostUpdate());
    PetscCall(EvaluateForce());
    residual_ = 0;
    reason_   = MECH_CONVERGED_ZERO_LOAD;
  } else {
    PetscCall(EvaluateForce());
    const double  tol = opt_.rtol * load_norm_, btol = opt_.break_rtol * load_norm_;
    const double *X   = dom_->x.data();
    double        c   = 0;
    bool          just_broke = false; // f_prev_ is from the old bond set: keep c for one iteration
    bool          first      = true;  // no velocity step taken yet
    int           below      = 0;     // successive iterates with r <= tol
    // Fused breaking: a check iteration's force sweep itself breaks the over-stretched bonds, so
    // f_ is already the force of the new bond set; checked = f_ came from such a sweep, n_dir its
    // local count of directed bonds broken (summed in the iteration's packed reduction).
    const bool    fused   = breaking && FusedBreaking();
    bool          checked = false;
    PetscInt64    n_dir   = 0;
    for (PetscInt it = 0;; ++it) {
      // One fused pass over the owned dofs: residual max norm and u K u, u u (double-double, from
      // the second iteration on); then a single packed MPI reduction.
      double red[kAdrLen] = {0};
      double r            = 0;
      bool   bad          = false;
      {
        AdrLaneSums<2> S;
        AdrResidualSums((int32_t)n_, f_.data(), f_prev_.data(), v_.data(), u4_.data(), lambda_.data(), fixed_.data(), fmask_.data(), !first, &r, &bad, &S);
        S.Total(0, &red[0], &red[1]);
        S.Total(1, &red[2], &red[3]);
      }
      red[4]             = checked ? (double)n_dir : 0.0;
      red[6]             = (interrupt_ && interrupt_()) ? 1.0 : 0.0;
      red[2 * kAdrPairs] = bad ? INFINITY : r;
      PetscCall(AdrAllreduce(red));
      r           = red[2 * kAdrPairs];
      residual_   = r;
      iterations_ = it;
      const PetscInt64 fused_broken = (PetscInt64)red[4] / 2; // pairs broken by this f_'s sweep
      if (fused_broken) {
        broken_here += fused_broken;
        n_broken_total_ += fused_broken;
        just_broke = true;
      }
      if (!std::isfinite(r) || !std::isfinite(red[0])) {
        for (size_t k = 0; k < nd; ++k) u4_[4 * (k / 3) + k % 3] = u_save_[k];
        PetscCall(GhostUpdate());
        reason_ = MECH_DIVERGED_NANORINF;
        SETERRQ(comm_, PETSC_ERR_FP, "Mechanics ADR diverged: non-finite force at iteration %" PetscInt_FMT " (load norm %g N/mm^3, -mech_sf %g); u restored to its value at entry", it, load_norm_, opt_.sf);
      }
      if (red[6] > 0) {
        reason_ = MECH_INTERRUPTED;
        break;
      }
      if (!first && !just_broke) c = AdrDamping(red[0], red[2]);
      just_broke = false;
      if (opt_.monitor && (it % opt_.monitor_every == 0)) PetscCall(PetscPrintf(comm_, "  %" PetscInt_FMT " ADR residual norm %14.12e, damping %g\n", it, r, c));
      if (fused && r <= tol && !(checked && !fused_broken)) {
        // At rtol, but f_ is not from a check sweep that broke none: check at this u.
        PetscCall(EvaluateForceBreaking(&n_dir));
        checked = true;
        continue;
      }
      if (!fused && breaking && (r <= tol || (r <= btol && it % opt_.break_interval == 0))) {
        // Break on the current iterate (u and its ghosts are current), then re-evaluate F at the
        // same u with the new bond set and test again: converged only when a check breaks none.
        PetscInt64 nb = 0;
        PetscCall(Break(&nb));
        if (nb) {
          broken_here += nb;
          PetscCall(EvaluateForce()); // f_ with the new bonds; f_prev_ keeps the last step's
          just_broke = true;
          continue;
        }
      }
      // Converged when two successive iterates are within rtol: one iterate below it can be the
      // low point of a residual that still oscillates (the displacement error then up to ~10 rtol).
      below = r <= tol ? below + 1 : 0;
      if (below >= 2 || (r <= tol && first)) {
        reason_ = MECH_CONVERGED_RTOL;
        break;
      }
      if (it >= opt_.max_it) {
        reason_ = MECH_DIVERGED_MAX_IT;
        break;
      }
      // Velocity update (Kilic & Madenci 2010, Dt = 1); v^{1/2} = F^0/(2 lambda) at every start.
      // Free specimen: the rigid moments of the new v are summed in the same pass, and removing
      // them is fused with u += v (the same arithmetic as ProjectRigid, so the same bits).
      const double a = first ? 0.0 : (2 - c) / (2 + c), b = first ? 0.0 : 2 / (2 + c);
      double       acc[12] = {0};
      {
        AdrLaneSums<6> S; // 0-2 sum v, 3-5 sum r x v
        AdrVelocityStep((int32_t)n_, first, a, b, f_.data(), lambda_.data(), fixed_.data(), active_.data(), fmask_.data(), amask_.data(), X, xbar_, rigid, v_.data(), u4_.data(), &S);
        for (int q = 0; q < 6; ++q) S.Total(q, &acc[2 * q], &acc[2 * q + 1]);
      }
      if (rigid) {
        PetscCall(DDAllreduce(comm_, acc, 6));
        double t[3] = {0, 0, 0}, om[3] = {0, 0, 0};
        if (n_active_) {
          const double M[3] = {acc[6], acc[8], acc[10]};
          for (int q = 0; q < 3; ++q) {
            t[q]  = acc[2 * q] / n_active_;
            om[q] = jinv_[3 * q] * M[0] + jinv_[3 * q + 1] * M[1] + jinv_[3 * q + 2] * M[2];
          }
        }
        AdrRigidMove((int32_t)n_, t, om, active_.data(), X, xbar_, v_.data(), u4_.data());
      }
      first = false;
      PetscCall(GhostUpdate());
      std::swap(f_, f_prev_);
      checked = fused && r <= btol && (it + 1) % opt_.break_interval == 0;
      if (checked) PetscCall(EvaluateForceBreaking(&n_dir));
      else PetscCall(EvaluateForce());
    }
  }
  PetscCall(PetscLogEventEnd(g_log.mech_relax, 0, 0, 0, 0));
  if (n_broken) *n_broken = broken_here;
  if (opt_.converged_reason)
    PetscCall(PetscPrintf(comm_, "Mechanics ADR %s due to %s iterations %" PetscInt_FMT " (residual %g, load %g N/mm^3)\n", reason_ > 0 ? "converged" : reason_ == MECH_INTERRUPTED ? "stopped" : "diverged", MechConvergedReasonName(reason_),
                          iterations_, residual_, load_norm_));
  PetscCheck(reason_ != MECH_DIVERGED_MAX_IT || !opt_.error_if_not_converged, comm_, PETSC_ERR_NOT_CONVERGED,
             "Mechanics ADR did not converge in -mech_max_it %" PetscInt_FMT " iterations: residual %g > -mech_rtol %g x load %g N/mm^3", opt_.max_it, residual_, opt_.rtol, load_norm_);
  PetscFunctionReturn(0);
}

void Mechanics::MarkBroken(int32_t b)
{
  const auto  &e  = dom_->stencil.entries[stencil_[b]];
  const double V  = dom_->volume;
  broken_[b]      = 1;
  ZeroBond(std::upper_bound(start_.begin(), start_.end(), b) - start_.begin() - 1, b);
  const double wg = CriticalBondEnergy(bc_.c[cls_[b]], g_[b], bc_.s0[cls_[b]], e.length) * V * V * e.beta;
  broken_energy_[0] += wg;
  broken_energy_[1] += wg / g_[b];
}

PetscErrorCode Mechanics::Break(PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.mech_break, 0, 0, 0, 0));
  // Candidates: intact bonds with (s - s*)/s0 >= 1, ratio stored as its (monotone) bit pattern.
  std::vector<std::pair<int32_t, int64_t>> cand;
  for (PetscInt i = 0; i < n_; ++i)
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b) {
      if (broken_[b]) continue;
      double       r;
      const double ms    = BondMechanicalStretch(&tab_[4 * stencil_[b]], &u4_[4 * i], &u4_[4 * (size_t)partner_[b]], &r);
      const double ratio = ms / bc_.s0[cls_[b]];
      if (ratio >= 1.0) {
        int64_t bits;
        std::memcpy(&bits, &ratio, sizeof bits);
        cand.push_back({b, bits});
      }
    }
  PetscInt64 nloc = (PetscInt64)cand.size(), ndir = 0;
  PetscCallMPI(MPI_Allreduce(&nloc, &ndir, 1, MPIU_INT64, MPI_SUM, comm_));
  const PetscInt64 ncand = ndir / 2;
  PetscInt64       target = ncand;
  if (opt_.break_fraction < 1) target = std::max<PetscInt64>(1, (PetscInt64)std::ceil(opt_.break_fraction * (double)ncand));
  if (opt_.break_max > 0) target = std::min<PetscInt64>(target, opt_.break_max);
  const double one       = 1.0;
  int64_t      threshold = 0;
  std::memcpy(&threshold, &one, sizeof threshold);
  if (target < ncand) {
    // Largest threshold with at least `target` pairs at or above it: bisection on the bit pattern
    // (exact, about 60 global counts). Both copies of a pair carry identical bits.
    int64_t lo = threshold, hi = 0;
    for (auto &c : cand) hi = std::max(hi, c.second);
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &hi, 1, MPI_INT64_T, MPI_MAX, comm_));
    auto count = [&](int64_t t, PetscInt64 *n) -> PetscErrorCode {
      PetscInt64 l = 0;
      PetscFunctionBeginUser;
      for (auto &c : cand) l += c.second >= t;
      PetscCallMPI(MPI_Allreduce(&l, n, 1, MPIU_INT64, MPI_SUM, comm_));
      *n /= 2;
      PetscFunctionReturn(0);
    };
    PetscInt64 nhi;
    PetscCall(count(hi, &nhi));
    if (nhi >= target) lo = hi;
    while (hi - lo > 1) {
      const int64_t mid = lo + (hi - lo) / 2;
      PetscInt64    nm;
      PetscCall(count(mid, &nm));
      if (nm >= target) lo = mid;
      else hi = mid;
    }
    threshold = lo;
  }
  PetscInt64 nb = 0;
  for (auto &c : cand) {
    if (c.second < threshold) continue;
    MarkBroken(c.first);
    ++nb;
  }
  if (opt_.kernel == MECH_KERNEL_PAIR_ONCE)
    for (size_t h = 0; h < hk_.size(); ++h) hk_[h] = k_[hbond_[h]];
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &nb, 1, MPIU_INT64, MPI_SUM, comm_));
  *n_broken = nb / 2;
  n_broken_total_ += nb / 2;
  PetscCall(PetscLogEventEnd(g_log.mech_break, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::RelaxAndBreak(PetscInt *passes, PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscInt64 total = 0, nb = 0;
  PetscInt   p     = 0;
  if (opt_.break_mode == MECH_BREAK_DURING) {
    PetscCall(RelaxBreaking(true, &total));
    if (passes) *passes = 1;
    if (n_broken) *n_broken = total;
    PetscFunctionReturn(0);
  }
  for (p = 1; p <= opt_.max_passes; ++p) {
    PetscCall(Relax());
    if (reason_ == MECH_INTERRUPTED) {
      nb = 0;
      break;
    }
    PetscCall(Break(&nb));
    total += nb;
    if (!nb) break;
  }
  if (nb) {
    PetscCall(Relax());
    PetscCall(PetscPrintf(comm_, "WARNING: Mechanics::RelaxAndBreak hit -mech_max_passes %" PetscInt_FMT " with %" PetscInt64_FMT " bond pairs broken in the last pass; the state is relaxed but not crack-stable\n",
                          opt_.max_passes, (PetscInt64)nb));
    p = opt_.max_passes;
  }
  if (passes) *passes = p;
  if (n_broken) *n_broken = total;
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::BreakBondsIf(const std::function<bool(const double *xi, const double *xj)> &cut, PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscInt64 nb = 0;
  for (PetscInt i = 0; i < n_; ++i)
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b) {
      const double *xi = &dom_->x[3 * i], *xj = &dom_->x[3 * (size_t)partner_[b]];
      if (broken_[b] || !(cut(xi, xj) || cut(xj, xi))) continue;
      broken_[b] = 1;
      ZeroBond(i, b);
      ++nb;
    }
  if (opt_.kernel == MECH_KERNEL_PAIR_ONCE)
    for (size_t h = 0; h < hk_.size(); ++h) hk_[h] = k_[hbond_[h]];
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &nb, 1, MPIU_INT64, MPI_SUM, comm_));
  if (n_broken) *n_broken = nb / 2;
  n_broken_total_ += nb / 2;
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::MaxBondForce(double *fmax) const
{
  PetscFunctionBeginUser;
  double m = 0;
  for (PetscInt i = 0; i < n_; ++i)
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b) {
      double       r;
      const double ms = BondMechanicalStretch(&tab_[4 * stencil_[b]], &u4_[4 * i], &u4_[4 * (size_t)partner_[b]], &r);
      const double f  = std::fabs((double)k_[b] * ms);
      if (!(f <= m)) m = std::isfinite(f) ? f : INFINITY;
    }
  PetscCallMPI(MPI_Allreduce(&m, fmax, 1, MPI_DOUBLE, MPI_MAX, comm_));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::ComputeDamage()
{
  PetscFunctionBeginUser;
  PetscScalar *d;
  PetscCall(VecGetArray(damage_, &d));
  for (PetscInt i = 0; i < n_; ++i) {
    double intact = 0, total = 0;
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b) {
      const double beta = dom_->stencil.entries[stencil_[b]].beta;
      total += beta;
      if (!broken_[b]) intact += beta;
    }
    d[i] = pdshrink::Damage(intact, total);
  }
  PetscCall(VecRestoreArray(damage_, &d));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::ComputeDilatation()
{
  PetscFunctionBeginUser;
  PetscScalar *t;
  const double V = dom_->volume;
  PetscCall(VecGetArray(theta_, &t));
  for (PetscInt i = 0; i < n_; ++i) {
    double num = 0, wsum = 0;
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b) {
      const auto &e = dom_->stencil.entries[stencil_[b]];
      double      r, nb, wb;
      BondMechanicalStretch(&tab_[4 * stencil_[b]], &u4_[4 * i], &u4_[4 * (size_t)partner_[b]], &r);
      DilatationTerms(r, e.length, V, e.beta, !broken_[b], &nb, &wb);
      num += nb;
      wsum += wb;
    }
    t[i] = wsum > 0 ? 3 * num / wsum : 0.0;
  }
  PetscCall(VecRestoreArray(theta_, &t));
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::StrainEnergy(double *W) const
{
  PetscFunctionBeginUser;
  double       acc[2] = {0, 0};
  const double V      = dom_->volume;
  for (PetscInt i = 0; i < n_; ++i)
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b) {
      const auto  &e = dom_->stencil.entries[stencil_[b]];
      double       r;
      const double ms = BondMechanicalStretch(&tab_[4 * stencil_[b]], &u4_[4 * i], &u4_[4 * (size_t)partner_[b]], &r);
      DDAdd(&acc[0], &acc[1], 0.5 * BondEnergy(bc_.c[cls_[b]], g_[b], ms, e.length, !broken_[b]) * V * V * e.beta);
    }
  PetscCall(DDAllreduce(comm_, acc, 1));
  *W = acc[0];
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::BrokenBondEnergy(double *with_g, double *without_g) const
{
  PetscFunctionBeginUser;
  double acc[4] = {broken_energy_[0], 0, broken_energy_[1], 0};
  PetscCall(DDAllreduce(comm_, acc, 2));
  if (with_g) *with_g = 0.5 * acc[0];
  if (without_g) *without_g = 0.5 * acc[2];
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::PlaneForce(int axis, double position, double force[3]) const
{
  PetscFunctionBeginUser;
  double       acc[6] = {0};
  const double V      = dom_->volume;
  for (PetscInt i = 0; i < n_; ++i) {
    if (!(dom_->x[3 * i + axis] < position)) continue;
    for (int32_t b = start_[i]; b < start_[i + 1]; ++b) {
      const int32_t j = partner_[b];
      if (!(dom_->x[3 * (size_t)j + axis] > position)) continue;
      double       y[3];
      const double t = BondForceFactor(&tab_[4 * stencil_[b]], &u4_[4 * i], &u4_[4 * (size_t)j], (double)k_[b], y);
      for (int a = 0; a < 3; ++a) DDAdd(&acc[2 * a], &acc[2 * a + 1], t * y[a] * V);
    }
  }
  PetscCall(DDAllreduce(comm_, acc, 3));
  for (int a = 0; a < 3; ++a) force[a] = acc[2 * a];
  PetscFunctionReturn(0);
}

PetscErrorCode Mechanics::GetDisplacement(Vec u) const
{
  PetscFunctionBeginUser;
  PetscScalar *a;
  PetscCall(VecGetArray(u, &a));
  for (PetscInt i = 0; i < n_; ++i)
    for (int c = 0; c < 3; ++c) a[3 * i + c] = u4_[4 * i + c];
  PetscCall(VecRestoreArray(u, &a));
  PetscCall(VecGhostUpdateBegin(u, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecGhostUpdateEnd(u, INSERT_VALUES, SCATTER_FORWARD));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
