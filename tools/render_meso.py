#!/usr/bin/python3
"""Render a pdshrink meso-structure: sections x = 0 and z = mid of the lattice phase field and a
3D view of the particles.

Reads /mesostructure (shape, center, rotation, scale, volume) and, when present, /lattice
(coordinates, phase: 0 paste, 1 aggregate, 2 shell). Polyhedra are rebuilt from the same canonical
vertex lists as src/shapes.cpp (RegularSolidVertices), scaled to the body volume volume/scale^3,
and placed as x = c + scale R v. Hull particles (shape 5) carry no vertices in the file and are
drawn as their equivalent spheres.

  /usr/bin/python3 tools/render_meso.py out.h5 [-o meso.png]
"""
import argparse
import math

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

SHAPES = ["sphere", "cube", "octahedron", "dodecahedron", "icosahedron", "hull"]
PHI = 0.5 * (1 + math.sqrt(5))


def cyclic(a, b, c):
    return [(a, b, c), (c, a, b), (b, c, a)]


def canonical(kind):
    """Vertices and volume of the canonical solid (same lists as RegularSolidVertices)."""
    signs = [(-1 if i & 1 == 0 else 1, -1 if i & 2 == 0 else 1, -1 if i & 4 == 0 else 1) for i in range(8)]
    if kind == 1:
        return np.array(signs, float), 8.0
    if kind == 2:
        v = cyclic(-1, 0, 0) + cyclic(1, 0, 0)
        return np.array(v, float), 4.0 / 3.0
    if kind == 3:
        v = list(signs)
        for i in range(4):
            v += cyclic(0, (1 if i & 1 else -1) / PHI, (1 if i & 2 else -1) * PHI)
        a = 2 / PHI
        return np.array(v, float), (15 + 7 * math.sqrt(5)) / 4 * a**3
    if kind == 4:
        v = []
        for i in range(4):
            v += cyclic(0, 1 if i & 1 else -1, (1 if i & 2 else -1) * PHI)
        return np.array(v, float), 5 * (3 + math.sqrt(5)) / 12 * 8.0
    raise ValueError(kind)


def hull_faces(v):
    """Outward triangles of the convex hull of a small vertex set (all-triples plane test)."""
    faces, n = [], len(v)
    c = v.mean(axis=0)
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(j + 1, n):
                nrm = np.cross(v[j] - v[i], v[k] - v[i])
                if np.linalg.norm(nrm) < 1e-12:
                    continue
                s = (v - v[i]) @ nrm
                if np.all(s <= 1e-9) or np.all(s >= -1e-9):
                    faces.append((i, j, k) if np.dot(c - v[i], nrm) < 0 else (i, k, j))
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
        m = f["/mesostructure"]
        shape, center, rot = m["shape"][...], m["center"][...], m["rotation"][...]
        scale, volume = m["scale"][...], m["volume"][...]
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
    cache = {}
    for i in range(len(shape)):
        k = int(shape[i])
        body_volume = volume[i] / scale[i] ** 3
        if k in (0, 5):
            r = scale[i] * (3 * body_volume / (4 * math.pi)) ** (1 / 3)
            u, w = np.meshgrid(np.linspace(0, 2 * math.pi, 24), np.linspace(0, math.pi, 12))
            ax.plot_surface(center[i, 0] + r * np.cos(u) * np.sin(w), center[i, 1] + r * np.sin(u) * np.sin(w),
                            center[i, 2] + r * np.cos(w), color=colors[k], linewidth=0, alpha=0.9)
            continue
        if k not in cache:
            v, v0 = canonical(k)
            cache[k] = (v, v0, hull_faces(v))
        v, v0, faces = cache[k]
        body = v * (body_volume / v0) ** (1 / 3)
        world = center[i] + scale[i] * body @ rot[i].T
        ax.add_collection3d(Poly3DCollection([world[list(t)] for t in faces], facecolor=colors[k], edgecolor="k",
                                             linewidths=0.2, alpha=0.9))
    lo, hi = center.min(axis=0) - 2, center.max(axis=0) + 2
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
