#pragma once
/// Bond-based peridynamic mechanics with a hygral free stretch, solved by adaptive dynamic
/// relaxation (options prefix -mech_). MODEL.md "Mechanics"; Kilic & Madenci 2010.
///
///   f_ij = c_ij g_ij psi_ij (s_ij - s*_ij) V_j beta_ij e_ij,   s*_ij = alpha gamma (S_i P_i + S_j P_j)/2
///   lambda_i = SF/4 sum_j c_ij g_ij beta_ij V_j/|xi_ij|                (fictitious mass, Dt = 1)
///   v^{n+1/2} = [(2 - c^n) v^{n-1/2} + 2 F^n/lambda]/(2 + c^n),  u^{n+1} = u^n + v^{n+1/2}
///   c^n = 2 sqrt(u K u / u u),  K_k = -(F^n_k - F^{n-1}_k)/(lambda_k v^{n-1/2}_k)   (dofs with v != 0)
/// Converged when max_k |F_k| (free dofs, the max norm) <= rtol max_k |F_k(u_ref)| at two successive
/// iterates (or at the start), u_ref = the prescribed displacements and zero elsewhere (for a free
/// specimen: the hygral load at u = 0).
/// A free specimen (no displacement constraint) has its rigid translation and rotation removed.
///
/// Reproducibility: forces are bitwise identical for any rank count (kernels_mech.h); global sums
/// use double-double accumulation and a double-double MPI reduction, max norms an exact MPI_MAX,
/// so ADR iteration counts and fields agree across rank counts (MECH_KERNEL_BOTH_ENDS).
#include <functional>
#include <vector>

#include <petscvec.h>

#include "pdshrink/domain.h"
#include "pdshrink/kernels_mech.h"
#include "pdshrink/materials.h"

namespace pdshrink {

/// both_ends: each bond from both ends, AVX-512 when compiled with it (rsqrt + Newton), else the
/// portable kernel; both_ends_portable: the portable C kernel always (exact sqrt and division);
/// pair_once: each owned pair once (not bitwise partition-independent).
enum MechKernel { MECH_KERNEL_BOTH_ENDS, MECH_KERNEL_PAIR_ONCE, MECH_KERNEL_BOTH_ENDS_PORTABLE };
extern const char *const MechKernels[];

/// passes: relax to rtol, break, re-relax from the broken state until a pass breaks none;
/// during: one ADR run that breaks on the current iterate every break_interval iterations once the
/// residual is below break_rtol x load, and stops at rtol only when a check there breaks none.
/// With break_fused the test runs inside that iteration's force sweep (no extra sweeps).
enum MechBreakMode { MECH_BREAK_PASSES, MECH_BREAK_DURING };
extern const char *const MechBreakModes[];

enum MechConvergedReason {
  MECH_CONVERGED_ITERATING = 0,
  MECH_CONVERGED_RTOL      = 2,
  MECH_CONVERGED_ZERO_LOAD = 3,
  MECH_DIVERGED_MAX_IT     = -3,
  MECH_DIVERGED_NANORINF   = -9,
  MECH_INTERRUPTED         = -10, // the interrupt test (SetInterrupt) was true on some rank: u is an iterate
};
const char *MechConvergedReasonName(MechConvergedReason r);

/// Mechanics solver options (prefix -mech_).
struct MechOptions {
  double     rtol           = 1e-6;   // relative residual (max norm) [-], (0, 1)
  PetscInt   max_it         = 200000; // ADR iterations per relaxation [-], >= 1
  double     sf             = 1.1;    // fictitious-mass safety factor [-], >= 1.02
  PetscBool  monitor        = PETSC_FALSE;
  PetscInt   monitor_every  = 1;      // print every n-th iteration [-], >= 1
  PetscBool  converged_reason = PETSC_FALSE;
  PetscBool  error_if_not_converged = PETSC_TRUE;
  PetscInt   max_passes     = 100;    // relax/break passes per RelaxAndBreak [-], >= 1
  double     break_fraction = 1.0;    // fraction of the over-stretched bonds broken per pass [-], (0, 1]
  PetscInt   break_max      = 0;      // at most this many pairs per pass, 0 = no limit [-]
  MechBreakMode break_mode  = MECH_BREAK_DURING;
  double     break_rtol     = 1e-2;   // during: break only once the residual is below this x load [-], [rtol, 1]
  PetscInt   break_interval = 1;      // during: ADR iterations between break checks [-], >= 1
  PetscBool  break_fused    = PETSC_TRUE; // during: test bonds inside the force sweep of a check iteration
  PetscBool  point_groups   = PETSC_TRUE; // both_ends AVX-512: sweep groups of 8 x-consecutive points with contiguous loads
  PetscBool  remove_rigid   = PETSC_TRUE; // remove rigid modes when no displacement is prescribed
  MechKernel kernel         = MECH_KERNEL_BOTH_ENDS;
};

/// Read -mech_* options and check their ranges. Collective.
PetscErrorCode MechProcessOptions(MPI_Comm comm, MechOptions *opt);

/// Axis-aligned box region [lo, hi] (closed) in reference coordinates [mm].
struct MechRegion {
  double lo[3] = {-1e300, -1e300, -1e300}, hi[3] = {1e300, 1e300, 1e300};
  bool   Contains(const double x[3]) const
  {
    return x[0] >= lo[0] && x[0] <= hi[0] && x[1] >= lo[1] && x[1] <= hi[1] && x[2] >= lo[2] && x[2] <= hi[2];
  }
};

/// Mechanics on a Domain. Owns its Vecs; the Domain and Materials must outlive it.
class Mechanics {
public:
  Mechanics() = default;
  Mechanics(const Mechanics &) = delete;
  Mechanics &operator=(const Mechanics &) = delete;
  ~Mechanics();

  /// Build the mechanical CSR (bond coefficients, tables, fictitious mass) from the Domain. Collective.
  /// keep (optional): only specimen points with keep(x) take part (e.g. a sphere cut from a box for
  /// verification); bonds to the other points are dropped and, when the Domain has the surface
  /// correction on, the mechanical correction is recomputed for the kept body (same energy method
  /// as Domain::SurfaceCorrection, so g = 1 in the bulk).
  PetscErrorCode Setup(const Domain &dom, const Materials &mat, const MechOptions &opt, const std::function<bool(const double *x)> &keep = nullptr);

  /// Hygral input S P [MPa] per owned point (aggregate and shell entries are ignored: S P = 0
  /// there). Sets s*_ij = alpha gamma (S_i P_i + S_j P_j)/2. Collective (ghost update).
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
  void SetInterrupt(std::function<bool()> test) { interrupt_ = std::move(test); }

  /// Set u on owned points (3 per point, nullptr = zero) and update ghosts. Collective.
  PetscErrorCode SetDisplacement(const double *u3);

  /// Adaptive dynamic relaxation to equilibrium from the current u (warm start). Collective.
  /// Errors on NaN/Inf (u restored to its value at entry) and, with error_if_not_converged, on
  /// reaching max_it.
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
  /// Damage D_i (paper Eq 16) and dilatation theta_i of owned points into Damage()/Dilatation(). Collective.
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
  /// Local state {u_x, u_y, u_z, h} per local point (owned, then ghosts); h = s*_i/2. Not collective.
  const double *State() const { return u4_.data(); }
  /// Force density of owned points (3 per point) from the last evaluation. Not collective.
  const std::vector<double> &Force() const { return f_; }
  Vec Damage() const { return damage_; }
  Vec Dilatation() const { return theta_; }

  PetscInt            Iterations() const { return iterations_; }
  MechConvergedReason Reason() const { return reason_; }
  double              ResidualNorm() const { return residual_; }
  double              LoadNorm() const { return load_norm_; }
  PetscInt64          NumBrokenPairs() const { return n_broken_total_; }
  /// Mark the broken mechanical bonds in an array over the Domain's CSR bonds (1 = broken; other
  /// entries untouched). Not collective.
  void BrokenDomainBonds(uint8_t *domain_broken) const
  {
    for (size_t b = 0; b < broken_.size(); ++b)
      if (broken_[b]) domain_broken[domain_bond_[b]] = 1;
  }
  PetscInt64          NumBondPairs() const { return n_pairs_; }
  PetscInt64          ForceSweeps() const { return sweeps_; }
  /// Directed mechanical bonds of this rank (sweep work). Not collective.
  PetscInt64 LocalDirectedBonds() const { return (PetscInt64)partner_.size(); }
  /// One force sweep at the current u (no ghost update, no reduction): the benchmark kernel. With
  /// sink, the sweep also tests every intact bond and appends the over-stretched ones (kernels_mech.h).
  void ForceSweep(const MechBreakSink *sink = nullptr);
  /// True when the both_ends kernel runs the AVX-512 path (compiled with __AVX512F__ and the rows
  /// are in stencil order). Not collective.
  bool SweepUsesAvx512() const;
  /// Directed bonds of this rank swept in point groups (contiguous loads). Not collective.
  PetscInt64 LocalGroupedBonds() const { return grp_bonds_; }
  /// True when owned point i has every stencil entry as a bond (an interior row). Not collective.
  bool FullRow(PetscInt i) const { return start_[i + 1] - start_[i] == rowtab_n_; }
  /// Lane slots of the point groups (bonds plus the k = 0 padding of surface rows and dummy lanes).
  PetscInt64 LocalGroupSlots() const { return (PetscInt64)grp_k_.size(); }
  const MechOptions &Options() const { return opt_; }

private:
  PetscErrorCode GhostUpdate();
  /// EvaluateForce with the breaking test fused into the sweep: the bonds that reach s0 break now
  /// (local directed count in *n_dir), and F excludes them. Not collective.
  PetscErrorCode EvaluateForceBreaking(PetscInt64 *n_dir);
  /// One force sweep (with the fused breaking test when sink is set), body forces, log event.
  PetscErrorCode EvaluateForceSink(const MechBreakSink *sink);
  /// True when RelaxBreaking tests bonds inside the force sweep (break_mode during, break_fused,
  /// all over-stretched bonds broken, a both_ends kernel).
  bool           FusedBreaking() const;
  /// Mark CSR bond b broken (k = 0) and add its critical energy to the broken-bond sums.
  void           MarkBroken(int32_t b);
  /// k of bond b of row i becomes 0 (broken), in the CSR and in the point-group copy.
  void           ZeroBond(PetscInt i, int32_t b);
  /// Find the point groups (MechPointGroups) and the remaining rows. Not collective.
  void           BuildPointGroups();
  /// Copy u4 into the structure-of-arrays state in lattice order (before a grouped sweep).
  void           FillGroupState();
  PetscErrorCode AdrAllreduce(double *red) const;
  PetscErrorCode ProjectRigid(double *v) const;
  PetscErrorCode ReferenceLoadNorm(double *norm);
  double         LocalMaxNorm(const double *f, bool *bad) const;
  void           RebuildHalf();
  PetscErrorCode KeptSurfaceCorrection(const std::vector<uint8_t> &kept, std::vector<double> *g) const;

  const Domain    *dom_ = nullptr;
  const Materials *mat_ = nullptr;
  MechOptions      opt_;
  BondConstants    bc_;
  MPI_Comm         comm_ = MPI_COMM_NULL;
  PetscInt         n_ = 0, n_local_ = 0; // owned, owned + ghosts

  // Mechanical CSR over owned points (MECH bonds only), rows in the Domain's stencil order.
  std::vector<int32_t> start_, partner_;
  std::vector<uint8_t> stencil_, cls_, broken_;
  std::vector<float>   k_, g_;
  std::vector<int32_t> domain_bond_; // index of the bond in the Domain's CSR
  // Half CSR (partner > i) for the once-per-pair kernel.
  std::vector<int32_t> hstart_, hpartner_, hbond_;
  std::vector<uint8_t> hstencil_;
  std::vector<float>   hk_;

  std::vector<double> tab_;      // 4 per stencil entry: xi, 1/|xi|
  std::vector<double> rowtab_;   // the same, structure of arrays padded to kMechLanes (MechRowTable)
  int32_t             rowtab_n_ = -1;
  std::vector<double> u4_;       // 4 per local point: u, h (storage of state_)
  std::vector<double> f_, f_prev_, f_local_, v_, lambda_, scratch_;
  std::vector<double> body_, u_bc_, u_save_;
  std::function<bool()> interrupt_;
  // Point groups (AVX-512 both_ends): lattice order of the local points, the groups and the rows
  // swept by the row kernel (all others).
  std::vector<int32_t> lex_pos_;                  // local point -> slot of the lattice-ordered state copy
  std::vector<double>  soa_;                      // 4 arrays of n_local + 8: u_x, u_y, u_z, h
  std::vector<int32_t> grp_rows_, grp_self_, grp_base_, rest_rows_;
  std::vector<float>   grp_k_;
  std::vector<uint8_t> grp_cls_;
  std::vector<uint8_t> oct_;                      // stencil octets per row (MechStencilOctets), empty when rows are not in stencil order
  const uint8_t       *oct() const { return oct_.empty() ? nullptr : oct_.data(); }
  std::vector<int32_t> row_group_;                // per owned row: 8 g + lane, or -1
  size_t               soa_n_ = 0;
  PetscInt64           grp_bonds_ = 0;               // directed bonds held by the groups
  std::vector<int32_t> newly_broken_; // fused breaking: CSR bonds broken by the last sweep (capacity kept)
  std::vector<uint8_t> fixed_;   // per owned dof: 1 = prescribed or not a mechanical dof
  std::vector<uint8_t> active_;  // per owned point: specimen point with mechanical bonds
  std::vector<uint8_t> fmask_, amask_; // ADR lane masks of free dofs and active points (AdrLaneMasks), set per Relax
  bool   has_bc_ = false;
  /// Relax; with breaking, break on the iterate as it relaxes (break_mode during). Collective.
  PetscErrorCode RelaxBreaking(bool breaking, PetscInt64 *n_broken);
  double xbar_[3] = {0, 0, 0}, jinv_[9] = {0};
  PetscInt64 n_active_ = 0, n_pairs_ = 0, n_broken_total_ = 0, sweeps_ = 0;
  double  broken_energy_[2] = {0, 0}; // local directed sums, with and without g
  PetscInt iterations_ = 0;
  MechConvergedReason reason_ = MECH_CONVERGED_ITERATING;
  double residual_ = 0, load_norm_ = 0;
  Vec    state_ = nullptr, damage_ = nullptr, theta_ = nullptr;
  MPI_Op dd_op_ = MPI_OP_NULL;
};

} // namespace pdshrink
