"""Independent reader of pdshrink's HDF5/XDMF output.

Checks: every XDMF DataItem points at an existing dataset of the stated shape; the lattice
datasets are identical across the given runs (natural order, any rank count); coordinates follow
the lattice convention of docs/model.md §2.1 (x, y = i dx, z = (k + 1/2) dx) and are in natural (k, j, i)
order; the point counts match an independent count; owner_rank differs between runs only in
value, and its range is [0, ranks).
"""
import argparse
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np


def check_xdmf(folder):
    tree = ET.parse(f"{folder}/pdshrink.xmf")
    items = tree.getroot().iter("DataItem")
    n = 0
    with h5py.File(f"{folder}/pdshrink.h5", "r") as f:
        for item in items:
            fname, path = item.text.strip().split(":")
            assert fname == "pdshrink.h5", fname
            dims = tuple(int(d) for d in item.get("Dimensions").split())
            assert path in f, f"{path} missing"
            assert f[path].shape == dims, f"{path}: {f[path].shape} vs {dims}"
            n += 1
    assert n >= 5, n
    return n


def independent_count(dx, R=4.5, H=18.0, ns=3):
    i = np.arange(-60, 61)
    X, Y = np.meshgrid(i * dx, i * dx, indexing="ij")
    r2 = X ** 2 + Y ** 2
    z = (np.arange(-20, 200) + 0.5) * dx
    spec_layer = np.count_nonzero(r2 <= (R + 1e-9 * dx) ** 2)
    ext_layer = np.count_nonzero(r2 <= (R + ns * dx + 1e-9 * dx) ** 2)
    nz = np.count_nonzero((z > 0) & (z < H))
    nz_ext = np.count_nonzero((z > -ns * dx) & (z < H + ns * dx))
    return spec_layer * nz, ext_layer * nz_ext


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, required=True)
    ap.add_argument("folders", nargs="+")
    a = ap.parse_args()
    ref = None
    for k, folder in enumerate(a.folders):
        n_items = check_xdmf(folder)
        with h5py.File(f"{folder}/pdshrink.h5", "r") as f:
            d = {name: f["/lattice/" + name][...] for name in ("coordinates", "phase", "particle_id", "neighbours", "owner_rank")}
        ranks = k + 1
        assert d["owner_rank"].min() == 0 and d["owner_rank"].max() == ranks - 1, (folder, d["owner_rank"].max())
        if ref is None:
            ref = d
            x = d["coordinates"]
            n_spec, n_all = independent_count(a.dx)
            assert x.shape == (n_all, 3), (x.shape, n_all)
            assert np.count_nonzero(d["phase"] == 0) == n_spec, (np.count_nonzero(d["phase"] == 0), n_spec)
            ijk = np.column_stack([x[:, 0] / a.dx, x[:, 1] / a.dx, x[:, 2] / a.dx - 0.5])
            assert np.abs(ijk - np.round(ijk)).max() < 1e-9, "coordinates off the lattice"
            key = np.round(ijk[:, 2]) * 1e6 + np.round(ijk[:, 1]) * 1e3 + np.round(ijk[:, 0])
            assert np.all(np.diff(key) > 0), "not in natural (k, j, i) order"
        else:
            for name in ("coordinates", "phase", "particle_id", "neighbours"):
                assert np.array_equal(ref[name], d[name]), f"{name} differs between {a.folders[0]} and {folder}"
        print(f"{folder}: {len(d['phase'])} points, {n_items} XDMF items ok")
    print("output identical across", len(a.folders), "runs")


if __name__ == "__main__":
    try:
        main()
    except AssertionError as e:
        print("FAILED:", e)
        sys.exit(1)
