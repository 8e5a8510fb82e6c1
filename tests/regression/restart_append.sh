#!/usr/bin/env bash
# Restart into the same folder appends to the run it continues (scene S of issue 17: cylinder
# 3 x 3 mm, dx 0.3, 20 % aggregates of 1 mm, gamma factor 3, 2 ranks):
#  1. a run with outputs 10, 30, 60 s, then a restart from its 60 s checkpoint into the same
#     folder with outputs 10, 30, 60, 120, 300 s: the CSV, the .h5 and the .xmf hold all five
#     times, and the first three CSV rows are the first run's, byte for byte;
#  2. the continued run equals the uninterrupted run with the five outputs: the same CSV (every
#     digit) and bitwise the same final fields (nothing in the solver history is lost);
#  3. restarting the finished run says "nothing to do", exits 0 and leaves every file unchanged;
#  4. an .h5 without its HDF5 signature (a run killed before the file's first flush): restarting
#     from the 60 s checkpoint with outputs 120, 300 (none done before it) writes the file anew,
#     and its last step equals the uninterrupted run's bitwise; with outputs 10 ... 300 (three done
#     in the lost file) the restart refuses with one line and a non-zero exit.
#   restart_append.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
S=(-geom_diameter 3 -geom_height 3 -geom_dx 0.3 -meso_diameter 1 -meso_fraction 0.2 -meso_max_time 10
   -paste_gamma_factor 3 -time_progress_interval 0 -time_checkpoint_interval 0)
"$MPIEXEC" -n 2 "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60 -out_dir "$WORK/run" > "$WORK/first.log" 2>&1
cp "$WORK/run/pdshrink_cracks.csv" "$WORK/first.csv"
cp "$WORK/run/pdshrink_checkpoint.h5" "$WORK/ckpt60.h5"
"$MPIEXEC" -n 2 "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60,120,300 -time_restart "$WORK/ckpt60.h5" -out_dir "$WORK/run" > "$WORK/restart.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60,120,300 -out_dir "$WORK/full" > "$WORK/full.log" 2>&1
diff "$WORK/full/pdshrink_cracks.csv" "$WORK/run/pdshrink_cracks.csv"
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/full/pdshrink.h5" "$WORK/run/pdshrink.h5" --bitwise
# 3. the finished run again: nothing to do, files untouched
(cd "$WORK/run" && md5sum pdshrink.h5 pdshrink.xmf pdshrink_cracks.csv pdshrink_checkpoint.h5 > "$WORK/before.md5")
"$MPIEXEC" -n 2 "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60,120,300 -time_restart "$WORK/run/pdshrink_checkpoint.h5" -out_dir "$WORK/run" > "$WORK/again.log" 2>&1
grep -q "nothing to do" "$WORK/again.log" || { echo "restart of a finished run: no 'nothing to do'"; cat "$WORK/again.log"; exit 1; }
(cd "$WORK/run" && md5sum -c --quiet "$WORK/before.md5") || { echo "restart of a finished run changed a file"; exit 1; }
# 4. an unreadable .h5: written anew when nothing in it is kept, refused when outputs are lost
mkdir -p "$WORK/lost" && cp "$WORK/run/pdshrink.h5" "$WORK/lost/" && dd if=/dev/zero of="$WORK/lost/pdshrink.h5" bs=4096 count=1 conv=notrunc status=none
"$MPIEXEC" -n 2 "$PDSHRINK" "${S[@]}" -time_outputs 120,300 -time_restart "$WORK/ckpt60.h5" -out_dir "$WORK/lost" > "$WORK/lost.log" 2>&1 || { echo "restart over an unreadable .h5 with no output done failed"; cat "$WORK/lost.log"; exit 1; }
grep -q "written anew" "$WORK/lost.log" || { echo "no 'written anew' notice"; cat "$WORK/lost.log"; exit 1; }
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/full/pdshrink.h5" "$WORK/lost/pdshrink.h5" --bitwise
dd if=/dev/zero of="$WORK/lost/pdshrink.h5" bs=4096 count=1 conv=notrunc status=none
if "$MPIEXEC" -n 2 "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60,120,300 -time_restart "$WORK/ckpt60.h5" -out_dir "$WORK/lost" > "$WORK/lost3.log" 2>&1; then
  echo "restart over an unreadable .h5 that held three outputs did not fail"; exit 1
fi
n=$(grep -c "cannot reopen .*3 output time(s)" "$WORK/lost3.log" || true)
[ "$n" -ge 1 ] || { echo "no one-line error naming the 3 lost output times"; cat "$WORK/lost3.log"; exit 1; }
"$PYTHON" - "$WORK" <<'PY'
import sys, h5py, re
work = sys.argv[1]
want = [10.0, 30.0, 60.0, 120.0, 300.0]
rows = open(f"{work}/run/pdshrink_cracks.csv").read().splitlines()
first = open(f"{work}/first.csv").read().splitlines()
bad = 0
times = [float(r.split(",")[0]) for r in rows[1:]]
if times != want: print("CSV times", times, "expected", want); bad = 1
if rows[:4] != first: print("the first run's CSV rows changed"); bad = 1
with h5py.File(f"{work}/run/pdshrink.h5", "r") as f:
    st = sorted(f["steps"].keys())
    ht = [float(f["steps"][k].attrs["time"]) for k in st]
    if ht != want: print(".h5 step times", ht, "expected", want); bad = 1
    for k in st:
        for name in ("P", "S", "u", "damage", "theta", "broken_pairs"):
            if name not in f["steps"][k]: print(".h5 step", k, "lacks", name); bad = 1
xt = [float(x) for x in re.findall(r'<Time Value="([^"]+)"', open(f"{work}/run/pdshrink.xmf").read())]
if xt != want: print(".xmf times", xt, "expected", want); bad = 1
print("restart append:", "FAIL" if bad else "ok", "(CSV, .h5 and .xmf hold", want, ")")
sys.exit(bad)
PY
