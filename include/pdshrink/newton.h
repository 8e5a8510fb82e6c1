#pragma once
/// Modified Newton-Krylov equilibrium (`-mech_solver newton`, docs/model.md §3.9): an
/// EquilibriumSolver beside the adaptive dynamic relaxation of record (adr.h).
///
/// The Newton step solves K0 du = F(u) with the bond stiffness of the reference configuration,
///   (K0 v)_i = sum_j k_ij/|xi_ij|^3 (xi_ij . (v_i - v_j)) xi_ij      (intact bonds, k = c g psi V beta),
/// the exact tangent of the geometrically exact force at u = 0, h = 0: a symmetric positive
/// semi-definite operator whose null space is the rigid translations and linearised rotations.
/// It is applied matrix-free (one bond sweep per Krylov iteration, counted as an operator
/// application). The tangent at the solution differs from K0 by O(strain + |s*|) ~ 1e-3, so each
/// Newton step contracts the error by about that: two or three steps reach -mech_rtol.
///
/// The preconditioner (PETSc KSP/PC, prefix -mech_newton_; CG by default) is Jacobi on diag K0,
/// matrix-free (`-mech_newton_pmat none`, the default), or built from an assembled matrix P: the
/// full diagonal blocks of K0 and the off-diagonal blocks of the bonds with |xi| <= sqrt(3) dx
/// only (`near`, 27 blocks per point, for GAMG), or of every bond (`full`). P is rebuilt from the
/// current bonds when bonds broke since it was built and a Krylov solve needed more than
/// -mech_newton_rebuild times the iterations of the first solve after the last build.
///
/// Breaking (the spec's rule, docs/model.md §3.4): bonds are tested only at equilibrium; after
/// breaks the state is re-equilibrated, until a pass breaks none (at most -mech_max_passes).
/// Convergence: max norm of F over the free dofs <= rtol x the load norm (as the ADR, one iterate).
/// Krylov dot products are PETSc's: the iterates are deterministic on a given rank count and agree
/// across rank counts to round-off (not bitwise, unlike the ADR).
#include <vector>

#include <petscksp.h>

#include "pdshrink/equilibrium.h"

namespace pdshrink {

class NewtonSolver : public EquilibriumSolver {
public:
  NewtonSolver()                                = default;
  NewtonSolver(const NewtonSolver &)            = delete;
  NewtonSolver &operator=(const NewtonSolver &) = delete;
  ~NewtonSolver() override;

  /// Operators, preconditioner matrix pattern and work vectors for op's bonds. Collective.
  PetscErrorCode Setup(const BondOperator &op, const MechOptions &opt);
  PetscErrorCode Equilibrate(BondOperator &op, const MechLoad &load, BondBreaking *breaking, PetscInt64 *n_broken) override;

  /// Newton-Krylov solve of the current bond set from the current u to rtol x load_norm (no
  /// breaking): the tail of an ADR relaxation (-mech_adr_krylov_tail). Stats() tells how it ended;
  /// the force of the final u is in op.Force(). Collective.
  PetscErrorCode SolveTail(BondOperator &op, const MechLoad &load, double load_norm, bool rigid);

  /// Applications of K0 (matrix-free Krylov products) since Setup: each costs about one sweep.
  PetscInt64 MatVecs() const { return matvecs_; }
  /// Krylov iterations, Newton steps and preconditioner builds since Setup.
  PetscInt64 KrylovIterations() const { return krylov_its_; }
  PetscInt64 NewtonSteps() const { return newton_steps_; }
  PetscInt64 PreconditionerBuilds() const { return pc_builds_; }

  /// y = K0 x on the owned dofs (3 per owned point; x on the dofs fixed in `fixed` is taken as 0
  /// in the coupling and y = x there). Public for the tests. Collective (ghost update).
  PetscErrorCode Apply(const double *x, double *y, const std::vector<uint8_t> &fixed);

private:
  static PetscErrorCode Mult(Mat A, Vec x, Vec y);
  static PetscErrorCode Diagonal(Mat A, Vec d);
  PetscErrorCode        AssemblePmat(const std::vector<uint8_t> &fixed);
  PetscErrorCode        BuildNullSpace(const std::vector<uint8_t> &fixed, bool rigid);
  /// One Newton solve of the current bond set from the current u. Collective.
  PetscErrorCode Solve(BondOperator &op, const MechLoad &load, bool rigid);

  const BondOperator         *op_ = nullptr;
  MechOptions                 opt_;
  const std::vector<uint8_t> *fixed_ = nullptr; // the load's fixed flags during a solve
  Mat                         A_ = nullptr, P_ = nullptr;
  KSP                         ksp_ = nullptr;
  Vec                         b_ = nullptr, x_ = nullptr, vg_ = nullptr; // rhs, step, ghosted bs-3 input of Apply
  MatNullSpace                ns_ = nullptr;
  std::vector<uint8_t>        fixed_pmat_;
  std::vector<double>         u_step_;               // u at the start of the last Newton step // fixed flags P was built with
  PetscInt64                  broken_at_build_ = -1; // global broken directed bonds when P was built
  PetscInt                    its_after_build_ = 0, passes_ = 0;
  bool                        need_build_ = true, tail_mode_ = false;
  PetscInt64                  matvecs_ = 0, krylov_its_ = 0, newton_steps_ = 0, pc_builds_ = 0;
};

} // namespace pdshrink
