#!/usr/bin/env bash
# Benchmark (not a test): how far one setting's operator applications move over rank counts (issue 14).
# Runs the scene with each setting below on each rank count of NPS (one run after the other; 3 ranks
# on 2 cores with --oversubscribe: the counts do not depend on load), into OUT/<name>_np<N>/ (crack CSV)
# and OUT/<name>_np<N>.log, then tools/count_spread.py against REF: OUT/count_spread.md with each
# setting's counts, median and largest crack deviation. A finished run is kept (the script resumes).
#   tools/count_spread.sh [-o OUT] [build-dir]
#   env: SCENE (inputs/paper_sphere.opts), EXTRA ("-geom_dx 0.3"), NPS ("1 2 3"),
#        REF (results/speed_error_dx03/reference, the spec's ADR at dsp 2 of that scene), PYTHON (/usr/bin/python3)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$ROOT/results/count_spread"
if [[ "${1:-}" == "-o" ]]; then OUT="$(realpath -m "$2")"; shift 2; fi
BIN="${1:-$ROOT/build}/pdshrink"
SCENE="${SCENE:-$ROOT/inputs/paper_sphere.opts}"
read -r -a EXTRA_OPTS <<<"${EXTRA:--geom_dx 0.3}"
read -r -a NPS <<<"${NPS:-1 2 3}"
REF="${REF:-$ROOT/results/speed_error_dx03/reference}"
PY="${PYTHON:-/usr/bin/python3}"
[[ -x "$BIN" ]] || { echo "count_spread: error: no pdshrink at $BIN (build first)" >&2; exit 1; }
[[ -f "$REF/pdshrink_cracks.csv" ]] || { echo "count_spread: error: no reference crack CSV at $REF" >&2; exit 1; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
mkdir -p "$OUT"
# shellcheck source=tools/bench_common.sh
source "$ROOT/tools/bench_common.sh"
# name | label | options over the scene file
SETTINGS=(
  "file|the paper file|"
  "bound|file, -mech_adr_mass bound|-mech_adr_mass bound"
  "local|file, -mech_adr_local 64|-mech_adr_local 64"
  "between_1e_2|file, -time_mech_rtol_between 1e-2|-time_mech_rtol_between 1e-2"
  "beta_0.25|file, -mech_adr_stiffness_damping 0.25|-mech_adr_stiffness_damping 0.25"
)
args=()
for entry in "${SETTINGS[@]}"; do
  IFS='|' read -r name label opts <<<"$entry"
  dirs=""
  for np in "${NPS[@]}"; do
    dir="$OUT/${name}_np$np"
    if run_finished "$dir.log" && [[ -f "$dir/pdshrink_cracks.csv" ]]; then
      echo "count_spread: $label on $np ranks: kept ($dir.log)"
    else
      read -r -a o <<<"$opts"
      echo "count_spread: $label on $np ranks: mpirun -n $np pdshrink -options_file $SCENE ${EXTRA_OPTS[*]} $opts"
      mpirun --oversubscribe -n "$np" "$BIN" -options_file "$SCENE" "${EXTRA_OPTS[@]}" "${o[@]}" -mech_converged_reason -time_checkpoint_interval 0 \
        -time_progress_interval 30 -out_dir "$dir" > "$dir.log" 2>&1 || { echo "count_spread: error: the run '$label' on $np ranks failed:" >&2; tail -3 "$dir.log" >&2; exit 1; }
      rm -f "$dir"/*.h5 "$dir"/*.xmf # keeps the crack CSV and the log
    fi
    dirs+="${dirs:+,}$dir"
  done
  args+=(--setting "$label=$dirs")
done
"$PY" "$ROOT/tools/count_spread.py" --ref "$REF" -o "$OUT/count_spread.md" "${args[@]}"
