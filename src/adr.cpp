#include "pdshrink/adr.h"

#include <algorithm>
#include <cmath>

#include "pdshrink/breaking.h"
#include "pdshrink/kernels_adr.h"
#include "pdshrink/log.h"

#include <Eigen/Dense>

namespace pdshrink {

namespace {
// One ADR iteration's global reductions packed in one message: kAdrPairs double-double sums
// (u K u, u u, directed bonds broken by the fused sweep, interrupt requests: exact integers; for a
// free specimen the last velocity step's sums of v and r x v, pairs 4-9) and one max (the residual
// norm).
constexpr int kAdrPairs = 10, kAdrRigid = 4, kAdrLen = 2 * kAdrPairs + 1;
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

bool Invert3(const double a[9], double inv[9])
{
  const double c0 = a[4] * a[8] - a[5] * a[7], c1 = a[5] * a[6] - a[3] * a[8], c2 = a[3] * a[7] - a[4] * a[6];
  const double det   = a[0] * c0 + a[1] * c1 + a[2] * c2;
  const double scale = std::fabs(a[0]) + std::fabs(a[4]) + std::fabs(a[8]);
  if (!(std::fabs(det) > 1e-12 * scale * scale * scale)) return false;
  const double id = 1.0 / det;
  inv[0] = c0 * id, inv[1] = (a[2] * a[7] - a[1] * a[8]) * id, inv[2] = (a[1] * a[5] - a[2] * a[4]) * id;
  inv[3] = c1 * id, inv[4] = (a[0] * a[8] - a[2] * a[6]) * id, inv[5] = (a[2] * a[3] - a[0] * a[5]) * id;
  inv[6] = c2 * id, inv[7] = (a[1] * a[6] - a[0] * a[7]) * id, inv[8] = (a[0] * a[4] - a[1] * a[3]) * id;
  return true;
}

/// Largest free force component of point i (dofs with fixed == 0).
double FreePointForce(const std::vector<double> &f, const std::vector<uint8_t> &fixed, PetscInt i)
{
  double m = 0;
  for (int a = 0; a < 3; ++a)
    if (!fixed[3 * i + a]) m = std::max(m, std::fabs(f[3 * i + a]));
  return m;
}

} // namespace

PetscErrorCode AdrSolver::Setup(const BondOperator &op, const MechOptions &opt)
{
  PetscFunctionBeginUser;
  if (g_adr_op == MPI_OP_NULL) {
    PetscCallMPI(MPI_Type_contiguous(kAdrLen, MPI_DOUBLE, &g_adr_type));
    PetscCallMPI(MPI_Type_commit(&g_adr_type));
    PetscCallMPI(MPI_Op_create(AdrReduce, 1, &g_adr_op));
  }
  opt_                  = opt;
  rtol_                 = opt.rtol;
  const Domain  &dom    = op.Dom();
  const PetscInt n      = op.NumOwned();
  const auto    &st     = dom.stencil.entries;
  const auto    &bc     = op.Constants();
  const auto    &active = op.Active();
  // Fictitious mass: every mechanical bond, broken or not (psi not applied).
  // With stiffness damping beta the step is stable for rho(Lambda^-1 K) < 4/(1 + 2 beta) (c = 0).
  // x^T K x = sum_bonds s (e.(x_i - x_j))^2 <= 2 sum_i x_i^T D_i x_i, D_i = sum_j s_ij e e^T, so
  // lambda_i >= (1 + 2 beta) SF/2 lambda_max(D_i) bounds rho by 4/((1 + 2 beta) SF). The spec's
  // lambda meets it in the bulk for beta <= 0.25 (lambda_max(D) = sum s/3 on the full stencil).
  // -mech_adr_mass bound takes that bound at every point, also where it is below the spec's (the
  // bulk: 2/3 of it at beta 0), so the slow modes, whose frequency goes as 1/sqrt(lambda), are faster.
  const double beta  = opt_.adr_stiffness_damping;
  const bool   bound = opt_.adr_mass == MECH_ADR_MASS_BOUND;
  lambda_.assign(n, 0.0);
  PetscInt64 raised = 0;
  for (PetscInt i = 0; i < n; ++i) {
    double lam = 0;
    op.ForEachBond(i, [&](int32_t b, int32_t db) {
      const auto &e = st[op.StencilIndex()[b]];
      lam += FictitiousMassTerm(bc.c[op.ClassOf(i, b)], (double)op.SurfaceFactor(i, b, db), dom.volume, e.beta, e.length);
    });
    lambda_[i] = 0.25 * opt_.sf * lam;
    if (beta > 0 || bound) {
      const double need = BoundMass(op, i, false);
      if (need > lambda_[i]) ++raised;
      if (need > lambda_[i] || bound) lambda_[i] = need;
    }
  }
  remassed_.clear();
  PetscCallMPI(MPI_Allreduce(&raised, &n_raised_, 1, MPI_INT64_T, MPI_SUM, op.Comm()));
  f_prev_.assign(3 * (size_t)n, 0.0);
  v_.assign(3 * (size_t)n, 0.0);
  u_save_.assign(3 * (size_t)n, 0.0);
  drive_.assign(beta > 0 ? 3 * (size_t)n : 0, 0.0); // only with stiffness damping

  // Rigid modes: centroid and inertia-like matrix J = sum (|r|^2 I - r r^T) of the active points.
  double acc[2 * 10] = {0};
  for (PetscInt i = 0; i < n; ++i) {
    if (!active[i]) continue;
    for (int a = 0; a < 3; ++a) DDAdd(&acc[2 * a], &acc[2 * a + 1], dom.x[3 * i + a]);
    DDAdd(&acc[6], &acc[7], 1.0);
  }
  PetscCall(DDAllreduce(op.Comm(), acc, 4));
  n_active_ = (PetscInt64)std::llround(acc[6]);
  for (int a = 0; a < 3; ++a) xbar_[a] = n_active_ ? acc[2 * a] / acc[6] : 0.0;
  std::fill(acc, acc + 20, 0.0);
  for (PetscInt i = 0; i < n; ++i) {
    if (!active[i]) continue;
    const double r[3] = {dom.x[3 * i] - xbar_[0], dom.x[3 * i + 1] - xbar_[1], dom.x[3 * i + 2] - xbar_[2]};
    const double r2   = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    int          e    = 0;
    for (int a = 0; a < 3; ++a)
      for (int c = a; c < 3; ++c, ++e) DDAdd(&acc[2 * e], &acc[2 * e + 1], (a == c ? r2 : 0.0) - r[a] * r[c]);
  }
  PetscCall(DDAllreduce(op.Comm(), acc, 6));
  const double J[9] = {acc[0], acc[2], acc[4], acc[2], acc[6], acc[8], acc[4], acc[8], acc[10]};
  if (!Invert3(J, jinv_)) std::fill(jinv_, jinv_ + 9, 0.0);
  stats_ = EquilibriumStats();
  PetscFunctionReturn(0);
}

PetscErrorCode AdrSolver::Allreduce(MPI_Comm comm, double *red) const
{
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, red, 1, g_adr_type, g_adr_op, comm));
  for (int i = 0; i < kAdrPairs; ++i) red[2 * i] += red[2 * i + 1], red[2 * i + 1] = 0;
  PetscFunctionReturn(0);
}

void AdrSolver::RigidOfSums(const double *acc, double t[3], double om[3]) const
{
  const double M[3] = {acc[6], acc[8], acc[10]};
  for (int q = 0; q < 3; ++q) t[q] = acc[2 * q] / n_active_, om[q] = jinv_[3 * q] * M[0] + jinv_[3 * q + 1] * M[1] + jinv_[3 * q + 2] * M[2];
}

PetscErrorCode AdrSolver::ProjectRigid(const BondOperator &op, double *v) const
{
  PetscFunctionBeginUser;
  // Translation t = mean(v), rotation omega = J^-1 sum r x v (linearised), v -= t + omega x r.
  const double *X       = op.Dom().x.data();
  const auto   &active  = op.Active();
  double        acc[12] = {0};
  for (PetscInt i = 0; i < op.NumOwned(); ++i) {
    if (!active[i]) continue;
    const double *w    = &v[3 * i];
    const double  r[3] = {X[3 * i] - xbar_[0], X[3 * i + 1] - xbar_[1], X[3 * i + 2] - xbar_[2]};
    const double  m[3] = {r[1] * w[2] - r[2] * w[1], r[2] * w[0] - r[0] * w[2], r[0] * w[1] - r[1] * w[0]};
    for (int a = 0; a < 3; ++a) {
      DDAdd(&acc[2 * a], &acc[2 * a + 1], w[a]);
      DDAdd(&acc[6 + 2 * a], &acc[7 + 2 * a], m[a]);
    }
  }
  PetscCall(DDAllreduce(op.Comm(), acc, 6));
  if (!n_active_) PetscFunctionReturn(0);
  double t[3], om[3];
  RigidOfSums(acc, t, om);
  for (PetscInt i = 0; i < op.NumOwned(); ++i) {
    if (!active[i]) continue;
    const double r[3] = {X[3 * i] - xbar_[0], X[3 * i + 1] - xbar_[1], X[3 * i + 2] - xbar_[2]};
    v[3 * i] -= t[0] + om[1] * r[2] - om[2] * r[1];
    v[3 * i + 1] -= t[1] + om[2] * r[0] - om[0] * r[2];
    v[3 * i + 2] -= t[2] + om[0] * r[1] - om[1] * r[0];
  }
  PetscFunctionReturn(0);
}

PetscErrorCode AdrSolver::Equilibrate(BondOperator &op, const MechLoad &load, BondBreaking *breaking, PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscInt64 broken_here = 0;
  PetscCheck(lambda_.size() == (size_t)op.NumOwned(), PETSC_COMM_SELF, PETSC_ERR_ORDER, "AdrSolver::Setup() must come before Equilibrate()");
  PetscCall(PetscLogEventBegin(g_log.mech_relax, 0, 0, 0, 0));
  const MPI_Comm comm  = op.Comm();
  const PetscInt n     = op.NumOwned();
  const bool     rigid = opt_.remove_rigid && !load.has_bc;
  double        *u4    = op.State();
  const size_t   nd    = 3 * (size_t)n;
  for (size_t k = 0; k < nd; ++k) {
    const size_t i = k / 3, a = k % 3;
    if (load.fixed[k]) u4[4 * i + a] = load.Prescribed(k);
    u_save_[k] = u4[4 * i + a];
  }
  fmask_.resize(3 * ((size_t)n / kAdrLanes + 1)), amask_.resize((size_t)n / kAdrLanes + 1);
  AdrLaneMasks((int32_t)n, load.fixed.data(), op.Active().data(), fmask_.data(), amask_.data());
  bool zero = false;
  PetscCall(load.IsZero(op, &zero));
  stats_.load = 0;
  if (!zero) {
    if (rigid) {
      PetscCall(ProjectRigid(op, u_save_.data()));
      for (size_t k = 0; k < nd; ++k) u4[4 * (k / 3) + k % 3] = u_save_[k];
    }
    PetscCall(ReferenceLoadNorm(op, load, u_save_, &stats_.load));
    PetscCheck(std::isfinite(stats_.load), comm, PETSC_ERR_FP, "Mechanics::Relax: the load at u = 0 is not finite (NaN or Inf in the free stretch or body force)");
  }
  stats_.iterations = 0;
  stats_.reason     = MECH_CONVERGED_ITERATING;
  if (zero || stats_.load == 0) {
    // No load: the equilibrium is u_ref, for any bond set (no bond is stretched there).
    PetscCall(SetReferenceState(op, load));
    PetscCall(op.Evaluate(load.Body()));
    stats_.residual = 0;
    stats_.reason   = MECH_CONVERGED_ZERO_LOAD;
  } else PetscCall(Iterate(op, load, breaking, rigid, &broken_here));
  PetscCall(PetscLogEventEnd(g_log.mech_relax, 0, 0, 0, 0));
  if (n_broken) *n_broken = broken_here;
  const MechConvergedReason reason = stats_.reason;
  if (opt_.converged_reason)
    PetscCall(PetscPrintf(comm, "Mechanics ADR %s due to %s iterations %" PetscInt_FMT " (residual %g, load %g N/mm^3)\n",
                          reason > 0                   ? "converged"
                          : reason == MECH_INTERRUPTED ? "stopped"
                                                       : "diverged",
                          MechConvergedReasonName(reason), stats_.iterations, stats_.residual, stats_.load));
  PetscCheck(reason != MECH_DIVERGED_MAX_IT || !opt_.error_if_not_converged, comm, PETSC_ERR_NOT_CONVERGED,
             "Mechanics ADR did not converge in -mech_max_it %" PetscInt_FMT " iterations: residual %g > rtol %g x load %g N/mm^3", opt_.max_it, stats_.residual, rtol_, stats_.load);
  PetscFunctionReturn(0);
}

PetscErrorCode AdrSolver::MonitorWorstPoints(const BondOperator &op, const MechLoad &load) const
{
  PetscFunctionBeginUser;
  const MPI_Comm comm = op.Comm();
  // The two points of largest free force on each rank: {force, x, y, z, intact bonds, bonds}.
  const PetscInt n = op.NumOwned();
  const auto    &f = op.Force();
  const double  *X = op.Dom().x.data();
  double         top[2][6] = {{-1, 0, 0, 0, 0, 0}, {-1, 0, 0, 0, 0, 0}};
  for (PetscInt i = 0; i < n; ++i) {
    const double m = FreePointForce(f, load.fixed, i);
    if (m <= top[1][0]) continue;
    double row[6] = {m, X[3 * i], X[3 * i + 1], X[3 * i + 2], 0, 0};
    op.ForEachBond(i, [&](int32_t b, int32_t) { row[4] += !op.Broken(i, b), row[5] += 1; });
    if (m > top[0][0]) std::copy(top[0], top[0] + 6, top[1]), std::copy(row, row + 6, top[0]);
    else std::copy(row, row + 6, top[1]);
  }
  int size;
  PetscCallMPI(MPI_Comm_size(comm, &size));
  std::vector<double> all(12 * (size_t)size);
  PetscCallMPI(MPI_Allgather(&top[0][0], 12, MPI_DOUBLE, all.data(), 12, MPI_DOUBLE, comm));
  std::vector<const double *> rows;
  for (int q = 0; q < 2 * size; ++q)
    if (all[6 * q] >= 0) rows.push_back(&all[6 * q]);
  std::sort(rows.begin(), rows.end(), [](const double *a, const double *b) { return a[0] > b[0]; });
  for (size_t q = 0; q < rows.size() && q < 2; ++q)
    PetscCall(PetscPrintf(comm, "    worst point %zu: force %g N/mm^3 at (%.4f, %.4f, %.4f) mm, %.0f of %.0f bonds intact\n", q + 1, rows[q][0], rows[q][1], rows[q][2], rows[q][3], rows[q][4],
                          rows[q][5]));
  if (rows.size() >= 2)
    PetscCall(PetscPrintf(comm, "    their distance %.4f mm\n", (Eigen::Map<const Eigen::Vector3d>(rows[0] + 1) - Eigen::Map<const Eigen::Vector3d>(rows[1] + 1)).norm()));
  PetscFunctionReturn(0);
}

double AdrSolver::BoundMass(const BondOperator &op, PetscInt i, bool intact_only) const
{
  const Domain   &dom = op.Dom();
  const auto     &st  = dom.stencil.entries;
  Eigen::Matrix3d D   = Eigen::Matrix3d::Zero();
  op.ForEachBond(i, [&](int32_t b, int32_t db) {
    if (intact_only && op.Broken(i, b)) return;
    const auto           &e   = st[op.StencilIndex()[b]];
    const double          s   = FictitiousMassTerm(op.Constants().c[op.ClassOf(i, b)], (double)op.SurfaceFactor(i, b, db), dom.volume, e.beta, e.length);
    const Eigen::Vector3d dir = Eigen::Vector3d(e.d[0], e.d[1], e.d[2]).normalized();
    D += s * dir * dir.transpose();
  });
  return (1 + 2 * opt_.adr_stiffness_damping) * 0.5 * opt_.sf * Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(D, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
}

PetscErrorCode AdrSolver::Remass(const BondOperator &op, const MechLoad &load, double tol)
{
  PetscFunctionBeginUser;
  const auto &f = op.Force();
  PetscInt64  cnt = 0;
  for (PetscInt i = 0; i < op.NumOwned(); ++i) {
    if (!(FreePointForce(f, load.fixed, i) > tol)) continue;
    int intact = 0, all = 0;
    op.ForEachBond(i, [&](int32_t b, int32_t) { intact += !op.Broken(i, b), ++all; });
    if (!((double)intact < opt_.adr_remass * (double)all)) continue;
    const double need = BoundMass(op, i, true); // 0 with no intact bond: left alone
    if (!(need > 0 && need < lambda_[i])) continue;
    remassed_.push_back({i, lambda_[i]});
    lambda_[i] = need;
    ++cnt;
  }
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &cnt, 1, MPI_INT64_T, MPI_SUM, op.Comm()));
  remassed_points_ += cnt;
  PetscFunctionReturn(0);
}

PetscErrorCode AdrSolver::LocalSolves(BondOperator &op, const MechLoad &load, double tol, PetscInt64 *moved)
{
  PetscFunctionBeginUser;
  const PetscInt n    = op.NumOwned();
  const double  *body = load.Body();
  double        *u4   = op.State();
  const auto    &f    = op.Force();
  // The points with a free force component above the tolerance: at most -mech_adr_local of them.
  std::vector<PetscInt> pts;
  for (PetscInt i = 0; i < n; ++i)
    if (FreePointForce(f, load.fixed, i) > tol) pts.push_back(i);
  PetscInt64 cnt = (PetscInt64)pts.size();
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &cnt, 1, MPI_INT64_T, MPI_SUM, op.Comm()));
  *moved = 0;
  if (cnt == 0 || cnt > opt_.adr_local) PetscFunctionReturn(0);
  // Newton on u_i alone: F_i(u_i + d) = F_i - A d, A = sum_j k [(1/|xi| - hh/r) I + hh y y^T/r^3]
  // with y = xi + u_j - u_i, hh = 1 + h_i + h_j; A's directions below 1e-10 of its largest
  // eigenvalue are left alone (a point on one bond moves only along it). Every step uses the
  // neighbours' state before any point moved, so the result does not depend on the partition.
  std::vector<double> step(3 * pts.size(), 0.0);
  for (size_t q = 0; q < pts.size(); ++q) {
    const PetscInt i     = pts[q];
    double         ui[3] = {u4[4 * i], u4[4 * i + 1], u4[4 * i + 2]};
    for (int newton = 0; newton < 8; ++newton) {
      Eigen::Vector3d Fi = Eigen::Vector3d::Zero();
      if (body)
        for (int a = 0; a < 3; ++a) Fi[a] = body[3 * i + a];
      Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
      // The bond force as BondForceFactor (kernels_bond.h) but with hh summed as 1 + h_i + h_j:
      // the runs of results/bench_paper_local were made with this rounding.
      op.ForEachBond(i, [&](int32_t b, int32_t) {
        const double k = (double)op.K(i, b);
        if (k == 0) return;
        const int32_t   j  = op.PartnerOf(i, b);
        const double   *t  = op.Table(op.StencilIndex()[b]);
        const Eigen::Vector3d y(t[0] + u4[4 * j] - ui[0], t[1] + u4[4 * j + 1] - ui[1], t[2] + u4[4 * j + 2] - ui[2]);
        const double    r  = y.norm(), hh = 1 + u4[4 * i + 3] + u4[4 * j + 3], cf = k * (t[3] - hh / r);
        Fi += cf * y;
        A += cf * Eigen::Matrix3d::Identity() + (k * hh / (r * r * r)) * y * y.transpose();
      });
      for (int a = 0; a < 3; ++a)
        if (load.fixed[3 * i + a]) Fi[a] = 0;
      if (Fi.lpNorm<Eigen::Infinity>() <= 0.01 * tol) break;
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(A);
      const Eigen::Vector3d ev = es.eigenvalues(), g = es.eigenvectors().transpose() * Fi;
      const double          floor = 1e-10 * ev.cwiseAbs().maxCoeff();
      Eigen::Vector3d       d  = Eigen::Vector3d::Zero();
      for (int a = 0; a < 3; ++a)
        if (ev[a] > floor) d += (g[a] / ev[a]) * es.eigenvectors().col(a);
      for (int a = 0; a < 3; ++a)
        if (!load.fixed[3 * i + a]) ui[a] += d[a];
    }
    for (int a = 0; a < 3; ++a) step[3 * q + a] = ui[a] - u4[4 * i + a];
  }
  for (size_t q = 0; q < pts.size(); ++q)
    for (int a = 0; a < 3; ++a) u4[4 * pts[q] + a] += step[3 * q + a], v_[3 * pts[q] + a] = 0;
  *moved = cnt;
  local_points_ += cnt;
  PetscFunctionReturn(0);
}

PetscErrorCode AdrSolver::Iterate(BondOperator &op, const MechLoad &load, BondBreaking *breaking, bool rigid, PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  const MPI_Comm comm = op.Comm();
  const PetscInt n    = op.NumOwned();
  const double  *body = load.Body();
  double        *u4   = op.State();
  auto          &f    = op.Force();
  PetscCall(op.Evaluate(body));
  const double  tol = rtol_ * stats_.load, btol = opt_.break_rtol * stats_.load;
  const double *X          = op.Dom().x.data();
  double        c          = 0;
  bool          just_broke = false; // f_prev_ is from the old bond set: keep c for one iteration
  bool          first      = true;  // no velocity step taken yet
  const bool    damped     = opt_.adr_stiffness_damping > 0;
  int           below      = 0;     // successive iterates with r <= tol
  PetscInt      last_break = 0;     // iteration of the last breaking (or tail solve)
  PetscInt      last_local = 0;     // iteration of the last check for -mech_adr_local
  PetscInt      last_remass = 0;    // iteration of the last check for -mech_adr_remass
  // -mech_adr_remass: every equilibrium starts from the set-up's masses (a function of the options
  // and the lattice alone, so a restart takes the same masses).
  for (auto it = remassed_.rbegin(); it != remassed_.rend(); ++it) lambda_[it->first] = it->second;
  remassed_.clear();
  const bool    use_tail   = tail_ && breaking && opt_.adr_krylov_tail > 0;
  bool          tail_off   = false; // a tail solve failed: the ADR alone finishes this equilibrium
  // Fused breaking: a check iteration's force sweep itself breaks the over-stretched bonds, so
  // f is already the force of the new bond set; checked = f came from such a sweep, n_dir its
  // local count of directed bonds broken (summed in the iteration's packed reduction).
  const bool fused   = breaking && breaking->Fused();
  bool       checked = false;
  PetscInt64 n_dir   = 0;
  // Free specimen: the rigid part of each velocity step is removed one step late
  // (AdrVelocityStepLag): rig_loc holds this rank's sums of the last step's v, reduced with the next
  // iteration's residual into t_lag, om_lag, which the next step (or the end) removes.
  // t_lag, om_lag: the rigid part of the last step's velocity (what u holds of rigid motion);
  // t_old, om_old: the part the last step removed (what v still holds is the difference).
  double rig_loc[12] = {0}, t_lag[3] = {0, 0, 0}, om_lag[3] = {0, 0, 0}, t_old[3] = {0, 0, 0}, om_old[3] = {0, 0, 0};
  auto   remove_lag  = [&]() -> PetscErrorCode { // u (ghosts too) without the rigid motion it holds
    PetscFunctionBeginUser;
    AdrRemoveRigid((int32_t)n, t_lag, om_lag, op.Active().data(), X, xbar_, v_.data(), u4);
    for (double *p : {t_lag, om_lag, t_old, om_old}) std::fill(p, p + 3, 0.0);
    PetscCall(op.GhostUpdate());
    PetscFunctionReturn(0);
  };
  for (PetscInt it = 0;; ++it) {
    // One fused pass over the owned dofs: residual max norm and u K u, u u (double-double, from
    // the second iteration on); then a single packed MPI reduction.
    double red[kAdrLen] = {0};
    double r            = 0;
    bool   bad          = false;
    {
      PetscCall(PetscLogEventBegin(g_log.mech_adr_pass, 0, 0, 0, 0));
      AdrLaneSums<2> S;
      // With stiffness damping the step's force F^n + beta (F^n - F^{n-1}) is formed here too
      // (drive_), used below unless this sweep changed the bond set.
      if (damped && !first)
        AdrResidualSumsDrive((int32_t)n, f.data(), f_prev_.data(), v_.data(), u4, lambda_.data(), load.fixed.data(), fmask_.data(), true, opt_.adr_stiffness_damping, drive_.data(), &r, &bad, &S);
      else AdrResidualSums((int32_t)n, f.data(), f_prev_.data(), v_.data(), u4, lambda_.data(), load.fixed.data(), fmask_.data(), !first, &r, &bad, &S);
      S.Total(0, &red[0], &red[1]);
      S.Total(1, &red[2], &red[3]);
      PetscCall(PetscLogEventEnd(g_log.mech_adr_pass, 0, 0, 0, 0));
    }
    red[4]             = checked ? (double)n_dir : 0.0;
    red[6]             = (interrupt_ && interrupt_()) ? 1.0 : 0.0;
    red[2 * kAdrPairs] = bad ? INFINITY : r;
    std::copy(rig_loc, rig_loc + 12, red + 2 * kAdrRigid), std::fill(rig_loc, rig_loc + 12, 0.0);
    PetscCall(PetscLogEventBegin(g_log.mech_adr_reduce, 0, 0, 0, 0));
    PetscCall(Allreduce(comm, red));
    PetscCall(PetscLogEventEnd(g_log.mech_adr_reduce, 0, 0, 0, 0));
    if (rigid && n_active_) {
      double t[3], om[3];
      RigidOfSums(red + 2 * kAdrRigid, t, om);
      for (int q = 0; q < 3; ++q) t_lag[q] += t[q], om_lag[q] += om[q];
    }
    r                             = red[2 * kAdrPairs];
    stats_.residual               = r;
    stats_.iterations             = it;
    const PetscInt64 fused_broken = (PetscInt64)red[4] / 2; // pairs broken by this f's sweep
    if (fused_broken) {
      last_break = it;
      *n_broken += fused_broken;
      breaking->AddBroken(fused_broken);
      just_broke = true;
    }
    if (!std::isfinite(r) || !std::isfinite(red[0])) {
      PetscCall(SetOwnedDisplacement(op, u_save_));
      stats_.reason = MECH_DIVERGED_NANORINF;
      SETERRQ(comm, PETSC_ERR_FP, "Mechanics ADR diverged: non-finite force at iteration %" PetscInt_FMT " (load norm %g N/mm^3, -mech_sf %g); u restored to its value at entry", it, stats_.load,
              opt_.sf);
    }
    if (red[6] > 0) {
      stats_.reason = MECH_INTERRUPTED;
      break;
    }
    if (!first && !just_broke) c = AdrDamping(red[0], red[2]);
    const bool same_bonds = !just_broke; // f_prev_ is of the current bond set
    just_broke            = false;
    if (opt_.monitor && (it % opt_.monitor_every == 0)) {
      // Where the residual is: the points with a free force component above rtol and above
      // 100 rtol x load (how local the remaining relaxation is).
      PetscInt64 cnt[2] = {0, 0};
      for (PetscInt i = 0; i < n; ++i) {
        const double m = FreePointForce(f, load.fixed, i);
        cnt[0] += m > tol, cnt[1] += m > 100 * tol;
      }
      PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, cnt, 2, MPI_INT64_T, MPI_SUM, comm));
      PetscCall(PetscPrintf(comm,
                            "  %" PetscInt_FMT " ADR residual norm %14.12e, damping %g, pairs broken %" PetscInt64_FMT ", points above rtol %" PetscInt64_FMT ", above 100 rtol %" PetscInt64_FMT "\n",
                            it, r, c, *n_broken, cnt[0], cnt[1]));
      if (cnt[0] > 0 && cnt[0] <= 8) PetscCall(MonitorWorstPoints(op, load));
    }
    // The checks of -mech_adr_remass and -mech_adr_local: every 100 iterations while the residual
    // is above the tolerance but below 100 x it.
    auto near_converged = [&](PetscInt last) { return !first && r > tol && r <= 100 * tol && it - last >= 100; };
    if (opt_.adr_remass > 0 && near_converged(last_remass)) {
      // A point left above the tolerance with few intact bonds carries the mass of all its bonds:
      // it takes the stability bound's over its intact ones, so its mode is no longer the slowest.
      last_remass = it;
      PetscCall(Remass(op, load, tol));
    }
    if (opt_.adr_local > 0 && near_converged(last_local)) {
      // A few points left above the tolerance while the rest has converged (a point left with a
      // nearly singular restoring stiffness relaxes far slower than the global damping sees):
      // each solves its own equilibrium with its neighbours held, then the relaxation goes on.
      last_local = it;
      PetscInt64 moved = 0;
      PetscCall(LocalSolves(op, load, tol, &moved));
      if (moved) {
        PetscCall(op.GhostUpdate());
        if (fused) {
          PetscCall(breaking->EvaluateBreaking(op, body, &n_dir));
          checked = true;
        } else {
          PetscCall(op.Evaluate(body));
          checked = false;
        }
        just_broke = true; // f_prev_ is not the force before this f: keep c for one iteration
        continue;
      }
    }
    if (use_tail && !tail_off && r > tol && r <= btol && it - last_break >= (PetscInt)opt_.adr_krylov_tail) {
      // The cascade has stopped: solve the rest with the Krylov solver of the current bonds, then
      // check the bonds at that state and restart the relaxation from it (v^{1/2} = F/(2 lambda)).
      if (rigid) PetscCall(remove_lag());
      PetscCall(tail_->SolveTail(op, load, stats_.load, rigid));
      last_break = it;
      first      = true;
      c          = 0;
      if (tail_->Stats().reason != MECH_CONVERGED_RTOL) {
        tail_off = true; // the relaxation goes on from the best Newton state (F is current)
        checked  = false;
        continue;
      }
      if (fused) {
        PetscCall(breaking->EvaluateBreaking(op, body, &n_dir));
        checked = true;
      } else {
        PetscInt64 nb = 0;
        PetscCall(breaking->Break(op, &nb));
        if (nb) {
          *n_broken += nb;
          PetscCall(op.Evaluate(body));
        }
      }
      continue;
    }
    if (fused && r <= tol && !(checked && !fused_broken)) {
      // At rtol, but f is not from a check sweep that broke none: check at this u.
      PetscCall(breaking->EvaluateBreaking(op, body, &n_dir));
      checked = true;
      continue;
    }
    if (!fused && breaking && (r <= tol || (r <= btol && it % opt_.break_interval == 0))) {
      // Break on the current iterate (u and its ghosts are current), then re-evaluate F at the
      // same u with the new bond set and test again: converged only when a check breaks none.
      PetscInt64 nb = 0;
      PetscCall(breaking->Break(op, &nb));
      if (nb) {
        last_break = it;
        *n_broken += nb;
        PetscCall(op.Evaluate(body)); // f with the new bonds; f_prev_ keeps the last step's
        just_broke = true;
        continue;
      }
    }
    // Converged when two successive iterates are within rtol: one iterate below it can be the
    // low point of a residual that still oscillates (the displacement error then up to ~10 rtol).
    below = r <= tol ? below + 1 : 0;
    if (below >= 2 || (r <= tol && first)) {
      stats_.reason = MECH_CONVERGED_RTOL;
      break;
    }
    if (it >= opt_.max_it) {
      stats_.reason = MECH_DIVERGED_MAX_IT;
      break;
    }
    // Velocity update (Kilic & Madenci 2010, Dt = 1); v^{1/2} = F^0/(2 lambda) at every start.
    // Free specimen: the rigid part of the last step's v is removed from v and u in the same pass,
    // and the moments of the new v are summed for the next iteration's reduction.
    PetscCall(PetscLogEventBegin(g_log.mech_adr_pass, 0, 0, 0, 0));
    const double  a = first ? 0.0 : (2 - c) / (2 + c), b = first ? 0.0 : 2 / (2 + c);
    // Stiffness-proportional damping: -beta K v^{n-1/2} = beta (F^n - F^{n-1}) (Dt = 1), the force
    // drive_ of pass 1; not after a change of the bond set (F^{n-1} is of the old one). (Formed
    // inside the velocity step instead, it took 0.5 ms per iteration more in the paper runs:
    // docs/NOTES_mech.md.)
    const double *f_drive = damped && !first && same_bonds ? drive_.data() : f.data();
    {
      AdrLaneSums<6> S; // 0-2 sum v, 3-5 sum r x v
      if (rigid) {
        const double tv[3] = {t_lag[0] - t_old[0], t_lag[1] - t_old[1], t_lag[2] - t_old[2]}, omv[3] = {om_lag[0] - om_old[0], om_lag[1] - om_old[1], om_lag[2] - om_old[2]};
        AdrVelocityStepLag((int32_t)n, first, a, b, f_drive, lambda_.data(), load.fixed.data(), op.Active().data(), fmask_.data(), amask_.data(), X, xbar_, tv, omv, t_lag, om_lag, v_.data(), u4, &S);
        for (int q = 0; q < 6; ++q) S.Total(q, &rig_loc[2 * q], &rig_loc[2 * q + 1]);
        std::copy(t_lag, t_lag + 3, t_old), std::copy(om_lag, om_lag + 3, om_old);
        std::fill(t_lag, t_lag + 3, 0.0), std::fill(om_lag, om_lag + 3, 0.0);
      } else AdrVelocityStep((int32_t)n, first, a, b, f_drive, lambda_.data(), load.fixed.data(), op.Active().data(), fmask_.data(), amask_.data(), X, xbar_, false, v_.data(), u4, &S);
    }
    PetscCall(PetscLogEventEnd(g_log.mech_adr_pass, 0, 0, 0, 0));
    first = false;
    PetscCall(op.GhostUpdate());
    std::swap(f, f_prev_);
    checked = fused && r <= btol && (it + 1) % opt_.break_interval == 0;
    if (checked) PetscCall(breaking->EvaluateBreaking(op, body, &n_dir));
    else PetscCall(op.Evaluate(body));
  }
  if (rigid) PetscCall(remove_lag()); // u of the last iterate without the last step's rigid velocity
  PetscFunctionReturn(0);
}

} // namespace pdshrink
