import csv, sys, os
D = sys.argv.pop(1)  # the folder of the runs: base_<shape> and <label>_<shape>
labs = sys.argv[1:]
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
        import statistics
        print("%-6s median %.3f, mean %.3f over %d shapes" % (lab, statistics.median(ratios), sum(ratios) / len(ratios), len(ratios)))
