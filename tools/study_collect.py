"""Collect a study folder (tools/study.sh) into one CSV: one row per run and output time.

    /usr/bin/python3 tools/study_collect.py OUT [-o OUT/study_runs.csv]
    /usr/bin/python3 tools/study_collect.py --finished RUN_DIR    # exit 0 when the run is finished
    /usr/bin/python3 tools/study_collect.py --record RUN_DIR      # keep a finished run without its .h5

Each run folder holds pdshrink.h5, pdshrink_cracks.csv and study.log (pdshrink's console output),
study_wall_s. Taken from the output file (not from folder names or tables): the shape, seed, gamma
and ITZ strength factors and horizon factor (its options attribute; an option absent from it had
pdshrink's default: -paste_gamma_factor 3, -itz_strength_factor 0.5, -geom_m 3.015), the lattice
spacing (grid_spacing attribute, else the spacing of the coordinates), the sphericity (mean of
/mesostructure/sphericity over the particles), the commit and the rank count (/lattice/owner_rank;
a warning when the runs differ in either); per output time the damaged points at
D >= 0.3 and D >= 0.5 (the damage field on the specimen points, shell excluded) and the broken
pairs by bond class (broken_pairs with /lattice/phase and /lattice/particle_id: paste-paste,
ITZ = paste-aggregate or two different particles, aggregate = inside one particle). From the crack
CSV: every crack measure with its surface / near-aggregate / internal split and the water loss;
from the log: the broken bonds of each region (pdshrink prints them, its CSV does not) and the
force sweep the run used (a warning when the runs differ in it). A run is
finished when its file holds the last output time asked for (the -time_outputs of its study_command,
else of the file) as a complete step and the CSV has that row; unfinished runs are left out with a note.

A run's record (--record) is what the study needs of it once its output file is gone (the .h5 of
a paper run is about 150 MB, too big to keep in the repository): RUN_DIR/study_rows.csv, its rows
of the study CSV, and RUN_DIR/study_sections.npz, its Figure 3 sections (tools/render_damage.py).
A run folder with a record and no output file counts as finished when the record holds the last
output time its study_command asks for, and the study CSV takes its rows from the record.
"""
import argparse
import csv
import glob
import os
import re
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pdread  # noqa: E402
import render_damage  # noqa: E402
from pdread import parse_options  # noqa: E402  (the project's one reader of the options text)

RECORD_ROWS, RECORD_SECTIONS = "study_rows.csv", render_damage.SECTIONS_FILE

PHASE_PASTE, PHASE_AGGREGATE, PHASE_SHELL = 0, 1, 2
DEFAULTS = {"-paste_gamma_factor": 3.0, "-itz_strength_factor": 0.5, "-geom_m": 3.015}
REGIONS = ("surface", "near_aggregate", "internal")
COLUMNS = (["run", "shape", "sphericity", "particles", "seed", "dx_mm", "delta_mm", "gamma_factor", "itz_strength_factor", "time_s",
            "length_mm", "area_mm2", "volume_mm3", "width_mm", "width_um", "L_times_w_mm2"]
           + [f"{r}_{q}" for r in REGIONS for q in ("length_mm", "volume_mm3", "width_mm")]
           + ["length_area_over_dx_mm", "length_area_over_delta_mm", "broken_bonds"]
           + [f"{r}_bonds" for r in REGIONS]
           + ["paste_bonds", "itz_bonds", "aggregate_bonds", "paste_share", "itz_share", "aggregate_share", "surface_share",
              "damaged_points_d03", "damaged_points_d05", "specimen_points", "water_loss_mm3", "wall_s", "ranks", "force_sweep", "commit", "h5"])


def _text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def options_of(f):
    """The options attribute as {"-name": "value"} (later occurrences win, as in PETSc)."""
    return parse_options(_text(f.attrs.get("options", "")))


def complete_steps(f):
    """[(time, group name)] of the complete steps (files without the flag: every step)."""
    out = []
    for name in sorted(f["steps"]) if "steps" in f else []:
        g = f["steps"][name]
        if "complete" in g.attrs or "program" not in f.attrs:
            out.append((float(g.attrs["time"]), name))
    return out


def read_crack_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def requested_outputs(run_dir):
    """-time_outputs asked for by the run's study_command (its options files read, later options
    winning as in PETSc), or None when it has no study_command or none of them sets it."""
    path = os.path.join(run_dir, "study_command")
    if not os.path.isfile(path):
        return None
    value = None

    def scan(tokens, depth):
        nonlocal value
        for i, w in enumerate(tokens):
            if i + 1 >= len(tokens):
                break
            if w == "-time_outputs":
                value = tokens[i + 1]
            elif w == "-options_file" and depth < 10 and os.path.isfile(tokens[i + 1]):
                with open(tokens[i + 1]) as fh:
                    scan(" ".join(line.split("#", 1)[0] for line in fh).split(), depth + 1)

    with open(path) as fh:
        scan(fh.read().split("\n"), 0)
    return value


def _is_time(t, last):
    return abs(t - last) <= 1e-9 * max(1.0, abs(last))


def finished(run_dir):
    """True when the run's output file holds the last output time asked for (study_command, else
    the file's own -time_outputs) as a complete step and its crack CSV has that row; without the
    output file, when the run's record holds the last time its study_command asks for."""
    h5, cc = os.path.join(run_dir, "pdshrink.h5"), os.path.join(run_dir, "pdshrink_cracks.csv")
    rec = os.path.join(run_dir, RECORD_ROWS)
    if not os.path.isfile(h5) and os.path.isfile(rec):
        want = requested_outputs(run_dir)
        try:
            times = [float(r["time_s"]) for r in read_crack_csv(rec)]
        except (OSError, KeyError, ValueError):
            return False
        if not want:
            return False
        last = max(float(w) for w in want.split(","))
        return any(_is_time(t, last) for t in times)
    if not (os.path.isfile(h5) and os.path.isfile(cc)):
        return False
    try:
        with h5py.File(h5, "r") as f:
            opts = options_of(f)
            steps = complete_steps(f)
        rows = read_crack_csv(cc)
    except (OSError, KeyError, ValueError):
        return False
    want = requested_outputs(run_dir) or opts.get("-time_outputs")
    if not steps or not rows or not want:
        return False
    last = max(float(t) for t in want.split(","))
    return any(_is_time(t, last) for t, _ in steps) and any(_is_time(float(r["time_s"]), last) for r in rows)


def log_region_bonds(path):
    """{time: {region: broken bonds}} from pdshrink's crack reports (the last report of each time)."""
    out, t = {}, None
    if not os.path.isfile(path):
        return out
    head = re.compile(r"^Cracks at t = (\S+) s:")
    line_re = re.compile(r"^\s+(surface|near_aggregate|internal)\s+length .*, (\d+) bonds\s*$")
    with open(path, errors="replace") as fh:
        for line in fh:
            m = head.match(line)
            if m:
                t = float(m.group(1))
                out[t] = {}
                continue
            m = line_re.match(line)
            if m and t is not None:
                out[t][m.group(1)] = int(m.group(2))
    return out


def log_force_sweep(path):
    """The force sweep the run used ("AVX2 point groups", "portable", ...: pdshrink's "Force sweep:"
    line; "" for a log without it). The sweeps differ by about 1e-13, which the breaking can grow
    into crack measures about 1-2 % apart (README), so a study should not mix them."""
    if os.path.isfile(path):
        with open(path, errors="replace") as fh:
            for line in fh:
                if line.startswith("Force sweep: "):
                    return line[len("Force sweep: "):].split(" (")[0].strip()
    return ""


def lookup(d, t):
    for k, v in d.items():
        if abs(k - t) <= 1e-6 * max(1.0, abs(t)):  # the log prints %g: 6 digits
            return v
    return {}


def collect_run(run_dir, root):
    h5 = os.path.join(run_dir, "pdshrink.h5")
    rows_csv = read_crack_csv(os.path.join(run_dir, "pdshrink_cracks.csv"))
    region_bonds = log_region_bonds(os.path.join(run_dir, "study.log"))
    sweep = log_force_sweep(os.path.join(run_dir, "study.log"))
    wall = float(open(os.path.join(run_dir, "study_wall_s")).read()) if os.path.isfile(os.path.join(run_dir, "study_wall_s")) else float("nan")
    out = []
    with h5py.File(h5, "r") as f:
        opts = options_of(f)
        if "mesostructure" not in f or len(f["mesostructure"]["sphericity"]) == 0:
            raise KeyError("no /mesostructure/sphericity (a run without aggregates)")
        sph = f["mesostructure"]["sphericity"][...]
        phase = f["lattice"]["phase"][...]
        pid = f["lattice"]["particle_id"][...]
        if "grid_spacing" in f.attrs:
            dx = float(np.asarray(f.attrs["grid_spacing"]))
        else:
            xs = np.unique(np.round(f["lattice"]["coordinates"][:, 0], 9))
            dx = float(np.min(np.diff(xs)))
        m = float(opts.get("-geom_m", DEFAULTS["-geom_m"]))
        spec = phase != PHASE_SHELL
        commit = _text(f.attrs.get("git_commit", "unknown"))
        ranks = int(f["lattice"]["owner_rank"][...].max()) + 1 if "owner_rank" in f["lattice"] else ""
        steps = complete_steps(f)
        for r in rows_csv:
            t = float(r["time_s"])
            name = next((n for ts, n in steps if abs(ts - t) <= 1e-9 * max(1.0, abs(t))), None)
            if name is None:
                continue
            g = f["steps"][name]
            dmg = g["damage"][...]
            bp = g["broken_pairs"][...] if "broken_pairs" in g else np.zeros((0, 2), dtype=np.int64)
            pa, pb = phase[bp[:, 0]], phase[bp[:, 1]]
            same = (pa == PHASE_AGGREGATE) & (pb == PHASE_AGGREGATE) & (pid[bp[:, 0]] == pid[bp[:, 1]])
            paste = (pa == PHASE_PASTE) & (pb == PHASE_PASTE)
            nb = len(bp)
            n_paste, n_agg = int(paste.sum()), int(same.sum())
            rb = lookup(region_bonds, t)
            share = lambda n: n / nb if nb else 0.0  # noqa: E731
            area = float(r["area_mm2"])
            row = {"run": os.path.relpath(run_dir, root), "shape": opts.get("-meso_shape", "sphere"), "sphericity": float(np.mean(sph)), "particles": len(sph),
                   "seed": int(opts.get("-meso_seed", 1)), "dx_mm": dx, "delta_mm": m * dx,
                   "gamma_factor": float(opts.get("-paste_gamma_factor", DEFAULTS["-paste_gamma_factor"])),
                   "itz_strength_factor": float(opts.get("-itz_strength_factor", DEFAULTS["-itz_strength_factor"])), "time_s": t,
                   "width_um": 1e3 * float(r["width_mm"]), "length_area_over_dx_mm": area / dx, "length_area_over_delta_mm": area / (m * dx),
                   "paste_bonds": n_paste, "itz_bonds": nb - n_paste - n_agg, "aggregate_bonds": n_agg, "paste_share": share(n_paste),
                   "itz_share": share(nb - n_paste - n_agg), "aggregate_share": share(n_agg),
                   "surface_share": share(rb["surface"]) if "surface" in rb else float("nan"),
                   "damaged_points_d03": int(np.count_nonzero(spec & (dmg >= 0.3))), "damaged_points_d05": int(np.count_nonzero(spec & (dmg >= 0.5))),
                   "specimen_points": int(np.count_nonzero(spec)), "wall_s": wall, "ranks": ranks, "force_sweep": sweep, "commit": commit, "h5": os.path.relpath(h5, root)}
            for k in ("length_mm", "area_mm2", "volume_mm3", "width_mm", "L_times_w_mm2", "broken_bonds", "water_loss_mm3") + tuple(
                    f"{reg}_{q}" for reg in REGIONS for q in ("length_mm", "volume_mm3", "width_mm")):
                row[k] = r[k]
            for reg in REGIONS:
                row[f"{reg}_bonds"] = rb.get(reg, "")
            if int(r["broken_bonds"]) != nb:
                print(f"study_collect: warning: {run_dir} t = {t:g} s: {nb} broken pairs in the file, {r['broken_bonds']} in the CSV", file=sys.stderr)
            out.append(row)
    return out


def write_rows(path, rows):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})


def record(run_dir):
    """Write the run's record (RECORD_ROWS, RECORD_SECTIONS) from its output file."""
    run_dir = os.path.abspath(run_dir).rstrip("/")
    rows = collect_run(run_dir, os.path.dirname(run_dir))
    if not rows:
        raise KeyError("no output time in both the output file and the crack CSV")
    write_rows(os.path.join(run_dir, RECORD_ROWS), rows)
    times = [float(r["time_s"]) for r in rows]
    secs, lo, hi = render_damage.specimen_sections(pdread.Run(os.path.join(run_dir, "pdshrink.h5")), times)
    render_damage.save_sections(os.path.join(run_dir, RECORD_SECTIONS), times, secs, lo, hi)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 2)[2], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", help="study folder (run folders inside) or, with --finished, one run folder")
    ap.add_argument("-o", "--out", help="CSV to write (default FOLDER/study_runs.csv)")
    ap.add_argument("--finished", action="store_true", help="only test whether FOLDER is a finished run (exit 0) or not (exit 1)")
    ap.add_argument("--record", action="store_true", help="write the record of the finished run FOLDER (its rows and Figure 3 sections)")
    a = ap.parse_args(argv)
    if a.finished:
        return 0 if finished(a.folder) else 1
    if a.record:
        if not finished(a.folder) or not os.path.isfile(os.path.join(a.folder, "pdshrink.h5")):
            print(f"study_collect: error: '{a.folder}' is not a finished run with its output file", file=sys.stderr)
            return 1
        try:
            rows = record(a.folder)
        except (OSError, KeyError, ValueError) as e:
            print(f"study_collect: error: {a.folder}: {e}", file=sys.stderr)
            return 1
        print(f"study_collect: recorded {a.folder} ({len(rows)} rows)")
        return 0
    if not os.path.isdir(a.folder):
        print(f"study_collect: error: '{a.folder}' is not a folder", file=sys.stderr)
        return 1
    rows, left = [], []
    for d in sorted(glob.glob(os.path.join(a.folder, "*", ""))):
        d = d.rstrip("/")
        has_h5 = os.path.isfile(os.path.join(d, "pdshrink.h5"))
        if not has_h5 and not os.path.isfile(os.path.join(d, RECORD_ROWS)):
            continue
        if not finished(d):
            left.append(os.path.basename(d))
            continue
        try:
            rows += collect_run(d, a.folder) if has_h5 else read_crack_csv(os.path.join(d, RECORD_ROWS))
        except (OSError, KeyError, ValueError) as e:
            print(f"study_collect: {d} left out: {e}", file=sys.stderr)
    for col, what, why in (("commit", "commits", ""), ("ranks", "rank counts", ": crack measures move by about 1 % between rank counts (README)"),
                           ("force_sweep", "force sweeps", ": crack measures move by about 1-2 % between them (README)")):
        vals = sorted({str(r[col]) for r in rows})
        if len(vals) > 1:
            print(f"study_collect: warning: the runs were made with {len(vals)} {what} ({', '.join(vals)}){why}", file=sys.stderr)
    if left:
        print(f"study_collect: {len(left)} unfinished run(s) left out: {', '.join(left)}", file=sys.stderr)
    if not rows:
        print(f"study_collect: error: no finished run in {a.folder}", file=sys.stderr)
        return 1
    out = a.out or os.path.join(a.folder, "study_runs.csv")
    write_rows(out, rows)
    print(f"study_collect: wrote {out} ({len(rows)} rows, {len({r['run'] for r in rows})} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
