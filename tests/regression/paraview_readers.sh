#!/usr/bin/env bash
# Every XDMF file of the default scene opened in ParaView's readers (Xdmf3ReaderS, Xdmf3ReaderT
# and the legacy XDMFReader) under pvbatch: point and cell counts, every array at every time
# against the HDF5 file, the box view against the point fields, and a Threshold on damage that
# must return the crack report's damaged-point count. Skipped (exit 77) without pvbatch/xvfb-run.
# Arguments: pdshrink mpiexec python src work
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
if ! command -v pvbatch >/dev/null || ! command -v xvfb-run >/dev/null; then
  echo "SKIP: pvbatch or xvfb-run not installed (apt-get install paraview python3-paraview xvfb, or tools/setup.sh test)"
  exit 77
fi
rm -rf "$WORK" && mkdir -p "$WORK"
cd "$SRC"
"$MPIEXEC" -n 2 "$PDSHRINK" -options_file inputs/default.opts -out_dir "$WORK/out" -time_checkpoint_interval 0 > "$WORK/run.log" 2>&1 || { cat "$WORK/run.log"; exit 1; }
xvfb-run -a pvbatch "$SRC/tests/regression/pv_check_readers.py" "$SRC/tools" "$WORK/out" 2>&1 | tee "$WORK/check.log"
grep -q "^paraview readers: ok" "$WORK/check.log"
