# Sourced by tools/study.sh and tools/bench_paper.sh (needs $PY): add_wall FILE START adds the wall
# time since START (seconds since the epoch, e.g. from date +%s.%N) to the total kept in FILE, so a
# run continued over several attempts keeps the sum of their wall times.
add_wall() {
  "$PY" -c "import os, sys, time; p = sys.argv[1]; w = float(open(p).read()) if os.path.exists(p) else 0.0; open(p, 'w').write('%.3f\n' % (w + time.time() - float(sys.argv[2])))" "$1" "$2"
}
