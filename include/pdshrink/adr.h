#pragma once
/// Adaptive dynamic relaxation (Kilic & Madenci 2010; docs/model.md §3.6), the mechanics'
/// solver of record, as an EquilibriumSolver:
///
///   lambda_i = SF/4 sum_j c_ij g_ij beta_ij V_j/|xi_ij|                (fictitious mass, Dt = 1)
///   v^{n+1/2} = [(2 - c^n) v^{n-1/2} + 2 F^n/lambda]/(2 + c^n),  u^{n+1} = u^n + v^{n+1/2}
///   c^n = 2 sqrt(u K u / u u),  K_k = -(F^n_k - F^{n-1}_k)/(lambda_k v^{n-1/2}_k)   (dofs with v != 0)
///
/// With -mech_adr_stiffness_damping beta > 0 the step takes F^n + beta (F^n - F^{n-1}) for F^n
/// (stiffness-proportional damping, -beta K v^{n-1/2}; not after a change of the bond set), and
/// lambda_i is raised to (1 + 2 beta) SF/2 lambda_max(sum_j s_ij e_ij e_ij^T) where that is larger,
/// so that rho(Lambda^-1 K) <= 4/((1 + 2 beta) SF): the step stays stable (docs/model.md §3.6).
/// With -mech_adr_mass bound every lambda_i is that bound, also where it is below the spec's.
/// Converged when max_k |F_k| (free dofs) <= rtol max_k |F_k(u_ref)| at two successive iterates
/// (or at the start), u_ref = the prescribed displacements and zero elsewhere. A load that is
/// exactly zero (MechLoad::IsZero) converges at once to u = u_ref (MECH_CONVERGED_ZERO_LOAD).
/// A free specimen (no displacement constraint) has its rigid translation and rotation removed,
/// each step's one step late (AdrVelocityStepLag): one packed reduction per iteration.
/// With breaking (break_mode during) bonds break on the iterate every break_interval iterations
/// once the residual is below break_rtol x load; converged only when a check breaks none.
/// Global sums are double-double (ddsum.h) in one packed reduction per iteration, so the iteration
/// is the same bits on any rank count.
#include <vector>

#include "pdshrink/equilibrium.h"
#include "pdshrink/newton.h"

namespace pdshrink {

class AdrSolver : public EquilibriumSolver {
public:
  /// Fictitious mass and rigid modes of op's bonds and points. Collective.
  PetscErrorCode Setup(const BondOperator &op, const MechOptions &opt);
  PetscErrorCode Equilibrate(BondOperator &op, const MechLoad &load, BondBreaking *breaking, PetscInt64 *n_broken) override;
  /// The Krylov solver of the tails (-mech_adr_krylov_tail); nullptr: none. Not collective.
  void SetTailSolver(NewtonSolver *tail) { tail_ = tail; }
  /// Points whose fictitious mass (1 + 2 beta) SF/2 lambda_max(D_i) is above the spec's (all ranks;
  /// 0 unless -mech_adr_stiffness_damping > 0 or -mech_adr_mass bound).
  PetscInt64 NumRaisedMass() const { return n_raised_; }
  /// Point solves of -mech_adr_local so far (all ranks).
  PetscInt64 NumLocalSolves() const { return local_points_; }
  /// Points that took the lighter mass of -mech_adr_remass so far (all ranks, counted per equilibrium).
  PetscInt64 NumRemassed() const { return remassed_points_; }

private:
  PetscErrorCode Iterate(BondOperator &op, const MechLoad &load, BondBreaking *breaking, bool rigid, PetscInt64 *n_broken);
  /// -mech_monitor, when at most 8 points are above the tolerance: where the two largest free
  /// forces are (position, intact bonds of the row). Collective.
  PetscErrorCode MonitorWorstPoints(const BondOperator &op, const MechLoad &load) const;
  /// -mech_adr_local: the local Newton solves of the points above tol when there are at most
  /// adr_local of them (all ranks); *moved = their count (0: none solved). Collective.
  PetscErrorCode LocalSolves(BondOperator &op, const MechLoad &load, double tol, PetscInt64 *moved);
  /// The stability bound's mass (1 + 2 beta) SF/2 lambda_max(D_i) of owned point i, D_i over its
  /// bonds (intact_only: its intact bonds). Not collective.
  double BoundMass(const BondOperator &op, PetscInt i, bool intact_only) const;
  /// -mech_adr_remass: the points above tol with fewer than adr_remass of their bonds intact take
  /// BoundMass over their intact bonds where that is lighter (remassed_ keeps the old masses until
  /// the next equilibrium). Collective.
  PetscErrorCode Remass(const BondOperator &op, const MechLoad &load, double tol);
  PetscErrorCode ProjectRigid(const BondOperator &op, double *v) const;
  /// The rigid velocity t + om x (x - xbar) of the global sums acc (6 double-double pairs: sum v,
  /// sum r x v over the active points): t = sum v / n_active, om = J^-1 sum r x v.
  void RigidOfSums(const double *acc, double t[3], double om[3]) const;
  PetscErrorCode Allreduce(MPI_Comm comm, double *red) const;

  MechOptions          opt_;
  NewtonSolver        *tail_ = nullptr;
  std::vector<double>  lambda_, v_, f_prev_, u_save_, drive_; // drive_: the stiffness-damped step's force (beta > 0 only)
  std::vector<uint8_t> fmask_, amask_;                         // lane masks of free dofs and active points (AdrLaneMasks)
  double               xbar_[3] = {0, 0, 0}, jinv_[9] = {0};
  PetscInt64           n_active_ = 0;
  PetscInt64           n_raised_     = 0; // points whose lambda the stiffness damping or the bound raised (all ranks)
  PetscInt64           local_points_ = 0; // point solves of -mech_adr_local so far (all ranks)
  PetscInt64           remassed_points_ = 0; // points -mech_adr_remass made lighter so far (all ranks)
  std::vector<std::pair<PetscInt, double>> remassed_; // this equilibrium's: point, its mass before
};

} // namespace pdshrink
