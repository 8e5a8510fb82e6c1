#pragma once
/// Bond-based peridynamic mechanics with a hygral free stretch (options prefix -mech_), docs/model.md
/// §3; Kilic & Madenci 2010.
///
///   f_ij = c_ij g_ij psi_ij (s_ij - s*_ij) V_j beta_ij e_ij,   s*_ij = h_i + h_j,
///   h = alpha gamma pi/2 on paste points (HalfFreeStretch, materials.h), 0 elsewhere.
///
/// Mechanics is a facade over three parts, each in its own file:
///   BondOperator (bond_operator.h)    bond storage, point groups, the state {u, h}, the force sweep;
///   EquilibriumSolver (equilibrium.h) "equilibrate this bond set under this load", implemented by
///                                     AdrSolver (adr.h), adaptive dynamic relaxation (the default);
///   BondBreaking (breaking.h)         the breaking tests, marks, counts and released energies.
/// The facade keeps the load (body forces, prescribed displacements: MechLoad) and the diagnostics.
///
/// Reproducibility: forces are bitwise identical for any rank count (kernels_bond.h); global sums
/// use double-double accumulation and a double-double MPI reduction (ddsum.h), max norms an exact
/// MPI_MAX, so ADR iteration counts and fields agree across rank counts (MECH_KERNEL_BOTH_ENDS).
#include <functional>
#include <vector>

#include <petscvec.h>

#include "pdshrink/domain.h"
#include "pdshrink/adr.h"
#include "pdshrink/bond_operator.h"
#include "pdshrink/breaking.h"
#include "pdshrink/equilibrium.h"
#include "pdshrink/kernels_mech.h"
#include "pdshrink/materials.h"
#include "pdshrink/mech_options.h"
#include "pdshrink/newton.h"

namespace pdshrink {

/// Mechanics on a Domain. Owns its Vecs; the Domain and Materials must outlive it.
class Mechanics {
public:
  Mechanics()                             = default;
  Mechanics(const Mechanics &)            = delete;
  Mechanics &operator=(const Mechanics &) = delete;
  ~Mechanics();

  /// Build the mechanical CSR (bond coefficients, tables, fictitious mass) from the Domain. Collective.
  /// keep (optional): only specimen points with keep(x) take part (e.g. a sphere cut from a box for
  /// verification); bonds to the other points are dropped and, when the Domain has the surface
  /// correction on, the mechanical correction is recomputed for the kept body (same energy method
  /// as Domain::SurfaceCorrection, so g = 1 in the bulk).
  PetscErrorCode Setup(const Domain &dom, const Materials &mat, const MechOptions &opt, const std::function<bool(const double *x)> &keep = nullptr);

  /// Hygral pressure pi [MPa] per owned point (HygralPressureOf, materials.h: S P for Bishop;
  /// aggregate and shell entries are ignored: h = 0 there). Sets h = HalfFreeStretch(pi), so
  /// s*_ij = alpha gamma (pi_i + pi_j)/2. Collective (ghost update).
  PetscErrorCode SetHygralInput(const double *sp);
  /// Prescribed free stretch per owned point (verification): s*_ij = (s*_i + s*_j)/2. Collective.
  PetscErrorCode SetFreeStretch(const double *s_star);
  /// Uniform free stretch on points where select(x, phase) is true, 0 elsewhere. Collective.
  PetscErrorCode SetFreeStretch(double s_star, const std::function<bool(const double *x, int phase)> &select = nullptr);

  /// Prescribe u_a = value[a] for the components a in `components` (bits 1, 2, 4 = x, y, z) on the
  /// specimen points inside the region. Turns rigid-mode removal off. Not collective.
  PetscErrorCode AddDisplacementBC(const MechRegion &region, unsigned components, const double value[3]);
  /// Add a body-force density b [N/mm^3] on the specimen points inside the region. Not collective.
  PetscErrorCode AddBodyForce(const MechRegion &region, const double b[3]);
  /// Remove all displacement constraints and body forces. Not collective.
  PetscErrorCode ClearLoads();
  /// Number of specimen points (global) inside a region. Collective.
  PetscErrorCode CountPoints(const MechRegion &region, PetscInt64 *n) const;

  /// Interrupt test polled every ADR iteration (e.g. a stop signal); true on any rank stops the
  /// relaxation (and RelaxAndBreak) at the current iterate with reason MECH_INTERRUPTED, which is
  /// not an error. nullptr: never. Not collective.
  void SetInterrupt(std::function<bool()> test) { solver_->SetInterrupt(std::move(test)); }
  /// Relative residual of the next relaxations (ADR, Newton and the Krylov tail); -mech_rtol until
  /// set. Not collective.
  void SetRtol(double rtol)
  {
    adr_.SetRtol(rtol);
    newton_.SetRtol(rtol);
  }
  /// Points whose ADR fictitious mass -mech_adr_stiffness_damping raised (all ranks). Not collective.
  PetscInt64 NumRaisedMass() const { return adr_.NumRaisedMass(); }
  /// Point solves of the ADR's -mech_adr_local so far (all ranks). Not collective.
  PetscInt64 NumLocalSolves() const { return adr_.NumLocalSolves(); }
  /// Points the ADR's -mech_adr_remass made lighter so far (all ranks, per equilibrium). Not collective.
  PetscInt64 NumRemassed() const { return adr_.NumRemassed(); }
  /// The solver of Relax and RelaxAndBreak (nullptr: adaptive dynamic relaxation, the default).
  /// It must outlive its use here; its interrupt test is set by SetInterrupt. Not collective.
  void SetEquilibriumSolver(EquilibriumSolver *solver) { solver_ = solver ? solver : &adr_; }

  /// Set u on owned points (3 per point, nullptr = zero) and update ghosts. Collective.
  PetscErrorCode SetDisplacement(const double *u3);

  /// Equilibrium from the current u (warm start), by adaptive dynamic relaxation unless another
  /// solver is set. A zero load (no free stretch, body force or prescribed displacement) gives
  /// u = 0 at once (MECH_CONVERGED_ZERO_LOAD). Collective. Errors on NaN/Inf (u restored to its
  /// value at entry) and, with error_if_not_converged, on reaching max_it.
  PetscErrorCode Relax();
  /// Break the bonds with s - s* >= s0 of their class (all, or the most over-stretched
  /// break_fraction / break_max of them). n_broken: pairs broken now (global). Collective.
  PetscErrorCode Break(PetscInt64 *n_broken);
  /// Relax; break; re-relax until a pass breaks none or max_passes is hit (reported); with
  /// break_mode during, one relaxation that breaks as it goes (passes = 1). Collective.
  PetscErrorCode RelaxAndBreak(PetscInt *passes, PetscInt64 *n_broken);
  /// Break (irreversibly) every bond for which cut(x_i, x_j) is true: notches, pre-cracks. Collective.
  PetscErrorCode BreakBondsIf(const std::function<bool(const double *xi, const double *xj)> &cut, PetscInt64 *n_broken);

  /// Force density F [N/mm^3] at the current u (body forces included) into Force(). Collective.
  PetscErrorCode EvaluateForce();
  /// EvaluateForce with the breaking test fused into the sweep (what break_mode during with
  /// break_fused does on a check iteration): every intact bond with s - s* >= s0 breaks, and F
  /// excludes it. n_broken: pairs broken now (global). Collective.
  PetscErrorCode EvaluateForceAndBreak(PetscInt64 *n_broken);
  /// Largest bond force density magnitude c g psi |s - s*| V beta over all bonds [N/mm^3]. Collective.
  PetscErrorCode MaxBondForce(double *fmax) const;
  /// Damage D_i (paper Eq 16) and dilatation theta_i of the owned points into d[0..n_owned) and
  /// t[0..n_owned) (ghosts of u current). Not collective.
  void DamageInto(double *d) const;
  void DilatationInto(double *t) const;
  /// The same into Damage()/Dilatation(), Vecs created by the first call (null before it). Collective.
  PetscErrorCode ComputeDamage();
  PetscErrorCode ComputeDilatation();
  /// Total strain energy sum_pairs 1/2 c g psi (s - s*)^2 |xi| V V beta [N mm]. Collective.
  PetscErrorCode StrainEnergy(double *W) const;
  /// Sum over broken pairs of the critical bond energy 1/2 c g s0^2 |xi| V V beta [N mm] (with g)
  /// and without g (bare lattice value). Collective.
  PetscErrorCode BrokenBondEnergy(double *with_g, double *without_g) const;
  /// Total force sum_i F_i V_i [N] transmitted through the plane x_axis = position by the bonds
  /// crossing it (force on the side below from the side above). Collective.
  PetscErrorCode PlaneForce(int axis, double position, double force[3]) const;

  /// Displacement u [mm] in a ghosted bs-3 Vec from Domain::CreateGhostVec(3) (ghosts updated). Collective.
  PetscErrorCode GetDisplacement(Vec u) const;
  /// Displacement [mm] of the local points (owned, then ghosts; 3 per point; ghosts current after
  /// any operation that changes u). u3 holds 3 (n_owned + n_ghost) values. Not collective.
  void LocalDisplacement(double *u3) const;
  /// Half free stretch h_i = s*_i/2 of the local points (owned, then ghosts; s*_ij = h_i + h_j).
  /// h holds n_owned + n_ghost values. Not collective.
  void LocalHalfFreeStretch(double *h) const;
  /// u_a of local point l [mm]. Not collective.
  double Displacement(PetscInt l, int a) const { return op_.State()[4 * l + a]; }
  /// The packed local state {u_x, u_y, u_z, h} per local point, for tests and benchmarks of the
  /// sweep; the layout is the mechanics' own: other code uses the accessors above. Not collective.
  const double *State() const { return op_.State(); }
  /// Force density of owned points (3 per point) from the last evaluation. Not collective.
  const std::vector<double> &Force() const { return op_.Force(); }
  Vec                        Damage() const { return damage_; }
  Vec                        Dilatation() const { return theta_; }

  PetscInt            Iterations() const { return solver_->Stats().iterations; }
  MechConvergedReason Reason() const { return solver_->Stats().reason; }
  double              ResidualNorm() const { return solver_->Stats().residual; }
  double              LoadNorm() const { return solver_->Stats().load; }
  PetscInt64          NumBrokenPairs() const { return brk_.NumBrokenPairs(); }
  /// Set the bits of the broken mechanical bonds over the Domain's CSR bonds (other bits
  /// untouched). Not collective.
  void BrokenDomainBonds(BondBits *domain_broken) const
  {
    for (PetscInt i = 0; i < op_.NumOwned(); ++i)
      op_.ForEachBond(i, [&](int32_t b, int32_t db) {
        if (op_.Broken(i, b)) domain_broken->Set(db);
      });
  }
  PetscInt64 NumBondPairs() const { return op_.NumPairs(); }
  PetscInt64 ForceSweeps() const { return op_.Sweeps(); }
  /// Force sweeps plus matrix-free Krylov products with the bond stiffness (-mech_solver newton):
  /// the machine-independent cost of the mechanics, each about one sweep.
  PetscInt64          OperatorApplications() const { return op_.Sweeps() + newton_.MatVecs(); }
  const NewtonSolver &Newton() const { return newton_; }
  /// Directed mechanical bonds of this rank (sweep work). Not collective.
  PetscInt64 LocalDirectedBonds() const { return op_.LocalDirectedBonds(); }
  /// One force sweep at the current u (no ghost update, no reduction): the benchmark kernel. With
  /// sink, the sweep also tests every intact bond and appends the over-stretched ones (kernels_break.h).
  void ForceSweep(const MechBreakSink *sink = nullptr) { op_.ForceSweep(sink); }
  /// True when the both_ends kernel runs the AVX-512 path (compiled with __AVX512F__ and the rows
  /// are in stencil order). Not collective.
  bool SweepUsesAvx512() const { return op_.SweepUsesAvx512(); }
  /// The force sweep in use (BondOperator::SweepKind). Not collective.
  const char *SweepKind() const { return op_.SweepKind(); }
  /// Directed bonds of this rank swept in point groups (contiguous loads). Not collective.
  PetscInt64 LocalGroupedBonds() const { return op_.LocalGroupedBonds(); }
  /// True when owned point i has every stencil entry as a bond (an interior row). Not collective.
  bool FullRow(PetscInt i) const { return op_.FullRow(i); }
  /// Lane slots of the point groups (bonds plus the k = 0 padding of surface rows and dummy lanes).
  PetscInt64         LocalGroupSlots() const { return op_.LocalGroupSlots(); }
  PetscInt64         LocalSweptEntries() const { return op_.LocalSweptEntries(); }
  PetscInt64         LocalHalfEntries() const { return op_.LocalHalfEntries(); }
  const MechOptions &Options() const { return opt_; }
  /// The parts (for other solvers and diagnostics).
  BondOperator       &Operator() { return op_; }
  const BondOperator &Operator() const { return op_; }
  const MechLoad     &Load() const { return load_; }
  BondBreaking       &Breaking() { return brk_; }

private:
  PetscErrorCode GhostUpdate() { return op_.GhostUpdate(); }
  PetscErrorCode FieldInto(Vec *v, const char *name, void (Mechanics::*into)(double *) const); // *v (created if null) = into

  const Domain      *dom_ = nullptr;
  const Materials   *mat_ = nullptr;
  MechOptions        opt_;
  MPI_Comm           comm_ = MPI_COMM_NULL;
  PetscInt           n_    = 0; // owned points
  BondOperator       op_;
  MechLoad           load_;
  BondBreaking       brk_;
  AdrSolver          adr_;
  NewtonSolver       newton_;
  EquilibriumSolver *solver_ = &adr_;
  Vec                damage_ = nullptr, theta_ = nullptr; // null until ComputeDamage/ComputeDilatation
};

} // namespace pdshrink
