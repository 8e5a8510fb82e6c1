#pragma once
/// Drying-boundary treatment of the flow (option -flow_boundary, docs/model.md §4.5). Pure math and
/// geometry: no PETSc objects, no MPI.
///
///   shell         every paste-shell bond sees the shell point at P_env: the ambient pressure is
///                 imposed over a whole horizon outside the specimen, a first-order boundary layer
///                 (the drying face acts as if it sat ~delta/4 outside the specimen).
///   surface       the ambient pressure sits where the bond crosses the specimen surface, at the
///                 fraction theta of the bond from its paste end (linear extrapolation through that
///                 point: a_ij -> a_ij/theta, exact for linear fields at a plane face), and the bond
///                 carries the exact steady 1D flux of that piece, a_ij/theta [phi(P_env) - phi(P_i)],
///                 with the Kirchhoff potential phi(P) = int k_r dP (dphi/dP = k_r, so the Newton
///                 Jacobian is a_ij k_r(P_i)/theta exactly). The dry skin at RH 50 % is far thinner
///                 than dx; its conductance is the integral of k_r, not a mean of the two ends.
///   surface_mean  the same crossing point, the bond k_r by -flow_kr_average (for comparison).
#include <cmath>
#include <vector>

#include "pdshrink/kernels_flow.h"
#include "pdshrink/specimen.h"

namespace pdshrink {

enum FlowBoundary { FLOW_BOUNDARY_SHELL, FLOW_BOUNDARY_SURFACE, FLOW_BOUNDARY_SURFACE_MEAN };
extern const char *const FlowBoundaries[];

/// Smallest crossing fraction used: a paste point on (or within theta_min |xi| of) the surface gets
/// at most 1/theta_min times its shell-bond conductance.
constexpr double kSurfaceThetaMin = 0.1;

/// Fraction t in [0, 1] of the segment from xi (inside the specimen) to xj (outside) at which it
/// leaves the specimen (cylinder or box, both convex): the smallest exit parameter of the lateral
/// face / the planes. Not collective.
double SurfaceCrossingFraction(const Specimen &s, const double xi[3], const double xj[3]);

/// Kirchhoff potential of the relative permeability, Phi(q) = int_0^q k_r(p_c) dp_c [MPa] (q = p_c
/// >= 0; Phi(q < 0) = q since k_r = 1 when saturated), so phi(P) = -Phi(-P) has dphi/dP = k_r(P).
/// Same scheme as WaterContent: Phi = q for q <= q0 = 1e-14 MPa (k_r = 1 - O((eps q)^(nm)),
/// relative error < 1e-12 there), then panels [q0 r^i, q0 r^(i+1)], r = sqrt(2), cumulative sums
/// tabulated at construction and one 8-point Gauss-Legendre partial panel per call (the branch
/// point of q^n at 0 lies 5.83 half-widths from each panel centre: ~1e-17 relative per panel).
/// Cost: 8 k_r evaluations per call. Construct once; not collective.
class KirchhoffPotential {
public:
  explicit KirchhoffPotential(const RetentionParams &rp = {}) : rp_(rp)
  {
    edge_.resize(kPanels + 1);
    cum_.resize(kPanels + 1);
    for (int i = 0; i <= kPanels; ++i) edge_[i] = std::ldexp(kQ0, i / 2) * (i % 2 ? kSqrt2 : 1.0);
    cum_[0] = kQ0;
    for (int i = 0; i < kPanels; ++i) cum_[i + 1] = cum_[i] + Panel(edge_[i], edge_[i + 1]);
  }

  /// Phi(q) [MPa].
  double operator()(double q) const
  {
    if (!(q > kQ0)) return q; // also NaN
    if (!std::isfinite(q)) return q;
    double a, s;
    if (q >= edge_[kPanels]) {
      a = edge_[kPanels], s = cum_[kPanels];
      while (kSqrt2 * a <= q) s += Panel(a, kSqrt2 * a), a *= kSqrt2;
    } else {
      int i = (int)(2.0 * std::log2(q / kQ0));
      if (i < 0) i = 0;
      if (i > kPanels - 1) i = kPanels - 1;
      while (i > 0 && edge_[i] > q) --i; // guard the rounding of log2
      while (edge_[i + 1] <= q) ++i;
      a = edge_[i], s = cum_[i];
    }
    return s + Panel(a, q);
  }

private:
  static constexpr double kQ0     = 1e-14;
  static constexpr int    kPanels = 180; // up to q0 2^90 = 1.2e13 MPa
  static constexpr double kSqrt2  = 1.41421356237309504880;

  double Panel(double a, double b) const
  {
    static constexpr double xi[4] = {0.960289856497536231684, 0.796666477413626739592, 0.525532409916328985818, 0.183434642495649804939};
    static constexpr double wi[4] = {0.101228536290376259153, 0.222381034453374470544, 0.313706645877887287338, 0.362683783378361982965};
    const double            c = 0.5 * (a + b), h = 0.5 * (b - a);
    double                  s = 0;
    for (int k = 0; k < 4; ++k) s += wi[k] * (RelativePermeability(rp_, c - h * xi[k]) + RelativePermeability(rp_, c + h * xi[k]));
    return h * s;
  }

  RetentionParams     rp_;
  std::vector<double> edge_, cum_;
};

} // namespace pdshrink
