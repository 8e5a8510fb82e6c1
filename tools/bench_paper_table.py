"""The table of tools/bench_paper.sh (issue 14): per paper scene, the wall time, operator
applications, peak memory and the crack measures at each output time, with their deviation from a
reference run of the same scene.

Each run is a folder RUN (its name is the shape) with pdshrink_cracks.csv and pdshrink.log (read as
tools/speed_error.py reads them), and optionally wall_s (the summed wall time of its attempts; else
the log's "Run:" line). Memory from the log's closing "Memory: peak X MB summed over N ranks ...,
B bytes per lattice point" line (the largest over the attempts of a continued run).

    /usr/bin/python3 tools/bench_paper_table.py [--ref REF_DIR] [--label RUN_DIR=TEXT]... [-o bench_paper.md] RUN_DIR...

With --ref, REF_DIR/<shape> is the reference of RUN_DIR <shape>, and the last column is the largest
absolute deviation over the measures and times both runs have. --label names a row (default: its
shape; the reference is still found by the folder's name). Exit 1 on a run without a crack CSV or
log; a run still going is listed with what it has.
"""
import argparse
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from speed_error import MEASURES, read_run  # noqa: E402


def memory(d):
    log = open(os.path.join(d, "pdshrink.log")).read()
    m = re.findall(r"^Memory: peak (\S+) MB summed over (\d+) ranks .*?, (\d+) bytes per lattice point", log, re.M)
    # The largest over the attempts of a continued run.
    return max(((float(x), int(n), int(b)) for x, n, b in m), default=None)


def wall(d, log_wall):
    p = os.path.join(d, "wall_s")
    return float(open(p).read()) if os.path.isfile(p) else log_wall


def minutes(s):
    if s != s:
        return "–"
    r = int(s + 0.5)  # half up, and 59.7 s is 1 min 00 s
    return "%d min %02d s" % (r // 60, r % 60)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", help="folder of the reference runs, one per shape")
    ap.add_argument("--label", action="append", default=[], metavar="RUN_DIR=TEXT", help="the row's name for a run folder (default its shape)")
    ap.add_argument("-o", default="bench_paper.md", help="output file (default bench_paper.md)")
    ap.add_argument("runs", nargs="+", help="run folders, named by their shape")
    a = ap.parse_args(argv)
    labels = {}
    for item in a.label:
        d, sep, text = item.partition("=")
        if not sep or not text:
            ap.error("--label needs RUN_DIR=TEXT, got '%s'" % item)
        labels[os.path.normpath(d)] = text
    times = None
    rows = []
    for d in a.runs:
        shape = os.path.basename(os.path.normpath(d))
        cr, sweeps, log_wall = read_run(d)
        ref = None
        if a.ref:
            rd = os.path.join(a.ref, shape)
            ref = read_run(rd) if os.path.isdir(rd) else None
        times = sorted(set(times or []) | set(cr))
        rows.append((labels.get(os.path.normpath(d), shape), cr, sweeps, wall(d, log_wall), memory(d), ref))
    any_ref = any(r[5] for r in rows)
    head = "| shape | wall | applications | peak memory in all | B per point | " + " | ".join("length / volume / width at %g s" % t for t in times) + (" | largest |" if any_ref else " |")
    out = ["Runs: " + ", ".join(a.runs) + (" against the references in %s" % a.ref if a.ref else ""), "", head, "|" + "---|" * (5 + len(times) + any_ref)]
    for shape, cr, sweeps, w, mem, ref in rows:
        cells = [shape, minutes(w), "%d" % sweeps]
        largest = None
        cells += ["%.1f MB (%d ranks)" % (mem[0], mem[1]), "%d" % mem[2]] if mem else ["–", "–"]
        if ref:
            cells[2] += " (%.3f of the reference's %d)" % (sweeps / ref[1], ref[1])
        for t in times:
            r = cr.get(t)
            if r is None:
                cells.append("–")
                continue
            vals = [float(r[m]) for m, _ in MEASURES]
            text = "%.0f mm / %.3f mm³ / %.2f μm" % (vals[0], vals[1], 1e3 * vals[2])
            rr = ref[0].get(t) if ref else None
            if rr:
                dev = [100 * (v / float(rr[m]) - 1) for v, (m, _) in zip(vals, MEASURES)]
                text += " (" + " / ".join("%+.1f %%" % x for x in dev) + ")"
                largest = max([abs(x) for x in dev] + ([largest] if largest is not None else []))
            cells.append(text)
        if any_ref:
            cells.append("–" if largest is None else "%.1f %%" % largest)
        out.append("| " + " | ".join(cells) + " |")
    with open(a.o, "w") as f:
        f.write("\n".join(out) + "\n")
    print("\n".join(out))
    print("bench_paper_table: wrote %s" % a.o)


if __name__ == "__main__":
    main()
