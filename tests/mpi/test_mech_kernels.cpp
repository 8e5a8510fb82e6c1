// The force-sweep kernels against each other and against an independent scalar reference, so the
// portable kernel is checked on every build (PDSHRINK_NATIVE ON or OFF) and the AVX-512 kernel
// wherever the build has it.
//
// Scene: a sealed paste box with one spherical aggregate (all three bond classes, surface rows and
// interior rows, surface correction on), a hygral free stretch on the paste points and a smooth
// non-affine displacement field, so every bond carries a different stretch.
//
// Reference (docs/model.md §3.1, written here from the formulas, not from kernels_mech.h):
//   f_i = sum_j c_ij g_ij (s_ij - s*_ij) V beta_ij (y_j - y_i)/|y_j - y_i|,
//   s = (|y_j - y_i| - |xi|)/|xi|,  s*_ij = (s*_i + s*_j)/2,
//   c_p = 12 E_p/(pi delta^4) cal, c_a the same with E_a, c_itz = 2 c_p c_a/(c_p + c_a) (factor 1),
//   cal = pi delta^4 / sum_stencil beta |xi| V.
// Tolerances: the kernels store k = c g V beta per bond as a float (relative rounding 2^-24), so
// a kernel force may differ from the double reference by up to 2^-24 sum_j |f_ij|: the test allows
// 1e-7 sum_j |f_ij| per point. Between kernels: the AVX-512 kernel forms 1/r by rsqrt14 and two
// Newton steps (~1e-16 relative per bond) and sums in the same lane order, so its force must be
// within 1e-12 of max |F| of the portable one; pair_once sums in another order (round-off only).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "mech_test_util.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

namespace {
constexpr double kFreeStretch = -1.5e-3; // paste free stretch [-], about s0 of the paste
constexpr double kAmplitude   = 2e-3;    // displacement amplitude [mm], ~1e-3 strains at dx 0.2

void Displacement(const double x[3], double u[3])
{
  u[0] = kAmplitude * std::sin(1.3 * x[0] + 0.4 * x[1]) * std::cos(0.7 * x[2]);
  u[1] = kAmplitude * 0.5 * x[0] * x[1] / (1.0 + x[2]);
  u[2] = kAmplitude * std::cos(0.9 * x[1] - 0.6 * x[2] + 0.2 * x[0]);
}

/// Force density [N/mm^3] and sum_j |f_ij| of every owned point, in double precision.
void ReferenceForce(const Domain &d, const Materials &mat, std::vector<double> *f, std::vector<double> *fabs_sum, double *cal)
{
  double sum = 0;
  for (const StencilEntry &e : d.stencil.entries) sum += e.beta * e.length * d.volume;
  *cal               = d.geom.calibrate ? M_PI * std::pow(d.delta, 4) / sum : 1.0;
  const double cp    = 12 * mat.paste.E / (M_PI * std::pow(d.delta, 4)) * *cal;
  const double ca    = 12 * mat.agg.E / (M_PI * std::pow(d.delta, 4)) * *cal;
  const double c[3]  = {cp, ca, 2 * cp * ca / (cp + ca) * mat.itz.stiffness_factor};
  auto         sstar = [&](PetscInt l) { return d.phase[l] == PHASE_PASTE ? kFreeStretch : 0.0; };
  f->assign(3 * (size_t)d.n_owned, 0.0);
  fabs_sum->assign((size_t)d.n_owned, 0.0);
  for (PetscInt i = 0; i < d.n_owned; ++i) {
    double ui[3];
    Displacement(&d.x[3 * i], ui);
    for (int32_t b = d.bond_start[i]; b < d.bond_start[i + 1]; ++b) {
      if (!(d.Flags(i, b) & BOND_MECH)) continue;
      const PetscInt      j = d.Partner(i, b);
      const StencilEntry &e = d.stencil.entries[d.StencilOf(i, b)];
      double              uj[3], y[3];
      Displacement(&d.x[3 * j], uj);
      for (int a = 0; a < 3; ++a) y[a] = (d.x[3 * j + a] - d.x[3 * i + a]) + (uj[a] - ui[a]);
      const double r  = std::sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
      const double s  = (r - e.length) / e.length;
      const double fm = c[d.Flags(i, b) & BOND_CLASS_MASK] * (double)d.MechCorrection(i, b) * (s - 0.5 * (sstar(i) + sstar(j))) * d.volume * e.beta;
      for (int a = 0; a < 3; ++a) (*f)[3 * i + a] += fm * y[a] / r;
      (*fabs_sum)[i] += std::fabs(fm);
    }
  }
}

PetscErrorCode KernelForce(const Domain &d, const Materials &mat, MechKernel kernel, std::vector<double> *f, bool *avx512)
{
  PetscFunctionBeginUser;
  MechOptions opt;
  opt.kernel = kernel;
  Mechanics m;
  PetscCall(m.Setup(d, mat, opt));
  PetscCall(m.SetFreeStretch(kFreeStretch, [](const double *, int phase) { return phase == PHASE_PASTE; }));
  std::vector<double> u3(3 * (size_t)d.n_owned);
  for (PetscInt i = 0; i < d.n_owned; ++i) Displacement(&d.x[3 * i], &u3[3 * i]);
  PetscCall(m.SetDisplacement(u3.data()));
  PetscCall(m.EvaluateForce());
  *f      = m.Force();
  *avx512 = m.SweepUsesAvx512();
  PetscFunctionReturn(0);
}
} // namespace

TEST(MechKernels, PortableAvx512AndPairOnceAgainstScalarReference)
{
  mechtest::SpherePhase sph;
  sph.c[0] = 1.2, sph.c[1] = sph.c[2] = 0.8, sph.a = 0.5;
  Domain d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 2.4, 1.6, 1.6, 0.2, 0, true, &sph, &d), 0);
  Materials mat;

  std::vector<double> fref, fabs_sum;
  double              cal = 0;
  ReferenceForce(d, mat, &fref, &fabs_sum, &cal);
  EXPECT_NEAR(cal / d.calibration, 1.0, 1e-14) << "calibration factor";

  const MechKernel    kernels[3] = {MECH_KERNEL_BOTH_ENDS_PORTABLE, MECH_KERNEL_BOTH_ENDS, MECH_KERNEL_PAIR_ONCE};
  std::vector<double> f[3];
  bool                avx[3];
  for (int v = 0; v < 3; ++v) ASSERT_EQ(KernelForce(d, mat, kernels[v], &f[v], &avx[v]), 0);
  EXPECT_FALSE(avx[0]) << "both_ends_portable must never take the AVX-512 path";

  double fmax = 0;
  for (double x : fref) fmax = std::max(fmax, std::fabs(x));
  fmax = mechtest::GlobalMax(PETSC_COMM_WORLD, fmax);
  ASSERT_GT(fmax, 0.0);
  for (int v = 0; v < 3; ++v) {
    // Worst point against the reference, in units of sum_j |f_ij| (the float-k bound).
    double worst = 0, worst_vs_portable = 0;
    for (PetscInt i = 0; i < d.n_owned; ++i)
      for (int a = 0; a < 3; ++a) {
        const size_t k = 3 * (size_t)i + a;
        if (fabs_sum[i] > 0) worst = std::max(worst, std::fabs(f[v][k] - fref[k]) / fabs_sum[i]);
        worst_vs_portable = std::max(worst_vs_portable, std::fabs(f[v][k] - f[0][k]) / fmax);
      }
    worst             = mechtest::GlobalMax(PETSC_COMM_WORLD, worst);
    worst_vs_portable = mechtest::GlobalMax(PETSC_COMM_WORLD, worst_vs_portable);
    PetscPrintf(PETSC_COMM_WORLD, "  %-18s (%s): max |F - F_ref| = %.3e sum|f_ij|; max |F - F_portable| = %.3e max|F| (max|F| = %.4g N/mm^3)\n", MechKernels[kernels[v]],
                avx[v] ? "AVX-512" : "portable", worst, worst_vs_portable, fmax);
    EXPECT_LE(worst, 1e-7) << MechKernels[kernels[v]] << " vs the scalar reference";
    EXPECT_LE(worst_vs_portable, 1e-12) << MechKernels[kernels[v]] << " vs the portable kernel";
  }
}
