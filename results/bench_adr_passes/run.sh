#!/usr/bin/env bash
# The ADR's vector passes by contiguous loads and permutes (build/pdshrink) against the gather and
# scatter passes of commit ad4de09 (OLD_BIN, built with
#   git worktree add /tmp/pd_ad4de09 ad4de09 && cmake -S /tmp/pd_ad4de09 -B /tmp/pd_ad4de09/build && make -C /tmp/pd_ad4de09/build -j2 pdshrink),
# the paper sphere to 120 s on 2 ranks, alternated new old new old; logs here as <build>_<k>.log.
# The time outside the force sweep per iteration: (MechRelax - MechForce) / (MechForce count).
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
OLD_BIN="${OLD_BIN:-/tmp/pd_ad4de09/build/pdshrink}"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
for k in 1 2; do
  for b in new old; do
    bin="$ROOT/build/pdshrink"; [ $b = old ] && bin="$OLD_BIN"
    mpirun -n 2 "$bin" -options_file "$ROOT/inputs/paper_sphere.opts" -out_dir "$(mktemp -d)" -time_outputs 120 \
      -time_checkpoint_interval 0 -log_view > "$HERE/${b}_$k.log" 2>&1
  done
done
for f in "$HERE"/{new,old}_?.log; do
  awk -v f="$(basename "$f")" '/^MechForce /{n=$2; fo=$4} /^MechRelax /{r=$4} /^Run:/{w=$2}
    END{printf "%s: wall %s s, sweep %.2f ms, outside the sweep %.2f ms per iteration (%d iterations)\n", f, w, 1e3*fo/n, 1e3*(r-fo)/n, n}' "$f"
done
