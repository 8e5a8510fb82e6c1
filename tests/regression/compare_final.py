"""Compare the last time step of two pdshrink output files (natural order): bitwise, or within a
relative tolerance of each field's largest magnitude. A field in neither file is skipped (a
flow-only run), in one file only fails. Broken-bond sets must be equal (bitwise) or differ in at
most 1 % of the pairs (tolerance mode)."""
import argparse
import sys

import h5py
import numpy as np


def last_step(f):
    steps = sorted(f["steps"].keys())
    return f["steps"][steps[-1]], steps[-1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--bitwise", action="store_true")
    ap.add_argument("--rtol", type=float, default=0.0)
    a = ap.parse_args()
    with h5py.File(a.a, "r") as fa, h5py.File(a.b, "r") as fb:
        sa, na = last_step(fa)
        sb, nb = last_step(fb)
        ta, tb = sa.attrs["time"], sb.attrs["time"]
        assert ta == tb, f"final times differ: {ta} vs {tb}"
        bad = 0
        for name in ("P", "S", "u", "damage", "theta"):
            if name not in sa and name not in sb:  # a flow-only run writes no mechanics
                print(f"{name:8s} t={ta:g} in neither file")
                continue
            if (name in sa) != (name in sb):
                print(f"{name:8s} t={ta:g} in one file only FAIL")
                bad += 1
                continue
            x, y = sa[name][...], sb[name][...]
            if a.bitwise:
                ok = np.array_equal(x, y)
                diff = 0.0 if ok else float(np.max(np.abs(x - y)))
            else:
                scale = max(float(np.max(np.abs(x))), 1e-300)
                diff = float(np.max(np.abs(x - y))) / scale
                ok = diff <= a.rtol
            print(f"{name:8s} t={ta:g} {'bitwise equal' if a.bitwise and ok else f'max diff {diff:.3g}'} {'ok' if ok else 'FAIL'}")
            bad += not ok
        pa = set(map(tuple, sa["broken_pairs"][...])) if "broken_pairs" in sa else set()
        pb = set(map(tuple, sb["broken_pairs"][...])) if "broken_pairs" in sb else set()
        sym = len(pa ^ pb)
        ok = sym == 0 if a.bitwise else sym <= 0.01 * max(1, len(pa))
        print(f"broken pairs: {len(pa)} vs {len(pb)}, differing {sym} {'ok' if ok else 'FAIL'}")
        bad += not ok
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
