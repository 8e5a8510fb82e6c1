#!/usr/bin/env bash
# -time_mech_extrapolate linear keeps the run's promise of the same bits on any rank count and
# across a restart: its coefficient a is a double-double sum (the same bits on any partition),
# and the checkpoint holds the two equilibria it extrapolates from (mech_extrapolation_count,
# x_u_last, x_u_older, x_sp_older). Scene S of regression.restart_ranks (breaking on the ADR
# iterate). The uninterrupted runs on 1, 2 and 3 ranks to 300 s are bitwise equal, and a 2-rank
# checkpoint at 60 s restarted on 2 and on 3 ranks ends bitwise equal to them (fields, broken
# pairs, crack CSV). Before the checkpoint held those equilibria, the restart's next two
# equilibria started plainly and the restarts ended on another crack path. The plain start's run
# must differ from the extrapolated one, so the test sees the extrapolation act.
#   restart_extrapolate.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
# shellcheck source=tests/common/runs.sh
source "$SRC/tests/common/runs.sh"
S=("${SCENE_S[@]}")
X=(-time_mech_extrapolate linear)
OUT=(-time_outputs 10,30,60,120,300)
run() { # run NP LOG ARGS...: one run, its log kept, a failure named
  local np=$1 log=$2; shift 2
  "$MPIEXEC" --oversubscribe -n "$np" "$PDSHRINK" "$@" > "$log" 2>&1 || { echo "FAIL: $log exited non-zero"; tail -5 "$log"; exit 1; }
}
run 2 "$WORK/first.log" "${S[@]}" "${X[@]}" -time_outputs 10,30,60 -out_dir "$WORK/first"
"$PYTHON" - "$WORK/first/pdshrink_checkpoint.h5" <<'PY'
import h5py, sys
s = h5py.File(sys.argv[1])["state"]
n = int(s.attrs["mech_extrapolation_count"])
print("checkpoint at t = %g s holds %d equilibria for the extrapolation" % (s.attrs["time"], n))
sys.exit(0 if n == 2 and all(k in s for k in ("x_u_last", "x_u_older", "x_sp_older")) else 1)
PY
for np in 1 2 3; do run $np "$WORK/full$np.log" "${S[@]}" "${X[@]}" "${OUT[@]}" -out_dir "$WORK/full$np"; done
for np in 2 3; do
  run $np "$WORK/restart$np.log" "${S[@]}" "${X[@]}" "${OUT[@]}" -time_restart "$WORK/first/pdshrink_checkpoint.h5" -out_dir "$WORK/restart$np"
done
run 2 "$WORK/plain.log" "${S[@]}" "${OUT[@]}" -out_dir "$WORK/plain"
bad=0
for r in full1 full3 restart2 restart3; do same_run "$WORK/full2" "$WORK/$r" || bad=1; done
if "$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/full2/pdshrink.h5" "$WORK/plain/pdshrink.h5" --bitwise > "$WORK/plain_compare.txt" 2>&1; then
  echo "FAIL: the plain start gives the extrapolated run's bits, so the extrapolation did not act"; bad=1
else echo "the plain start's run differs from the extrapolated one: ok"; fi
exit $bad
