#!/usr/bin/env bash
# Study (not a test): crack measures of the default scene against the coupling tolerance
# -time_mech_dsp and the flow step tolerance -flow_dS_max (three values each), and of the breaking
# strategy (-mech_break_mode passes against during: the test fused into the sweep at check
# intervals 1, 3, 10 and gates 1e-1, 1e-2, 1e-3, and the separate check of -mech_break_fused 0),
# printed as a table with the force sweeps and the wall time of each run (2 ranks, one after the other).
#   tools/sensitivity.sh [build-dir]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${1:-$ROOT/build}/pdshrink"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
run() { # name, extra options
  local name=$1; shift
  local t0=$(date +%s.%N)
  mpirun -n 2 "$BIN" -options_file "$ROOT/inputs/default.opts" -out_dir "$tmp/$name" -time_progress_interval 0 "$@" > "$tmp/$name.log" 2>&1
  local t1=$(date +%s.%N)
  local sweeps=$(grep -o 'force sweeps *[0-9]*' "$tmp/$name.log" | tail -1 | awk '{print $3}')
  tail -n +2 "$tmp/$name/pdshrink_cracks.csv" | awk -F, -v n="$name" -v w="$(echo "$t1 - $t0" | bc)" -v sw="$sweeps" '{printf "%-26s %6g %10.4g %10.4g %10.4g %8d %8d %8.1f\n", n, $1, $2, $4, $5, $7, sw, w}'
}
printf "%-26s %6s %10s %10s %10s %8s %8s %8s\n" run t_s length_mm volume_mm3 width_mm bonds sweeps wall_s
for d in 1 2 4; do run "mech_dsp_$d" -time_mech_dsp $d; done
for s in 0.01 0.02 0.05; do run "flow_dS_max_$s" -flow_dS_max $s; done
run "break_passes" -mech_break_mode passes
run "break_separate_interval_10" -mech_break_fused 0 -mech_break_interval 10
for i in 1 3 10; do run "break_fused_interval_$i" -mech_break_interval $i; done
for r in 1e-1 1e-3; do run "break_fused_rtol_$r" -mech_break_rtol $r; done
