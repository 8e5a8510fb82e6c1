// Bond classes, damage, dilatation and the lattice's elastic constants against hand values
// (docs/model.md §3.2, §2.4, §3.4, §5).
//
// Classes: a bar of two aggregate particles and paste (x < 0.8 particle 0, x < 1.6 particle 1,
// else paste), no surface correction (g = 1). Under the uniform stretch u = eps x every bond has
// s = eps exactly (|(1 + eps) xi| - |xi| = eps |xi|), so the strain energy is
// 1/2 eps^2 sum_classes c_class sum_pairs |xi| V^2 beta, with the class of a pair decided here from
// the particle ids of its ends: same particle = aggregate, paste-paste = paste, anything else
// (paste-aggregate, or two different particles) = ITZ with c_i = 2 c_p c_a/(c_p + c_a) and
// s0_i = 0.5 s0_p. eps = 0.75 s0_p lies between s0_i and s0_p: exactly the ITZ pairs break;
// eps = 1.2 s0_p (< s0_a) breaks the paste too. The energies left, the broken-bond energy, the
// damage D_i = 1 - sum_intact beta / sum beta and the dilatation theta_i = 3 eps sum_intact
// |xi|^2 beta / sum |xi|^2 beta then follow from the same sums. Tolerances: round-off (1e-9
// relative; the AVX-512 kernel's stretch carries ~1e-13 relative to eps).
//
// Lattice constants: with u quadratic the force density at a point whose stencil is complete is the
// local operator C : grad grad u exactly (the odd terms of the symmetric stencil cancel), so
// u_x = k x^2/2, u_x = k y^2/2 and u_x = k x y give C11, C44 and C12 + C44 from the production
// kernel. Reference: the stencil sums C11 = 1/2 c sum beta V xi_x^4/|xi|^3, C12 = C44 = 1/2 c sum
// beta V xi_x^2 xi_y^2/|xi|^3; then E[100] = (C11 - C12)(C11 + 2 C12)/(C11 + C12) and
// 1/E[111] = S11 - 2/3 (S11 - S12 - S44/2), which docs/model.md §2.4 states as 0.924 E and 1.050 E, and the
// bulk modulus (C11 + 2 C12)/3 = K = 10000 MPa exactly (the calibration). Geometric nonlinearity
// enters at the strain k x ~ 3e-6: tolerance 1e-4 relative against the stencil sums.
#include <gtest/gtest.h>

#include <cmath>

#include "mech_test_util.h"
#include "pdshrink/materials.h"

using namespace pdshrink;

namespace {
struct TwoParticles : PhaseFunction {
  int ParticleAt(const double x[3]) const override { return x[0] < 0.8 ? 0 : x[0] < 1.6 ? 1 : -1; }
};
int HandClass(int pi, int pj) { return (pi >= 0 && pi == pj) ? BOND_AGGREGATE : (pi < 0 && pj < 0) ? BOND_PASTE : BOND_ITZ; }

double Sum(MPI_Comm comm, double v)
{
  MPI_Allreduce(MPI_IN_PLACE, &v, 1, MPI_DOUBLE, MPI_SUM, comm);
  return v;
}
} // namespace

TEST(MechClasses, StiffnessStrengthDamageDilatation)
{
  TwoParticles ph;
  Domain       d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 2.4, 1.2, 1.2, 0.2, 0, false, &ph, &d), 0);
  Materials           mat;
  const BondConstants bc = mat.Constants(d.delta, d.calibration);
  // Hand constants (docs/model.md §3.2), not the Materials ones.
  const double d4 = std::pow(d.delta, 4), cp = d.calibration * 12 * mat.paste.E / (M_PI * d4), ca = d.calibration * 12 * mat.agg.E / (M_PI * d4);
  const double ch[3] = {cp, ca, 2 * cp * ca / (cp + ca)};
  const double sp = std::sqrt(5 * mat.paste.G0 / (6 * mat.paste.E * d.delta)), sa = std::sqrt(5 * mat.agg.G0 / (6 * mat.agg.E * d.delta));
  const double s0h[3] = {sp, sa, 0.5 * sp};
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(bc.c[k] / ch[k], 1.0, 1e-14) << "class " << k;
    EXPECT_NEAR(bc.s0[k] / s0h[k], 1.0, 1e-14) << "class " << k;
  }
  EXPECT_NEAR(sp, 1.66e-3 * std::sqrt(0.2 / d.dx), 0.01e-3); // docs/model.md §3.2 at delta = 3.015 x 0.2
  // Per-class pair sums |xi| V^2 beta (directed / 2) and pair counts, classified here.
  double  S[3]      = {0, 0, 0};
  int64_t npairs[4] = {0, 0, 0, 0}; // classes, then aggregate-aggregate pairs of two particles
  for (PetscInt l = 0; l < d.n_owned; ++l)
    for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
      if (!(d.Flags(l, b) & BOND_MECH)) continue;
      const int32_t q   = d.Partner(l, b);
      const int     cls = HandClass(ph.ParticleAt(&d.x[3 * l]), ph.ParticleAt(&d.x[3 * q]));
      const auto   &e   = d.stencil.entries[d.StencilOf(l, b)];
      S[cls] += 0.5 * e.length * d.volume * d.volume * e.beta;
      ++npairs[cls];
      const int pl = ph.ParticleAt(&d.x[3 * l]), pq = ph.ParticleAt(&d.x[3 * q]);
      if (pl >= 0 && pq >= 0 && pl != pq) ++npairs[3];
    }
  for (int k = 0; k < 3; ++k) S[k] = Sum(d.comm, S[k]);
  MPI_Allreduce(MPI_IN_PLACE, npairs, 4, MPI_INT64_T, MPI_SUM, d.comm);
  for (int k = 0; k < 4; ++k) npairs[k] /= 2;
  ASSERT_GT(npairs[3], 0);
  MechOptions opt;
  Mechanics   mech;
  ASSERT_EQ(mech.Setup(d, mat, opt), 0);
  auto set_stretch = [&](double eps) {
    std::vector<double> u(3 * d.n_owned);
    for (PetscInt l = 0; l < d.n_owned; ++l)
      for (int a = 0; a < 3; ++a) u[3 * l + a] = eps * d.x[3 * l + a];
    return mech.SetDisplacement(u.data());
  };
  // Intact: all three classes.
  double eps = 0.75 * sp, W;
  ASSERT_EQ(set_stretch(eps), 0);
  ASSERT_EQ(mech.StrainEnergy(&W), 0);
  const double W_all = 0.5 * eps * eps * (ch[0] * S[0] + ch[1] * S[1] + ch[2] * S[2]);
  EXPECT_NEAR(W / W_all, 1.0, 1e-9);
  ASSERT_EQ(mech.ComputeDilatation(), 0);
  {
    const PetscScalar *t;
    double             err = 0;
    VecGetArrayRead(mech.Dilatation(), &t);
    for (PetscInt l = 0; l < d.n_owned; ++l) err = std::max(err, std::fabs(t[l] / (3 * eps) - 1));
    VecRestoreArrayRead(mech.Dilatation(), &t);
    EXPECT_LE(mechtest::GlobalMax(d.comm, err), 1e-9) << "theta = 3 eps at every point, surface points included";
  }
  // s0_i < eps < s0_p: exactly the ITZ pairs (paste-aggregate and particle 0 - particle 1) break.
  PetscInt64 nb;
  ASSERT_EQ(mech.Break(&nb), 0);
  EXPECT_EQ(nb, npairs[BOND_ITZ]);
  ASSERT_EQ(mech.StrainEnergy(&W), 0);
  EXPECT_NEAR(W / (0.5 * eps * eps * (ch[0] * S[0] + ch[1] * S[1])), 1.0, 1e-9);
  double Eg, E0;
  ASSERT_EQ(mech.BrokenBondEnergy(&Eg, &E0), 0);
  EXPECT_NEAR(Eg / (0.5 * ch[2] * s0h[2] * s0h[2] * S[2]), 1.0, 1e-9);
  EXPECT_NEAR(E0 / Eg, 1.0, 1e-12); // g = 1
  // Damage and dilatation of the known pattern.
  ASSERT_EQ(mech.ComputeDamage(), 0);
  ASSERT_EQ(mech.ComputeDilatation(), 0);
  {
    const PetscScalar *D, *t;
    double             errD = 0, errT = 0, Dmax = 0;
    VecGetArrayRead(mech.Damage(), &D);
    VecGetArrayRead(mech.Dilatation(), &t);
    for (PetscInt l = 0; l < d.n_owned; ++l) {
      double    bi = 0, ball = 0, mi = 0, mall = 0;
      const int pl = ph.ParticleAt(&d.x[3 * l]);
      for (int32_t b = d.bond_start[l]; b < d.bond_start[l + 1]; ++b) {
        if (!(d.Flags(l, b) & BOND_MECH)) continue;
        const auto &e      = d.stencil.entries[d.StencilOf(l, b)];
        const bool  intact = HandClass(pl, ph.ParticleAt(&d.x[3 * d.Partner(l, b)])) != BOND_ITZ;
        ball += e.beta, mall += e.length * e.length * e.beta;
        if (intact) bi += e.beta, mi += e.length * e.length * e.beta;
      }
      errD = std::max(errD, std::fabs(D[l] - (1 - bi / ball)));
      errT = std::max(errT, std::fabs(t[l] - 3 * eps * mi / mall) / (3 * eps));
      Dmax = std::max(Dmax, D[l]);
    }
    VecRestoreArrayRead(mech.Damage(), &D);
    VecRestoreArrayRead(mech.Dilatation(), &t);
    EXPECT_LE(mechtest::GlobalMax(d.comm, errD), 1e-12);
    EXPECT_LE(mechtest::GlobalMax(d.comm, errT), 1e-9);
    EXPECT_GT(mechtest::GlobalMax(d.comm, Dmax), 0.3); // the pattern is not trivial
  }
  // s0_p < eps < s0_a: the paste pairs break as well; only the aggregate bonds carry energy.
  eps = 1.2 * sp;
  ASSERT_LT(eps, sa);
  ASSERT_EQ(set_stretch(eps), 0);
  ASSERT_EQ(mech.Break(&nb), 0);
  EXPECT_EQ(nb, npairs[BOND_PASTE]);
  ASSERT_EQ(mech.StrainEnergy(&W), 0);
  EXPECT_NEAR(W / (0.5 * eps * eps * ch[1] * S[1]), 1.0, 1e-9);
  PetscPrintf(PETSC_COMM_WORLD, "  pairs: paste %lld, aggregate %lld, ITZ %lld (%lld of them between the two particles)\n", (long long)npairs[0], (long long)npairs[1], (long long)npairs[2],
              (long long)npairs[3]);
}

TEST(MechLattice, CubicConstantsE100E111)
{
  Domain d;
  ASSERT_EQ(mechtest::BuildBox(PETSC_COMM_WORLD, 3.0, 3.0, 3.0, 0.2, 0, false, nullptr, &d), 0);
  Materials           mat;
  const BondConstants bc = mat.Constants(d.delta, d.calibration);
  const double        c = bc.c[BOND_PASTE], dx = d.dx;
  // Stencil sums (reference).
  double C11 = 0, C12 = 0;
  for (const auto &e : d.stencil.entries) {
    const double xx = e.d[0] * dx, xy = e.d[1] * dx, L3 = std::pow(e.length, 3);
    C11 += 0.5 * c * e.beta * d.volume * xx * xx * xx * xx / L3;
    C12 += 0.5 * c * e.beta * d.volume * xx * xx * xy * xy / L3;
  }
  MechOptions opt;
  Mechanics   mech;
  ASSERT_EQ(mech.Setup(d, mat, opt), 0);
  const double kq = 1e-6; // [1/mm]
  // Mean force component at complete-stencil points under one quadratic field.
  auto force = [&](int field, int comp, double *mean, double *spread) {
    std::vector<double> u(3 * d.n_owned, 0.0);
    for (PetscInt l = 0; l < d.n_owned; ++l) {
      const double *x = &d.x[3 * l];
      u[3 * l]        = field == 0 ? 0.5 * kq * x[0] * x[0] : field == 1 ? 0.5 * kq * x[1] * x[1] : kq * x[0] * x[1];
    }
    EXPECT_EQ(mech.SetDisplacement(u.data()), 0);
    EXPECT_EQ(mech.EvaluateForce(), 0);
    double acc[2] = {0, 0}, mn = INFINITY, mx = -INFINITY;
    for (PetscInt l = 0; l < d.n_owned; ++l) {
      if (d.bond_start[l + 1] - d.bond_start[l] != (int32_t)d.stencil.entries.size()) continue;
      const double f = mech.Force()[3 * l + comp] / kq;
      acc[0] += f, acc[1] += 1, mn = std::min(mn, f), mx = std::max(mx, f);
    }
    MPI_Allreduce(MPI_IN_PLACE, acc, 2, MPI_DOUBLE, MPI_SUM, d.comm);
    MPI_Allreduce(MPI_IN_PLACE, &mn, 1, MPI_DOUBLE, MPI_MIN, d.comm);
    MPI_Allreduce(MPI_IN_PLACE, &mx, 1, MPI_DOUBLE, MPI_MAX, d.comm);
    *mean = acc[0] / acc[1], *spread = mx - mn;
  };
  double m11, s11, m44, s44, m1244, s1244;
  force(0, 0, &m11, &s11);
  force(1, 0, &m44, &s44);
  force(2, 1, &m1244, &s1244);
  const double k11 = m11, k44 = m44, k12 = m1244 - m44;
  EXPECT_NEAR(k11 / C11, 1.0, 1e-4);
  EXPECT_NEAR(k44 / C12, 1.0, 1e-4);
  EXPECT_NEAR(k12 / C12, 1.0, 1e-4);
  EXPECT_LE(std::max({s11 / C11, s44 / C12, s1244 / C12}), 1e-4); // the same at every complete point
  auto E100 = [](double a11, double a12) { return (a11 - a12) * (a11 + 2 * a12) / (a11 + a12); };
  auto E111 = [](double a11, double a12, double a44) {
    const double den = (a11 - a12) * (a11 + 2 * a12), S11 = (a11 + a12) / den, S12 = -a12 / den, S44 = 1 / a44;
    return 1.0 / (S11 - 2.0 / 3.0 * (S11 - S12 - 0.5 * S44));
  };
  const double E = mat.paste.E;
  PetscPrintf(PETSC_COMM_WORLD, "  kernel: C11 %.2f, C12 %.2f, C44 %.2f MPa; E[100] = %.4f E, E[111] = %.4f E, K = %.3f MPa (stencil: %.4f, %.4f)\n", k11, k12, k44, E100(k11, k12) / E,
              E111(k11, k12, k44) / E, (k11 + 2 * k12) / 3, E100(C11, C12) / E, E111(C11, C12, C12) / E);
  // Kernel against the stencil sums (round-off and the 1e-4 nonlinearity), then the stencil against
  // docs/model.md's three digits (0.9239 and 1.0495 here: within the rounding of the last digit).
  EXPECT_NEAR(E100(k11, k12) / E100(C11, C12), 1.0, 1e-4);
  EXPECT_NEAR(E111(k11, k12, k44) / E111(C11, C12, C12), 1.0, 1e-4);
  EXPECT_NEAR(E100(C11, C12) / E, 0.924, 0.001);
  EXPECT_NEAR(E111(C11, C12, C12) / E, 1.050, 0.001);
  EXPECT_NEAR((C11 + 2 * C12) / 3 / mat.paste.K(), 1.0, 1e-12); // calibration: the bulk modulus is exact
  EXPECT_NEAR((k11 + 2 * k12) / 3 / mat.paste.K(), 1.0, 2e-4);
}
