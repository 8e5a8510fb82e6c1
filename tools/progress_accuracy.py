"""Measure pdshrink's time-left estimate against the truth.

Runs a scene with frequent progress lines, then compares every line's estimate ("left ~L s")
with the wall time that was actually left (the run's final wall time minus the line's). Prints
the table and the ratio estimate/actual at the first line after 10 % (and 25 %, 50 %) of the
run's wall time; exit 1 when the 10 % ratio is outside [1/1.5, 1.5].

    /usr/bin/python3 tools/progress_accuracy.py [-n 2] [--interval 0.5] -- -options_file inputs/default.opts
    /usr/bin/python3 tools/progress_accuracy.py --log run.log     # an existing log instead of a run
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile

LINE = re.compile(r"^t\s+(\S+) s \(\s*(\S+) %\).*wall (\S+) s\s+left (\S+)")
END = re.compile(r"^Run: (\S+) s wall")


def parse(text):
    rows, total = [], None
    for line in text.splitlines():
        m = LINE.match(line)
        if m:
            left = m.group(4)
            rows.append((float(m.group(1)), float(m.group(2)), float(m.group(3)), float(left.lstrip("~")) if left != "?" else None))
        m = END.match(line)
        if m:
            total = float(m.group(1))
    return rows, total


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=2, help="MPI ranks (default 2)")
    ap.add_argument("--interval", type=float, default=0.5, help="-time_progress_interval [s] (default 0.5)")
    ap.add_argument("--pdshrink", default="build/pdshrink")
    ap.add_argument("--mpirun", default="mpirun")
    ap.add_argument("--log", help="parse this log instead of running")
    ap.add_argument("args", nargs="*", help="pdshrink options (after --)")
    a = ap.parse_args(argv)
    if a.log:
        text = open(a.log).read()
    else:
        out = tempfile.mkdtemp(prefix="pdshrink_progress_")
        cmd = [a.mpirun, "--oversubscribe", "-n", str(a.n), a.pdshrink] + a.args + ["-time_progress_interval", str(a.interval), "-time_checkpoint_interval", "0", "-out_dir", out]
        print("progress_accuracy: " + " ".join(cmd))
        r = subprocess.run(cmd, capture_output=True, text=True)
        text = r.stdout
        with open(os.path.join(out, "run.log"), "w") as f:
            f.write(text)
        print(f"progress_accuracy: log in {out}/run.log")
        if r.returncode:
            print(f"progress_accuracy: error: the run failed (exit {r.returncode}):\n{r.stdout[-2000:]}{r.stderr[-2000:]}", file=sys.stderr)
            return 1
    rows, total = parse(text)
    if not rows or total is None:
        print("progress_accuracy: error: no progress lines or no final 'Run:' line in the log", file=sys.stderr)
        return 1
    # The progress wall clock starts at set-up; the "Run:" line counts about the same span.
    total = max(total, rows[-1][2])
    print(f"{'t [s]':>10} {'done %':>7} {'wall [s]':>9} {'estimate [s]':>13} {'actual [s]':>11} {'ratio':>7}")
    for t, pct, wall, left in rows:
        actual = total - wall
        ratio = left / actual if left is not None and actual > 0 else float("nan")
        print(f"{t:10.4g} {pct:7.1f} {wall:9.1f} {left if left is not None else float('nan'):13.1f} {actual:11.1f} {ratio:7.2f}")
    verdict = 0
    for frac in (0.10, 0.25, 0.50):
        hit = [r for r in rows if r[2] >= frac * total and r[3] is not None and total - r[2] > 0]
        if not hit:
            print(f"after {100 * frac:.0f} % of the wall time: no estimate")
            continue
        t, pct, wall, left = hit[0]
        ratio = left / (total - wall)
        print(f"after {100 * frac:.0f} % of the wall time ({wall:.1f} of {total:.1f} s, t = {t:g} s): estimate {left:.1f} s, actual {total - wall:.1f} s, ratio {ratio:.2f}")
        if frac == 0.10 and not (1 / 1.5 <= ratio <= 1.5):
            verdict = 1
    return verdict


if __name__ == "__main__":
    sys.exit(main())
