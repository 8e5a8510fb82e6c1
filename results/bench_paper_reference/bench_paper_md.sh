#!/usr/bin/env bash
# Regenerates results/bench_paper_reference/bench_paper.md from the runs it lists (run from anywhere).
cd "$(dirname "$0")/../.."
L=()
for s in sphere icosahedron octahedron dodecahedron cube; do
  L+=(--label "results/bench_paper_reference/$s=$s, the reference (spec's ADR, dsp 2)" results/bench_paper_reference/$s)
  L+=(--label "results/bench_paper/$s=$s, the file" results/bench_paper/$s)
  L+=(--label "results/bench_paper_local/$s=$s, the file with -mech_adr_mass bound -mech_adr_local 64" results/bench_paper_local/$s)
  [ $s = sphere ] && L+=(--label "results/bench_paper_bound/$s=$s, the file with -mech_adr_mass bound" results/bench_paper_bound/$s)
  [ $s = sphere ] && L+=(--label "results/bench_paper_s24/$s=$s, the file at commit 95d3dee (results/bench_paper_s24)" results/bench_paper_s24/$s)
  [ $s = dodecahedron ] && L+=(--label "results/bench_paper_s24/$s=$s, the file at commit 95d3dee (results/bench_paper_s24)" results/bench_paper_s24/$s)
  if [ $s = cube ] || [ $s = sphere ]; then
    [ -f results/bench_paper_s26/$s/wall_s ] && L+=(--label "results/bench_paper_s26/$s=$s, the file at commit 95d3dee, AVX-512 (results/bench_paper_s26)" results/bench_paper_s26/$s)
  fi
done
# the tool takes labels then dirs; split
labels=() dirs=()
i=0
while [ $i -lt ${#L[@]} ]; do
  if [ "${L[$i]}" = --label ]; then labels+=(--label "${L[$((i+1))]}"); i=$((i+2)); else dirs+=("${L[$i]}"); i=$((i+1)); fi
done
/usr/bin/python3 tools/bench_paper_table.py --ref results/bench_paper_reference "${labels[@]}" -o results/bench_paper_reference/bench_paper.md "${dirs[@]}"
