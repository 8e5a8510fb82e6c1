"""Seed 1 at dx 0.3: the files before (base_, dsp 4 and 1e-6) and now (dsp3r5_, dsp 3 and 1e-5) of
../dsp3_rtol5_dx03_s30 against the issue's reference (ref_<shape> here; the sphere's
../speed_error_dx03/reference). Prints a Markdown table.
    /usr/bin/python3 results/ref_dx03_s31/compare.py [shape...]"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools"))
from speed_error import read_run  # noqa: E402

R = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def rows(d):
    return {round(k): v for k, v in read_run(d)[0].items()}


def sweeps(d):
    return read_run(d)[1]


M = (("length_mm", "L"), ("volume_mm3", "V"), ("width_mm", "w"))
shapes = sys.argv[1:] or ["sphere", "icosahedron", "dodecahedron", "octahedron", "cube"]
print("| shape | reference's sweeps | run | sweeps | / reference | length / volume / width at 1800 s | at 3600 s | at 18,000 s | largest |")
print("|---|---:|---|---:|---:|---|---|---|---:|")
for s in shapes:
    ref = f"{R}/speed_error_dx03/reference" if s == "sphere" else f"{R}/ref_dx03_s31/ref_{s}"
    rs = sweeps(ref)
    rr = rows(ref)
    for lab, d in (("dsp 4, 1e-6 (before)", f"{R}/dsp3_rtol5_dx03_s30/base_{s}"), ("dsp 3, 1e-5 (now)", f"{R}/dsp3_rtol5_dx03_s30/dsp3r5_{s}")):
        r = rows(d); n = sweeps(d); cells = []; big = 0
        for t in (1800, 3600, 18000):
            dv = [100 * (float(r[t][k]) / float(rr[t][k]) - 1) for k, _ in M]
            big = max(big, max(abs(x) for x in dv))
            cells.append(" / ".join(f"{x:+.1f}" for x in dv) + " %")
        print(f"| {s} | {rs:,} | {lab} | {n:,} | {n/rs:.3f} | " + " | ".join(cells) + f" | {big:.1f} % |")
