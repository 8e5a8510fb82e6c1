#!/usr/bin/env python3
"""A solver variant against the files' runs, shape by shape (a benchmark helper, not a test).

    tools/compare_variant.py DIR LABEL [LABEL ...]

DIR holds base_<shape> (the files' runs) and LABEL_<shape> (the variant's) for the five paper
shapes, each a pdshrink output folder with pdshrink.log, pdshrink_cracks.csv and a file `done`.
Prints per shape the force sweeps (the last progress line's count) of the variant against the
base, and the largest relative change of crack length, volume and width over the output times;
then the median and mean ratio. Uses only the standard library.
"""
import csv
import os
import statistics
import sys

if len(sys.argv) < 3 or not os.path.isdir(sys.argv[1]):
    sys.exit("usage: compare_variant.py DIR LABEL [LABEL ...] (DIR holds base_<shape> and LABEL_<shape>)")
D = sys.argv[1]  # the folder of the runs
labs = sys.argv[2:]
shapes = ["sphere", "icosahedron", "dodecahedron", "octahedron", "cube"]
def sweeps(d):
    s = None
    for l in open(os.path.join(d, "pdshrink.log")):
        if l.startswith("t ") and "force sweeps" in l:
            w = l.split(); s = int(w[w.index("sweeps") + 1])
    return s
def cracks(d):
    return {r["time_s"]: r for r in csv.DictReader(open(os.path.join(d, "pdshrink_cracks.csv")))}
for lab in labs:
    ratios = []
    for s in shapes:
        b, v = os.path.join(D, "base_" + s), os.path.join(D, lab + "_" + s)
        if not os.path.exists(os.path.join(v, "done")): continue
        nb, nv = sweeps(b), sweeps(v); ratios.append(nv / nb)
        cb, cv = cracks(b), cracks(v); dev = 0; where = ""
        for t in cb:
            for m in ("length_mm", "volume_mm3", "width_mm"):
                d = float(cv[t][m]) / float(cb[t][m]) - 1
                if abs(d) > abs(dev): dev, where = d, "%s %s" % (m.split("_")[0], t)
        print("%-6s %-13s %6d / %6d = %.3f   largest crack change %+.2f %% (%s)" % (lab, s, nv, nb, nv / nb, 100 * dev, where))
    if ratios:
        print("%-6s median %.3f, mean %.3f over %d shapes" % (lab, statistics.median(ratios), sum(ratios) / len(ratios), len(ratios)))
