#include "pdshrink/materials.h"

#include <cmath>
#include <cstdio>

#include "pdshrink/config.h"

namespace pdshrink {

const char *const HygralPressures[] = {"bishop", "coussy", "HygralPressure", "HYGRAL_", nullptr};

BondConstants Materials::Constants(double delta, double calibration) const
{
  BondConstants bc;
  const double  d4 = std::pow(delta, 4);
  const double  cp = 12 * paste.E / (M_PI * d4), ca = 12 * agg.E / (M_PI * d4);
  bc.c[BOND_PASTE]      = calibration * cp;
  bc.c[BOND_AGGREGATE]  = calibration * ca;
  bc.c[BOND_ITZ]        = calibration * itz.stiffness_factor * 2 * cp * ca / (cp + ca);
  bc.s0[BOND_PASTE]     = std::sqrt(5 * paste.G0 / (6 * paste.E * delta));
  bc.s0[BOND_AGGREGATE] = std::sqrt(5 * agg.G0 / (6 * agg.E * delta));
  bc.s0[BOND_ITZ]       = itz.strength_factor * bc.s0[BOND_PASTE];
  bc.kappa              = calibration * 6 * paste.k / (M_PI * paste.mu * d4);
  return bc;
}

PetscErrorCode MaterialsProcessOptions(MPI_Comm comm, Materials *mat)
{
  PasteParams     &p = mat->paste;
  AggregateParams &a = mat->agg;
  ItzParams       &z = mat->itz;
  PetscFunctionBeginUser;
  PetscOptionsBegin(comm, "paste_", "Cement paste (paper Table 1)", "");
  PetscCall(PetscOptionsReal("-E", "Young's modulus [MPa], (0, 1e7]", "", p.E, &p.E, nullptr));
  PetscCall(PetscOptionsReal("-nu", "Poisson's ratio [-], [0, 0.5); bond-based PD implies 0.25", "", p.nu, &p.nu, nullptr));
  PetscCall(PetscOptionsReal("-G0", "Energy release rate [N/mm], > 0", "", p.G0, &p.G0, nullptr));
  PetscCall(PetscOptionsReal("-rho", "Density [t/mm^3], > 0", "", p.rho, &p.rho, nullptr));
  PetscCall(PetscOptionsReal("-porosity", "Porosity phi [-], (0, 1)", "", p.phi, &p.phi, nullptr));
  PetscCall(PetscOptionsReal("-biot", "Biot coefficient alpha [-], (phi, 1]", "", p.alpha, &p.alpha, nullptr));
  PetscCall(PetscOptionsReal("-viscosity", "Fluid viscosity mu [MPa s], > 0", "", p.mu, &p.mu, nullptr));
  PetscCall(PetscOptionsReal("-permeability", "Intrinsic permeability k [mm^2], > 0", "", p.k, &p.k, nullptr));
  PetscCall(PetscOptionsReal("-Kf", "Fluid bulk modulus [MPa], > 0", "", p.Kf, &p.Kf, nullptr));
  PetscCall(PetscOptionsReal("-Ks", "Solid-grain bulk modulus [MPa], > 0 (K/(1-alpha) = 27000 at defaults)", "", p.Ks, &p.Ks, nullptr));
  PetscCall(PetscOptionsReal("-gamma_factor", "gamma = factor (1-2nu)/E: 3 (the scenes' reading, docs/model.md §8.1) or 1 [-], (0, 10]", "", p.gamma_factor, &p.gamma_factor, nullptr));
  PetscCall(PetscOptionsEnum("-hygral_pressure", "Pressure in the hygral stretch: bishop S P, or coussy int_0^P S dP'", "", HygralPressures, (PetscEnum)p.hygral, (PetscEnum *)&p.hygral, nullptr));
  PetscOptionsEnd();
  PetscOptionsBegin(comm, "agg_", "Aggregate (elastic, impermeable; paper Table 1)", "");
  PetscCall(PetscOptionsReal("-E", "Young's modulus [MPa], (0, 1e7]", "", a.E, &a.E, nullptr));
  PetscCall(PetscOptionsReal("-nu", "Poisson's ratio [-], [0, 0.5)", "", a.nu, &a.nu, nullptr));
  PetscCall(PetscOptionsReal("-G0", "Energy release rate [N/mm], > 0", "", a.G0, &a.G0, nullptr));
  PetscCall(PetscOptionsReal("-rho", "Density [t/mm^3], > 0", "", a.rho, &a.rho, nullptr));
  PetscOptionsEnd();
  PetscOptionsBegin(comm, "itz_", "Interfacial transition zone bonds", "");
  PetscCall(PetscOptionsReal("-stiffness_factor", "ITZ micromodulus over the harmonic mean of paste and aggregate [-], (0, 10]", "", z.stiffness_factor, &z.stiffness_factor, nullptr));
  PetscCall(PetscOptionsReal("-strength_factor", "ITZ critical stretch over the paste's [-], (0, 10]", "", z.strength_factor, &z.strength_factor, nullptr));
  PetscOptionsEnd();
  PetscCall(CheckRange(comm, "-paste_E", p.E, "(0, 1e7]", "MPa"));
  PetscCall(CheckRange(comm, "-paste_nu", p.nu, "[0, 0.5)"));
  PetscCall(CheckRange(comm, "-paste_G0", p.G0, "(0, inf)", "N/mm"));
  PetscCall(CheckRange(comm, "-paste_rho", p.rho, "(0, inf)", "t/mm^3"));
  PetscCall(CheckRange(comm, "-paste_porosity", p.phi, "(0, 1)"));
  {
    char iv[64];
    std::snprintf(iv, sizeof iv, "(%.17g, 1]", p.phi);
    PetscCall(CheckRange(comm, "-paste_biot", p.alpha, iv, "", "the Biot coefficient exceeds the porosity -paste_porosity"));
  }
  PetscCall(CheckRange(comm, "-paste_viscosity", p.mu, "(0, inf)", "MPa s"));
  PetscCall(CheckRange(comm, "-paste_permeability", p.k, "(0, inf)", "mm^2"));
  PetscCall(CheckRange(comm, "-paste_Kf", p.Kf, "(0, inf)", "MPa"));
  PetscCall(CheckRange(comm, "-paste_Ks", p.Ks, "(0, inf)", "MPa"));
  PetscCall(CheckRange(comm, "-paste_gamma_factor", p.gamma_factor, "(0, 10]"));
  PetscCall(CheckRange(comm, "-agg_E", a.E, "(0, 1e7]", "MPa"));
  PetscCall(CheckRange(comm, "-agg_nu", a.nu, "[0, 0.5)"));
  PetscCall(CheckRange(comm, "-agg_G0", a.G0, "(0, inf)", "N/mm"));
  PetscCall(CheckRange(comm, "-agg_rho", a.rho, "(0, inf)", "t/mm^3"));
  PetscCall(CheckRange(comm, "-itz_stiffness_factor", z.stiffness_factor, "(0, 10]"));
  PetscCall(CheckRange(comm, "-itz_strength_factor", z.strength_factor, "(0, 10]"));
  PetscFunctionReturn(0);
}

} // namespace pdshrink
