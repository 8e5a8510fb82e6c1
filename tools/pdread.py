"""Read pdshrink's HDF5 output as numpy arrays (importable; needs numpy and h5py).

    import sys; sys.path.insert(0, "tools")
    import pdread
    run = pdread.Run("pdshrink_out/pdshrink.h5")
    run.times                          # output times [s]
    run.lattice["phase"]               # static point fields, natural order (N,) or (N, 3)
    f = run.fields(300)                # fields of the step at t = 300 s (nearest time within 1e-9 relative)
    f["damage"], f["u"], f["P"]        # (N,) / (N, 3) arrays, natural order
    g = run.grid(300)                  # the same on the lattice box, shape (nk, nj, ni[, 3]), NaN off the specimen
    x, y, z = run.grid_axes()          # box coordinates [mm] of the i, j, k indices
    run.broken_pairs(300)              # (nb, 2) natural ids of the broken bonds
    run.meso                           # /mesostructure datasets (dict), empty without aggregates
    run.units("P"), run.describe("P")  # units and meaning stored with the field

Also a command line: `pdread.py FILE` prints the file's summary (program, commit, times, fields).
"""
import sys

import h5py
import numpy as np

PHASE_PASTE, PHASE_AGGREGATE, PHASE_SHELL = 0, 1, 2
STEP_FIELDS = ("P", "S", "u", "damage", "theta")


def _text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


class Run:
    """One pdshrink output file (<prefix>.h5). Only complete steps are listed."""

    def __init__(self, path):
        self.path = path
        with h5py.File(path, "r") as f:
            self.attrs = {k: (_text(v) if isinstance(v, (bytes, str)) else np.asarray(v)) for k, v in f.attrs.items()}
            self.lattice = {k: f["lattice"][k][...] for k in f["lattice"]}
            steps = []
            for name in sorted(f["steps"]):
                g = f["steps"][name]
                # Files of older versions carry no "complete" flag: every listed step is taken.
                if "complete" in g.attrs or "program" not in f.attrs:
                    steps.append((float(g.attrs["time"]), name))
            self._steps = steps
            self.times = np.array([t for t, _ in steps])
            self.meso = {k: f["mesostructure"][k][...] for k in f["mesostructure"]} if "mesostructure" in f else {}
            self._info = {}
            for k in list(f["lattice"]) + (list(f["steps"][steps[0][1]]) if steps else []):
                obj = f["lattice"][k] if k in f["lattice"] else f["steps"][steps[0][1]][k]
                if isinstance(obj, h5py.Dataset):
                    self._info[k] = (_text(obj.attrs.get("units", "")), _text(obj.attrs.get("description", "")))
        self.n_points = len(self.lattice["phase"])

    @property
    def options(self):
        """The options attribute as a dict {"-name": "value"} (value "" for flags)."""
        return parse_options(self.attrs.get("options", ""))

    def units(self, name):
        return self._info.get(name, ("", ""))[0]

    def describe(self, name):
        return self._info.get(name, ("", ""))[1]

    def step_name(self, t):
        """Group name of the step at time t (nearest; error if none within 1e-9 relative)."""
        if not self._steps:
            raise KeyError(f"{self.path} holds no complete step")
        k = int(np.argmin(np.abs(self.times - t)))
        if abs(self.times[k] - t) > 1e-9 * max(abs(t), 1.0):
            raise KeyError(f"{self.path} has no step at t = {t:g} s (times: {', '.join(f'{x:g}' for x in self.times)})")
        return self._steps[k][1]

    def fields(self, t):
        """Point fields of the step at t: {name: array in natural order}."""
        with h5py.File(self.path, "r") as f:
            g = f["steps"][self.step_name(t)]
            return {k: g[k][...] for k in g if isinstance(g[k], h5py.Dataset) and k != "broken_pairs"}

    def grid(self, t=None):
        """Box fields of the step at t (static ones when t is None): {name: (nk, nj, ni[, 3])}."""
        with h5py.File(self.path, "r") as f:
            out = {k: f["grid"][k][...] for k in f["grid"]}
            if t is not None:
                g = f["steps"][self.step_name(t)]["grid"]
                out.update({k: g[k][...] for k in g})
            return out

    def grid_axes(self):
        """Coordinates [mm] of the box indices i, j, k: arrays x (ni), y (nj), z (nk)."""
        nk, nj, ni = (int(v) for v in self.attrs["grid_shape"])
        x0 = np.asarray(self.attrs["grid_origin"], dtype=float)
        dx = float(np.asarray(self.attrs["grid_spacing"]))
        return x0[0] + dx * np.arange(ni), x0[1] + dx * np.arange(nj), x0[2] + dx * np.arange(nk)

    def broken_pairs(self, t):
        with h5py.File(self.path, "r") as f:
            g = f["steps"][self.step_name(t)]
            return g["broken_pairs"][...] if "broken_pairs" in g else np.zeros((0, 2), dtype=np.int64)


def parse_options(text):
    """Options text "-a 1 -b -c x" as {"-name": "value"} (value "" for flags; later occurrences win,
    as in PETSc; negative numbers are values)."""
    out, tok = {}, text.split()
    for i, w in enumerate(tok):
        if w.startswith("-") and not _is_number(w):
            out[w] = tok[i + 1] if i + 1 < len(tok) and (not tok[i + 1].startswith("-") or _is_number(tok[i + 1])) else ""
    return out


def _is_number(w):
    try:
        float(w)
        return True
    except ValueError:
        return False


def main(argv):
    if len(argv) != 2 or argv[1] in ("-h", "--help"):
        print("usage: pdread.py FILE.h5   (summary of a pdshrink output file)", file=sys.stderr)
        return 2
    try:
        run = Run(argv[1])
    except (OSError, KeyError) as e:
        print(f"pdread: error: {argv[1]}: {e}", file=sys.stderr)
        return 1
    a = run.attrs
    print(f"{run.path}: {a.get('program', '?')} {a.get('version', '?')} commit {a.get('git_commit', '?')}")
    print(f"  {run.n_points} points ({int(np.count_nonzero(run.lattice['phase'] != PHASE_SHELL))} specimen), box {a.get('grid_shape')}")
    print(f"  times [s]: {', '.join(f'{t:g}' for t in run.times)}")
    for k, (u, d) in run._info.items():
        print(f"  {k:13s} [{u}] {d}")
    print(f"  options: {a.get('options', '')}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
