#!/usr/bin/env bash
# Benchmark (not a test): the 2-rank parallel efficiency T1 / (2 T2) of a paper scene, as a whole
# and per stage (-log_view: set-up, flow, mechanics, output), with the force sweeps of each run
# (the mechanics per sweep is the fair comparison when the rank counts break a few bonds
# differently). The 1- and 2-rank runs are made one after the other: run it on a quiet machine.
#   tools/bench_efficiency.sh [build-dir]   env: SCENE (inputs/paper_sphere.opts), END (300 s), REPEAT (1),
#                                           EXTRA (more pdshrink options, e.g. "-geom_dx 0.3")
# END=file keeps the scene's own output times (the whole run: tools/bench_efficiency.sh with
# SCENE=inputs/paper_cube.opts END=file EXTRA="-geom_dx 0.3"). KEEP=DIR keeps each run's log and
# crack CSV there (np<ranks>_<repeat>.log, np<ranks>_<repeat>_cracks.csv).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${1:-$ROOT/build}/pdshrink"
SCENE="${SCENE:-$ROOT/inputs/paper_sphere.opts}"
END="${END:-300}"
REPEAT="${REPEAT:-1}"
read -r -a EXTRA_OPTS <<<"${EXTRA:-}"
OUTS=(-time_outputs "$END")
[[ "$END" == file ]] && OUTS=()
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for r in $(seq "$REPEAT"); do
  for n in 2 1; do # alternated, so drift of the machine falls on both
    mpirun --oversubscribe -n "$n" "$BIN" -options_file "$SCENE" "${OUTS[@]}" -time_checkpoint_interval 0 \
      -time_progress_interval 0 -log_view "${EXTRA_OPTS[@]}" -out_dir "$tmp/np${n}_$r" >"$tmp/np${n}_$r.log" 2>&1 || {
      echo "bench_efficiency: the $n-rank run failed:" >&2
      tail -5 "$tmp/np${n}_$r.log" >&2
      exit 1
    }
  done
done
if [[ -n "${KEEP:-}" ]]; then
  mkdir -p "$KEEP"
  for f in "$tmp"/np*.log; do
    b="$(basename "$f" .log)"
    cp "$f" "$KEEP/$b.log"
    if [[ -f "$tmp/$b/pdshrink_cracks.csv" ]]; then cp "$tmp/$b/pdshrink_cracks.csv" "$KEEP/${b}_cracks.csv"; fi
  done
fi
PY="${PYTHON:-python3}"
"$PY" - "$tmp" "$REPEAT" "$SCENE" "$END" "${EXTRA:-}" <<'PYEOF'
import re, sys, statistics
tmp, rep, scene, end, extra = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
stages = ["Setup", "Flow", "Mechanics", "Output"]
def parse(path):
    txt = open(path).read()
    wall = float(re.search(r"^Run: ([0-9.]+) s wall", txt, re.M).group(1))
    st = {m.group(1): float(m.group(2)) for m in re.finditer(r"^ *\d+: +(\w+): ([0-9.e+-]+)", txt, re.M)}
    sw = [int(x) for x in re.findall(r"force sweeps (\d+)", txt)]
    br = [int(x) for x in re.findall(r"broken (\d+)", txt)]
    return wall, st, sw[-1] if sw else 0, br[-1] if br else 0
runs = {n: [parse(f"{tmp}/np{n}_{r}.log") for r in range(1, rep + 1)] for n in (1, 2)}
print(f"scene {scene}{' ' + extra if extra else ''} to {'its output times' if end == 'file' else end + ' s'}, {rep} pair(s) of runs (2 ranks, then 1)")
print("| | 1 rank | 2 ranks | efficiency T1/(2 T2) |")
print("|---|---:|---:|---:|")
med = lambda xs: statistics.median(xs)
w1, w2 = med([r[0] for r in runs[1]]), med([r[0] for r in runs[2]])
print(f"| whole run [s] | {w1:.1f} | {w2:.1f} | {w1 / (2 * w2):.3f} |")
for s in stages:
    a, b = med([r[1].get(s, 0) for r in runs[1]]), med([r[1].get(s, 0) for r in runs[2]])
    if b > 0: print(f"| {s} [s] | {a:.2f} | {b:.2f} | {a / (2 * b):.3f} |")
s1, s2 = med([r[2] for r in runs[1]]), med([r[2] for r in runs[2]])
m1, m2 = med([r[1].get("Mechanics", 0) / max(r[2], 1) for r in runs[1]]), med([r[1].get("Mechanics", 0) / max(r[2], 1) for r in runs[2]])
print(f"| force sweeps | {s1:.0f} | {s2:.0f} | |")
print(f"| mechanics per sweep [ms] | {1e3 * m1:.2f} | {1e3 * m2:.2f} | {m1 / (2 * m2):.3f} |")
print(f"| broken pairs at the end | {med([r[3] for r in runs[1]]):.0f} | {med([r[3] for r in runs[2]]):.0f} | |")
PYEOF
