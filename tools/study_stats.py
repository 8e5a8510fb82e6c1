"""Statistics of a study CSV (tools/study_collect.py): for each measure and output time (and each
gamma factor, ITZ strength factor and dx of the study), the least-squares slope of the measure
against sphericity over all runs with its 95 % interval, the cube/sphere ratio of the means with
its 95 % interval, and whether the trend is resolved against the spread over seeds.

    /usr/bin/python3 tools/study_stats.py OUT/study_runs.csv [-o OUT/study_stats]

Writes PREFIX.csv (every measure) and PREFIX.md (the main measures; when the study has more than
one dx, gamma or ITZ factor, then a sensitivity table at the last output time: the cube/sphere
ratios of length and volume, and cube / sphere means of the length as area/dx and area/delta, the
volume, the broken pairs, their paste, ITZ and surface shares, and the points at D >= 0.3, 0.5).

- slope b of y = a + b psi, ordinary least squares over all runs (every seed its own point); its
  standard error sqrt(s^2 / Sxx) with s^2 = SSR / (n - 2); 95 % interval b +- t(0.975, n - 2) SE.
  slope_rel_pct = 100 b / mean(y): per cent of the mean per unit sphericity.
- resolved: "yes" when the slope's 95 % interval excludes 0. The seed spread is the pooled
  within-shape standard deviation s_w (ddof 1 per shape, df = sum (n_k - 1)); effect_over_spread =
  |b| (psi_max - psi_min) / s_w, the fitted change over the study's sphericity range in units of
  the seed scatter.
- cube/sphere ratio R = mean(cube) / mean(sphere) with Fieller's 95 % interval for the ratio of two
  independent means: the R with (m_c - R m_s)^2 <= t^2 (v_c + R^2 v_s), v = s^2 / n (ddof 1), t
  at 0.975 and the Welch-Satterthwaite degrees of freedom of m_c - R m_s at the estimate R. The
  interval is unbounded ("inf") when the sphere mean is not resolved from zero (m_s^2 <= t^2 v_s);
  needs two runs of each shape.
"""
import argparse
import csv
import math
import sys
from collections import defaultdict

import numpy as np
from scipy import stats as st

MEASURES = ["length_mm", "area_mm2", "volume_mm3", "width_um", "surface_length_mm", "near_aggregate_length_mm", "internal_length_mm",
            "surface_volume_mm3", "near_aggregate_volume_mm3", "internal_volume_mm3", "length_area_over_dx_mm", "length_area_over_delta_mm",
            "broken_bonds", "surface_bonds", "near_aggregate_bonds", "internal_bonds", "paste_bonds", "itz_bonds", "paste_share", "itz_share",
            "surface_share", "damaged_points_d03", "damaged_points_d05", "water_loss_mm3", "wall_s"]
MAIN = ["length_mm", "volume_mm3", "width_um", "surface_length_mm", "near_aggregate_length_mm", "internal_length_mm", "length_area_over_delta_mm",
        "broken_bonds", "itz_share", "damaged_points_d03", "damaged_points_d05", "water_loss_mm3"]
GROUP = ("dx_mm", "gamma_factor", "itz_strength_factor", "time_s")
OUT_COLUMNS = list(GROUP) + ["measure", "runs", "shapes", "mean", "slope", "slope_lo", "slope_hi", "slope_rel_pct", "seed_spread", "spread_df",
                             "effect_over_spread", "resolved", "cube_mean", "sphere_mean", "ratio", "ratio_lo", "ratio_hi", "ratio_df"]


def slope_ci(x, y, level=0.95):
    """(b, lo, hi): least-squares slope of y on x with its t interval (n - 2 df); NaN when n < 3."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(x)
    sxx = float(np.sum((x - x.mean()) ** 2))
    if n < 2 or sxx <= 0:
        return math.nan, math.nan, math.nan
    b = float(np.sum((x - x.mean()) * (y - y.mean())) / sxx)
    if n < 3:
        return b, math.nan, math.nan
    res = y - (y.mean() + b * (x - x.mean()))
    se = math.sqrt(float(np.sum(res ** 2)) / (n - 2) / sxx)
    h = st.t.ppf(0.5 + level / 2, n - 2) * se
    return b, b - h, b + h


def pooled_spread(groups):
    """(s_w, df): pooled within-group standard deviation over the groups with two values or more."""
    ss, df = 0.0, 0
    for v in groups:
        v = np.asarray(v, float)
        if len(v) > 1:
            ss += float(np.sum((v - v.mean()) ** 2))
            df += len(v) - 1
    return (math.sqrt(ss / df), df) if df else (math.nan, 0)


def fieller_ratio(a, b, level=0.95):
    """(R, lo, hi, df): ratio of the means of samples a and b with Fieller's interval (see module doc)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) == 0 or len(b) == 0 or b.mean() == 0:
        return math.nan, math.nan, math.nan, math.nan
    ma, mb = a.mean(), b.mean()
    r = ma / mb
    if len(a) < 2 or len(b) < 2:
        return r, math.nan, math.nan, math.nan
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    den = va ** 2 / (len(a) - 1) + r ** 4 * vb ** 2 / (len(b) - 1)
    if va + r * r * vb == 0:  # no scatter at all: the ratio is exact
        return r, r, r, math.inf
    df = (va + r * r * vb) ** 2 / den
    t2 = st.t.ppf(0.5 + level / 2, df) ** 2
    qa = mb * mb - t2 * vb  # (mb^2 - t^2 vb) R^2 - 2 ma mb R + (ma^2 - t^2 va) <= 0
    qb = ma * mb
    qc = ma * ma - t2 * va
    disc = qb * qb - qa * qc
    if qa <= 0 or disc < 0:
        return r, -math.inf, math.inf, df
    s = math.sqrt(disc)
    return r, (qb - s) / qa, (qb + s) / qa, df


def effect_over_spread(b, span, sw):
    if math.isnan(b) or math.isnan(sw):
        return math.nan
    if sw == 0:
        return math.inf if b else math.nan
    return abs(b) * span / sw


def analyse(rows):
    """Rows of the output table, one per group and measure."""
    groups = defaultdict(list)
    for r in rows:
        groups[tuple(float(r[k]) for k in GROUP)].append(r)
    out = []
    for key in sorted(groups):
        g = groups[key]
        for m in MEASURES:
            pts = [(float(r["sphericity"]), float(r[m]), r["shape"]) for r in g if r.get(m, "") not in ("", None) and not math.isnan(float(r[m]))]
            if not pts:
                continue
            x = [p[0] for p in pts]
            y = [p[1] for p in pts]
            by_shape = defaultdict(list)
            for p in pts:
                by_shape[p[2]].append(p[1])
            b, lo, hi = slope_ci(x, y)
            sw, sdf = pooled_spread(by_shape.values())
            ybar = float(np.mean(y))
            span = max(x) - min(x)
            ratio = fieller_ratio(by_shape.get("cube", []), by_shape.get("sphere", []))
            rec = dict(zip(GROUP, key))
            rec.update(measure=m, runs=len(pts), shapes=len(by_shape), mean=ybar, slope=b, slope_lo=lo, slope_hi=hi,
                       slope_rel_pct=100 * b / ybar if ybar else math.nan, seed_spread=sw, spread_df=sdf,
                       effect_over_spread=effect_over_spread(b, span, sw),
                       resolved=("n/a" if math.isnan(lo) else ("yes" if lo > 0 or hi < 0 else "no")),
                       cube_mean=float(np.mean(by_shape["cube"])) if "cube" in by_shape else math.nan,
                       sphere_mean=float(np.mean(by_shape["sphere"])) if "sphere" in by_shape else math.nan,
                       ratio=ratio[0], ratio_lo=ratio[1], ratio_hi=ratio[2], ratio_df=ratio[3])
            out.append(rec)
    return out


def fmt(v, digits=4):
    if isinstance(v, str):
        return v
    if isinstance(v, int):
        return str(v)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"


def markdown(table):
    lines = ["Slope against sphericity (least squares over all runs, 95 % t interval), cube/sphere ratio "
             "(Fieller 95 %), resolved = slope interval excludes 0; effect/spread = fitted change over "
             "the sphericity range / pooled seed standard deviation.", ""]
    keys = sorted({tuple(r[k] for k in GROUP[:3]) for r in table})
    for k in keys:
        lines.append(f"### dx {fmt(k[0])} mm, gamma factor {fmt(k[1])}, ITZ strength factor {fmt(k[2])}")
        lines.append("")
        lines.append("| t [s] | measure | runs | mean | slope [1/psi] (95 %) | slope [% of mean] | resolved | seed std | effect/spread | cube/sphere (95 %) |")
        lines.append("|---|---|---|---|---|---|---|---|---|---|")
        for r in table:
            if tuple(r[g] for g in GROUP[:3]) != k or r["measure"] not in MAIN:
                continue
            lines.append(f"| {fmt(r['time_s'])} | {r['measure']} | {r['runs']} | {fmt(r['mean'])} | {fmt(r['slope'])} [{fmt(r['slope_lo'])}, {fmt(r['slope_hi'])}] | "
                         f"{fmt(r['slope_rel_pct'], 3)} | {r['resolved']} | {fmt(r['seed_spread'])} | {fmt(r['effect_over_spread'], 3)} | "
                         f"{fmt(r['ratio'])} [{fmt(r['ratio_lo'])}, {fmt(r['ratio_hi'])}] |")
        lines.append("")
    if len(keys) > 1:
        last = max(r["time_s"] for r in table)
        lines.append(f"### Sensitivity at t = {fmt(last)} s: cube/sphere ratios (Fieller 95 %) and means of cube / sphere")
        lines.append("")
        lines.append("| dx [mm] | gamma factor | ITZ strength factor | length ratio | volume ratio | length (area/dx) [mm] | length (area/delta) [mm] | volume [mm^3] | "
                     "broken pairs | paste share | ITZ share | surface share | D >= 0.3 points | D >= 0.5 points |")
        lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        idx = {(tuple(r[g] for g in GROUP), r["measure"]): r for r in table}
        for k in keys:
            cells = []
            for m in ("length_mm", "volume_mm3"):
                r = idx.get((k + (last,), m))
                cells.append("-" if r is None else f"{fmt(r['ratio'], 3)} [{fmt(r['ratio_lo'], 3)}, {fmt(r['ratio_hi'], 3)}]")
            for m in ("length_area_over_dx_mm", "length_area_over_delta_mm", "volume_mm3", "broken_bonds", "paste_share", "itz_share", "surface_share",
                      "damaged_points_d03", "damaged_points_d05"):
                r = idx.get((k + (last,), m))
                cells.append("-" if r is None else f"{fmt(r['cube_mean'], 3)} / {fmt(r['sphere_mean'], 3)}")
            lines.append(f"| {fmt(k[0])} | {fmt(k[1])} | {fmt(k[2])} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 2)[2], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", help="study CSV (tools/study_collect.py)")
    ap.add_argument("-o", "--out", help="output prefix (default: the CSV's name without .csv, plus _stats)")
    a = ap.parse_args(argv)
    try:
        with open(a.csv) as fh:
            rows = list(csv.DictReader(fh))
    except OSError as e:
        print(f"study_stats: error: {e}", file=sys.stderr)
        return 1
    missing = [c for c in ("shape", "sphericity") + GROUP if not rows or c not in rows[0]]
    if missing:
        print(f"study_stats: error: {a.csv} has no rows or lacks the columns {', '.join(missing)}", file=sys.stderr)
        return 1
    table = analyse(rows)
    prefix = a.out or (a.csv[:-4] if a.csv.endswith(".csv") else a.csv) + "_stats"
    with open(prefix + ".csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=OUT_COLUMNS)
        w.writeheader()
        for r in table:
            w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})
    md = markdown(table)
    with open(prefix + ".md", "w") as fh:
        fh.write(md + "\n")
    print(md)
    print(f"study_stats: wrote {prefix}.csv, {prefix}.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
