#!/usr/bin/env bash
# Regenerates results/bench_paper_reference/bench_paper.md from the runs it lists (run from anywhere).
set -euo pipefail
cd "$(dirname "$0")/../.."
labels=() dirs=()
row() { [ -f "$1/pdshrink_cracks.csv" ] || return 0; labels+=(--label "$1=$2"); dirs+=("$1"); }
for s in sphere icosahedron octahedron dodecahedron cube; do
  row results/bench_paper_reference/$s "$s, the reference (spec's ADR, dsp 2)"
  row results/bench_paper/$s "$s, the file"
  row results/bench_paper_local/$s "$s, the file with -mech_adr_mass bound -mech_adr_local 64"
  [ $s = sphere ] && row results/bench_paper_bound/$s "$s, the file with -mech_adr_mass bound"
  row results/bench_paper_s24/$s "$s, the file at commit 95d3dee (results/bench_paper_s24)"
  row results/bench_paper_s26/$s "$s, the file at commit 95d3dee, AVX-512 (results/bench_paper_s26)"
done
/usr/bin/python3 tools/bench_paper_table.py --ref results/bench_paper_reference "${labels[@]}" -o results/bench_paper_reference/bench_paper.md "${dirs[@]}"
