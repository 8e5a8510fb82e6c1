#include "pdshrink/breaking.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "pdshrink/ddsum.h"
#include "pdshrink/log.h"

namespace pdshrink {

void BondBreaking::Setup(const MechOptions &opt)
{
  fraction_         = opt.break_fraction;
  max_              = opt.break_max;
  pair_once_        = opt.kernel == MECH_KERNEL_PAIR_ONCE;
  fused_            = opt.break_mode == MECH_BREAK_DURING && opt.break_fused && opt.break_fraction >= 1 && opt.break_max == 0 && !pair_once_;
  n_broken_total_   = 0; // the set-up makes every bond intact (BondOperator::Setup checks k > 0)
  broken_energy_[0] = broken_energy_[1] = 0;
}

void BondBreaking::MarkBroken(BondOperator &op, int32_t b)
{
  const Domain  &d = op.Dom();
  const auto    &e = d.stencil.entries[op.StencilIndex()[b]];
  const double   V = d.volume;
  const PetscInt i = op.RowOf(b);
  const uint8_t  c = op.ClassOf(i, b);
  const float    g = op.SurfaceFactor(i, b, op.DomainBondOf(i, b));
  op.ZeroBond(i, b);
  const double wg = CriticalBondEnergy(op.Constants().c[c], g, op.Constants().s0[c], e.length) * V * V * e.beta;
  broken_energy_[0] += wg;
  broken_energy_[1] += wg / g;
}

PetscErrorCode BondBreaking::Break(BondOperator &op, PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(g_log.mech_break, 0, 0, 0, 0));
  const MPI_Comm comm  = op.Comm();
  const int32_t *start   = op.Start();
  const uint8_t *stencil = op.StencilIndex();
  const double  *u4 = op.State(), *s0 = op.Constants().s0;
  // Candidates: intact bonds with (s - s*)/s0 >= 1, ratio stored as its (monotone) bit pattern.
  auto &cand = cand_;
  cand.clear();
  for (PetscInt i = 0; i < op.NumOwned(); ++i)
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      if (op.Broken(i, b)) continue;
      double       r;
      const double ms    = BondMechanicalStretch(op.Table(stencil[b]), &u4[4 * i], &u4[4 * (size_t)op.PartnerOf(i, b)], &r);
      const double ratio = ms / s0[op.ClassOf(i, b)];
      if (ratio >= 1.0) {
        int64_t bits;
        std::memcpy(&bits, &ratio, sizeof bits);
        cand.push_back({b, bits});
      }
    }
  PetscInt64 nloc = (PetscInt64)cand.size(), ndir = 0;
  PetscCallMPI(MPI_Allreduce(&nloc, &ndir, 1, MPIU_INT64, MPI_SUM, comm));
  const PetscInt64 ncand  = ndir / 2;
  PetscInt64       target = ncand;
  if (fraction_ < 1) target = std::max<PetscInt64>(1, (PetscInt64)std::ceil(fraction_ * (double)ncand));
  if (max_ > 0) target = std::min<PetscInt64>(target, max_);
  const double one       = 1.0;
  int64_t      threshold = 0;
  std::memcpy(&threshold, &one, sizeof threshold);
  if (target < ncand) {
    // Largest threshold with at least `target` pairs at or above it: bisection on the bit pattern
    // (exact, about 60 global counts). Both copies of a pair carry identical bits.
    int64_t lo = threshold, hi = 0;
    for (auto &c : cand) hi = std::max(hi, c.second);
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &hi, 1, MPI_INT64_T, MPI_MAX, comm));
    auto count = [&](int64_t t, PetscInt64 *n) -> PetscErrorCode {
      PetscInt64 l = 0;
      PetscFunctionBeginUser;
      for (auto &c : cand) l += c.second >= t;
      PetscCallMPI(MPI_Allreduce(&l, n, 1, MPIU_INT64, MPI_SUM, comm));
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
    MarkBroken(op, c.first);
    ++nb;
  }
  op.SyncHalf();
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &nb, 1, MPIU_INT64, MPI_SUM, comm));
  *n_broken = nb / 2;
  n_broken_total_ += nb / 2;
  PetscCall(PetscLogEventEnd(g_log.mech_break, 0, 0, 0, 0));
  PetscFunctionReturn(0);
}

PetscErrorCode BondBreaking::BreakIf(BondOperator &op, const std::function<bool(const double *xi, const double *xj)> &cut, PetscInt64 *n_broken)
{
  PetscFunctionBeginUser;
  const Domain  &d     = op.Dom();
  const int32_t *start = op.Start();
  PetscInt64     nb    = 0;
  for (PetscInt i = 0; i < op.NumOwned(); ++i)
    for (int32_t b = start[i]; b < start[i + 1]; ++b) {
      const double *xi = &d.x[3 * i], *xj = &d.x[3 * (size_t)op.PartnerOf(i, b)];
      if (op.Broken(i, b) || !(cut(xi, xj) || cut(xj, xi))) continue;
      op.ZeroBond(i, b);
      ++nb;
    }
  op.SyncHalf();
  PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, &nb, 1, MPIU_INT64, MPI_SUM, op.Comm()));
  if (n_broken) *n_broken = nb / 2;
  n_broken_total_ += nb / 2;
  PetscFunctionReturn(0);
}

PetscErrorCode BondBreaking::EvaluateBreaking(BondOperator &op, const double *body, PetscInt64 *n_dir)
{
  PetscFunctionBeginUser;
  PetscCheck(!pair_once_, PETSC_COMM_SELF, PETSC_ERR_SUP, "Fused breaking needs a both_ends kernel");
  MechBreakSink sink;
  sink.cls = op.ClassArray();
  for (int c = 0; c < 3; ++c) sink.s0[c] = op.Constants().s0[c];
  for (int c = 3; c < 8; ++c) sink.s0[c] = INFINITY;
  newly_broken_.clear();
  sink.out = &newly_broken_;
  PetscCall(op.Evaluate(body, &sink));
  for (const int32_t b : newly_broken_) MarkBroken(op, b);
  *n_dir = (PetscInt64)newly_broken_.size();
  PetscFunctionReturn(0);
}

PetscErrorCode BondBreaking::BrokenBondEnergy(MPI_Comm comm, double *with_g, double *without_g) const
{
  PetscFunctionBeginUser;
  double acc[4] = {broken_energy_[0], 0, broken_energy_[1], 0};
  PetscCall(DDAllreduce(comm, acc, 2));
  if (with_g) *with_g = 0.5 * acc[0];
  if (without_g) *without_g = 0.5 * acc[2];
  PetscFunctionReturn(0);
}

} // namespace pdshrink
