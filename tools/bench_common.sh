# Sourced by tools/bench_paper.sh, tools/speed_error_grid.sh and tools/study.sh (they set $ROOT).
# The spec's ADR over a paper file: the files set the stiffness damping, the looser equilibria
# between output times and at them (README "Scenes"); these options take all three back.
SPEC_ADR_OPTS=(-mech_adr_stiffness_damping 0 -time_mech_rtol_between 0 -mech_rtol 1e-6)
# run_finished LOG: true when LOG's last attempt closed with its "Run:" line and was not stopped by
# a signal (a stopped run writes "Run:" too, with a checkpoint to continue from).
run_finished() {
  [[ -f "$1" ]] && [[ $(awk '/^Scene: /{f=0; s=0} /stopped by a signal/{s=1} /^Run: /{f=1} END{print (f && !s) ? 1 : 0}' "$1") == 1 ]]
}
# The options of each -options_file in the arguments, as a digest: sha256 of its words without
# comments (an edited comment is the same scene), and its path from the repository's top.
options_files_digest() {
  local prev="" a
  for a in "$@"; do
    if [[ "$prev" == -options_file ]]; then
      echo "$(sed 's/#.*//' "$a" | tr -s ' \t\n' '\n' | grep -v '^$' | sha256sum | cut -c1-64) ${a#"$ROOT"/}"
    fi
    prev=$a
  done
}
