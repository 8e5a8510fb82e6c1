#pragma once
/// Material parameters (options prefixes -paste_, -agg_, -itz_), paper Table 1, docs/model.md §1.1 units:
/// mm, s, N, MPa, tonne/mm^3. Derived PD constants per bond class are computed here once.
#include "pdshrink/domain.h"
#include "pdshrink/kernels_flow.h"

namespace pdshrink {

enum HygralPressure { HYGRAL_BISHOP, HYGRAL_COUSSY };
extern const char *const HygralPressures[];

struct PasteParams {
  double         E            = 15000;   // Young's modulus [MPa]
  double         nu           = 0.25;    // Poisson's ratio [-]
  double         G0           = 0.03;    // energy release rate [N/mm]
  double         rho          = 1.53e-9; // density [t/mm^3]
  double         phi          = 0.35;    // porosity [-]
  double         alpha        = 0.63;    // Biot coefficient [-]
  double         mu           = 1e-9;    // fluid viscosity [MPa s]
  double         k            = 1e-14;   // intrinsic permeability [mm^2]
  double         Kf           = 2200;    // fluid bulk modulus [MPa]
  double         Ks           = 27000;   // solid-grain bulk modulus [MPa] (= K/(1-alpha))
  double         gamma_factor = 1;       // gamma = gamma_factor (1 - 2 nu)/E (docs/model.md §8.1: 1 or 3)
  HygralPressure hygral       = HYGRAL_BISHOP;
  double         K() const { return E / (3 * (1 - 2 * nu)); }
  double         Gamma() const { return gamma_factor * (1 - 2 * nu) / E; }
};

struct AggregateParams {
  double E = 68000, nu = 0.25, G0 = 0.5, rho = 2.5e-9;
};

struct ItzParams {
  double stiffness_factor = 1.0; // c_i = harmonic mean of c_p, c_a times this
  double strength_factor  = 0.5; // s0_i = this times s0_p
};

/// Micromodulus [N/mm^6... i.e. MPa/mm^4 per unit stretch] and critical stretch per bond class,
/// calibration included.
struct BondConstants {
  double c[3]  = {0, 0, 0}; // indexed by BondClass
  double s0[3] = {0, 0, 0};
  double kappa = 0; // flow micro-permeability 6k/(pi mu delta^4), calibrated [1/(MPa s mm^2)]
};

struct Materials {
  PasteParams     paste;
  AggregateParams agg;
  ItzParams       itz;
  /// Constants for a lattice of horizon delta with the given calibration factor.
  BondConstants Constants(double delta, double calibration) const;
};

/// The hygral law (docs/model.md §3.3), the one place it is computed: a paste point at liquid
/// pressure P [MPa] and saturation S [-] has the hygral pressure
///   pi = S P                                   (Bishop, -paste_hygral_pressure bishop)
///   pi = int_0^P S dP' = -int_0^{-P} S dp_c    (Coussy, for P < 0; pi = P for P >= 0)
/// and the half free stretch h = alpha gamma pi/2, gamma = gamma_factor (1 - 2 nu)/E, so the free
/// stretch of a bond is s*_ij = h_i + h_j = alpha gamma (pi_i + pi_j)/2 (0 at aggregate points).
/// wc: the water content of the flow's retention curve (its integral I_1 serves Coussy).
inline double HygralPressureOf(const PasteParams &p, const WaterContent &wc, double P, double S)
{
  if (p.hygral != HYGRAL_COUSSY) return S * P;
  if (P >= 0) return P;
  double I1 = 0, I2 = 0;
  wc.Integrals(-P, &I1, &I2);
  return -I1;
}

/// Half free stretch h = alpha gamma pi/2 [-] of a paste point of hygral pressure pi [MPa].
inline double HalfFreeStretch(const PasteParams &p, double pi) { return 0.5 * p.alpha * p.Gamma() * pi; }

/// Read -paste_*, -agg_*, -itz_* options with range checks. Collective.
PetscErrorCode MaterialsProcessOptions(MPI_Comm comm, Materials *mat);

} // namespace pdshrink
