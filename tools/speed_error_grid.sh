#!/usr/bin/env bash
# Benchmark (not a test): speed against error of the solver settings on a coupled scene (issue 14).
# Runs one scene with each setting of the grid below (16 and the reference), one run after the other on NP ranks, into
# OUT/<label>/ (crack CSV) and OUT/<label>.log, and then tools/speed_error.py against the reference
# run (the spec's ADR at -time_mech_dsp 2, the issue's reference): OUT/speed_error.{md,csv,png}
# with the Pareto front. A finished run (run_finished, tools/bench_common.sh) made with the same scene file
# options, rank count and options (OUT/<label>.grid) is kept (the grid resumes); any other is run again. Each
# run's fields and checkpoint are deleted after it (the grid keeps its crack CSV and log).
#   tools/speed_error_grid.sh [-o OUT] [build-dir]
#   env: SCENE (inputs/paper_sphere.opts), EXTRA ("-geom_dx 0.3"), NP (2), PYTHON (/usr/bin/python3),
#        FINE=1 adds the spec's ADR at dsp 2 and -mech_rtol 1e-7 (the reference's own tolerance error)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$ROOT/results/speed_error"
if [[ "${1:-}" == "-o" ]]; then OUT="$(realpath -m "$2")"; shift 2; fi
BIN="${1:-$ROOT/build}/pdshrink"
SCENE="${SCENE:-$ROOT/inputs/paper_sphere.opts}"
read -r -a EXTRA_OPTS <<<"${EXTRA:--geom_dx 0.3}"
NP="${NP:-2}"
PY="${PYTHON:-/usr/bin/python3}"
[[ -x "$BIN" ]] || { echo "speed_error_grid: error: no pdshrink at $BIN (build first)" >&2; exit 1; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
mkdir -p "$OUT"
# shellcheck source=tools/bench_common.sh
source "$ROOT/tools/bench_common.sh"
SPEC="${SPEC_ADR_OPTS[*]}"
# label | options over the scene file (the file's own settings when empty)
GRID=(
  "reference|$SPEC -time_mech_dsp 2"
  "spec ADR, dsp 4|$SPEC -time_mech_dsp 4"
  "file (dsp 3, beta 0.1, between 1e-3, rtol 1e-5)|"
  "file, dsp 4, rtol 1e-6 (the files before)|-time_mech_dsp 4 -mech_rtol 1e-6"
  "file, dsp 2|-time_mech_dsp 2"
  "file, dsp 8|-time_mech_dsp 8"
  "file, rtol 1e-6|-mech_rtol 1e-6"
  "file, between 1e-2|-time_mech_rtol_between 1e-2"
  "file, gate 1e-3|-mech_break_rtol 1e-3"
  "file, beta 0.25|-mech_adr_stiffness_damping 0.25"
  "file, dS_max 0.05|-flow_dS_max 0.05"
  "file, extrapolate|-time_mech_extrapolate linear"
  "file, beta 0.25, extrapolate|-mech_adr_stiffness_damping 0.25 -time_mech_extrapolate linear"
  "file, between 1e-2, extrapolate|-time_mech_rtol_between 1e-2 -time_mech_extrapolate linear"
  "file, beta 0.25, between 1e-2, extrapolate|-mech_adr_stiffness_damping 0.25 -time_mech_rtol_between 1e-2 -time_mech_extrapolate linear"
  "spec ADR, dsp 4, mass bound|$SPEC -time_mech_dsp 4 -mech_adr_mass bound"
  "file, mass bound|-mech_adr_mass bound"
)
[[ "${FINE:-0}" == 1 ]] && GRID+=("spec ADR, dsp 2, rtol 1e-7|$SPEC -time_mech_dsp 2 -mech_rtol 1e-7")
dirs=() labels=()
for entry in "${GRID[@]}"; do
  label="${entry%%|*}" opts="${entry#*|}"
  name="$(echo "$label" | tr -c 'A-Za-z0-9.\n' '_' | sed 's/__*/_/g; s/_$//')"
  dir="$OUT/$name"
  # What a run was made with: the scene file's options (options_files_digest: a changed comment is the
  # same scene), the rank count and the options. A finished run is kept only when they are the same.
  want="scene $(options_files_digest -options_file "$SCENE") np $NP options ${EXTRA_OPTS[*]} $opts"
  if run_finished "$OUT/$name.log" && [[ -f "$dir/pdshrink_cracks.csv" ]] && [[ "$(cat "$OUT/$name.grid" 2>/dev/null)" == "$want" ]]; then
    echo "speed_error_grid: $label: kept ($OUT/$name.log)"
  else
    [[ -f "$dir/pdshrink_cracks.csv" ]] && echo "speed_error_grid: $label: made with another scene file, rank count or options (or before $name.grid was kept): running again"
    rm -f "$OUT/$name.grid"
    read -r -a o <<<"$opts"
    echo "speed_error_grid: $label: mpirun -n $NP pdshrink -options_file $SCENE ${EXTRA_OPTS[*]} $opts"
    mpirun -n "$NP" "$BIN" -options_file "$SCENE" "${EXTRA_OPTS[@]}" "${o[@]}" -time_checkpoint_interval 0 -time_progress_interval 0 \
      -out_dir "$dir" > "$OUT/$name.log" 2>&1 || { echo "speed_error_grid: error: the run '$label' failed:" >&2; tail -3 "$OUT/$name.log" >&2; exit 1; }
    rm -f "$dir"/*.h5 "$dir"/*.xmf # the grid keeps the crack CSV and the log (60 MB of fields a run otherwise)
    echo "$want" > "$OUT/$name.grid"
  fi
  [[ "$label" == reference ]] && continue
  dirs+=("$dir") labels+=(--label "$dir=$label")
done
"$PY" "$ROOT/tools/speed_error.py" --ref "$OUT/reference" "${labels[@]}" -o "$OUT/speed_error" \
  --title "$(basename "$SCENE") ${EXTRA_OPTS[*]}, $NP ranks: largest deviation from the spec's ADR at dsp 2" "${dirs[@]}"
