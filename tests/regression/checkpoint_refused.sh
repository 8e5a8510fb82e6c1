#!/usr/bin/env bash
# A checkpoint is refused, with one line naming the reason and a non-zero exit (no hang), when it
# belongs to another problem or is damaged:
#  - foreign: another meso seed, horizon (-geom_m), paste E, ambient RH; a box with its x and y sides swapped;
#  - crafted: interval 0, next_output -1, time NaN, /state/broken_pairs or /state/u missing, a
#    broken pair stored twice or out of order,
#    /state/P of the wrong length, /problem missing (an older file), not an HDF5 file at all.
# Every case at 2 ranks, some at 1 rank; each within 120 s (a hang fails).
#   checkpoint_refused.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
S=(-geom_diameter 3 -geom_height 3 -geom_dx 0.3 -meso_diameter 1 -meso_fraction 0.2 -meso_max_time 10
   -paste_gamma_factor 3 -time_progress_interval 0 -time_checkpoint_interval 0 -time_outputs 2,4)
B=(-geom_type box -geom_lx 2 -geom_ly 3 -geom_lz 2 -geom_dx 0.3 -meso_none -time_progress_interval 0 -time_checkpoint_interval 0 -time_outputs 2,4)
"$MPIEXEC" -n 2 "$PDSHRINK" "${S[@]}" -time_outputs 2 -out_dir "$WORK/s" > "$WORK/s.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" "${B[@]}" -time_outputs 2 -out_dir "$WORK/b" > "$WORK/b.log" 2>&1
"$PYTHON" - "$WORK" <<'PY'
import sys, shutil, h5py, numpy as np
w = sys.argv[1]
src = f"{w}/s/pdshrink_checkpoint.h5"
def craft(name, fn):
    shutil.copy(src, f"{w}/{name}.h5")
    with h5py.File(f"{w}/{name}.h5", "r+") as f: fn(f)
craft("interval0", lambda f: f["state"].attrs.modify("interval", 0.0))
craft("next_output", lambda f: f["state"].attrs.modify("next_output", -1.0))
craft("time_nan", lambda f: f["state"].attrs.modify("time", float("nan")))
def nopairs(f): del f["state/broken_pairs"]
craft("no_pairs", nopairs)
def setpairs(rows):
    def fn(f):
        del f["state/broken_pairs"]; f["state/broken_pairs"] = np.array(rows, dtype=np.int64).reshape(-1, 2)
    return fn
craft("pair_twice", setpairs([[0, 1], [2, 3], [0, 1]]))
craft("pair_reversed", setpairs([[5, 3]]))
def nou(f): del f["state/u"]
craft("no_u", nou)
def shortP(f):
    p = f["state/P"][...]; del f["state/P"]; f["state/P"] = p[:-1]
craft("short_P", shortP)
def noproblem(f): del f["problem"]
craft("no_problem", noproblem)
open(f"{w}/not_hdf5.h5", "w").write("not a checkpoint\n")
PY
fail=0
check() { # np scene-array-name checkpoint expected-text extra options...
  local np=$1 scene=$2 ck=$3 want=$4; shift 4
  local -n sc=$scene
  local log="$WORK/case_$((++n)).log" rc=0
  timeout 120 "$MPIEXEC" -n "$np" "$PDSHRINK" "${sc[@]}" -out_dir "$WORK/out_$n" -time_restart "$ck" "$@" > "$log" 2>&1 || rc=$?
  local lines; lines=$(grep -c "pdshrink: error:" "$log" || true)
  if [ "$rc" -eq 0 ] || [ "$rc" -eq 124 ] || [ "$lines" -ne 1 ] || ! grep "pdshrink: error:" "$log" | grep -qF -- "$want" || grep -q "PETSC ERROR\|HDF5-DIAG" "$log"; then
    echo "FAIL ($np ranks, $ck $*): exit $rc, expected one error line with '$want':"; cat "$log"; fail=1
  else echo "ok ($np ranks) $(grep "pdshrink: error:" "$log")"; fi
}
n=0
C="$WORK/s/pdshrink_checkpoint.h5"
check 2 S "$C" "meso_seed" -meso_seed 2
check 1 S "$C" "meso_seed" -meso_seed 2
check 2 S "$C" "geom_m" -geom_m 2.5
check 2 S "$C" "paste_E" -paste_E 20000
check 2 S "$C" "flow_rh" -flow_rh 0.6
check 2 B "$WORK/b/pdshrink_checkpoint.h5" "geom_lx" -geom_lx 3 -geom_ly 2
for np in 1 2; do
  check $np S "$WORK/interval0.h5" "interval"
  check $np S "$WORK/next_output.h5" "next_output"
  check $np S "$WORK/no_pairs.h5" "/state/broken_pairs is missing"
done
check 2 S "$WORK/pair_twice.h5" "holds a pair twice"
check 3 S "$WORK/pair_twice.h5" "holds a pair twice"
check 2 S "$WORK/pair_reversed.h5" "holds a pair outside 0 <= a < b"
check 2 S "$WORK/time_nan.h5" "time"
check 2 S "$WORK/no_u.h5" "/state/u is missing"
check 2 S "$WORK/short_P.h5" "/state/P"
check 2 S "$WORK/no_problem.h5" "/problem"
check 2 S "$WORK/not_hdf5.h5" "not a readable HDF5 file"
# The genuine checkpoint restarts (on another rank count too).
"$MPIEXEC" -n 1 "$PDSHRINK" "${S[@]}" -out_dir "$WORK/ok" -time_restart "$C" > "$WORK/ok.log" 2>&1 || { echo "FAIL: the genuine checkpoint was refused"; cat "$WORK/ok.log"; fail=1; }
exit $fail
