#include "pdshrink/flow_boundary.h"

#include <algorithm>
#include <cmath>

namespace pdshrink {

const char *const FlowBoundaries[] = {"shell", "surface", "surface_mean", "FlowBoundary", "FLOW_BOUNDARY_", nullptr};

namespace {
/// Exit parameter of p(t) = a + t d from the slab lo <= p <= hi (p(0) inside): +inf when d = 0.
inline double ExitSlab(double a, double d, double lo, double hi)
{
  if (d > 0) return (hi - a) / d;
  if (d < 0) return (lo - a) / d;
  return INFINITY;
}
} // namespace

double SurfaceCrossingFraction(const Specimen &s, const double xi[3], const double xj[3])
{
  const double d[3] = {xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]};
  double       t    = ExitSlab(xi[2], d[2], 0.0, s.ZLength());
  if (s.type == SPECIMEN_CYLINDER) {
    // |a + t b|^2 = R^2 with |a| <= R: the non-negative root.
    const double R = s.Radius(), bb = d[0] * d[0] + d[1] * d[1], ab = xi[0] * d[0] + xi[1] * d[1];
    const double c = xi[0] * xi[0] + xi[1] * xi[1] - R * R;
    if (bb > 0) {
      const double disc = std::max(0.0, ab * ab - bb * c);
      // Stable form of (-ab + sqrt(disc))/bb.
      const double tr = ab > 0 ? -c / (ab + std::sqrt(disc)) : (-ab + std::sqrt(disc)) / bb;
      t               = std::min(t, tr);
    }
  } else {
    t = std::min(t, ExitSlab(xi[0], d[0], 0.0, s.lx));
    t = std::min(t, ExitSlab(xi[1], d[1], 0.0, s.ly));
  }
  return std::clamp(t, 0.0, 1.0);
}

} // namespace pdshrink
