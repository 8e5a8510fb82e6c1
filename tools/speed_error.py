"""Speed against error of pdshrink runs of one scene (issue 14): operator applications and wall
time of each run against its crack measures' deviation from a reference run.

Each run is a folder with pdshrink_cracks.csv and a log (RUN.log next to the folder, or
RUN/study.log, or RUN/pdshrink.log). From the log: the last progress line's "force sweeps N" (the
machine-independent count: force sweeps plus Krylov products with a bond operator) and the
"Run: X s wall" line. The error of a run is, per output time present in both, the relative
deviation of length, volume and mean width from the reference; the table gives each, the largest
over the times, and the plot the largest against the applications (log x).

    /usr/bin/python3 tools/speed_error.py --ref DIR [--label DIR=TEXT ...] [-o speed_error] RUN_DIR...

Writes OUT.md (table), OUT.csv (the same numbers, deviations as fractions) and OUT.png (needs
matplotlib). A run is on the Pareto front ("front" column, filled in the plot) when no other run,
the reference (error 0) included, has at most its applications and at most its error, one of them
smaller. Exit 1 on a missing file or no common time.
"""
import argparse
import csv
import math
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from speed_error_common import on_front, pyplot_or_none  # noqa: E402

MEASURES = (("length_mm", "length"), ("volume_mm3", "volume"), ("width_mm", "width"))


def fail(msg):
    sys.stderr.write("speed_error: error: %s\n" % msg)
    sys.exit(1)


def read_run(d):
    csv_path = os.path.join(d, "pdshrink_cracks.csv")
    if not os.path.isfile(csv_path):
        fail("no crack CSV in '%s'" % d)
    with open(csv_path) as f:
        rows = {round(float(r["time_s"]), 6): r for r in csv.DictReader(f)}
    log = None
    for cand in (d.rstrip("/") + ".log", os.path.join(d, "study.log"), os.path.join(d, "pdshrink.log")):
        if os.path.isfile(cand):
            log = open(cand).read()
            break
    if log is None:
        fail("no log for '%s' (looked for DIR.log, DIR/study.log, DIR/pdshrink.log)" % d)
    sweeps = re.findall(r"force sweeps (\d+)", log)
    wall = re.findall(r"^Run: (\S+) s wall", log, re.M)
    if not sweeps:
        fail("no progress line with 'force sweeps' in the log of '%s'" % d)
    return rows, int(sweeps[-1]), float(wall[-1]) if wall else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", required=True, help="reference run folder")
    ap.add_argument("--label", action="append", default=[], help="DIR=TEXT: the name of a run in the table and plot")
    ap.add_argument("-o", default="speed_error", help="output prefix (default speed_error)")
    ap.add_argument("--title", default="", help="plot title")
    ap.add_argument("runs", nargs="+", help="run folders")
    a = ap.parse_args(argv)
    labels = {}
    for lab in a.label:
        if "=" not in lab:
            fail("--label needs DIR=TEXT, got '%s'" % lab)
        k, v = lab.split("=", 1)
        labels[os.path.normpath(k)] = v
    name = lambda d: labels.get(os.path.normpath(d), os.path.basename(os.path.normpath(d)))
    ref, ref_sw, ref_wall = read_run(a.ref)
    lines = ["Reference: %s (%d operator applications, %.1f s wall)." % (name(a.ref), ref_sw, ref_wall), "",
             "| run | applications | / reference | wall [s] | " + " | ".join("%s at %g s" % (m[1], t) for t in sorted(ref) for m in MEASURES) + " | largest | front |",
             "|---|---|---|---|" + "---|" * (3 * len(ref)) + "---|---|"]
    rows_out = []
    for d in a.runs:
        rows, sw, wall = read_run(d)
        times = [t for t in sorted(ref) if t in rows]
        if not times:
            fail("'%s' has no output time in common with the reference" % d)
        cells, devs, worst = [], [], 0.0
        for t in sorted(ref):
            for c, _ in MEASURES:
                if t not in rows:
                    cells.append("-")
                    devs.append("")
                    continue
                r = float(ref[t][c])
                e = (float(rows[t][c]) - r) / r if r else 0.0
                worst = max(worst, abs(e))
                cells.append("%+.2f %%" % (100 * e))
                devs.append("%.6g" % e)
        rows_out.append((name(d), sw, wall, cells, devs, worst))
    # Pareto front in (applications, largest deviation); the reference is the point (ref_sw, 0).
    pts = [(r[1], r[5]) for r in rows_out]
    front = on_front(pts, [(ref_sw, 0.0)])
    for (lab, sw, wall, cells, devs, worst), on in zip(rows_out, front):
        lines.append("| %s | %d | %.3f | %.1f | %s | %.2f %% | %s |" % (lab, sw, sw / ref_sw, wall, " | ".join(cells), 100 * worst, "yes" if on else ""))
    text = "\n".join(lines) + "\n"
    with open(a.o + ".md", "w") as f:
        f.write(text)
    with open(a.o + ".csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["run", "applications", "ratio_to_reference", "wall_s"] + ["%s_dev_%g" % (m[1], t) for t in sorted(ref) for m in MEASURES] + ["largest_dev", "pareto_front"])
        for (lab, sw, wall, cells, devs, worst), on in zip(rows_out, front):
            w.writerow([lab, sw, "%.6g" % (sw / ref_sw), "%.6g" % wall] + devs + ["%.6g" % worst, int(on)])
    sys.stdout.write(text)
    plt = pyplot_or_none("speed_error")
    if plt is None:
        return 0
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for (lab, sw, wall, cells, devs, worst), on in zip(rows_out, front):
        ax.plot(sw, 100 * worst, "o", color="C3" if on else "C0", mfc="C3" if on else "none")
        ax.annotate(lab, (sw, 100 * worst), textcoords="offset points", xytext=(4, 4), fontsize=7)
    fr = sorted([(sw, 100 * w) for (sw, w), on in zip(pts, front) if on] + [(ref_sw, 0.0)])
    ax.step([p[0] for p in fr], [p[1] for p in fr], where="post", color="C3", lw=0.8, label="Pareto front (filled)")
    ax.legend(fontsize=7, loc="upper right")
    ax.axvline(ref_sw, color="grey", lw=0.8, ls="--")
    ax.annotate("reference: " + name(a.ref), (ref_sw, 0), textcoords="offset points", xytext=(3, 3), fontsize=7, color="grey")
    ax.set_xscale("log")
    ax.set_xlabel("operator applications (force sweeps + Krylov products)")
    ax.set_ylabel("largest |deviation| of length, volume, width [%]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    if a.title:
        ax.set_title(a.title, fontsize=9)
    fig.tight_layout()
    fig.savefig(a.o + ".png", dpi=130)
    sys.stdout.write("speed_error: wrote %s.md, %s.png\n" % (a.o, a.o))
    return 0


if __name__ == "__main__":
    sys.exit(main())
