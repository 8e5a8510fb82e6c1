#!/usr/bin/env bash
# The aggregate-shape study (issue 15): runs shapes x seeds (x paste gamma factors x ITZ strength
# factors) of a base scene at a chosen lattice spacing, one pdshrink run per folder
# OUT/<shape>_s<seed>[_g<gamma>][_i<itz>], then writes OUT/study_runs.csv (tools/study_collect.py,
# one row per run and output time), OUT/study_stats.{csv,md} (tools/study_stats.py) and the
# Figure 4 and Figure 3 analogues OUT/study_fig4.png, OUT/study_fig3.png (tools/plot_study.py).
#
#   tools/study.sh [options] [-- extra pdshrink options]
#     -o DIR        results folder (default results/study)
#     -base FILE    base options file, {shape} replaced by the shape (default inputs/paper_{shape}.opts)
#     -shapes LIST  comma-separated shapes (default sphere,icosahedron,dodecahedron,octahedron,cube)
#     -seeds LIST   comma-separated -meso_seed values (default 1,2,3,4,5)
#     -dx DX        -geom_dx [mm] (default: the base file's)
#     -gamma LIST   comma-separated -paste_gamma_factor values (default: the base file's)
#     -itz LIST     comma-separated -itz_strength_factor values (default: the base file's)
#     -np N         MPI ranks per run (default 2)
#     -bin PATH     the pdshrink binary (default build/pdshrink); -mpiexec CMD (default "mpirun --oversubscribe")
#     -runs-only    run, do not collect, analyse or plot; -report-only: only collect, analyse, plot
#     -h            this text
# Resumable: a run whose output file holds its last output time (as a complete step, with its row
# in the crack CSV) is skipped; an unfinished run continues from its checkpoint (-time_restart),
# or starts again when it has none. A finished run made with other options, or with an options file
# whose options have changed since, is an error (use another -o). Each folder keeps the options
# (study_command; an options file inside the repository by its path from the repository's top, so a
# study folder moves between checkouts), a digest of each options file's options without its comments
# (study_options_files), the log (study.log),
# the summed wall time of its attempts (study_wall_s) and, once finished, its record
# (study_rows.csv, study_sections.npz: tools/study_collect.py --record). The record is what the
# report needs: a finished run whose pdshrink.h5 was removed (it is too big for the repository)
# still counts as finished and still gives its rows and Figure 3 sections.
# The paper's protocol (5 shapes x 5 seeds at dx 0.2 mm to 18,000 s; 13-20 min a run on 2 ranks with
# the AVX2 point-group sweep, results/bench_paper; about 6 hours):
#   tools/study.sh -o results/study_dx02
# The sensitivity runs of issue 15 (cube and sphere, 3 seeds, dx 0.3; -gamma and -itz together
# run every combination, so the two sweeps go to two folders):
#   tools/study.sh -o results/sens_gamma -shapes cube,sphere -seeds 1,2,3 -dx 0.3 -gamma 1.5,2,2.5,3
#   tools/study.sh -o results/sens_itz -shapes cube,sphere -seeds 1,2,3 -dx 0.3 -itz 0.5,0.75,1
# A small look (about a minute a run on 2 shared cores): 6 x 12 mm cylinder at dx 0.4, 2 shapes x 2 seeds:
#   tools/study.sh -o /tmp/small -shapes cube,sphere -seeds 1,2 -dx 0.4 -- -geom_diameter 6 -geom_height 12 -meso_diameter 2 -time_outputs 60,300
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY=${PDSHRINK_PYTHON:-/usr/bin/python3}
die() { echo "study.sh: error: $*" >&2; exit 1; }
usage() { sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
OUT=results/study BASE="$ROOT/inputs/paper_{shape}.opts" SHAPES=sphere,icosahedron,dodecahedron,octahedron,cube SEEDS=1,2,3,4,5
DX="" GAMMAS="" ITZS="" NP=2 BIN="$ROOT/build/pdshrink" MPIEXEC="mpirun --oversubscribe" DO_RUNS=1 DO_REPORT=1
EXTRA=()
while (($#)); do
  case "$1" in
    -h | -help | --help) usage; exit 0 ;;
    --) shift; EXTRA=("$@"); break ;;
    -runs-only) DO_REPORT=0; shift; continue ;;
    -report-only) DO_RUNS=0; shift; continue ;;
    -o | -base | -shapes | -seeds | -dx | -gamma | -itz | -np | -bin | -mpiexec)
      (($# >= 2)) && [[ -n "$2" ]] || die "$1 needs a value (study.sh -h for usage)" ;;
    *) die "unknown argument '$1' (pdshrink options go after --; study.sh -h for usage)" ;;
  esac
  case "$1" in
    -o) OUT=$2 ;; -base) BASE=$2 ;; -shapes) SHAPES=$2 ;; -seeds) SEEDS=$2 ;; -dx) DX=$2 ;;
    -gamma) GAMMAS=$2 ;; -itz) ITZS=$2 ;; -np) NP=$2 ;; -bin) BIN=$2 ;; -mpiexec) MPIEXEC=$2 ;;
  esac
  shift 2
done
num='^[0-9]*\.?[0-9]+([eE][-+]?[0-9]+)?$'
[[ "$NP" =~ ^[1-9][0-9]*$ ]] || die "-np must be a positive integer, got '$NP'"
for s in ${SEEDS//,/ }; do [[ "$s" =~ ^[0-9]+$ ]] || die "-seeds must be non-negative integers, got '$s'"; done
for v in $DX ${GAMMAS//,/ } ${ITZS//,/ }; do [[ "$v" =~ $num ]] || die "-dx, -gamma and -itz take positive numbers, got '$v'"; done
# The base options file of a shape, as an absolute path (the runs' recorded options do not depend
# on the folder study.sh is started from).
base_of() {
  local f=${BASE//\{shape\}/$1}
  [[ -r "$f" && -f "$f" ]] || die "base options file '$f' cannot be read"
  echo "$(cd "$(dirname "$f")" && pwd)/$(basename "$f")"
}
for shape in ${SHAPES//,/ }; do
  case "$shape" in sphere | cube | octahedron | dodecahedron | icosahedron) ;; *) die "-shapes: unknown shape '$shape' (sphere, cube, octahedron, dodecahedron, icosahedron)" ;; esac
  base_of "$shape" > /dev/null
done
if ((DO_RUNS)); then
  [[ -x "$BIN" ]] || die "pdshrink binary '$BIN' not found (build it, or give -bin)"
fi
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
mkdir -p "$OUT"
# Ctrl-C or SIGTERM: pdshrink writes its checkpoint and exits 0; stop the study there too (the same
# command continues it).
CUR_DIR="" CUR_T0=""
# shellcheck source=tools/add_wall.sh
source "$ROOT/tools/add_wall.sh"
trap '[[ -n "$CUR_DIR" ]] && add_wall "$CUR_DIR/study_wall_s" "$CUR_T0"; echo "study: interrupted; the same command continues the study" >&2; exit 130' INT TERM

# shellcheck source=tools/bench_common.sh
source "$ROOT/tools/bench_common.sh" # options_files_digest

# One run: folder, then the pdshrink options. Skips a finished run, continues an unfinished one
# from its checkpoint, refuses a finished run made with other options.
run_one() {
  local dir=$1 name
  shift
  name=$(basename "$dir")
  local want a rec=()
  for a in "$@"; do rec+=("${a#"$ROOT"/}"); done
  want=$(printf '%s\n' "${rec[@]}")
  local scenes
  scenes=$(options_files_digest "$@")
  # Other options, or an options file whose options changed since (study_options_files; a run made
  # before the digest was kept has none and is taken as it is): refused when finished, else started again.
  local other=""
  if [[ -f "$dir/study_command" ]]; then
    if [[ "$(cat "$dir/study_command")" != "$want" ]]; then
      other="was run with other options (see $dir/study_command)"
    elif [[ -f "$dir/study_options_files" && "$(cat "$dir/study_options_files")" != "$scenes" ]]; then
      other="was run with an options file whose options have changed since (see $dir/study_options_files)"
    fi
  fi
  if [[ -n "$other" ]]; then
    "$PY" "$ROOT/tools/study_collect.py" --finished "$dir" && die "$dir $other: use another -o"
    echo "study: $name: unfinished run that $other, starting again"
    rm -rf "$dir"
  fi
  if [[ -f "$dir/study_command" ]] && "$PY" "$ROOT/tools/study_collect.py" --finished "$dir"; then
    echo "study: $name finished already, skipped"
    if [[ -f "$dir/pdshrink.h5" && ! -f "$dir/study_rows.csv" ]]; then
      "$PY" "$ROOT/tools/study_collect.py" --record "$dir" > /dev/null || return 1
    fi
    return 0
  fi
  local restart=()
  [[ -f "$dir/pdshrink_checkpoint.h5" ]] && mv -f "$dir/pdshrink_checkpoint.h5" "$dir/study_restart.h5"
  if [[ -f "$dir/study_restart.h5" && -f "$dir/study_command" ]]; then
    restart=(-time_restart "$dir/study_restart.h5")
    echo "study: $name continues from its checkpoint"
  else
    rm -rf "$dir"
    echo "study: $name"
  fi
  mkdir -p "$dir"
  printf '%s\n' "$want" > "$dir/study_command"
  printf '%s\n' "$scenes" > "$dir/study_options_files"
  local rc=0
  CUR_DIR=$dir CUR_T0=$(date +%s.%N)
  # shellcheck disable=SC2086
  $MPIEXEC -n "$NP" "$BIN" "$@" "${restart[@]}" -out_dir "$dir" >> "$dir/study.log" 2>&1 || rc=$?
  add_wall "$dir/study_wall_s" "$CUR_T0"
  CUR_DIR=""
  if ((rc)); then
    echo "study: $name failed (exit $rc, log $dir/study.log):" >&2
    grep -m 3 'error:' "$dir/study.log" >&2 || tail -n 5 "$dir/study.log" >&2
    return 1
  fi
  "$PY" "$ROOT/tools/study_collect.py" --finished "$dir" || { echo "study: $name ended without its last output time (see $dir/study.log)" >&2; return 1; }
  rm -f "$dir/study_restart.h5"
  "$PY" "$ROOT/tools/study_collect.py" --record "$dir" > /dev/null || { echo "study: $name: its record could not be written" >&2; return 1; }
}

failed=0
G_LIST=${GAMMAS:-_} I_LIST=${ITZS:-_}
G_LIST=${G_LIST//,/ } I_LIST=${I_LIST//,/ }
if ((DO_RUNS)); then
  for shape in ${SHAPES//,/ }; do
    for seed in ${SEEDS//,/ }; do
      for g in $G_LIST; do
        for i in $I_LIST; do
          dir="$OUT/${shape}_s${seed}"
          opts=(-options_file "$(base_of "$shape")" -meso_shape "$shape" -meso_seed "$seed")
          [[ -n "$DX" ]] && opts+=(-geom_dx "$DX")
          [[ "$g" != _ ]] && { dir+="_g$g"; opts+=(-paste_gamma_factor "$g"); }
          [[ "$i" != _ ]] && { dir+="_i$i"; opts+=(-itz_strength_factor "$i"); }
          run_one "$dir" "${opts[@]}" "${EXTRA[@]}" || failed=$((failed + 1))
        done
      done
    done
  done
fi
if ((DO_REPORT)); then
  "$PY" "$ROOT/tools/study_collect.py" "$OUT" -o "$OUT/study_runs.csv"
  "$PY" "$ROOT/tools/study_stats.py" "$OUT/study_runs.csv" -o "$OUT/study_stats"
  "$PY" "$ROOT/tools/plot_study.py" "$OUT/study_runs.csv" -o "$OUT/study"
fi
((failed == 0)) || die "$failed run(s) failed (their logs: $OUT/*/study.log)"
