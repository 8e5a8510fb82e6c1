"""Figures of a study (tools/study.sh) from its CSV (tools/study_collect.py) and its output files.

    /usr/bin/python3 tools/plot_study.py OUT/study_runs.csv [-o OUT/study] [--seed N] [--vmax D]

PREFIX_fig4.png, the paper's Figure 4 analogue: crack length [mm], mean width [um] and crack
volume [mm^3] against the sphericity read from the output files, one panel per quantity, one line
per output time, mean +- standard deviation over the seeds of a shape (ddof 1), shapes labelled,
and the paper's values marked (read off its Figure 4: length about 1600 mm at sphericity 0.5 to
1000 mm at 1.0, volume 4e-3 to 2.5e-3 mm^3; its width is not given: the mean opening those imply,
V / (L dx) at dx 0.2 mm, about 12.5 nm, is drawn dashed). Width and volume panels are logarithmic
when the model and the paper differ by more than 10x.
PREFIX_fig3.png, the Figure 3 analogue: damage on the vertical section through the axis (x-z at
the axis) and the horizontal one (x-y at mid-height), one row per shape, one column per output
time (vertical and horizontal side by side), aggregates grey, one colour scale for every panel;
one run per shape (the seed of --seed, default the smallest), sections by tools/render_damage.py
from the output file, or, when that is gone, from the run's study_sections.npz (study_collect.py
--record).
A study with several gamma / ITZ factors or dx gets one pair of figures per combination
(PREFIX_fig4_dx<dx>_g<gamma>_i<itz>.png, ...) and PREFIX_sensitivity.png: the cube/sphere ratio of
length and volume (Fieller 95 %, tools/study_stats.py) at the last output time against the gamma
and the ITZ strength factors.
"""
import argparse
import csv
import math
import os
import sys
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pdread  # noqa: E402
import render_damage  # noqa: E402
import study_stats  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

# The paper's Figure 4, read off the figure (issue 15): (sphericity, value) at the ends.
PAPER = {"length_mm": ((0.5, 1600.0), (1.0, 1000.0)), "volume_mm3": ((0.5, 4e-3), (1.0, 2.5e-3)),
         "width_um": ((0.5, 1e3 * 4e-3 / (1600.0 * 0.2)), (1.0, 1e3 * 2.5e-3 / (1000.0 * 0.2)))}
PANELS = [("length_mm", "crack length $L_c$ [mm]"), ("width_um", "mean crack width $\\bar w$ [$\\mu$m]"), ("volume_mm3", "crack volume $V_c$ [mm$^3$]")]
GROUP = ("dx_mm", "gamma_factor", "itz_strength_factor")


def mean_std(v):
    v = np.asarray(v, float)
    return float(v.mean()), (float(v.std(ddof=1)) if len(v) > 1 else 0.0)


def figure4(rows, png, title):
    times = sorted({float(r["time_s"]) for r in rows})
    shapes = sorted({r["shape"] for r in rows}, key=lambda s: np.mean([float(r["sphericity"]) for r in rows if r["shape"] == s]))
    psi = {s: float(np.mean([float(r["sphericity"]) for r in rows if r["shape"] == s])) for s in shapes}
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4), constrained_layout=True)
    for ax, (k, label) in zip(axes, PANELS):
        model_vals = []
        for it, t in enumerate(times):
            xs, ms, ss, ns = [], [], [], []
            for s in shapes:
                v = [float(r[k]) for r in rows if r["shape"] == s and float(r["time_s"]) == t]
                if v:
                    m, sd = mean_std(v)
                    xs.append(psi[s]), ms.append(m), ss.append(sd), ns.append(len(v))
            model_vals += ms
            ax.errorbar(xs, ms, yerr=ss, marker="o", capsize=3, color=f"C{it}", label=f"model, t = {t:g} s")
        (x0, y0), (x1, y1) = PAPER[k]
        ax.plot([x0, x1], [y0, y1], "k--" if k == "width_um" else "k-", marker="s", lw=1.2,
                label="paper (implied V/(L dx), dx 0.2 mm)" if k == "width_um" else "paper, Fig. 4 (approx.)")
        pos = [v for v in model_vals if v > 0]
        if k != "length_mm" and pos and max(max(pos) / min(y0, y1), max(y0, y1) / min(pos)) > 10:
            ax.set_yscale("log")
        ax.set_xlabel("aggregate sphericity $\\psi$ (from the output files)")
        ax.set_ylabel(label)
        ax.set_xlim(min(0.45, min(psi.values()) - 0.05), 1.05)
        top = ax.secondary_xaxis("top")
        top.set_xticks([psi[s] for s in shapes])
        top.set_xticklabels(shapes, rotation=35, fontsize=7, ha="left")
        ax.grid(alpha=0.3)
    n = {s: len({r["seed"] for r in rows if r["shape"] == s}) for s in shapes}
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{title}: mean $\\pm$ std over seeds (ddof 1; seeds per shape: " + ", ".join(f"{s} {n[s]}" for s in shapes) + ")", fontsize=9)
    fig.savefig(png, dpi=120)
    plt.close(fig)


def figure3(rows, base, png, seed, vmax):
    shapes = sorted({r["shape"] for r in rows}, key=lambda s: np.mean([float(r["sphericity"]) for r in rows if r["shape"] == s]))
    times = sorted({float(r["time_s"]) for r in rows})
    data = {}
    for s in shapes:
        seeds = sorted({int(r["seed"]) for r in rows if r["shape"] == s})
        sd = seed if seed in seeds else seeds[0]
        r0 = next(r for r in rows if r["shape"] == s and int(r["seed"]) == sd)
        h5 = os.path.join(base, r0["h5"])
        if os.path.isfile(h5):
            secs, lo, hi = render_damage.specimen_sections(pdread.Run(h5), times)
        else:  # a kept run without its output file: its sections (tools/study_collect.py --record)
            secs, lo, hi = render_damage.load_sections(os.path.join(base, r0["run"], render_damage.SECTIONS_FILE), times)
        data[s] = (sd, secs, lo, hi)
    if vmax is None:
        vmax = max(float(np.nanmax(np.where(p == pdread.PHASE_PASTE, d, 0))) for _, secs, _, _ in data.values() for sec in secs for d, p, _ in sec[:2]) or 1.0
    _, _, lo0, hi0 = data[shapes[0]]
    hv, hh, wx = hi0[2] - lo0[2], hi0[1] - lo0[1], hi0[0] - lo0[0]
    wr = [1.0, 1.0] * len(times)
    fig, axes = plt.subplots(len(shapes), 2 * len(times), figsize=(2.2 * 2 * len(times) + 1.2, 2.2 * max(hv, hh) / wx * len(shapes) + 0.8),
                             squeeze=False, constrained_layout=True, gridspec_kw={"width_ratios": wr})
    grey = ListedColormap(["0.6"])
    im = None
    for row, s in enumerate(shapes):
        sd, secs, lo, hi = data[s]
        for it, t in enumerate(times):
            (dv, pv, yv), (dh, phh, zh), (x, y, z) = secs[it]
            for c, (d, ph, ext, what, ylab) in enumerate(((dv, pv, [x[0], x[-1], z[0], z[-1]], f"x-z, y = {yv:.2f}", "z [mm]"),
                                                          (dh, phh, [x[0], x[-1], y[0], y[-1]], f"x-y, z = {zh:.2f}", "y [mm]"))):
                ax = axes[row, 2 * it + c]
                im = ax.imshow(np.ma.masked_where(ph != pdread.PHASE_PASTE, d), origin="lower", extent=ext, cmap="inferno_r", vmin=0, vmax=vmax, interpolation="nearest")
                ax.imshow(np.ma.masked_where(ph != pdread.PHASE_AGGREGATE, np.ones_like(d)), origin="lower", extent=ext, cmap=grey, interpolation="nearest")
                ax.set_xlim(lo[0], hi[0])
                ax.set_ylim((lo[2], hi[2]) if c == 0 else (lo[1], hi[1]))
                ax.set_aspect("equal")
                ax.set_title(f"t = {t:g} s, {what}", fontsize=7)
                ax.tick_params(labelsize=6)
                if it == 0 and c == 0:
                    ax.set_ylabel(f"{s} (seed {sd})\n{ylab}", fontsize=8)
                if row == len(shapes) - 1:
                    ax.set_xlabel("x [mm]", fontsize=7)
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.6, label="damage [-] (aggregates grey, one scale)")
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return vmax


def sensitivity(rows, png):
    """Cube/sphere ratio of length and volume (Fieller 95 %) at the last output time against the
    gamma factor and against the ITZ strength factor (the factors that vary in the study)."""
    last = max(float(r["time_s"]) for r in rows)
    rows = [r for r in rows if float(r["time_s"]) == last]
    factors = [(k, lab) for k, lab in (("gamma_factor", "paste gamma factor"), ("itz_strength_factor", "ITZ strength factor"))
               if len({float(r[k]) for r in rows}) > 1]
    if not factors:
        return False
    fig, axes = plt.subplots(1, len(factors), figsize=(5.5 * len(factors), 4), squeeze=False, constrained_layout=True)
    for ax, (k, lab) in zip(axes[0], factors):
        other = [g for g in GROUP if g != k]
        for c, ov in enumerate(sorted({tuple(float(r[o]) for o in other) for r in rows})):
            sub = [r for r in rows if tuple(float(r[o]) for o in other) == ov]
            xs = sorted({float(r[k]) for r in sub})
            for m, (q, mk) in enumerate((("length_mm", "o-"), ("volume_mm3", "s--"))):
                rat = [study_stats.fieller_ratio([float(r[q]) for r in sub if float(r[k]) == x and r["shape"] == "cube"],
                                                 [float(r[q]) for r in sub if float(r[k]) == x and r["shape"] == "sphere"]) for x in xs]
                y = np.array([v[0] for v in rat])
                lo = np.array([v[1] if math.isfinite(v[1]) else np.nan for v in rat])
                hi = np.array([v[2] if math.isfinite(v[2]) else np.nan for v in rat])
                ax.errorbar(np.array(xs) + 0.01 * m, y, yerr=[np.nan_to_num(y - lo), np.nan_to_num(hi - y)], fmt=mk, capsize=3, color=f"C{c}",
                            label=f"{q.split('_')[0]}, " + ", ".join(f"{o.split('_')[0]} {v:g}" for o, v in zip(other, ov)))
        ax.axhline(1.0, color="0.5", lw=0.8)
        ax.set_xlabel(lab)
        ax.set_ylabel("cube / sphere ratio (Fieller 95 %; no bar: unbounded)")
        ax.set_title(f"t = {last:g} s", fontsize=9)
        ax.legend(fontsize=7)
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 2)[2], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", help="study CSV (tools/study_collect.py); its h5 column is relative to the CSV's folder")
    ap.add_argument("-o", "--out", help="prefix of the PNGs (default: the CSV's folder/study)")
    ap.add_argument("--seed", type=int, default=None, help="seed of the run drawn per shape in Figure 3 (default the smallest)")
    ap.add_argument("--vmax", type=float, default=None, help="top of the damage scale of Figure 3 (default the largest paste damage shown)")
    ap.add_argument("--no-fig3", action="store_true", help="Figure 4 only (no output files needed)")
    a = ap.parse_args(argv)
    try:
        with open(a.csv) as fh:
            rows = list(csv.DictReader(fh))
    except OSError as e:
        print(f"plot_study: error: {e}", file=sys.stderr)
        return 1
    need = ("shape", "sphericity", "seed", "time_s", "h5") + GROUP + tuple(k for k, _ in PANELS)
    if not rows or any(c not in rows[0] for c in need):
        print(f"plot_study: error: {a.csv} has no rows or lacks some of the columns {', '.join(need)}", file=sys.stderr)
        return 1
    base = os.path.dirname(os.path.abspath(a.csv))
    prefix = a.out or os.path.join(base, "study")
    groups = defaultdict(list)
    for r in rows:
        groups[tuple(float(r[k]) for k in GROUP)].append(r)
    if len(groups) > 1 and sensitivity(rows, f"{prefix}_sensitivity.png"):
        print(f"plot_study: wrote {prefix}_sensitivity.png")
    for key in sorted(groups):
        g = groups[key]
        tag = "" if len(groups) == 1 else f"_dx{key[0]:g}_g{key[1]:g}_i{key[2]:g}"
        title = f"dx {key[0]:g} mm, gamma factor {key[1]:g}, ITZ strength factor {key[2]:g}"
        figure4(g, f"{prefix}_fig4{tag}.png", title)
        print(f"plot_study: wrote {prefix}_fig4{tag}.png")
        if not a.no_fig3:
            try:
                vmax = figure3(g, base, f"{prefix}_fig3{tag}.png", a.seed, a.vmax)
            except (OSError, KeyError) as e:
                print(f"plot_study: error: Figure 3 ({title}): {e}", file=sys.stderr)
                return 1
            print(f"plot_study: wrote {prefix}_fig3{tag}.png (damage scale 0..{vmax:.3g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
