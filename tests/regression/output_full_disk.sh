#!/usr/bin/env bash
# A full disk during the output: a 1000 kB tmpfs holds the tiny scene's first output step but
# not the second. The run must end (no hang) with a non-zero exit and the "no room" error, and
# the .h5 and both .xmf files must hold exactly the first step, readable by h5py (tools/pdread.py).
# Needs root for mount -t tmpfs: skipped (exit 77) otherwise.
# Arguments: pdshrink mpiexec python src work
set -uo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK/mnt"
if ! mount -t tmpfs -o size=1000k tmpfs "$WORK/mnt" 2>/dev/null; then
  echo "SKIP: cannot mount a tmpfs (needs root)"
  exit 77
fi
trap 'umount "$WORK/mnt"' EXIT
S="-geom_diameter 3 -geom_height 3 -geom_dx 0.3 -meso_diameter 1 -meso_fraction 0.2 -meso_max_time 10 -paste_gamma_factor 3 -time_outputs 10,30,60 -time_checkpoint_interval 0"
cd "$SRC"
timeout 300 "$MPIEXEC" -n 2 "$PDSHRINK" -options_file inputs/default.opts $S -out_dir "$WORK/mnt/o" > "$WORK/run.log" 2>&1
rc=$?
echo "exit $rc"
[ $rc -ne 124 ] || { echo "FAIL: the run hung"; exit 1; }
[ $rc -ne 0 ] || { echo "FAIL: exit 0 on a full disk"; exit 1; }
grep -q "no room in $WORK/mnt/o for the output at t = 30" "$WORK/run.log" || { echo "FAIL: no 'no room' error"; cat "$WORK/run.log"; exit 1; }
"$PYTHON" - "$SRC/tools" "$WORK/mnt/o" <<'PY' || exit 1
import sys, xml.etree.ElementTree as ET
sys.path.insert(0, sys.argv[1])
import pdread
out = sys.argv[2]
run = pdread.Run(f"{out}/pdshrink.h5")
assert list(run.times) == [10.0], run.times
f = run.fields(10)
assert set(f) == {"P", "S", "u", "damage", "theta"}, sorted(f)
for x in ("pdshrink.xmf", "pdshrink_grid.xmf"):
    grids = [g for g in ET.parse(f"{out}/{x}").getroot().iter("Grid") if g.get("GridType") == "Uniform"]
    times = [float(g.find("Time").get("Value")) for g in grids]
    assert times == [10.0], (x, times)
print("full disk: the .h5 and both .xmf hold the step at t = 10 s, readable")
PY
