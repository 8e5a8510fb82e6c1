#!/usr/bin/env bash
# The study tools (tools/study.sh, study_collect.py, study_stats.py, plot_study.py) on a tiny
# study: cylinder 3 x 3 mm, dx 0.3, 20 % aggregates of 1 mm, gamma factor 3, outputs 60 and 300 s,
# cube and sphere x seeds 1 and 2, 1 rank (about 2 s a run). Checks
#  1. the CSV: its columns, one row per run and output time, the sphericity read from the files
#     against the closed forms (cube: inscribed-sphere volume / cube volume = pi/6; sphere 1), the
#     split of length and broken bonds over the regions adding up to the totals, the bond classes
#     (recomputed here from particle ids rather than phases) and the damaged-point count at
#     D >= 0.3 (from the damage field) against pdshrink's own count;
#  2. resumption: a second call skips every finished run and changes no file; a call with other
#     options is refused (and so is the same command after its options file's options changed, not
#     after a comment changed); a run cut short (it ran to 60 s only, with a checkpoint there) continues
#     from its checkpoint and ends with the uninterrupted run's crack table, digit for digit (the
#     restart is exact: regression.restart_append);
#  3. the statistics against hand computations on synthetic data (slope and t interval of points
#     off a line, an exact line, Fieller's ratio interval, the pooled seed spread);
#  4. the figures are written;
#  5. the records: with every pdshrink.h5 removed (a study folder as the repository keeps it, moved
#     to another place), a call skips the 4 runs, the study CSV comes out byte for byte the same as
#     from the output files, Figure 3 is drawn from the kept sections, and study_command names the
#     base file by its path from the repository's top.
#   study_tools.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
export PDSHRINK_PYTHON=$PYTHON
STUDY=(bash "$SRC/tools/study.sh" -o "$WORK/st" -base "$SRC/inputs/default.opts" -shapes cube,sphere -seeds 1,2 -np 1 -bin "$PDSHRINK" -mpiexec "$MPIEXEC")
SCENE=(-geom_diameter 3 -geom_height 3 -geom_dx 0.3 -meso_diameter 1 -meso_fraction 0.2 -meso_max_time 10 -time_outputs 60,300
       -time_progress_interval 0 -time_checkpoint_interval 0)
fail() { echo "study_tools: FAIL: $*"; exit 1; }

"${STUDY[@]}" -runs-only -- "${SCENE[@]}" > "$WORK/first.out" 2>&1 || { cat "$WORK/first.out"; fail "first study call"; }
[[ $(grep -c '^study: ' "$WORK/first.out") == 4 ]] || { cat "$WORK/first.out"; fail "the first call did not run 4 runs"; }
cp "$WORK/st/cube_s2/pdshrink_cracks.csv" "$WORK/cube_s2_full.csv"
(cd "$WORK/st" && md5sum */pdshrink.h5 */pdshrink_cracks.csv */study_command > "$WORK/md5")

# 2a. the same call again: every run skipped, nothing changed; then the report
"${STUDY[@]}" -- "${SCENE[@]}" > "$WORK/again.out" 2>&1 || { cat "$WORK/again.out"; fail "second study call"; }
[[ $(grep -c 'finished already, skipped' "$WORK/again.out") == 4 ]] || { cat "$WORK/again.out"; fail "the second call did not skip the 4 finished runs"; }
(cd "$WORK/st" && md5sum -c --quiet "$WORK/md5") || fail "the second call changed a file of a finished run"
# 2b. other options in the same folder: refused, nothing changed
if "${STUDY[@]}" -runs-only -- "${SCENE[@]}" -paste_gamma_factor 2 > "$WORK/other.out" 2>&1; then fail "a call with other options was not refused"; fi
grep -q "was run with other options" "$WORK/other.out" || { cat "$WORK/other.out"; fail "no 'was run with other options' message"; }
(cd "$WORK/st" && md5sum -c --quiet "$WORK/md5") || fail "the refused call changed a file"
# 2c. a run cut short at 60 s (same options, but only the first output time): continued from its checkpoint
cmd=$(cat "$WORK/st/cube_s2/study_command")
rm -rf "$WORK/st/cube_s2" && mkdir -p "$WORK/st/cube_s2"
printf '%s\n' "$cmd" > "$WORK/st/cube_s2/study_command"
mapfile -t OPTS < "$WORK/st/cube_s2/study_command"
# shellcheck disable=SC2086
(cd "$SRC" && $MPIEXEC -n 1 "$PDSHRINK" "${OPTS[@]}" -time_outputs 60 -out_dir "$WORK/st/cube_s2") > "$WORK/st/cube_s2/study.log" 2>&1
echo 1.5 > "$WORK/st/cube_s2/study_wall_s"
if "$PYTHON" "$SRC/tools/study_collect.py" --finished "$WORK/st/cube_s2"; then fail "a run that reached 60 of 300 s counts as finished"; fi
"${STUDY[@]}" -- "${SCENE[@]}" > "$WORK/resume.out" 2>&1 || { cat "$WORK/resume.out"; fail "the resuming call"; }
grep -q "cube_s2 continues from its checkpoint" "$WORK/resume.out" || { cat "$WORK/resume.out"; fail "cube_s2 did not continue from its checkpoint"; }
[[ $(grep -c 'finished already, skipped' "$WORK/resume.out") == 3 ]] || { cat "$WORK/resume.out"; fail "the resuming call did not skip the 3 finished runs"; }
diff "$WORK/cube_s2_full.csv" "$WORK/st/cube_s2/pdshrink_cracks.csv" || fail "the continued run's crack table differs from the uninterrupted run's"
for f in study_runs.csv study_stats.csv study_stats.md study_fig4.png study_fig3.png; do
  [[ -s "$WORK/st/$f" ]] || { cat "$WORK/resume.out"; fail "$f not written"; }
done
# 2d. the same command, but the base options file changed since: a comment edited is the same scene
# (the run is skipped); an option changed is another scene (refused, nothing changed)
cp "$SRC/inputs/default.opts" "$WORK/base.opts"
STUDY2=(bash "$SRC/tools/study.sh" -o "$WORK/st2" -base "$WORK/base.opts" -shapes sphere -seeds 1 -np 1 -bin "$PDSHRINK" -mpiexec "$MPIEXEC" -runs-only)
"${STUDY2[@]}" -- "${SCENE[@]}" > "$WORK/st2.out" 2>&1 || { cat "$WORK/st2.out"; fail "the study on a copied base file"; }
[[ -s "$WORK/st2/sphere_s1/study_options_files" ]] || fail "no study_options_files"
md5=$(md5sum "$WORK/st2/sphere_s1/pdshrink_cracks.csv")
echo "# a comment, edited" >> "$WORK/base.opts"
"${STUDY2[@]}" -- "${SCENE[@]}" > "$WORK/st2b.out" 2>&1 || { cat "$WORK/st2b.out"; fail "a comment added to the base file was taken for another scene"; }
grep -q "finished already, skipped" "$WORK/st2b.out" || { cat "$WORK/st2b.out"; fail "the run was not skipped after a comment edit"; }
echo "-paste_E 15001" >> "$WORK/base.opts"
if "${STUDY2[@]}" -- "${SCENE[@]}" > "$WORK/st2c.out" 2>&1; then cat "$WORK/st2c.out"; fail "a changed base file was not refused"; fi
grep -q "options have changed since" "$WORK/st2c.out" || { cat "$WORK/st2c.out"; fail "no 'options have changed since' message"; }
[[ "$(md5sum "$WORK/st2/sphere_s1/pdshrink_cracks.csv")" == "$md5" ]] || fail "the refused call changed the crack CSV"

# 1. the CSV
"$PYTHON" - "$WORK/st" <<'PY'
import csv, math, os, sys
import h5py, numpy as np
st = sys.argv[1]
rows = list(csv.DictReader(open(os.path.join(st, "study_runs.csv"))))
want = ("run shape sphericity particles seed dx_mm delta_mm gamma_factor itz_strength_factor time_s length_mm area_mm2 volume_mm3 width_mm "
        "width_um L_times_w_mm2 surface_length_mm surface_volume_mm3 surface_width_mm near_aggregate_length_mm near_aggregate_volume_mm3 "
        "near_aggregate_width_mm internal_length_mm internal_volume_mm3 internal_width_mm length_area_over_dx_mm length_area_over_delta_mm "
        "broken_bonds surface_bonds near_aggregate_bonds internal_bonds paste_bonds itz_bonds aggregate_bonds paste_share itz_share "
        "aggregate_share surface_share damaged_points_d03 damaged_points_d05 specimen_points water_loss_mm3 wall_s ranks force_sweep commit h5").split()
bad = []
def check(ok, what):
    if not ok:
        bad.append(what)
check(list(rows[0].keys()) == want, f"columns {list(rows[0].keys())}")
check(sorted((r["run"], float(r["time_s"])) for r in rows) == sorted((f"{s}_s{k}", t) for s in ("cube", "sphere") for k in (1, 2) for t in (60.0, 300.0)),
      "one row per run and output time")
rel = lambda a, b, tol: abs(float(a) - float(b)) <= tol * max(abs(float(a)), abs(float(b)), 1e-300)  # noqa: E731
for r in rows:
    name = f"{r['run']} t={r['time_s']}"
    psi = math.pi / 6 if r["shape"] == "cube" else 1.0
    check(rel(r["sphericity"], psi, 1e-9), f"{name}: sphericity {r['sphericity']} against {psi}")  # exact shapes, 10 digits in the CSV
    check(r["seed"] == r["run"].split("_s")[1], f"{name}: seed")
    check(rel(r["dx_mm"], 0.3, 1e-12) and rel(r["delta_mm"], 3.015 * 0.3, 1e-9), f"{name}: dx {r['dx_mm']}, delta {r['delta_mm']}")
    check(float(r["gamma_factor"]) == 3 and float(r["itz_strength_factor"]) == 0.5, f"{name}: factors")
    # 8 significant digits in pdshrink's CSV: sums and the area/dx agree to 1e-7 of the total
    L = float(r["length_mm"])
    check(abs(sum(float(r[f"{g}_length_mm"]) for g in ("surface", "near_aggregate", "internal")) - L) <= 1e-7 * max(L, 1e-12), f"{name}: region lengths")
    check(abs(float(r["length_area_over_dx_mm"]) - L) <= 1e-7 * max(L, 1e-12), f"{name}: area/dx against length")
    check(rel(float(r["length_area_over_delta_mm"]) * 3.015, float(r["length_area_over_dx_mm"]), 1e-8) or L == 0, f"{name}: area/delta")
    nb = int(r["broken_bonds"])
    check(sum(int(r[f"{g}_bonds"]) for g in ("surface", "near_aggregate", "internal")) == nb, f"{name}: region bonds")
    check(int(r["paste_bonds"]) + int(r["itz_bonds"]) + int(r["aggregate_bonds"]) == nb, f"{name}: bond classes")
    check(rel(r["width_um"], 1e3 * float(r["width_mm"]), 1e-9) or float(r["width_mm"]) == 0, f"{name}: width in um")
    check(float(r["wall_s"]) > 0 and r["commit"] not in ("", "unknown") and r["ranks"] == "1", f"{name}: wall time, commit, ranks")
    check(r["force_sweep"] in ("AVX-512 point groups", "AVX-512 rows", "AVX2 point groups", "portable"), f"{name}: force sweep '{r['force_sweep']}'")
    with h5py.File(os.path.join(st, r["h5"]), "r") as f:
        pid = f["lattice/particle_id"][...]
        step = next(g for g in f["steps"].values() if abs(g.attrs["time"] - float(r["time_s"])) < 1e-9)
        bp = step["broken_pairs"][...]
        a, b = pid[bp[:, 0]], pid[bp[:, 1]]
        # particle ids only: paste (and shell) points carry -1; the shell has no mechanical bonds
        n_paste = int(np.sum((a < 0) & (b < 0))); n_agg = int(np.sum((a >= 0) & (a == b)))
        check((n_paste, nb - n_paste - n_agg, n_agg) == (int(r["paste_bonds"]), int(r["itz_bonds"]), int(r["aggregate_bonds"])), f"{name}: bond classes from particle ids")
        check(len(bp) == nb, f"{name}: broken pairs in the file")
    own = {float(c["time_s"]): c for c in csv.DictReader(open(os.path.join(st, r["run"], "pdshrink_cracks.csv")))}[float(r["time_s"])]
    check(int(r["damaged_points_d03"]) == int(own["damaged_points"]), f"{name}: D >= 0.3 count {r['damaged_points_d03']} against pdshrink's {own['damaged_points']}")
    check(0 <= int(r["damaged_points_d05"]) <= int(r["damaged_points_d03"]), f"{name}: D >= 0.5 count")
check(any(int(r["broken_bonds"]) > 0 for r in rows), "no broken bonds at all: the scene does not exercise the crack columns")
w = {r["run"]: float(r["wall_s"]) for r in rows}
check(w["cube_s2"] > 1.5, "the wall time of the continued run includes its first attempt")
if bad:
    print("study_tools: FAIL (CSV):\n  " + "\n  ".join(bad)); sys.exit(1)
print(f"study_tools: CSV of {len(rows)} rows checked")
PY

# 3. the statistics on synthetic data, against hand computations
"$PYTHON" - "$SRC" "$WORK" <<'PY'
import csv, math, os, sys
src, work = sys.argv[1], sys.argv[2]
head = ["shape", "sphericity", "seed", "dx_mm", "gamma_factor", "itz_strength_factor", "time_s", "length_mm", "volume_mm3"]
rows = []
# t = 1: one run per shape at psi 0.5, 0.6, 0.7, 0.8; length 0, 1, 1, 3 (off a line); volume 100 - 50 psi (on it)
for s, x, y in (("cube", 0.5, 0), ("octahedron", 0.6, 1), ("dodecahedron", 0.7, 1), ("sphere", 0.8, 3)):
    rows.append([s, x, 1, 0.3, 3, 0.5, 1, y, 100 - 50 * x])
# t = 2: cube (psi 0.5236) length 4, 5, 6, volume 4, 6; sphere (psi 1) length 2, 2, 2, volume 1.9, 2.1
for k, (yl, yv) in enumerate(((4, 4), (5, 6), (6, ""))):
    rows.append(["cube", 0.5236, k + 1, 0.3, 3, 0.5, 2, yl, yv])
for k, (yl, yv) in enumerate(((2, 1.9), (2, 2.1), (2, ""))):
    rows.append(["sphere", 1.0, k + 1, 0.3, 3, 0.5, 2, yl, yv])
with open(os.path.join(work, "synthetic.csv"), "w", newline="") as f:
    w = csv.writer(f); w.writerow(head); w.writerows(rows)
import subprocess
subprocess.run([sys.executable, os.path.join(src, "tools", "study_stats.py"), os.path.join(work, "synthetic.csv"), "-o", os.path.join(work, "synthetic_stats")],
               check=True, stdout=subprocess.DEVNULL)
out = {(float(r["time_s"]), r["measure"]): r for r in csv.DictReader(open(os.path.join(work, "synthetic_stats.csv")))}
bad = []
def close(key, col, ref, tol=1e-8):  # the tool writes 10 significant digits
    v = float(out[key][col])
    if not (abs(v - ref) <= tol * max(abs(ref), 1e-12) or (math.isinf(ref) and v == ref)):
        bad.append(f"{key} {col}: {v} against {ref}")
T2 = 4.302652729911275  # t(0.975, 2 df), from tables
# t = 1, length: xbar 0.65, Sxx 0.05, Sxy 0.45 -> b 9; residuals 0.1, 0.2, -0.7, 0.4 -> SSR 0.7; SE sqrt(0.7 / 2 / 0.05) = sqrt(7)
close((1, "length_mm"), "slope", 9.0)
close((1, "length_mm"), "slope_lo", 9.0 - T2 * math.sqrt(7))
close((1, "length_mm"), "slope_hi", 9.0 + T2 * math.sqrt(7))
close((1, "length_mm"), "slope_rel_pct", 100 * 9.0 / 1.25)
if out[(1, "length_mm")]["resolved"] != "no": bad.append("t=1 length: the interval contains 0, not resolved")
close((1, "volume_mm3"), "slope", -50.0)
for c in ("slope_lo", "slope_hi"):
    v = float(out[(1, "volume_mm3")][c])
    if abs(v + 50) > 1e-9: bad.append(f"exact line: {c} {v} against -50")  # SSR is round-off only
if out[(1, "volume_mm3")]["resolved"] != "yes": bad.append("exact line not resolved")
close((1, "volume_mm3"), "ratio", 75.0 / 60.0)
# t = 2, length: two groups, so b = (mean sphere - mean cube) / (1 - 0.5236) = -3 / 0.4764
close((2, "length_mm"), "slope", -3 / 0.4764)
close((2, "length_mm"), "seed_spread", math.sqrt((2 + 0) / (2 + 2)))  # pooled: SS 2 (cube) + 0 (sphere), df 2 + 2
close((2, "length_mm"), "effect_over_spread", 3 / math.sqrt(0.5))
# Fieller, sphere without scatter: R 5/2, v_c 1/3, df 2 (Welch with v_s = 0): R +- t sqrt(v_c) / m_s
close((2, "length_mm"), "ratio", 2.5)
close((2, "length_mm"), "ratio_lo", 2.5 - T2 * math.sqrt(1 / 3) / 2)
close((2, "length_mm"), "ratio_hi", 2.5 + T2 * math.sqrt(1 / 3) / 2)
close((2, "length_mm"), "ratio_df", 2.0)
# Fieller with both scattered (volume): m_c 5, v_c 1, m_s 2, v_s 0.01, R 2.5; Welch df (1 + 6.25e-2)^2 / (1 + 39.0625e-4)
df = (1 + 6.25 * 0.01) ** 2 / (1 + 2.5 ** 4 * 0.01 ** 2)
from scipy.stats import t as tdist
t2 = tdist.ppf(0.975, df) ** 2
qa, qb, qc = 4 - t2 * 0.01, 10.0, 25 - t2 * 1.0
close((2, "volume_mm3"), "ratio_df", df)
close((2, "volume_mm3"), "ratio_lo", (qb - math.sqrt(qb * qb - qa * qc)) / qa)
close((2, "volume_mm3"), "ratio_hi", (qb + math.sqrt(qb * qb - qa * qc)) / qa)
if bad:
    print("study_tools: FAIL (statistics):\n  " + "\n  ".join(bad)); sys.exit(1)
print("study_tools: statistics match the hand computations")
PY
# 5. the records, without the output files, in another folder
[[ "$(sed -n 2p "$WORK/st/cube_s1/study_command")" == inputs/default.opts ]] || fail "study_command does not name the base file as inputs/default.opts: $(sed -n 2p "$WORK/st/cube_s1/study_command")"
rm -rf "$WORK/kept" && cp -r "$WORK/st" "$WORK/kept" && rm -f "$WORK"/kept/*/pdshrink.h5 "$WORK"/kept/study_*
for r in cube_s1 cube_s2 sphere_s1 sphere_s2; do
  [[ -s "$WORK/kept/$r/study_rows.csv" && -s "$WORK/kept/$r/study_sections.npz" ]] || fail "$r has no record"
done
KEPT=("${STUDY[@]}")
KEPT[3]="$WORK/kept"
"${KEPT[@]}" -- "${SCENE[@]}" > "$WORK/kept.out" 2>&1 || { cat "$WORK/kept.out"; fail "the call on the kept folder"; }
[[ $(grep -c 'finished already, skipped' "$WORK/kept.out") == 4 ]] || { cat "$WORK/kept.out"; fail "the kept runs were not skipped"; }
# the h5 column still names the (removed) output file; everything else from the records
cmp "$WORK/st/study_runs.csv" "$WORK/kept/study_runs.csv" || fail "the study CSV from the records differs from the one from the output files"
[[ -s "$WORK/kept/study_fig3.png" ]] || fail "no Figure 3 from the records"
if "$PYTHON" "$SRC/tools/study_collect.py" --record "$WORK/kept/cube_s1" 2> "$WORK/rec.err"; then fail "--record without an output file was not refused"; fi
grep -q "not a finished run with its output file" "$WORK/rec.err" || fail "--record without an output file: $(cat "$WORK/rec.err")"
echo "study_tools: OK"
