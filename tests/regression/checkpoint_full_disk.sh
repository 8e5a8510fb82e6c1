#!/usr/bin/env bash
# A checkpoint that cannot be written (full disk) is one clear error on every rank, without a
# hang or a crash, and the previous checkpoint stays intact with no temporary file left. Scene S
# S with outputs at 2 and 4 s into a 1450 KB tmpfs: the 2 s output and checkpoint fit, and so does
# the 4 s output (its room check asks for about 540 KB), but not the 4 s checkpoint (sizes measured: .h5 after one
# step 607 KB and after two 992 KB, checkpoint 245 KB, so 1.24 MB are used before the second
# checkpoint's temporary file). Needs permission
# to mount a tmpfs (root); otherwise the test says so and passes.
#   checkpoint_full_disk.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -uo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK/disk"
if ! mount -t tmpfs -o size=1450k tmpfs "$WORK/disk" 2> /dev/null; then echo "skipped: cannot mount a tmpfs here"; exit 0; fi
trap 'umount "$WORK/disk"' EXIT
S=(-geom_diameter 3 -geom_height 3 -geom_dx 0.3 -meso_diameter 1 -meso_fraction 0.2 -meso_max_time 10
   -paste_gamma_factor 3 -time_progress_interval 0 -time_checkpoint_interval 0 -time_outputs 2,4)
fail=0
for np in 1 2; do
  rc=0
  timeout 120 "$MPIEXEC" -n $np "$PDSHRINK" "${S[@]}" -out_dir "$WORK/disk/o$np" > "$WORK/np$np.log" 2>&1 || rc=$?
  lines=$(grep -c "pdshrink: error:" "$WORK/np$np.log" || true)
  if [ $rc -eq 0 ] || [ $rc -eq 124 ] || [ $rc -gt 128 ] || [ "$lines" -ne 1 ] || ! grep -q "pdshrink: error: checkpoint .*_checkpoint.h5.tmp: writing dataset" "$WORK/np$np.log"; then
    echo "FAIL ($np ranks): exit $rc, $lines error lines"; cat "$WORK/np$np.log"; fail=1
  fi
  if ls "$WORK/disk/o$np"/*.tmp > /dev/null 2>&1; then echo "FAIL ($np ranks): a temporary file is left"; fail=1; fi
  "$PYTHON" -c "import h5py,sys; t=h5py.File(sys.argv[1],'r')['state'].attrs['time']; print('$np ranks: the previous checkpoint is intact, t =', t); sys.exit(int(t != 2.0))" "$WORK/disk/o$np/pdshrink_checkpoint.h5" || fail=1
  rm -rf "$WORK/disk/o$np"
done
exit $fail
