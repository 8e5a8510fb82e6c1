"""Seed 2 at dx 0.3: the files before (base_, dsp 4 and 1e-6) and now (new_, dsp 3 and 1e-5) against
the issue's reference (ref_, the spec's ADR at dsp 2), sphere and cube. Prints a Markdown table.
    /usr/bin/python3 results/seed2_dx03_s31/compare.py"""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
MEASURES = ("length_mm", "volume_mm3", "width_mm")
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools"))
from speed_error import read_run  # noqa: E402


def rows(d):
    return {round(k): v for k, v in read_run(d)[0].items()}


def sweeps(d):
    return read_run(d)[1]


print("| shape | run | force sweeps | / reference | length / volume / width at 1800 s | at 3600 s | at 18,000 s | largest |")
print("|---|---|---:|---:|---|---|---|---:|")
for s in ("sphere", "cube"):
    ref = os.path.join(HERE, f"ref_{s}_s2")
    rr, rs = rows(ref), sweeps(ref)
    print(f"| {s} | reference | {rs:,} | 1 | | | | |")
    for lab, name in (("dsp 4, 1e-6 (before)", "base"), ("dsp 3, 1e-5 (now)", "new")):
        d = os.path.join(HERE, f"{name}_{s}_s2")
        r, n, cells, big = rows(d), sweeps(d), [], 0.0
        for t in (1800, 3600, 18000):
            dv = [100 * (float(r[t][k]) / float(rr[t][k]) - 1) for k in MEASURES]
            big = max(big, max(abs(x) for x in dv))
            cells.append(" / ".join(f"{x:+.1f}" for x in dv) + " %")
        print(f"| {s} | {lab} | {n:,} | {n / rs:.3f} | " + " | ".join(cells) + f" | {big:.1f} % |")
