"""pvbatch script: damage iso-surface of a pdshrink box view (<prefix>_grid.xmf) at one time,
over the translucent specimen surface. Usage (ParaView and xvfb installed):

    xvfb-run -a pvbatch tools/pv_damage_iso.py OUT/pdshrink_grid.xmf TIME ISO_VALUE OUT.png

tools/render_damage.py --iso calls it.
"""
import sys

from paraview.simple import (Contour, CreateView, Delete, GetActiveCamera, Render, SaveScreenshot, Show, Threshold, Xdmf3ReaderS, ColorBy, ExtractSurface)


def main(xmf, t, value, png):
    r = Xdmf3ReaderS(FileName=[xmf])
    r.UpdatePipelineInformation()
    times = list(r.TimestepValues) if r.TimestepValues else [0.0]
    t = min(times, key=lambda x: abs(x - t))
    view = CreateView("RenderView")
    view.ViewSize = [900, 1000]
    view.ViewTime = t
    try:
        view.UseColorPaletteForBackground = 0  # ParaView >= 5.10
    except AttributeError:
        pass
    view.Background = [1, 1, 1]
    view.OrientationAxesVisibility = 1
    # The specimen: points with the specimen mask set (the shell and the rest of the box dropped).
    spec = Threshold(Input=r, Scalars=["POINTS", "specimen"], LowerThreshold=0.5, UpperThreshold=1.5)
    surf = ExtractSurface(Input=spec)
    ds = Show(surf, view)
    ColorBy(ds, None)
    ds.DiffuseColor = [0.75, 0.75, 0.75]
    ds.Opacity = 0.18
    # Aggregates as a darker translucent set.
    agg = Threshold(Input=r, Scalars=["POINTS", "phase"], LowerThreshold=0.5, UpperThreshold=1.5)
    da = Show(ExtractSurface(Input=agg), view)
    ColorBy(da, None)
    da.DiffuseColor = [0.45, 0.45, 0.5]
    da.Opacity = 0.25
    # Damage iso-surface (NaN off the specimen, so the contour stays inside it).
    iso = Contour(Input=r, ContourBy=["POINTS", "damage"], Isosurfaces=[value])
    di = Show(iso, view)
    ColorBy(di, None)
    di.DiffuseColor = [0.8, 0.1, 0.05]
    # z (the specimen axis) up, seen from -y, turned a little.
    view.CameraFocalPoint = [0, 0, 0]
    view.CameraPosition = [0, -1, 0]
    view.CameraViewUp = [0, 0, 1]
    view.ResetCamera()
    cam = GetActiveCamera()
    cam.Azimuth(30)
    cam.Elevation(20)
    view.ResetCamera()
    Render(view)
    SaveScreenshot(png, view, ImageResolution=[900, 1000])
    Delete(view)


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit("usage: pvbatch pv_damage_iso.py GRID.xmf TIME ISO_VALUE OUT.png")
    main(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4])
