#!/usr/bin/python3
"""Render a pdshrink meso-structure: sections x = 0 and z = mid of the lattice phase field and a
3D view of the particles.

Reads /mesostructure and, when present, /lattice (coordinates, phase: 0 paste, 1 aggregate,
2 shell). Each polyhedron is drawn as the faces of the scipy.spatial.ConvexHull of its vertices
as the file stores them (vertices, rows vertex_offset[i] .. vertex_offset[i+1]-1, in mm, already
rotated, scaled and placed); coplanar hull triangles are merged into one polygon per face.
Spheres (no vertices) are drawn as spheres of their volume, centred at center.

  /usr/bin/python3 tools/render_meso.py out.h5 [-o meso.png]
"""
import argparse
import math
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

SHAPES = ["sphere", "cube", "octahedron", "dodecahedron", "icosahedron", "hull"]


def hull_polygons(v):
    """Faces of the convex hull of v (m x 3) as vertex arrays, each ordered around its face."""
    hull = ConvexHull(v)
    planes = {}
    for simplex, eq in zip(hull.simplices, hull.equations):
        key = tuple(np.round(eq / np.linalg.norm(eq[:3]), 6))
        planes.setdefault(key, set()).update(int(k) for k in simplex)
    faces = []
    for key, idx in planes.items():
        p = v[sorted(idx)]
        n = np.array(key[:3])
        c = p.mean(axis=0)
        e1 = p[0] - c
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        faces.append(p[np.argsort(np.arctan2((p - c) @ e2, (p - c) @ e1))])
    return faces


def section(ax, coords, phase, axis, value, dx, title):
    sel = np.abs(coords[:, axis] - value) < 0.5 * dx
    other = [a for a in range(3) if a != axis]
    cmap = ListedColormap(["#bdbdbd", "#4d4d4d", "#9ecae1"])
    ax.scatter(coords[sel, other[0]], coords[sel, other[1]], c=phase[sel], cmap=cmap, vmin=0, vmax=2, marker="s",
               s=(72.0 * dx / 3.0) ** 2 * 0.9, linewidths=0)
    ax.set_aspect("equal")
    ax.set_title(title)
    ax.set_xlabel("xyz"[other[0]] + " [mm]")
    ax.set_ylabel("xyz"[other[1]] + " [mm]")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("h5")
    ap.add_argument("-o", "--output", default=None)
    args = ap.parse_args()
    out = args.output or args.h5.rsplit(".", 1)[0] + "_meso.png"
    with h5py.File(args.h5, "r") as f:
        if "/mesostructure" not in f:
            sys.exit(f"render_meso.py: error: {args.h5} has no /mesostructure (write one with -run_mode meso)")
        m = f["/mesostructure"]
        if "vertices" not in m or "vertex_offset" not in m:
            sys.exit(f"render_meso.py: error: {args.h5} has no /mesostructure/vertices (written by an older pdshrink): write it again")
        shape, center, volume = m["shape"][...], m["center"][...], m["volume"][...]
        vertices, offset = m["vertices"][...].reshape(-1, 3), m["vertex_offset"][...]
        coords = f["/lattice/coordinates"][...] if "/lattice/coordinates" in f else None
        phase = f["/lattice/phase"][...] if "/lattice/phase" in f else None

    fig = plt.figure(figsize=(15, 6))
    if coords is not None:
        xs = np.unique(np.round(coords[:, 0], 9))
        dx = float(np.min(np.diff(xs))) if len(xs) > 1 else 0.2
        section(fig.add_subplot(1, 3, 1), coords, phase, 0, xs[np.argmin(np.abs(xs))], dx, "section x = 0")
        zs = np.unique(np.round(coords[:, 2], 9))
        zmid = zs[np.argmin(np.abs(zs - 0.5 * (zs.min() + zs.max())))]
        section(fig.add_subplot(1, 3, 2), coords, phase, 2, zmid, dx, "section z = %.2f mm" % zmid)
    ax = fig.add_subplot(1, 3, 3, projection="3d")
    colors = plt.cm.tab10(np.linspace(0, 1, 10))
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for i in range(len(shape)):
        k = int(shape[i])
        v = vertices[offset[i]:offset[i + 1]]
        if len(v) == 0:  # a sphere
            r = (3 * volume[i] / (4 * math.pi)) ** (1 / 3)
            u, w = np.meshgrid(np.linspace(0, 2 * math.pi, 24), np.linspace(0, math.pi, 12))
            ax.plot_surface(center[i, 0] + r * np.cos(u) * np.sin(w), center[i, 1] + r * np.sin(u) * np.sin(w),
                            center[i, 2] + r * np.cos(w), color=colors[k], linewidth=0, alpha=0.9)
            lo, hi = np.minimum(lo, center[i] - r), np.maximum(hi, center[i] + r)
            continue
        ax.add_collection3d(Poly3DCollection(hull_polygons(v), facecolor=colors[k], edgecolor="k", linewidths=0.2, alpha=0.9))
        lo, hi = np.minimum(lo, v.min(axis=0)), np.maximum(hi, v.max(axis=0))
    if not np.all(np.isfinite(lo)):
        lo, hi = np.zeros(3), np.ones(3)
    pad = 0.05 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    counts = "\n".join("%d %s" % (np.sum(shape == k), SHAPES[k]) for k in range(6) if np.any(shape == k))
    ax.set_title(counts, fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print("wrote", out)


if __name__ == "__main__":
    main()
