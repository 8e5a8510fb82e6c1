#!/usr/bin/python3
"""Fuzz pdshrink's options (not a test: minutes, machine-dependent timing).

Draws option sets on tiny scenes (a 3 mm cylinder or box at dx 0.3-0.5, outputs within 10 s):
each set changes 1-4 options to a value from its valid range or a hostile one (zero, negative,
NaN, inf, huge, a word, hexadecimal, an integer that does not fit 32 bits, no value at all), runs
pdshrink on 1 or 2 ranks under a time limit, and classifies the run:

  ran          exit 0, no NaN/inf in the crack lines
  clean error  exit != 0 with exactly one 'pdshrink: error:' line, no PETSc traceback, no
               HDF5-DIAG stack, no signal
  crash        anything else with exit != 0 (signal, traceback, several or no error lines)
  hang         killed at the time limit
  NaN          exit 0 but NaN or inf in the printed crack measures

  /usr/bin/python3 tools/fuzz_options.py [-n 300] [-seed 1] [-timeout 90] [-build build] [-log fuzz.log]

The counts go to stdout; every run that is not 'ran' or 'clean error' is written to the log with
its command line and the tail of its output.
"""
import argparse
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

HOSTILE = ["0", "-1", "nan", "inf", "-inf", "1e300", "-1e300", "abc", "0x10", "4294967297", "99999999999999999999", "1e-300", None]

# name: (kind, valid generator)
OPTIONS = {
    "-geom_dx": ("real", lambda r: r.choice(["0.3", "0.4", "0.5"])),
    "-geom_m": ("real", lambda r: r.choice(["2", "3.015", "4"])),
    "-geom_shell_layers": ("int", lambda r: str(r.randint(1, 4))),
    "-geom_volume": ("enum", lambda r: r.choice(["linear", "full", "linear_extended"])),
    "-geom_dry_faces": ("enum", lambda r: r.choice(["all", "top", "lateral", "bottom,top"])),
    "-geom_calibrate": ("bool", lambda r: r.choice(["0", "1"])),
    "-geom_surface_correction": ("bool", lambda r: r.choice(["0", "1"])),
    "-part_block": ("int", lambda r: str(r.randint(1, 4))),
    "-part_seed": ("int", lambda r: str(r.randint(0, 100))),
    "-part_ufactor": ("int", lambda r: str(r.randint(1, 100))),
    "-paste_E": ("real", lambda r: str(r.uniform(5e3, 3e4))),
    "-paste_nu": ("real", lambda r: str(r.uniform(0.1, 0.3))),
    "-paste_G0": ("real", lambda r: str(r.uniform(0.01, 0.1))),
    "-paste_porosity": ("real", lambda r: str(r.uniform(0.2, 0.5))),
    "-paste_biot": ("real", lambda r: str(r.uniform(0.6, 0.9))),
    "-paste_permeability": ("real", lambda r: r.choice(["1e-14", "1e-12", "1e-10"])),
    "-paste_gamma_factor": ("real", lambda r: r.choice(["1", "3", "5"])),
    "-paste_hygral_pressure": ("enum", lambda r: r.choice(["bishop", "coussy"])),
    "-agg_E": ("real", lambda r: str(r.uniform(3e4, 1e5))),
    "-itz_strength_factor": ("real", lambda r: str(r.uniform(0.3, 1))),
    "-meso_fraction": ("real", lambda r: str(r.uniform(0.05, 0.3))),
    "-meso_diameter": ("real", lambda r: r.choice(["0.8", "1", "1.2"])),
    "-meso_shape": ("enum", lambda r: r.choice(["sphere", "cube", "octahedron", "dodecahedron", "icosahedron"])),
    "-meso_seed": ("int", lambda r: str(r.randint(0, 1000))),
    "-meso_gap_particles": ("real", lambda r: r.choice(["0.05", "0.1", "0.2"])),
    "-flow_rh": ("real", lambda r: str(r.uniform(0.3, 0.9))),
    "-flow_temperature": ("real", lambda r: str(r.uniform(273, 320))),
    "-flow_scheme": ("enum", lambda r: r.choice(["implicit", "explicit"])),
    "-flow_nonlinear": ("enum", lambda r: r.choice(["newton", "picard"])),
    "-flow_dS_max": ("real", lambda r: str(r.uniform(0.02, 0.3))),
    "-flow_max_it": ("int", lambda r: str(r.randint(5, 50))),
    "-flow_kr_average": ("enum", lambda r: r.choice(["arithmetic", "harmonic", "upwind"])),
    "-flow_vg_n": ("real", lambda r: str(r.uniform(1.2, 3))),
    "-mech_rtol": ("real", lambda r: r.choice(["1e-4", "1e-6", "1e-8"])),
    "-mech_max_it": ("int", lambda r: str(r.randint(1000, 200000))),
    "-mech_sf": ("real", lambda r: str(r.uniform(1.05, 3))),
    "-mech_break_mode": ("enum", lambda r: r.choice(["passes", "during"])),
    "-mech_break_fraction": ("real", lambda r: str(r.uniform(0.1, 1))),
    "-mech_kernel": ("enum", lambda r: r.choice(["both_ends", "pair_once", "both_ends_portable"])),
    "-time_mech_dsp": ("real", lambda r: str(r.uniform(0.5, 8))),
    "-time_coupling": ("enum", lambda r: r.choice(["two_way", "one_way", "flow_only"])),
    "-time_interval_initial": ("real", lambda r: str(r.uniform(0.1, 2))),
    "-time_outputs": ("list", lambda r: r.choice(["5", "2,6", "3,6,9"])),
    "-time_fixed_stress_its": ("int", lambda r: r.choice(["0", "0", "5"])),
}

BASES = [
    ["-geom_diameter", "3", "-geom_height", "3", "-geom_dx", "0.4", "-meso_none"],
    ["-geom_diameter", "3", "-geom_height", "3", "-geom_dx", "0.3", "-meso_diameter", "1", "-meso_fraction", "0.2", "-meso_max_time", "10"],
    ["-geom_type", "box", "-geom_lx", "3", "-geom_ly", "3", "-geom_lz", "3", "-geom_dx", "0.4", "-meso_none"],
]


def draw(r):
    """Option list and the index where the drawn options start."""
    args = list(r.choice(BASES)) + ["-time_outputs", "5", "-time_progress_interval", "0", "-time_checkpoint_interval", "0"]
    start = len(args)
    hostile = r.random() < 0.6
    for name in r.sample(sorted(OPTIONS), r.randint(1, 4)):
        kind, valid = OPTIONS[name]
        if hostile and r.random() < 0.5:
            v = r.choice(HOSTILE)
            args += [name] if v is None else [name, v]
        else:
            args += [name, valid(r)]
    return args, start


def classify(rc, text, timed_out):
    if timed_out:
        return "hang"
    if rc == 0:
        crack = [l for l in text.splitlines() if l.startswith("Cracks at") or l.startswith("t ")]
        return "NaN" if any(re.search(r"\b(nan|inf)\b", l, re.I) for l in crack) else "ran"
    n = len(re.findall(r"pdshrink: error:", text))
    bad = "PETSC ERROR" in text or "HDF5-DIAG" in text or re.search(r"signal \d+|Segmentation|Aborted|core dumped", text)
    return "clean error" if n == 1 and not bad else "crash"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-n", type=int, default=300)
    ap.add_argument("-seed", type=int, default=1)
    ap.add_argument("-timeout", type=float, default=90)
    ap.add_argument("-build", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "build"))
    ap.add_argument("-log", default="fuzz_options.log")
    a = ap.parse_args()
    exe = os.path.join(a.build, "pdshrink")
    if not os.access(exe, os.X_OK):
        sys.exit(f"fuzz_options.py: error: {exe} not found (build pdshrink first)")
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_btl_vader_single_copy_mechanism="none")
    r = random.Random(a.seed)
    counts = {k: 0 for k in ("ran", "clean error", "crash", "hang", "NaN")}
    work = tempfile.mkdtemp(prefix="pdshrink_fuzz_")
    t0 = time.time()
    with open(a.log, "w") as log:
        for i in range(a.n):
            args, start = draw(r)
            np_ = 1 + i % 2
            cmd = ["mpirun", "-n", str(np_), exe] + args + ["-out_dir", os.path.join(work, str(i))]
            timed_out = False
            # Own process group: on time-out the whole run (mpirun and its ranks) is ended by its id.
            p = subprocess.Popen(["nice"] + cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=work, start_new_session=True)
            try:
                text, _ = p.communicate(timeout=a.timeout)
                rc = p.returncode
            except subprocess.TimeoutExpired:
                timed_out, rc = True, None
                for sig in (signal.SIGTERM, signal.SIGKILL):
                    try:
                        os.killpg(p.pid, sig)
                    except ProcessLookupError:
                        pass
                    time.sleep(2)
                text, _ = p.communicate()
            c = classify(rc, text, timed_out)
            counts[c] += 1
            if c not in ("ran", "clean error"):
                log.write(f"=== {c} (rc {rc}): {' '.join(cmd)}\n{text[-3000:]}\n")
                log.flush()
            shutil.rmtree(os.path.join(work, str(i)), ignore_errors=True)
            print(f"{i + 1:4d}/{a.n} {c:12s} np {np_} {' '.join(args[start:])[:150]}", flush=True)
    shutil.rmtree(work, ignore_errors=True)
    print(f"fuzz_options: {a.n} runs in {time.time() - t0:.0f} s: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    sys.exit(0 if counts["crash"] == counts["hang"] == counts["NaN"] == 0 else 1)


if __name__ == "__main__":
    main()
