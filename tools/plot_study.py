"""Plot a study folder (tools/study.sh): crack measures against aggregate sphericity at every
output time, and crack measures and water loss against time.

Reads <folder>/<shape>_<seed>/pdshrink_cracks.csv and the sphericity of the particles from
<folder>/<shape>_<seed>/pdshrink.h5 (/mesostructure/sphericity, through tools/pdread.py).
Mean and sample standard deviation (ddof = 1) over the seeds of a shape; points labelled by
shape; widths in um. Writes <folder>/study.png (measures against sphericity, one colour per
output time), <folder>/study_time.png (against time, one colour per shape) and study.csv.

    /usr/bin/python3 tools/plot_study.py results/study
"""
import csv
import glob
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pdread  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

KEYS = [("length_mm", "crack length L_c [mm]", 1.0), ("width_mm", "mean width w [um]", 1e3), ("volume_mm3", "crack volume V_c [mm^3]", 1.0),
        ("L_times_w_mm2", "L_c w [mm^2]", 1.0), ("water_loss_mm3", "water loss [mm^3]", 1.0)]


def load(folder):
    """{shape: [(sphericity, {column: array over output times})...]}, one entry per seed."""
    runs = {}
    for path in sorted(glob.glob(os.path.join(folder, "*_*", "pdshrink_cracks.csv"))):
        d = os.path.dirname(path)
        shape = os.path.basename(d).rsplit("_", 1)[0]
        with open(path) as f:
            rows = list(csv.DictReader(f))
        if not rows:
            continue
        cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
        try:
            meso = pdread.Run(os.path.join(d, "pdshrink.h5")).meso
        except (OSError, KeyError) as e:
            print(f"plot_study: skipping {d}: {e}", file=sys.stderr)
            continue
        if "sphericity" not in meso or len(meso["sphericity"]) == 0:
            print(f"plot_study: skipping {d}: no /mesostructure/sphericity", file=sys.stderr)
            continue
        runs.setdefault(shape, []).append((float(np.mean(meso["sphericity"])), cols))
    return runs


def stats(v):
    v = np.asarray(v, dtype=float)
    return v.mean(), (v.std(ddof=1) if len(v) > 1 else 0.0)


def main(argv):
    if len(argv) != 2 or argv[1] in ("-h", "--help"):
        print(__doc__.strip().split("\n\n")[-1].strip(), file=sys.stderr)
        return 2
    folder = argv[1]
    runs = load(folder)
    if not runs:
        print(f"plot_study: error: no results (shape_seed/pdshrink_cracks.csv with pdshrink.h5) in {folder}", file=sys.stderr)
        return 1
    shapes = sorted(runs, key=lambda s: np.mean([p for p, _ in runs[s]]))
    times = runs[shapes[0]][0][1]["time_s"]
    table = []
    fig, axes = plt.subplots(1, len(KEYS), figsize=(4 * len(KEYS), 3.8))
    for it, t in enumerate(times):
        for shape in shapes:
            psi = np.mean([p for p, _ in runs[shape]])
            rec = [t, shape, psi, len(runs[shape])]
            for ax, (k, label, scale) in zip(axes, KEYS):
                vals = [c[k][it] * scale for _, c in runs[shape] if k in c and len(c[k]) > it]
                m, s = stats(vals)
                ax.errorbar(psi, m, yerr=s, fmt="o", capsize=3, color=f"C{it}", label=f"t = {t:g} s" if shape == shapes[0] else None)
                if it == len(times) - 1:
                    ax.annotate(shape, (psi, m), textcoords="offset points", xytext=(3, 4), fontsize=7)
                ax.set_xlabel("sphericity (from the output file)")
                ax.set_ylabel(label)
                rec += [m, s]
            table.append(rec)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(folder, "study.png"), dpi=120)
    fig, axes = plt.subplots(1, len(KEYS), figsize=(4 * len(KEYS), 3.8))
    for c, shape in enumerate(shapes):
        for ax, (k, label, scale) in zip(axes, KEYS):
            n = min(len(cols["time_s"]) for _, cols in runs[shape])
            v = np.array([cols[k][:n] * scale for _, cols in runs[shape]])
            m = v.mean(axis=0)
            s = v.std(axis=0, ddof=1) if len(v) > 1 else np.zeros(n)
            tt = runs[shape][0][1]["time_s"][:n]
            ax.errorbar(tt, m, yerr=s, marker="o", capsize=3, color=f"C{c}", label=shape)
            ax.set_xscale("log")
            ax.set_xlabel("t [s]")
            ax.set_ylabel(label)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(folder, "study_time.png"), dpi=120)
    with open(os.path.join(folder, "study.csv"), "w") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "shape", "sphericity", "runs"] + [f"{k.replace('width_mm', 'width_um')}_{s}" for k, _, _ in KEYS for s in ("mean", "std_ddof1")])
        w.writerows(table)
    for rec in table:
        print(" ".join(str(x) if isinstance(x, (str, int)) else f"{x:.4g}" for x in rec))
    print("plot_study: wrote", os.path.join(folder, "study.png"), os.path.join(folder, "study_time.png"), os.path.join(folder, "study.csv"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
