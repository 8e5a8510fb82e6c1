"""The spread of operator applications over repeated runs of one setting (issue 14): for each
setting, the applications of its runs (e.g. one per rank count), their median, the median's ratio
to the first setting's, and each run's largest crack deviation from a reference run.

Each run is a folder with pdshrink_cracks.csv and a log (read as tools/speed_error.py reads them).

    /usr/bin/python3 tools/count_spread.py --ref REF_DIR [-o count_spread.md] --setting "LABEL=DIR[,DIR...]"...

The median of an even number of runs is the mean of the middle two. The largest deviation is over
length, volume and mean width at the output times both runs have. Exit 1 on a run without a crack
CSV or log, or on a setting without a run.
"""
import argparse
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from speed_error import MEASURES, read_run  # noqa: E402


def fail(msg):
    sys.stderr.write("count_spread: error: %s\n" % msg)
    sys.exit(1)


def largest_deviation(cr, ref):
    devs = [abs(float(cr[t][m]) / float(ref[t][m]) - 1) for t in cr if t in ref for m, _ in MEASURES]
    return 100 * max(devs) if devs else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", required=True, help="reference run folder")
    ap.add_argument("--setting", action="append", required=True, metavar="LABEL=DIR[,DIR...]", help="a setting and its run folders")
    ap.add_argument("-o", default="count_spread.md", help="output file (default count_spread.md)")
    a = ap.parse_args(argv)
    ref = read_run(a.ref)[0]
    rows = []
    for item in a.setting:
        label, sep, dirs = item.partition("=")
        dirs = [d for d in dirs.split(",") if d]
        if not sep or not label or not dirs:
            fail("--setting needs LABEL=DIR[,DIR...], got '%s'" % item)
        runs = [read_run(d) for d in dirs]
        rows.append((label, dirs, [r[1] for r in runs], [largest_deviation(r[0], ref) for r in runs]))
    base = statistics.median(rows[0][2])
    out = ["Reference: %s. Applications of each run (folder), their median, and the largest crack deviation of each run." % a.ref, "",
           "| settings | applications | median | / the first's median | largest deviation |", "|---|---|---:|---:|---|"]
    for label, dirs, counts, devs in rows:
        med = statistics.median(counts)
        apps = ", ".join("%d (%s)" % (c, os.path.basename(os.path.normpath(d))) for c, d in zip(counts, dirs))
        out.append("| %s | %s | %g | %.2f | %s |" % (label, apps, med, med / base, " / ".join("%.2f %%" % x for x in devs)))
    with open(a.o, "w") as f:
        f.write("\n".join(out) + "\n")
    print("\n".join(out))
    print("count_spread: wrote %s" % a.o)


if __name__ == "__main__":
    main()
