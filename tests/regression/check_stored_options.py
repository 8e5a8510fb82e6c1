"""The output file stores every resolved option (group /options, one string attribute per option
name without the '-'), defaults included.

  check_stored_options.py HELP.txt DEFAULT.h5 GIVEN.h5

HELP.txt is `pdshrink -help`; DEFAULT.h5 a default-scene run given only -time_checkpoint_interval 0
and -out_dir; GIVEN.h5 a -run_mode lattice run given the options of GIVEN below. References, none
of them the registry's own output:
- the names: every pdshrink option -help documents (the families of check_help.py and -restart),
  and the flow KSP/PC settings pdshrink sets (type, pc_type, tolerances, max_it);
- the values: each scalar option's current value as -help prints it (PETSc's own formatting, %g:
  6 significant digits, hence the relative tolerance 1e-5), the spec's defaults
  (/work/shared/MODEL.md: RH 0.5, -mech_rtol 1e-6; the default scene: dx 0.3 mm, outputs 60 and
  300 s, whose list -help truncates to its first entry), and the values given on the command line.
"""
import re
import sys

import h5py

FAMILIES = r"(geom|part|out|paste|agg|itz|meso|flow|mech|time|run)_"
KSP = ["flow_ksp_type", "flow_pc_type", "flow_ksp_rtol", "flow_ksp_atol", "flow_ksp_divtol", "flow_ksp_max_it"]
# Given to the GIVEN run (lists in full, a number in another spelling, enum and string options).
GIVEN = {"flow_rh": "0.7", "mech_rtol": "1e-7", "time_outputs": "10,20.5,30", "geom_dry_faces": "bottom,top", "meso_shapes": "cube,sphere",
         "meso_shape_fractions": "0.25,0.75", "paste_hygral_pressure": "coussy", "part_seed": "11", "mech_monitor": "true", "out_prefix": "given", "run_mode": "lattice"}


def stored(path):
    with h5py.File(path, "r") as f:
        assert "options" in f, f"{path}: no /options group"
        return {k: (v.decode() if isinstance(v, bytes) else str(v)) for k, v in f["options"].attrs.items()}


def help_values(path):
    """name -> value shown by -help ('' for a list or a value -help does not show as current)."""
    out = {}
    for line in open(path):
        m = re.match(r"^  -([A-Za-z_0-9]+):? <(?:now )?([^:>]*?)(?: : (?:formerly )?[^>]*)?>", line)
        if not m:
            continue
        name = m.group(1)
        if not (re.match(FAMILIES, name) or name == "restart") or (re.match(r"flow_(ksp|pc|mg)_", name) and name not in KSP) or re.match(r"mech_newton_(ksp|pc|mg)_", name):
            continue
        is_list = " : " not in line.split(">")[0]  # arrays print <v1,v2,...> with no default part
        out[name] = None if is_list else m.group(2).strip()
    return out


def same(a, b):
    """Values equal: booleans and words exactly, numbers to -help's %g precision."""
    if a.upper() in ("TRUE", "FALSE"):
        return a.upper() == b.upper()
    try:
        x, y = float(a), float(b)
    except ValueError:
        return a == b
    return x == y or abs(x - y) <= 1e-5 * max(abs(x), abs(y))


def numbers(s):
    return [float(v) for v in s.split(",")] if s else []


def main():
    helpfile, default_h5, given_h5 = sys.argv[1:4]
    shown = help_values(helpfile)
    assert len(shown) >= 100, f"only {len(shown)} options parsed from -help"
    bad = []
    d = stored(default_h5)
    missing = sorted(set(shown) - set(d))
    bad += [f"default run: -{n} documented by -help but not stored" for n in missing]
    passed = {"time_checkpoint_interval": "0", "out_dir": None}  # given to the default run
    for n, v in shown.items():
        if v is None or n not in d or n in passed:
            continue
        if not same(v, d[n]):
            bad.append(f"default run: -{n} stored '{d[n]}', -help shows '{v}'")
    # The spec's defaults and the whole output list.
    expect = {"geom_dx": 0.3, "flow_rh": 0.5, "mech_rtol": 1e-6, "time_checkpoint_interval": 0.0}
    for n, x in expect.items():
        if n not in d or float(d[n]) != x:
            bad.append(f"default run: -{n} stored '{d.get(n)}', expected {x}")
    if d.get("time_outputs") != "60,300":
        bad.append(f"default run: -time_outputs stored '{d.get('time_outputs')}', expected '60,300'")
    if d.get("flow_ksp_type") != "gmres" or d.get("flow_pc_type") != "jacobi" or numbers(d.get("flow_ksp_rtol", "")) != [1e-8]:
        bad.append("default run: flow KSP stored " + str({k: d.get(k) for k in KSP}))
    if not d.get("out_dir", "").endswith("default"):
        bad.append(f"default run: -out_dir stored '{d.get('out_dir')}'")

    g = stored(given_h5)
    for n, v in GIVEN.items():
        got = g.get(n)
        ok = got is not None and (numbers(got) == numbers(v) if re.match(r"^[0-9.e,-]+$", v) else got == v)
        if not ok:
            bad.append(f"given run: -{n} {v} stored '{got}'")
    if g.get("geom_dx") != "0.3" or g.get("meso_seed") != "1":
        bad.append(f"given run: defaults not kept: geom_dx '{g.get('geom_dx')}', meso_seed '{g.get('meso_seed')}'")
    missing = sorted(n for n in set(shown) - set(g) if not n.startswith("flow_ksp_") and not n.startswith("flow_pc_"))  # lattice mode builds no flow KSP
    bad += [f"given run: -{n} documented by -help but not stored" for n in missing]

    print(f"{len(shown)} options documented by -help; {len(d)} stored by the default run, {len(g)} by the lattice run")
    for b in bad:
        print("FAIL:", b)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
