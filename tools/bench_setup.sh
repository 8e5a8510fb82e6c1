#!/usr/bin/env bash
# Benchmark (not a test): time and peak memory to build lattice, bonds and partition of the
# paper's 197,088-point lattice (cylinder 9 x 18 mm, dx 0.2 mm, 3 shell layers) at 1 and 2 ranks.
# Medians of REPS runs (default 3), measured side by side in one invocation.
#   tools/bench_setup.sh [build-dir]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${1:-$ROOT/build}/pdshrink"
REPS="${REPS:-3}"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for rep in $(seq "$REPS"); do
  for np in 1 2; do
    mpirun --oversubscribe -n "$np" "$BIN" -geom_diameter 9 -geom_height 18 -geom_dx 0.2 -meso_diameter 3 -paste_gamma_factor 1 -time_outputs 1800,3600,18000 -out_enable 0 -log_view >"$tmp/np$np.$rep" 2>&1
  done
done
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
printf "%-6s %10s %10s %10s %10s %12s %12s\n" ranks setup_s partition bonds surf_corr MB_per_rank MB_total
for np in 1 2; do
  s=$(grep -h "^Setup:" "$tmp"/np$np.* | awk '{print $2}' | median)
  p=$(grep -h "^Partition  " "$tmp"/np$np.* | awk '{print $4}' | median)
  b=$(grep -h "^BondBuild" "$tmp"/np$np.* | awk '{print $4}' | median)
  c=$(grep -h "^SurfaceCorr" "$tmp"/np$np.* | awk '{print $4}' | median)
  m=$(grep -h "^Setup:" "$tmp"/np$np.* | awk '{print $7}' | median)
  t=$(grep -h "^Setup:" "$tmp"/np$np.* | awk '{print $12}' | median)
  printf "%-6s %10s %10s %10s %10s %12s %12s\n" "$np" "$s" "$p" "$b" "$c" "$m" "$t"
done
grep -h "^Points:" "$tmp/np1.1"
