#!/usr/bin/env bash
source /work/mpienv.sh
cd /work/runs/s26/sbs
for k in 1 2; do
  for b in avx512 avx2; do
    bin=/work/main/build/pdshrink; [ $b = avx2 ] && bin=/work/runs/s26/b_avx2/pdshrink
    mpirun -n 2 $bin -options_file /work/main/inputs/paper_sphere.opts -out_dir /tmp/sbs_$b -time_outputs 120 -time_checkpoint_interval 0 -log_view > ${b}_$k.log 2>&1
  done
done
