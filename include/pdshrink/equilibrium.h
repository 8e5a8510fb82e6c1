#pragma once
/// "Equilibrate this bond set under this load": the interface every mechanics solver implements
/// (adaptive dynamic relaxation, adr.h, is the solver of record), and the load it is given.
///
/// The bond set and the free stretch h are in the BondOperator; the load adds body forces and
/// prescribed displacements (MechLoad). A solver brings the operator's state u from its current
/// value (a warm start) to F(u) = 0 on the free dofs, u = u_bc on the prescribed ones, within its
/// tolerance. With a BondBreaking it may also break bonds on its iterates (break_mode during).
#include <functional>
#include <vector>

#include "pdshrink/bond_operator.h"

namespace pdshrink {

class BondBreaking;

/// The load besides the free stretch: body forces and prescribed displacements, per owned dof.
struct MechLoad {
  std::vector<double>  body;  // body-force density [N/mm^3], 3 per owned point; empty: none (a drying scene)
  std::vector<double>  u_bc;  // prescribed displacement [mm] where fixed == 2; empty: no prescribed dof
  std::vector<uint8_t> fixed; // per owned dof: 0 free, 1 not a mechanical dof, 2 prescribed
  bool                 has_bc = false;

  /// Size for the operator's owned points: no body force, no prescribed dof (body and u_bc hold
  /// nothing until a load needs them). Not collective.
  void Reset(const BondOperator &op);
  /// The body force for BondOperator::Evaluate (null when there is none). Not collective.
  const double *Body() const { return body.empty() ? nullptr : body.data(); }
  /// The value of a fixed dof k: its prescribed displacement, 0 on a dof that is not mechanical. Not collective.
  double Prescribed(size_t k) const { return u_bc.empty() ? 0.0 : u_bc[k]; }
  /// True on every rank when the load is exactly zero: h = 0 at every owned point, no body force,
  /// every prescribed displacement 0. Then u = 0 is the equilibrium of any bond set. Collective.
  PetscErrorCode IsZero(const BondOperator &op, bool *zero) const;
};

/// What a solve ended with.
struct EquilibriumStats {
  MechConvergedReason reason     = MECH_CONVERGED_ITERATING;
  PetscInt            iterations = 0;
  double              residual   = 0; // max norm of the free force components [N/mm^3]
  double              load       = 0; // the reference load's max norm [N/mm^3]
};

/// Set the owned u to u_ref (the prescribed values, 0 elsewhere) and update ghosts. Collective.
PetscErrorCode SetReferenceState(BondOperator &op, const MechLoad &load);
/// Set the owned u to u3 (3 per owned point) and update ghosts. Collective.
PetscErrorCode SetOwnedDisplacement(BondOperator &op, const std::vector<double> &u3);
/// Max norm [N/mm^3] of F at u_ref over the free dofs (the reference load of the convergence test);
/// u is set back to u3 afterwards. Collective.
PetscErrorCode ReferenceLoadNorm(BondOperator &op, const MechLoad &load, const std::vector<double> &u3, double *norm);
/// Max norm of the components of f on dofs with fixed == 0; *bad = some free one is not finite.
/// Not collective.
double FreeMaxNorm(const std::vector<double> &f, const std::vector<uint8_t> &fixed, bool *bad);

class EquilibriumSolver {
public:
  virtual ~EquilibriumSolver() = default;
  /// Equilibrate op's state under load from the current u. breaking (optional): break bonds on the
  /// iterates as the solve goes; *n_broken (optional) receives the pairs broken. Errors on a
  /// non-finite state and, when the options say so, on not converging. Collective.
  virtual PetscErrorCode Equilibrate(BondOperator &op, const MechLoad &load, BondBreaking *breaking, PetscInt64 *n_broken) = 0;

  const EquilibriumStats &Stats() const { return stats_; }
  /// Interrupt test polled every iteration; true on any rank ends the solve at the current
  /// iterate with MECH_INTERRUPTED (not an error). nullptr: never. Not collective.
  void SetInterrupt(std::function<bool()> test) { interrupt_ = std::move(test); }
  /// Relative residual of the next solves (the options' -mech_rtol until set). Not collective.
  void SetRtol(double rtol) { rtol_ = rtol; }

protected:
  EquilibriumStats      stats_;
  std::function<bool()> interrupt_;
  double                rtol_ = 0; // set by each solver's Setup from its options
};

} // namespace pdshrink
