#!/usr/bin/env bash
# Force sweep of pdshrink (bench_force) beside LAMMPS pair_style peri/pmb on the same lattice, in one
# invocation: the paper's cylinder (9 x 18 mm, dx 0.2 mm: the specimen points of the Domain, written
# by bench_force -bench_lammps_data), lattice sc, horizon 3.015 dx, `run STEPS` at 1 and 2 ranks.
# Reports LAMMPS's pair time per step and directed bonds/s/core (its own bond count) next to
# bench_force's both_ends numbers.
#
# Usage: tools/bench_lammps.sh [BUILD_DIR (default build-perf)] [STEPS (default 20)] [extra bench_force options]
# Installs Debian's `lammps` package with apt-get when no LAMMPS binary is found.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$here/build-perf}
steps=${2:-20}
shift $(($# > 2 ? 2 : $#)) || true
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1

find_lmp() {
  for c in lmp lmp_stable lmp_mpi lmp_openmpi lmp_serial; do
    if command -v "$c" >/dev/null 2>&1; then echo "$c"; return 0; fi
  done
  return 1
}
lmp=$(find_lmp || true)
if [ -z "$lmp" ]; then
  echo "# installing Debian's lammps package" >&2
  apt-get update -qq >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq lammps >&2
  lmp=$(find_lmp)
fi

work=$(mktemp -d /tmp/bench_lammps.XXXXXX)
echo "# work folder $work, LAMMPS binary $lmp, $steps steps; $(uptime)"

# 1. pdshrink: sweeps at 1 and 2 ranks, and the data file of the same lattice.
mpirun -n 2 --oversubscribe "$build/bench_force" -bench_adr 0 -bench_lammps_data "$work/lattice.data" "$@" > "$work/bench_force.txt"
dx_mm=$(awk '/^pdshrink specimen lattice/ {print $5}' "$work/lattice.data")

# 2. LAMMPS input (SI units). c = 18 K/(pi delta^4), K = 14.9 GPa; s00 0.0005, alpha 0.25.
awk -v dx="$dx_mm" -v steps="$steps" 'BEGIN {
  a = dx * 1e-3; d = 3.015 * a; c = 18 * 14.9e9 / (3.141592653589793 * d^4);
  printf "units si\ndimension 3\nboundary s s s\natom_style peri\natom_modify map array\n";
  printf "lattice sc %.9e\nread_data %s\n", a, "lattice.data";
  printf "pair_style peri/pmb\npair_coeff * * %.9e %.9e 0.0005 0.25\n", c, d;
  printf "neighbor %.9e bin\nneigh_modify delay 0 every 100 check no\n", 0.1 * a;
  printf "fix 1 all nve\ntimestep 1.0e-8\nthermo %d\nrun %d\n", steps, steps;
}' > "$work/in.peri"

pair_time() { awk -F'|' '/^Pair /{gsub(/ /,"",$3); print $3}' "$1"; }
bonds_lmp() { awk '/total # of bonds/ {print $NF}' "$1"; }
for np in 1 2; do
  (cd "$work" && mpirun -n $np --oversubscribe "$lmp" -in in.peri -log log.np$np > out.np$np 2>&1) || { echo "LAMMPS failed at $np rank(s): see $work/out.np$np"; exit 1; }
done

# 3. Table.
cat "$work/bench_force.txt" | sed -n '/^Force sweep/,$p'
echo
echo "LAMMPS pair_style peri/pmb ($lmp), $steps steps; load average: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "ranks | pair s total | ms/step | directed bonds | bonds/s/core"
b=$(bonds_lmp "$work/log.np1")
for np in 1 2; do
  t=$(pair_time "$work/log.np$np")
  awk -v np=$np -v t="$t" -v s="$steps" -v b="$b" 'BEGIN { printf "%5d | %12.3f | %7.2f | %14.0f | %12.3e\n", np, t, 1e3 * t / s, b, b * s / t / np }'
done
