#!/usr/bin/env bash
# results/seed2_dx03_s31/run.sh OUT BIN "name|shape|seed|extra"...: paper files at dx 0.3 to 18000 s, 1 rank, a pool of two
set -uo pipefail
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
OUT=$1 BIN=$2; shift 2; mkdir -p $OUT
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
export OUT BIN ROOT
one() {
  IFS='|' read -r name s seed extra <<< "$1"
  d=$OUT/$name; [ -f $d/done ] && return; mkdir -p $d
  /usr/bin/time -f %e -o $d/wall mpirun -n 1 $BIN -options_file $ROOT/inputs/paper_$s.opts -geom_dx 0.3 -meso_seed $seed -out_dir $d -time_checkpoint_interval 0 $extra > $d/pdshrink.log 2>&1 && touch $d/done
}
export -f one
printf '%s\n' "$@" | xargs -P 2 -I{} bash -c 'one "{}"'
