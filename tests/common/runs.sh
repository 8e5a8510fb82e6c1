# Sourced by the regression scripts (needs PYTHON and SRC).
# SCENE_S: scene S of issue 17, a 3 x 3 mm cylinder at dx 0.3 with 20 % aggregates of 1 mm and the
# paper's cracking gamma (a 10 s wall-time bound on the packing), without output times or out_dir.
SCENE_S=(-geom_diameter 3 -geom_height 3 -geom_dx 0.3 -meso_diameter 1 -meso_fraction 0.2 -meso_max_time 10
         -paste_gamma_factor 3 -time_progress_interval 0 -time_checkpoint_interval 0)
# same_run REF RUN [LABEL] is true when the
# run folder RUN ends with bitwise the final fields, broken pairs (compare_final.py --bitwise) and
# the crack CSV bytes of REF, and prints what differs.
same_run() {
  local ref=$1 run=$2 ok=0
  echo "${3:-$(basename "$run")} against $(basename "$ref"):"
  "$PYTHON" "$SRC/tests/regression/compare_final.py" "$ref/pdshrink.h5" "$run/pdshrink.h5" --bitwise || ok=1
  if cmp -s "$ref/pdshrink_cracks.csv" "$run/pdshrink_cracks.csv"; then echo "  crack CSV: the same bytes"
  else echo "  crack CSV DIFFERS"; ok=1; fi
  return $ok
}
