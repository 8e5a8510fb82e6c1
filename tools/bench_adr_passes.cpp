static const char help[] = "The ADR's vector passes (include/pdshrink/kernels_adr.h) on one rank's share of the paper lattice, each timed\n"
                           "alone and against a STREAM-like triad on the same machine (bytes each pass must move / its time), with the\n"
                           "stiffness-proportional damping loop of AdrSolver::Iterate. Before each timed pass a 64 MB buffer is written,\n"
                           "so the arrays come from memory, as after a force sweep. At -n 2 every rank runs its own copy at once.\n"
                           "All variants alternate repetition by repetition; medians. Pure kernels: no MPI traffic, no force sweep.\n"
                           "Run: build/bench_adr_passes [-bench_points 98544] [-bench_reps 101]\n";
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <petscsys.h>

#include "bench_util.h"

#include "pdshrink/kernels_adr.h"

using namespace pdshrink;

int main(int argc, char **argv)
{
  PetscCall(PetscInitialize(&argc, &argv, nullptr, help));
  PetscInt n = 98544, reps = 101; // half the paper lattice's 197,088 points: one of 2 ranks
  PetscCall(PetscOptionsGetInt(nullptr, nullptr, "-bench_points", &n, nullptr));
  PetscCall(PetscOptionsGetInt(nullptr, nullptr, "-bench_reps", &reps, nullptr));
  PetscCheck(n >= 8 && n <= 50000000, PETSC_COMM_WORLD, PETSC_ERR_ARG_OUTOFRANGE, "-bench_points %" PetscInt_FMT " is out of range [8, 5e7]", n);
  PetscCheck(reps >= 3 && reps <= 100000, PETSC_COMM_WORLD, PETSC_ERR_ARG_OUTOFRANGE, "-bench_reps %" PetscInt_FMT " is out of range [3, 1e5]", reps);
  const size_t         nd = 3 * (size_t)n;
  std::vector<double>  f(nd), fp(nd), v(nd), X(nd), u4(4 * (size_t)n), lam(n), fd(nd), ta(nd), tb(nd, 1.0), tc(nd, 2.0);
  std::vector<uint8_t> fixed(nd, 0), active(n, 1), fm(3 * ((size_t)n / kAdrLanes + 1)), am((size_t)n / kAdrLanes + 1);
  for (PetscInt i = 0; i < n; ++i) {
    lam[i] = 1.0 + 0.1 * std::sin(0.37 * i);
    for (int a = 0; a < 3; ++a) {
      const size_t k = 3 * (size_t)i + a;
      f[k] = 1e-3 * std::sin(0.7 * k), fp[k] = 1e-3 * std::cos(0.4 * k), v[k] = 1e-6 * std::cos(0.9 * k), X[k] = std::fmod(0.2 * k, 9.0);
      u4[4 * (size_t)i + a] = 1e-4 * std::sin(1.1 * k);
    }
  }
  AdrLaneMasks((int32_t)n, fixed.data(), active.data(), fm.data(), am.data());
  const double        xbar[3] = {4.5, 4.5, 9.0}, t[3] = {1e-9, 0, 0}, om[3] = {0, 0, 1e-12}, beta = 0.1;
  std::vector<double> t_res, t_step, t_move, t_damp, t_triad, t_resd, t_lag;
  double              sink = 0;
  std::vector<double> evict((size_t)8 << 20, 0.0); // 64 MB, beyond the caches
  auto                flush = [&](int r) {
    for (size_t k = 0; k < evict.size(); k += 8) evict[k] = r;
  };
  for (PetscInt r = 0; r < reps; ++r) {
    flush((int)r);
    double t0 = MPI_Wtime(), rr;
    bool   bad;
    {
      AdrLaneSums<2> S;
      AdrResidualSums((int32_t)n, f.data(), fp.data(), v.data(), u4.data(), lam.data(), fixed.data(), fm.data(), true, &rr, &bad, &S);
      sink += rr + S.hi[0][0];
    }
    double t1 = MPI_Wtime();
    t_res.push_back(t1 - t0);
    AdrLaneSums<6> S6;
    flush((int)r);
    t0 = MPI_Wtime();
    AdrVelocityStep((int32_t)n, false, 0.9, 0.95, f.data(), lam.data(), fixed.data(), active.data(), fm.data(), am.data(), X.data(), xbar, true, v.data(), u4.data(), &S6);
    t1 = MPI_Wtime();
    t_step.push_back(t1 - t0);
    flush((int)r);
    t0 = MPI_Wtime();
    AdrRigidMove((int32_t)n, t, om, active.data(), am.data(), X.data(), xbar, v.data(), u4.data());
    t1 = MPI_Wtime();
    t_move.push_back(t1 - t0);
    // The stiffness-proportional damping loop of AdrSolver::Iterate (-mech_adr_stiffness_damping).
    flush((int)r);
    t0 = MPI_Wtime();
    for (size_t k = 0; k < nd; ++k) fd[k] = f[k] + beta * (f[k] - fp[k]);
    t1 = MPI_Wtime();
    t_damp.push_back(t1 - t0);
    // Today's passes: pass 1 forming the damped force too, and passes 2 and 3 in one (the rigid part
    // removed one step late).
    flush((int)r);
    t0 = MPI_Wtime();
    {
      AdrLaneSums<2> S;
      AdrResidualSumsDrive((int32_t)n, f.data(), fp.data(), v.data(), u4.data(), lam.data(), fixed.data(), fm.data(), true, beta, fd.data(), &rr, &bad, &S);
      sink += rr + S.hi[0][0];
    }
    t1 = MPI_Wtime();
    t_resd.push_back(t1 - t0);
    flush((int)r);
    t0 = MPI_Wtime();
    AdrVelocityStepLag((int32_t)n, false, 0.9, 0.95, f.data(), lam.data(), fixed.data(), active.data(), fm.data(), am.data(), X.data(), xbar, t, om, t, om, v.data(), u4.data(), &S6);
    t1 = MPI_Wtime();
    t_lag.push_back(t1 - t0);
    flush((int)r);
    t0 = MPI_Wtime();
    const double s = 3.0 + r;
    for (size_t k = 0; k < nd; ++k) ta[k] = tb[k] + s * tc[k];
    t1 = MPI_Wtime();
    t_triad.push_back(t1 - t0);
    sink += ta[r % nd] + S6.hi[0][0] + v[r % nd];
  }
  // Bytes each pass must move (8 B per double; masks and the lane sums neglected): residual reads
  // f, fp, v (3 each), u4 (4), lambda (1); the step reads f, lambda, X, v and writes v; the move
  // reads v, X, u4 and writes v, u4 (a write counted once, as STREAM does); the damping reads f, fp
  // and writes fp; triad 3 arrays of 3n.
  // Pass 1 with the drive also writes it (3); the lagged step reads f, lambda, X, v, u4 and writes
  // v, u4.
  const double B = 8.0 * (double)n, b_res = 14 * B, b_step = 13 * B, b_move = 16 * B, b_damp = 9 * B, b_triad = 9 * B, b_resd = 17 * B, b_lag = 17 * B;
  const double tr = Median(t_triad);
  auto         row = [&](const char *name, const std::vector<double> &tv, double bytes) {
    const double tm = Median(tv);
    return PetscPrintf(PETSC_COMM_WORLD, "  %-34s %8.3f ms  %6.2f GB/s  %5.2f of the triad's bandwidth\n", name, 1e3 * tm, bytes / tm / 1e9, (bytes / tm) / (b_triad / tr));
  };
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "ADR passes over %" PetscInt_FMT " points (%" PetscInt_FMT " repetitions, alternated; medians; a free specimen, every dof free)\n", n, reps));
  PetscCall(row("triad a = b + s c (3n each)", t_triad, b_triad));
  PetscCall(row("pass 1: residual and Rayleigh sums", t_res, b_res));
  PetscCall(row("pass 2: velocity step, rigid sums", t_step, b_step));
  PetscCall(row("pass 3: rigid move, u += v", t_move, b_move));
  PetscCall(row("damping loop (beta > 0)", t_damp, b_damp));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  passes 1-3 and the damping loop (before): %.3f ms per ADR iteration\n", 1e3 * (Median(t_res) + Median(t_step) + Median(t_move) + Median(t_damp))));
  PetscCall(row("pass 1 with the damped force", t_resd, b_resd));
  PetscCall(row("passes 2+3, rigid part one step late", t_lag, b_lag));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "  the two passes of today: %.3f ms per ADR iteration\n", 1e3 * (Median(t_resd) + Median(t_lag))));
  PetscCall(PetscPrintf(PETSC_COMM_WORLD, "(checksum %g)\n", sink));
  PetscCall(PetscFinalize());
  return 0;
}
