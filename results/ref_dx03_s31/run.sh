#!/usr/bin/env bash
# results/ref_dx03_s31/run.sh OUT BIN shape...: the spec's ADR at dsp 2 (the issue's reference) on the paper files at dx 0.3, 1 rank, two at a time (a pool)
set -uo pipefail
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
OUT=$1 BIN=$2; shift 2; mkdir -p $OUT
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
export OUT BIN ROOT
one() {
  s=$1 d=$OUT/ref_$s; [ -f $d/done ] && return; mkdir -p $d
  /usr/bin/time -f %e -o $d/wall mpirun -n 1 $BIN -options_file $ROOT/inputs/paper_$s.opts -geom_dx 0.3 -out_dir $d -time_checkpoint_interval 0 \
    -time_mech_dsp 2 -mech_adr_stiffness_damping 0 -time_mech_rtol_between 0 -mech_rtol 1e-6 -mech_max_it 12000 -mech_error_if_not_converged 0 > $d/pdshrink.log 2>&1 && touch $d/done
}
export -f one
printf '%s\n' "$@" | xargs -P 2 -I{} bash -c 'one {}'
