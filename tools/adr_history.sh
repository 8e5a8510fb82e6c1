#!/usr/bin/env bash
# ADR convergence history (not a test) on the paper's cylinder with 40 % spherical aggregates
# (gamma factor 1: no bond breaks, so each equilibrium is one relaxation): the first relaxation
# starts from rest, the later ones from the previous equilibrium (warm start). Prints, per
# relaxation, the iterations to -mech_rtol 1e-6, the damping range and the share of iterations
# with c = 0; the full history goes to adr_history.txt.
#   tools/adr_history.sh [build-dir] [np]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${1:-$ROOT/build}/pdshrink"
NP="${2:-2}"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mpirun -n "$NP" "$BIN" -options_file "$ROOT/inputs/paper_sphere.opts" -paste_gamma_factor 1 -time_outputs 10 -mech_monitor \
  -out_enable 0 -time_progress_interval 0 > adr_history.txt 2>&1
awk '/ADR residual norm/ { k = $1; c = $7 + 0; sub(",", "", $5);
       if (k == 0) { if (n) report(); n = 0; z = 0; cmin = 1e9; cmax = -1; r0 = $5 }
       n++; if (k > 0) { if (c == 0) z++; if (c < cmin) cmin = c; if (c > cmax) cmax = c } ; last = $5 }
     function report() { printf "relaxation %2d: %5d iterations, residual %s -> %s, damping in [%g, %g], c = 0 in %.1f %% of iterations\n", ++m, n - 1, r0, last, cmin, cmax, 100 * z / (n > 1 ? n - 1 : 1) }
     END { if (n) report() }' adr_history.txt
