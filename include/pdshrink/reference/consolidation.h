#pragma once
/// 1D linear consolidation (Terzaghi's series) of a column of length L whose two ends are held at
/// the pressure Pb from t = 0, saturated at P = 0 before (both ends drained; by symmetry the same
/// as a column of length L/2 drained at one end and sealed at the other):
///
///   P(x, t) = Pb [1 - sum_{k odd} 4/(k pi) sin(k pi x/L) exp(-k^2 pi^2 D t/L^2)],
///   mean P  = Pb [1 - sum_{k odd} 8/(k pi)^2 exp(-k^2 pi^2 D t/L^2)],
///
/// with the consolidation coefficient D = (k/mu)/C_eff. In a poroelastic body whose total stress
/// stays zero (a free body whose pore pressure varies slowly over its smallest dimension) the
/// volumetric strain follows the pressure, theta = alpha P/K, so the fluid content is
/// zeta = C P + alpha theta = (C + alpha^2/K) P and C_eff = C + alpha^2/K: the consolidation
/// equation of the coupled problem is a diffusion equation (docs/model.md §5.2; Coussy 2004, §4.3).
/// Header-only, no PETSc. Used by tests/mpi/test_coupled_consolidation.cpp.
#include <cmath>

namespace pdshrink::reference {

struct Consolidation1D {
  double L  = 1; // column length [mm]
  double D  = 1; // consolidation coefficient [mm^2/s]
  double Pb = 1; // boundary pressure [MPa]

  /// Pressure at 0 <= x <= L, t > 0 [MPa]. Terms are summed until exp(...) < 1e-17 (their sum is
  /// then below 1e-16 |Pb|) or 200,000 odd terms (x within ~1e-5 L of an end at t ~ 1e-9 L^2/D).
  double Pressure(double x, double t) const
  {
    double s = 0;
    for (int k = 1; k < 400000; k += 2) {
      const double kk = (double)k * k, e = std::exp(-kk * M_PI * M_PI * D * t / (L * L));
      if (e < 1e-17) break;
      s += 4 / (k * M_PI) * std::sin(k * M_PI * x / L) * e;
    }
    return Pb * (1 - s);
  }
  /// Mean pressure over the column [MPa] (the consolidated fraction times Pb).
  double MeanPressure(double t) const
  {
    double s = 0;
    for (int k = 1; k < 400000; k += 2) {
      const double kk = (double)k * k, e = std::exp(-kk * M_PI * M_PI * D * t / (L * L));
      if (e < 1e-17) break;
      s += 8 / (kk * M_PI * M_PI) * e;
    }
    return Pb * (1 - s);
  }
};

} // namespace pdshrink::reference
