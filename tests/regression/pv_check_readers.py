"""pvbatch script of tests/regression/paraview_readers.sh: pv_check_readers.py TOOLS_DIR OUT_DIR.

The reference is the HDF5 file read with h5py (tools/pdread.py), independent of the XDMF text.
Points view: N points, N vertex cells, every array equal (bitwise) to its dataset at every time.
Box view: ni nj nk points and (ni-1)(nj-1)(nk-1) cells; at the box point of every specimen point,
found here from its coordinates, the box arrays equal the point arrays; elsewhere NaN (fields)
or -1 / 0 (phase / specimen). Threshold(specimen = 1) then Threshold(damage in [0.3, 1]) on the
points view counts the crack report's "points with D >= 0.3" (CSV column damaged_points).
"""
import csv
import glob
import os
import sys

import numpy as np
from paraview import servermanager as sm
from paraview.simple import Threshold, XDMFReader, Xdmf3ReaderS, Xdmf3ReaderT
from vtk.util.numpy_support import vtk_to_numpy

sys.path.insert(0, sys.argv[1])
import pdread  # noqa: E402

out = sys.argv[2]
run = pdread.Run(os.path.join(out, "pdshrink.h5"))
N = run.n_points
nk, nj, ni = (int(v) for v in run.attrs["grid_shape"])
x, y, z = run.grid_axes()
dx = float(run.attrs["grid_spacing"])
xyz = run.lattice["coordinates"]
spec = run.lattice["phase"] != pdread.PHASE_SHELL
# Box index of every point from its coordinates (independent of the writer's scatter).
ii = np.rint((xyz[:, 0] - x[0]) / dx).astype(int)
jj = np.rint((xyz[:, 1] - y[0]) / dx).astype(int)
kk = np.rint((xyz[:, 2] - z[0]) / dx).astype(int)
flat = (kk * nj + jj) * ni + ii
assert np.allclose(x[ii], xyz[:, 0], atol=1e-9) and np.allclose(z[kk], xyz[:, 2], atol=1e-9)
with open(os.path.join(out, "pdshrink_cracks.csv")) as f:
    damaged = {float(r["time_s"]): int(r["damaged_points"]) for r in csv.DictReader(f)}

xmfs = sorted(glob.glob(os.path.join(out, "*.xmf")))
assert [os.path.basename(p) for p in xmfs] == ["pdshrink.xmf", "pdshrink_grid.xmf"], xmfs
failures, checks = [], 0


def expect(cond, msg):
    global checks
    checks += 1
    if not cond:
        failures.append(msg)
        print("FAIL", msg)


def arrays(data):
    pd = data.GetPointData()
    return {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())}


readers = {"Xdmf3ReaderS": lambda f: Xdmf3ReaderS(FileName=[f]), "Xdmf3ReaderT": lambda f: Xdmf3ReaderT(FileName=[f]), "XDMFReader": lambda f: XDMFReader(FileNames=[f])}
for xmf in xmfs:
    box = xmf.endswith("_grid.xmf")
    for rname, make in readers.items():
        tag = f"{rname} {os.path.basename(xmf)}"
        r = make(xmf)
        r.UpdatePipelineInformation()
        times = np.array(r.TimestepValues if r.TimestepValues else [])
        expect(times.shape == run.times.shape and np.all(times == run.times), f"{tag}: times {times} vs {run.times}")
        for t in run.times:
            r.UpdatePipeline(t)
            d = sm.Fetch(r)
            a = arrays(d)
            ref = run.fields(t)
            names = set(ref) | ({"phase", "specimen"} if box else {k for k in run.lattice if k not in ("coordinates", "connectivity")})
            expect(set(a) == names, f"{tag} t={t:g}: arrays {sorted(a)} vs {sorted(names)}")
            if not box:
                expect(d.GetNumberOfPoints() == N and d.GetNumberOfCells() == N, f"{tag} t={t:g}: {d.GetNumberOfPoints()} points {d.GetNumberOfCells()} cells, {N} expected")
                pts = vtk_to_numpy(d.GetPoints().GetData())
                expect(np.array_equal(pts, xyz), f"{tag} t={t:g}: point coordinates differ")
                # Polyvertex cells of one point each (VTK_VERTEX 1 or VTK_POLY_VERTEX 2), cell c = point c.
                expect(all(d.GetCellType(c) in (1, 2) and d.GetCell(c).GetNumberOfPoints() == 1 and d.GetCell(c).GetPointId(0) == c for c in range(0, N, max(1, N // 200))), f"{tag}: cells are not one-point vertices")
                for k, v in {**{k: run.lattice[k] for k in names if k in run.lattice}, **ref}.items():
                    expect(k in a and np.array_equal(a[k].reshape(v.shape), v), f"{tag} t={t:g}: array {k} differs from the HDF5")
                # Threshold: specimen points with damage >= 0.3 = the crack report's count.
                th = Threshold(Input=Threshold(Input=r, Scalars=["POINTS", "specimen"], LowerThreshold=0.5, UpperThreshold=1.5), Scalars=["POINTS", "damage"], LowerThreshold=0.3, UpperThreshold=1.0)
                th.UpdatePipeline(t)
                n_th = sm.Fetch(th).GetNumberOfCells()
                expect(n_th == damaged[t], f"{tag} t={t:g}: Threshold(damage >= 0.3) {n_th} cells, crack report {damaged[t]}")
                print(f"{tag} t={t:g}: {N} points, {N} cells, {len(a)} arrays equal; Threshold(damage >= 0.3) {n_th} = report {damaged[t]}")
            else:
                npts, ncell = ni * nj * nk, (ni - 1) * (nj - 1) * (nk - 1)
                expect(d.GetNumberOfPoints() == npts and d.GetNumberOfCells() == ncell, f"{tag} t={t:g}: {d.GetNumberOfPoints()} points {d.GetNumberOfCells()} cells, {npts}/{ncell} expected")
                p0 = d.GetPoint(0)
                expect(np.allclose(p0, [x[0], y[0], z[0]]) and np.allclose(d.GetPoint(npts - 1), [x[-1], y[-1], z[-1]]), f"{tag}: box corners {p0}")
                ph = a["phase"].ravel()
                expect(np.array_equal(ph[flat], run.lattice["phase"]) and np.count_nonzero(ph == -1) == npts - N, f"{tag}: box phase")
                expect(np.array_equal(a["specimen"].ravel()[flat], spec.astype(np.float32)), f"{tag}: box specimen mask")
                for k, v in ref.items():
                    g = a[k].reshape((npts,) + v.shape[1:])
                    off = np.ones(npts, bool)
                    off[flat[spec]] = False
                    # The box holds single precision: equal to the point value rounded to float32.
                    expect(g.dtype == np.float32 and np.array_equal(g[flat[spec]], v[spec].astype(np.float32)) and np.all(np.isnan(g[off])), f"{tag} t={t:g}: box array {k}")
                print(f"{tag} t={t:g}: {npts} points, {ncell} cells, {len(a)} arrays equal at the specimen points, NaN elsewhere")
print(f"paraview readers: {'ok' if not failures else 'FAILED'} ({checks} checks, {len(failures)} failures)")
sys.exit(1 if failures else 0)
