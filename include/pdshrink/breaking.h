#pragma once
/// Bond breaking (docs/model.md §3.4): a bond breaks irreversibly when its mechanical stretch
/// s - s* reaches s0 of its class. The tests (at equilibrium, or fused into a force sweep), the
/// marks on the bond operator's storage and the counts and released energies.
#include <functional>
#include <vector>

#include "pdshrink/bond_operator.h"
#include "pdshrink/kernels_break.h"

namespace pdshrink {

class BondBreaking {
public:
  /// Take the options (break_fraction, break_max, break_mode, break_fused, kernel); no bond is
  /// broken yet (the operator's set-up makes every bond intact). Not collective.
  void Setup(const MechOptions &opt);

  /// Break the bonds with s - s* >= s0 of their class at the current state (all, or the most
  /// over-stretched break_fraction / break_max of them). n_broken: pairs broken now. Collective.
  PetscErrorCode Break(BondOperator &op, PetscInt64 *n_broken);
  /// Break every bond for which cut(x_i, x_j) is true (notches, pre-cracks). Collective.
  PetscErrorCode BreakIf(BondOperator &op, const std::function<bool(const double *xi, const double *xj)> &cut, PetscInt64 *n_broken);

  /// True when bonds are tested inside the force sweep (break_mode during, break_fused, all
  /// over-stretched bonds broken, a both_ends kernel).
  bool Fused() const { return fused_; }
  /// op.Evaluate with the breaking test fused into the sweep: the bonds that reach s0 break now
  /// (local directed count in *n_dir, not yet counted in NumBrokenPairs: see AddBroken), and F
  /// excludes them. Not collective.
  PetscErrorCode EvaluateBreaking(BondOperator &op, const double *body, PetscInt64 *n_dir);
  /// Count pairs broken by fused sweeps (after the solver's global sum of their directed counts).
  void AddBroken(PetscInt64 pairs) { n_broken_total_ += pairs; }

  PetscInt64 NumBrokenPairs() const { return n_broken_total_; }
  /// Sum over the pairs broken here of the critical bond energy 1/2 c g s0^2 |xi| V V beta [N mm],
  /// with g and without g. Collective.
  PetscErrorCode BrokenBondEnergy(MPI_Comm comm, double *with_g, double *without_g) const;

private:
  /// Mark CSR bond b broken (k = 0) and add its critical energy to the broken-bond sums.
  void MarkBroken(BondOperator &op, int32_t b);

  double                                   fraction_ = 1;
  PetscInt64                               max_      = 0;
  bool                                     fused_ = false, pair_once_ = false;
  PetscInt64                               n_broken_total_   = 0;
  double                                   broken_energy_[2] = {0, 0}; // local directed sums, with and without g
  std::vector<int32_t>                     newly_broken_;              // fused: CSR bonds broken by the last sweep (capacity kept)
  std::vector<std::pair<int32_t, int64_t>> cand_;                      // Break: candidates and their ratio bits (capacity kept)
};

} // namespace pdshrink
