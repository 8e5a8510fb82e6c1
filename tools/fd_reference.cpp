// Fine 1D finite-volume reference for nonlinear drying of homogeneous paste (include/pdshrink/reference/fd_reference.h).
// Prints CSV to stdout: t [s], mass loss per unit volume W0 - mean W [-], time-integrated outflow [-],
// depths [mm] from the drying face where the local loss (W0 - W)/(W0 - W_env) falls to 0.9, 0.5, 0.01;
// with --profile, the profile P(r) (or P(x)) at each output time after the summary.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "pdshrink/reference/fd_reference.h"

using namespace pdshrink;

namespace {

const char help[] = "fd_reference: 1D reference for drying of homogeneous paste, mixed-form backward Euler + Newton.\n"
                    "  dW(P)/dt = (1/r^j) d/dr(r^j k k_r(P)/mu dP/dr), P(R) = P_env = 135.05 MPa*ln(RH) (at 293.15 K), P(r,0) = P0\n"
                    "  j = 1: cylinder with sealed ends (lateral drying); j = 0: slab x in [0,L] drying at x = 0, sealed at L.\n"
                    "Options (units mm, s, MPa):\n"
                    "  --geometry cylinder|slab   (cylinder)\n"
                    "  --length L                 cylinder radius or slab thickness [mm] (4.5)\n"
                    "  --cells N                  finite-volume cells (2000)\n"
                    "  --grading G                largest/smallest cell, smallest at the drying face (1000)\n"
                    "  --rh RH --temperature T    face relative humidity [-] (0.5) and temperature [K] (293.15)\n"
                    "  --p0 P0                    initial pressure [MPa] (0)\n"
                    "  --k K --mu MU              permeability [mm^2] (1e-14), viscosity [MPa s] (1e-9)\n"
                    "  --kr-average arithmetic|harmonic|upwind   face k_r (arithmetic)\n"
                    "  --dt-initial DT --dt-rel F --ds-max DS --dt-max DTMAX   step control: first step [s] (1e-8),\n"
                    "                             dt <= F t (0.02), max |dS| per step (0.02), dt <= DTMAX [s] (200)\n"
                    "  --times t1,t2,...          output times [s] (60,300,600,1800,3600,7200,18000)\n"
                    "  --profile                  also print P at the cell centres at each output time\n"
                    "  --richardson               also run at dt-rel/2, ds-max/2 and print 2 M(dt/2) - M(dt) (backward Euler\n"
                    "                             is first order in time; the space error is ~1e-6 at 1000 cells)\n"
                    "  --help\n"
                    "Example: fd_reference --cells 1000 --richardson --times 1800,3600,18000 --profile\n";

std::vector<double> ParseList(const char *s)
{
  std::vector<double> v;
  const char         *p = s;
  while (*p) {
    char *end;
    v.push_back(std::strtod(p, &end));
    if (end == p) break;
    p = (*end == ',') ? end + 1 : end;
  }
  return v;
}

} // namespace

int main(int argc, char **argv)
{
  fdref::FdOptions    o;
  double              rh = 0.5, T = 293.15;
  bool                profile = false, richardson = false;
  std::vector<double> times = {60, 300, 600, 1800, 3600, 7200, 18000};
  for (int i = 1; i < argc; ++i) {
    const std::string a    = argv[i];
    auto              next = [&]() -> const char              *{
      if (i + 1 >= argc) {
        std::fprintf(stderr, "fd_reference: option %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::fputs(help, stdout);
      return 0;
    } else if (a == "--geometry") {
      const std::string g = next();
      if (g == "cylinder") o.geometry = fdref::FD_CYLINDER;
      else if (g == "slab") o.geometry = fdref::FD_SLAB;
      else {
        std::fprintf(stderr, "fd_reference: --geometry must be cylinder or slab, got %s\n", g.c_str());
        return 2;
      }
    } else if (a == "--length") o.length = std::atof(next());
    else if (a == "--cells") o.cells = std::atoi(next());
    else if (a == "--grading") o.grading = std::atof(next());
    else if (a == "--rh") rh = std::atof(next());
    else if (a == "--temperature") T = std::atof(next());
    else if (a == "--p0") o.P0 = std::atof(next());
    else if (a == "--k") o.k = std::atof(next());
    else if (a == "--mu") o.mu = std::atof(next());
    else if (a == "--dt-initial") o.dt_initial = std::atof(next());
    else if (a == "--dt-rel") o.dt_rel = std::atof(next());
    else if (a == "--ds-max") o.dS_max = std::atof(next());
    else if (a == "--dt-max") o.dt_max = std::atof(next());
    else if (a == "--times") times = ParseList(next());
    else if (a == "--profile") profile = true;
    else if (a == "--richardson") richardson = true;
    else if (a == "--kr-average") {
      const std::string v = next();
      int               k = 0;
      for (; k < 3 && v != KrAverages[k]; ++k) {
      }
      if (k == 3) {
        std::fprintf(stderr, "fd_reference: --kr-average must be arithmetic, harmonic or upwind, got %s\n", v.c_str());
        return 2;
      }
      o.kr_average = (KrAverage)k;
    } else {
      std::fprintf(stderr, "fd_reference: unknown option %s (see --help)\n", a.c_str());
      return 2;
    }
  }
  if (!(rh > 0 && rh <= 1) || o.cells < 2 || !(o.length > 0) || !(o.grading >= 1) || times.empty()) {
    std::fprintf(stderr, "fd_reference: need RH in (0,1] (got %g), cells >= 2 (%d), length > 0 (%g), grading >= 1 (%g), times\n", rh, o.cells, o.length, o.grading);
    return 2;
  }
  o.P_env = KelvinPressure(rh, T);

  fdref::FdReference fd(o);
  fdref::FdOptions   o2 = o;
  o2.dt_rel *= 0.5, o2.dS_max *= 0.5;
  fdref::FdReference fd2(richardson ? o2 : o);
  std::printf("# geometry=%s length=%g cells=%d grading=%g (cells %.3e..%.3e mm) P_env=%.6f MPa P0=%g\n", o.geometry == fdref::FD_CYLINDER ? "cylinder" : "slab", o.length, o.cells, o.grading,
              fd.SmallestCell(), fd.LargestCell(), o.P_env, o.P0);
  std::printf("t,mass_loss,outflow,front_depth_90,front_depth_50,front_depth_01,steps,newton_its%s\n", richardson ? ",mass_loss_half_dt,mass_loss_extrapolated" : "");
  std::vector<std::vector<double>> profiles;
  for (double t : times) {
    if (!fd.AdvanceTo(t) || (richardson && !fd2.AdvanceTo(t))) {
      std::fprintf(stderr, "fd_reference: Newton failed before t = %g s\n", t);
      return 1;
    }
    std::printf("%.10g,%.15e,%.15e,%.6e,%.6e,%.6e,%d,%ld", t, fd.MassLoss(), fd.Outflow(), fd.FrontDepth(0.9), fd.FrontDepth(0.5), fd.FrontDepth(0.01), fd.Steps(), fd.NewtonIterations());
    if (richardson) std::printf(",%.15e,%.15e", fd2.MassLoss(), 2.0 * fd2.MassLoss() - fd.MassLoss());
    std::printf("\n");
    if (profile) profiles.push_back(fd.Pressure());
  }
  if (profile) {
    std::printf("\n%s", o.geometry == fdref::FD_CYLINDER ? "r" : "x");
    for (double t : times) std::printf(",P_t%.10g", t);
    std::printf("\n");
    const std::vector<double> x = fd.Coordinates();
    for (std::size_t i = 0; i < x.size(); ++i) {
      std::printf("%.10e", x[i]);
      for (const auto &p : profiles) std::printf(",%.12e", p[i]);
      std::printf("\n");
    }
  }
  return 0;
}
