"""Speed against error on the verification problems (issue 14, part (a)): the CSV of
build/bench_verify_grid as one table per problem, the Pareto front of each problem in (wall time,
error), and a plot with one panel per problem (error against wall time, log-log; filled points on
the front, joined by its step line; one marker per lattice spacing).

    /usr/bin/python3 tools/speed_error_verify.py CSV [-o OUT] [--title TEXT]

Writes OUT.md (default: the CSV's name without .csv, plus _report) and OUT.png (needs matplotlib).
A run is on its problem's front when no other run of that problem has at most its wall time and at
most its error, one of them smaller; where the error is against a tight run on the same lattice
(reference column "lattice"), among the runs of its dx only. Exit 1 on a missing file, a missing column or an empty CSV.
"""
import argparse
import csv
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from speed_error_common import on_front, pyplot_or_none  # noqa: E402

COLUMNS = ("problem", "setting", "dx_mm", "points", "applications", "iterations", "wall_s", "error", "error2", "reference")
WHAT = {
    "shrink": ("free shrinkage, box 3 x 2 x 2 mm with a stiff sphere", "max |u - u_exact| / max |u_exact|", None),
    "lame": ("Lame problem (stiff sphere in a shrinking paste sphere)", "interface pressure, larger |deviation| of the two fits", "pointwise rms of u_r (matrix)"),
    "flow": ("radial drying of the 9 mm cylinder, RH 50 %", "|water loss / FD reference - 1|", "water loss / FD reference - 1 (signed)"),
    "consolidation": ("coupled consolidation bar, water loss at T_v = 0.1", "|water loss / Terzaghi - 1|", "water loss / flow alone with C_eff - 1 (the coupling's own, signed)"),
    "notched": ("single-edge-notched bar, peak load", "|peak / peak of passes at rtol 1e-8 - 1|", "peak / LEFM (Tada) - 1"),
}


def fail(msg):
    sys.stderr.write("speed_error_verify: error: %s\n" % msg)
    sys.exit(1)


def read(path):
    if not os.path.isfile(path):
        fail("no CSV %s" % path)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        fail("%s has no rows" % path)
    missing = [c for c in COLUMNS if c not in rows[0]]
    if missing:
        fail("%s lacks the column(s) %s" % (path, ", ".join(missing)))
    for r in rows:
        for c in ("dx_mm", "wall_s", "error", "error2"):
            r[c] = float(r[c])
        for c in ("points", "applications", "iterations"):
            r[c] = int(r[c])
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv")
    ap.add_argument("-o", default=None)
    ap.add_argument("--title", default="")
    a = ap.parse_args(argv)
    rows = read(a.csv)
    out = a.o or (a.csv[:-4] if a.csv.endswith(".csv") else a.csv) + "_report"
    problems = []
    for r in rows:
        if r["problem"] not in problems:
            problems.append(r["problem"])
    lines = []
    for p in problems:
        rs = [r for r in rows if r["problem"] == p]
        # An error against a tight run on the same lattice ("lattice") ranks runs of one dx only:
        # one front per dx. An error against the analytic answer ranks every run: one front.
        groups = {}
        for r in rs:
            groups.setdefault(r["dx_mm"] if r["reference"] == "lattice" else None, []).append(r)
        for g in groups.values():
            for r, on in zip(g, on_front([(r["wall_s"], r["error"]) for r in g])):
                r["front"] = on
        title, err, err2 = WHAT.get(p, (p, "error", None))
        if err2 is None and any(r["error2"] != 0 for r in rs):
            err2 = "error2"
        lines.append("### %s: %s" % (p, title))
        lines.append("")
        lines.append("error: %s%s" % (err, "; error2: %s" % err2 if err2 else ""))
        lines.append("")
        lines.append("| setting | dx [mm] | points | applications | iterations | wall [s] | error |%s front |" % (" error2 |" if err2 else ""))
        lines.append("|---|---|---|---|---|---|---|%s---|" % ("---|" if err2 else ""))
        for r in rs:
            lines.append("| %s | %g | %d | %d | %d | %.3f | %.3e |%s %s |" % (r["setting"], r["dx_mm"], r["points"], r["applications"], r["iterations"], r["wall_s"], r["error"],
                                                                            " %+.3e |" % r["error2"] if err2 else "", "yes" if r["front"] else ""))
        lines.append("")
        for key in groups:
            fr = sorted((r["wall_s"], r["error"], r["setting"], r["dx_mm"]) for r in groups[key] if r["front"])
            lines.append("Front%s (fastest first): " % ("" if key is None else " at dx %g" % key) + "; ".join("%s at dx %g (%.3g s, %.2e)" % (s, dx, w, e) for w, e, s, dx in fr) + ".")
            lines.append("")
    text = "\n".join(lines)
    with open(out + ".md", "w") as f:
        f.write(text)
    sys.stdout.write(text)
    plt = pyplot_or_none("speed_error_verify")
    if plt is None:
        return 0
    ncol = min(2, len(problems))
    nrow = (len(problems) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.0 * ncol, 4.8 * nrow), squeeze=False)
    for ax in axes.flat[len(problems):]:
        ax.axis("off")
    markers = "os^Dv<>p*h"
    for ax, p in zip(axes.flat, problems):
        rs = [r for r in rows if r["problem"] == p]
        settings = []
        for r in rs:
            if r["setting"] not in settings:
                settings.append(r["setting"])
        dxs = sorted({r["dx_mm"] for r in rs}, reverse=True)
        for r in rs:
            if r["error"] <= 0:
                continue  # a reference run (error 0) has no place on a log axis; it is in the table
            col = "C%d" % (settings.index(r["setting"]) % 10)
            mk = markers[dxs.index(r["dx_mm"]) % len(markers)]
            ax.plot(r["wall_s"], r["error"], mk, color=col, mfc=col if r["front"] else "none", ms=6)
        for key in sorted({r["dx_mm"] if r["reference"] == "lattice" else -1.0 for r in rs}):
            fr = sorted((r["wall_s"], r["error"]) for r in rs if r["front"] and r["error"] > 0 and (key < 0 or r["dx_mm"] == key))
            ax.step([q[0] for q in fr], [q[1] for q in fr], where="post", color="k", lw=0.7)
        for k, s in enumerate(settings):
            ax.plot([], [], "-", color="C%d" % (k % 10), label=s)
        for k, dx in enumerate(dxs):
            ax.plot([], [], markers[k % len(markers)], color="grey", mfc="none", label="dx %g mm" % dx)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time of the solve [s]")
        ax.set_ylabel(WHAT.get(p, (p, "error"))[1], fontsize=8)
        ax.set_title(WHAT.get(p, (p,))[0], fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=6, loc="best")
    if a.title:
        fig.suptitle(a.title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out + ".png", dpi=120)
    sys.stdout.write("speed_error_verify: wrote %s.md, %s.png\n" % (out, out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
