#!/usr/bin/env bash
# Benchmark (not a test): peak resident memory per lattice point of a paper scene, all ranks
# together (issue 14's target: at most 3 KB per point), for the coupled run and a flow-only run,
# with the memory after each set-up phase (-run_memory_phases). The run stops at END seconds of
# simulated time (default 1 s: set-up, a few flow steps and one equilibrium at the output time,
# which is where the peak is reached; a few minutes of CPU on 2 ranks).
#   tools/bench_memory.sh [build-dir]      env: NP (2), SCENE (inputs/paper_sphere.opts), END (1)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${1:-$ROOT/build}/pdshrink"
NP="${NP:-2}"
SCENE="${SCENE:-$ROOT/inputs/paper_sphere.opts}"
END="${END:-1}"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
run() { # name, extra options
  local name="$1"
  shift
  mpirun --oversubscribe -n "$NP" "$BIN" -options_file "$SCENE" -time_outputs "$END" -time_checkpoint_interval 0 -time_progress_interval 0 \
    -run_memory_phases 1 -out_dir "$tmp/$name" "$@" >"$tmp/$name.log" 2>&1 || {
    echo "bench_memory: the $name run failed:" >&2
    tail -5 "$tmp/$name.log" >&2
    exit 1
  }
}
run coupled
run flow_only -time_coupling flow_only -out_enable 0
echo "scene: $SCENE to $END s on $NP ranks ($(grep -h '^Points:' "$tmp/coupled.log" | sed 's/^Points: //'))"
for name in coupled flow_only; do
  echo "-- $name: memory after each set-up phase (MB, sums over ranks)"
  grep -h "^memory after" "$tmp/$name.log" | sed 's/^memory after /  /'
  grep -h "^Memory:" "$tmp/$name.log" | sed "s/^Memory:/  $name:/"
done
