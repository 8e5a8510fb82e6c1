"""Plot crack measures against aggregate sphericity from a study folder (tools/study.sh).

Reads <folder>/<shape>_<seed>/pdshrink_cracks.csv, takes the row of the last output time,
and plots length, mean width and volume (V_c and L_c * w) against the sphericity of the shape
(MODEL.md closed forms), mean and standard deviation over seeds. Writes study.png, study.csv.
Run with Debian's /usr/bin/python3.
"""
import csv
import glob
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

SPHERICITY = {"cube": 0.5236, "octahedron": 0.6046, "dodecahedron": 0.7547, "icosahedron": 0.8288, "sphere": 1.0}


def main(folder):
    rows = {}
    for path in sorted(glob.glob(os.path.join(folder, "*_*", "pdshrink_cracks.csv"))):
        shape = os.path.basename(os.path.dirname(path)).rsplit("_", 1)[0]
        with open(path) as f:
            data = list(csv.DictReader(f))
        if not data or shape not in SPHERICITY:
            continue
        rows.setdefault(shape, []).append({k: float(v) for k, v in data[-1].items()})
    if not rows:
        sys.exit(f"no results in {folder}")
    keys = [("length_mm", "crack length L_c [mm]"), ("width_mm", "mean width [mm]"), ("volume_mm3", "crack volume V_c [mm^3]"), ("L_times_w_mm2", "L_c * w [mm^2]")]
    fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 3.6))
    table = []
    for shape in sorted(rows, key=lambda s: SPHERICITY[s]):
        psi = SPHERICITY[shape]
        rec = [shape, psi, len(rows[shape])]
        for ax, (k, label) in zip(axes, keys):
            v = np.array([r[k] for r in rows[shape]])
            ax.errorbar(psi, v.mean(), yerr=v.std() if len(v) > 1 else 0, fmt="o", capsize=3, color="C0")
            ax.set_xlabel("sphericity")
            ax.set_ylabel(label)
            rec += [v.mean(), v.std()]
        table.append(rec)
    fig.tight_layout()
    fig.savefig(os.path.join(folder, "study.png"), dpi=120)
    with open(os.path.join(folder, "study.csv"), "w") as f:
        w = csv.writer(f)
        w.writerow(["shape", "sphericity", "runs"] + [f"{k}_{s}" for k, _ in keys for s in ("mean", "std")])
        w.writerows(table)
    for rec in table:
        print(" ".join(str(x) if isinstance(x, (str, int)) else f"{x:.4g}" for x in rec))
    print("wrote", os.path.join(folder, "study.png"))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/study")
