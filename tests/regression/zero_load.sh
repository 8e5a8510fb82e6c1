#!/usr/bin/env bash
# A scene without load is valid and finishes at once: with -flow_rh 1 (saturated air, P_env = 0)
# or -geom_dry_faces none (sealed) nothing dries, so the water loss is exactly 0 and every
# equilibrium is the zero-load equilibrium u = 0 (one force sweep each, no ADR iterations), so no
# bond breaks. Asserts exit 0, zero crack length and water loss at both output times, and at most
# one force sweep per equilibrium (the ADR would otherwise chase round-off to -mech_max_it).
#   zero_load.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
for case in "rh:-flow_rh 1" "sealed:-geom_dry_faces none"; do
  name=${case%%:*} opts=${case#*:}
  # shellcheck disable=SC2086
  "$MPIEXEC" -n 2 "$PDSHRINK" -time_checkpoint_interval 0 -out_dir "$WORK/$name" $opts > "$WORK/$name.log" 2>&1 \
    || { echo "FAIL: $name exited non-zero"; tail -5 "$WORK/$name.log"; exit 1; }
  "$PYTHON" - "$WORK/$name/pdshrink_cracks.csv" "$WORK/$name.log" "$name" <<'PY'
import csv, re, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert len(rows) == 2, f"{sys.argv[3]}: {len(rows)} rows, expected 2 output times"
for r in rows:
    assert float(r["length_mm"]) == 0 and float(r["water_loss_mm3"]) == 0, f"{sys.argv[3]}: {r}"
last = [l for l in open(sys.argv[2]) if "force sweeps" in l][-1]
eq = int(re.search(r"equilibria\s+(\d+)", last).group(1)); sw = int(re.search(r"force sweeps\s+(\d+)", last).group(1))
assert sw <= eq, f"{sys.argv[3]}: {sw} force sweeps for {eq} equilibria"
print(f"{sys.argv[3]}: no cracks, no water loss, {sw} sweeps for {eq} equilibria: ok")
PY
done
