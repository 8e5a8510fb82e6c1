#!/usr/bin/env bash
# SIGTERM sent to mpirun (what a batch system or Ctrl-C does): Open MPI forwards it to the ranks and
# sends SIGKILL 1 s later (odls_base_sigkill_timeout), so the ranks must stop and checkpoint within
# that time, even inside an equilibrium of thousands of ADR iterations. The signal is sent while
# over a thousand bond pairs have broken (the equilibria then take most of the wall time, so the
# signal usually lands inside one; at a step boundary the run stops there). The test asserts that
# 1. the run says it stopped on the signal and left a checkpoint;
# 2. a restart from it finishes the run (an interrupted equilibrium is finished first);
# 3. the crack measures at the last output agree with an uninterrupted run within 1 %: breaking on
#    the ADR iterate makes a resumed equilibrium another realisation of the crack path, as a
#    different rank count does (coupled_smoke: 0.28 % across ranks on this scene; measured here
#    0.14 % in length).
#   sigterm_mpirun.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
SCENE=(-options_file "$SRC/inputs/default.opts" -time_progress_interval 0.2 -time_checkpoint_interval 0)
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -out_dir "$WORK/full" > "$WORK/full.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -out_dir "$WORK/killed" > "$WORK/killed.log" 2>&1 &
pid=$!
for i in $(seq 1200); do
  if grep -q "broken [1-9][0-9][0-9][0-9]" "$WORK/killed.log" 2>/dev/null; then break; fi
  sleep 0.05
done
sleep 0.1
kill -TERM "$pid"
wait "$pid" || true
grep -E "^pdshrink: stopped" "$WORK/killed.log" || { echo "FAIL: no stop message (killed before it could checkpoint?)"; tail -5 "$WORK/killed.log"; exit 1; }
test -f "$WORK/killed/pdshrink_checkpoint.h5" || { echo "FAIL: no checkpoint"; exit 1; }
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -out_dir "$WORK/restart" -time_restart "$WORK/killed/pdshrink_checkpoint.h5" > "$WORK/restart.log" 2>&1
grep "^Restart from" "$WORK/restart.log"
"$PYTHON" - "$WORK" "$SRC" <<'PY'
import sys
sys.path.insert(0, sys.argv[2] + "/tests/regression")
from crackcsv import rows as csv_rows
work = sys.argv[1]
def last(d):
    return csv_rows(work, d)[-1]
a, b = last("full"), last("restart")
assert a["time_s"] == b["time_s"], (a["time_s"], b["time_s"])
bad = 0
for key in ("length_mm", "volume_mm3", "width_mm"):
    x, y = float(a[key]), float(b[key])
    rel = abs(x - y) / x
    print(f"t={a['time_s']}: {key} uninterrupted {x:.6g} stopped and resumed {y:.6g} rel diff {rel:.2e} (bound 0.01)")
    bad += rel > 0.01
sys.exit(1 if bad else 0)
PY
