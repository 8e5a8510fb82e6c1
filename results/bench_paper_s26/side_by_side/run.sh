#!/usr/bin/env bash
# The AVX-512 build (build/pdshrink) against an AVX2 build of the same code (AVX2_BIN, made with
# cmake -S . -B build_avx2 -DCMAKE_BUILD_TYPE=Release -DPDSHRINK_NATIVE=OFF -DCMAKE_CXX_FLAGS=-march=haswell),
# the paper sphere to 120 s on 2 ranks, alternated A B A B; logs here as <build>_<k>.log.
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../../.." && pwd)"
AVX2_BIN="${AVX2_BIN:-$ROOT/build_avx2/pdshrink}"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
for k in 1 2; do
  for b in avx512 avx2; do
    bin="$ROOT/build/pdshrink"; [ $b = avx2 ] && bin="$AVX2_BIN"
    mpirun -n 2 "$bin" -options_file "$ROOT/inputs/paper_sphere.opts" -out_dir "$(mktemp -d)" -time_outputs 120 \
      -time_checkpoint_interval 0 -log_view > "$HERE/${b}_$k.log" 2>&1
  done
done
