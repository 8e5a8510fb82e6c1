"""The paper's Figure 3 layout for a pdshrink output: damage on a vertical section through the
axis (x-z plane at y = axis) and on a horizontal section (x-y plane at mid-height), aggregates
masked in grey, one row per output time. Optionally a damage iso-surface picture with ParaView.

    /usr/bin/python3 tools/render_damage.py pdshrink_out/pdshrink.h5 -o damage.png
    /usr/bin/python3 tools/render_damage.py OUT/pdshrink.h5 -t 1800 -t 18000 --z 9 -o fig3.png
    /usr/bin/python3 tools/render_damage.py OUT/pdshrink.h5 --iso damage_iso.png   # pvbatch under xvfb-run

Reads the structured-box fields through tools/pdread.py (no ParaView needed for the sections).
"""
import argparse
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pdread  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402


def sections(run, t, y_cut, z_cut):
    """Damage on the vertical (k, i) and horizontal (j, i) sections, aggregates and outside masked."""
    g = run.grid(t)
    x, y, z = run.grid_axes()
    j = int(np.argmin(np.abs(y - y_cut)))
    k = int(np.argmin(np.abs(z - z_cut)))
    d, ph = g["damage"], g["phase"]
    return (d[:, j, :], ph[:, j, :], y[j]), (d[k, :, :], ph[k, :, :], z[k]), (x, y, z)


SECTIONS_FILE = "study_sections.npz"  # a study run's Figure 3 sections (save_sections), kept in its folder


def specimen_sections(run, times):
    """Figure 3's sections of a run at the given times: ([sections(run, t, ...)], lo, hi), cut
    through the specimen's axis and mid-height; lo, hi: the specimen's box grown by one spacing."""
    spec = run.lattice["phase"] != pdread.PHASE_SHELL
    xyz = run.lattice["coordinates"][spec]
    dx = float(np.asarray(run.attrs["grid_spacing"]))
    yc, zc = 0.5 * (xyz[:, 1].min() + xyz[:, 1].max()), 0.5 * (xyz[:, 2].min() + xyz[:, 2].max())
    return [sections(run, t, yc, zc) for t in times], xyz.min(axis=0) - dx, xyz.max(axis=0) + dx


def save_sections(path, times, secs, lo, hi):
    """specimen_sections() to a compressed .npz (about 35 kB for the paper cylinder at dx 0.2):
    what Figure 3 needs once the output file is gone. Damage is kept in single precision."""
    arrays = {"times": np.asarray(times, dtype=float), "lo": lo, "hi": hi}
    for i, ((dv, pv, yv), (dh, phh, zh), (x, y, z)) in enumerate(secs):
        arrays.update({f"dv{i}": dv.astype(np.float32), f"pv{i}": pv.astype(np.int8), f"yv{i}": yv,
                       f"dh{i}": dh.astype(np.float32), f"ph{i}": phh.astype(np.int8), f"zh{i}": zh})
    x, y, z = secs[0][2] if secs else (np.zeros(0),) * 3
    np.savez_compressed(path, x=x, y=y, z=z, **arrays)


def load_sections(path, times):
    """save_sections() back, for the given times (KeyError when one is not in the file)."""
    with np.load(path) as f:
        have = list(f["times"])
        secs = []
        for t in times:
            i = next((k for k, tk in enumerate(have) if abs(tk - t) <= 1e-9 * max(1.0, abs(t))), None)
            if i is None:
                raise KeyError(f"{path} holds no sections at t = {t:g} s")
            secs.append(((f[f"dv{i}"].astype(float), f[f"pv{i}"], float(f[f"yv{i}"])),
                         (f[f"dh{i}"].astype(float), f[f"ph{i}"], float(f[f"zh{i}"])), (f["x"], f["y"], f["z"])))
        return secs, f["lo"], f["hi"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("h5", help="pdshrink output file (<prefix>.h5)")
    ap.add_argument("-t", "--time", type=float, action="append", help="output time [s] (repeat; default: every time)")
    ap.add_argument("-o", "--out", default="damage_sections.png", help="PNG to write")
    ap.add_argument("--y", type=float, help="y of the vertical section [mm] (default: the specimen axis)")
    ap.add_argument("--z", type=float, help="z of the horizontal section [mm] (default: mid-height)")
    ap.add_argument("--vmax", type=float, default=None, help="top of the damage colour scale (default: largest damage shown)")
    ap.add_argument("--iso", metavar="PNG", help="also render a damage iso-surface with pvbatch (needs ParaView and xvfb-run)")
    ap.add_argument("--iso-value", type=float, default=0.25, help="damage of the iso-surface [-] (default 0.25)")
    a = ap.parse_args(argv)
    try:
        run = pdread.Run(a.h5)
        times = a.time if a.time else list(run.times)
        for t in times:
            run.step_name(t)
    except (OSError, KeyError) as e:
        print(f"render_damage: error: {e}", file=sys.stderr)
        return 1
    if not times:
        print(f"render_damage: error: {a.h5} holds no complete step", file=sys.stderr)
        return 1
    spec = run.lattice["phase"] != pdread.PHASE_SHELL
    xyz = run.lattice["coordinates"][spec]
    y_cut = a.y if a.y is not None else 0.5 * (xyz[:, 1].min() + xyz[:, 1].max())
    z_cut = a.z if a.z is not None else 0.5 * (xyz[:, 2].min() + xyz[:, 2].max())
    data = [sections(run, t, y_cut, z_cut) for t in times]
    vmax = a.vmax or max(max(np.nanmax(np.where(v[1] == pdread.PHASE_PASTE, v[0], 0)) for v in (s[0], s[1])) for s in data) or 1.0
    grey = ListedColormap(["0.6"])
    fig, axes = plt.subplots(len(times), 2, figsize=(8, 3.4 * len(times)), squeeze=False, constrained_layout=True)
    for row, (t, ((dv, pv, yv), (dh, phh, zh), (x, y, z))) in enumerate(zip(times, data)):
        ext_v = [x[0], x[-1], z[0], z[-1]]
        ext_h = [x[0], x[-1], y[0], y[-1]]
        for ax, d, ph, ext, title, ylab in (
            (axes[row, 0], dv, pv, ext_v, f"vertical section y = {yv:.2f} mm", "z [mm]"),
            (axes[row, 1], dh, phh, ext_h, f"horizontal section z = {zh:.2f} mm", "y [mm]"),
        ):
            im = ax.imshow(np.ma.masked_where(ph != pdread.PHASE_PASTE, d), origin="lower", extent=ext, cmap="inferno_r", vmin=0, vmax=vmax, interpolation="nearest")
            ax.imshow(np.ma.masked_where(ph != pdread.PHASE_AGGREGATE, np.ones_like(d)), origin="lower", extent=ext, cmap=grey, interpolation="nearest")
            ax.set_title(f"t = {t:g} s: {title}", fontsize=9)
            ax.set_xlabel("x [mm]")
            ax.set_ylabel(ylab)
            ax.set_aspect("equal")
        fig.colorbar(im, ax=axes[row, :].tolist(), shrink=0.8, label="damage [-] (aggregates grey)")
    fig.savefig(a.out, dpi=130)
    print(f"render_damage: wrote {a.out} ({len(times)} time(s), damage scale 0..{vmax:.3g})")
    if a.iso:
        return render_iso(a.h5, times[-1], a.iso_value, a.iso)
    return 0


def render_iso(h5, t, value, png):
    """Damage iso-surface of the box view at time t, with pvbatch under xvfb-run."""
    xmf = h5[:-3] + "_grid.xmf" if h5.endswith(".h5") else h5
    pv, xvfb = shutil.which("pvbatch"), shutil.which("xvfb-run")
    if not pv or not xvfb:
        print("render_damage: pvbatch or xvfb-run not found (apt-get install paraview xvfb): no iso-surface picture", file=sys.stderr)
        return 1
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pv_damage_iso.py")
    r = subprocess.run([xvfb, "-a", pv, script, xmf, str(t), str(value), png], capture_output=True, text=True)
    if r.returncode != 0 or not os.path.exists(png):
        print(f"render_damage: error: pvbatch failed:\n{r.stdout}{r.stderr}", file=sys.stderr)
        return 1
    print(f"render_damage: wrote {png} (damage iso-surface {value:g} at t = {t:g} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
