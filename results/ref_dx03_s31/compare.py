import csv, sys, os, re
R = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
def rows(d):
    return {round(float(r["time_s"])): r for r in csv.DictReader(open(os.path.join(d, "pdshrink_cracks.csv")))}
def sweeps(d):
    s = re.findall(r"force sweeps (\d+)", open(os.path.join(d, "pdshrink.log")).read())
    return int(s[-1]) if s else None
M = (("length_mm", "L"), ("volume_mm3", "V"), ("width_mm", "w"))
shapes = sys.argv[1:] or ["sphere", "icosahedron", "dodecahedron", "octahedron", "cube"]
print("| shape | reference's sweeps | run | sweeps | / reference | length / volume / width at 1800 s | at 3600 s | at 18,000 s | largest |")
print("|---|---:|---|---:|---:|---|---|---|---:|")
for s in shapes:
    ref = f"{R}/speed_error_dx03/reference" if s == "sphere" else f"{R}/ref_dx03_s31/ref_{s}"
    refl = ref + ".log" if s == "sphere" else ref + "/pdshrink.log"
    rs = int(re.findall(r"force sweeps (\d+)", open(refl).read())[-1])
    rr = rows(ref)
    for lab, d in (("dsp 4, 1e-6 (before)", f"{R}/dsp3_rtol5_dx03_s30/base_{s}"), ("dsp 3, 1e-5 (now)", f"{R}/dsp3_rtol5_dx03_s30/dsp3r5_{s}")):
        r = rows(d); n = sweeps(d); cells = []; big = 0
        for t in (1800, 3600, 18000):
            dv = [100 * (float(r[t][k]) / float(rr[t][k]) - 1) for k, _ in M]
            big = max(big, max(abs(x) for x in dv))
            cells.append(" / ".join(f"{x:+.1f}" for x in dv) + " %")
        print(f"| {s} | {rs:,} | {lab} | {n:,} | {n/rs:.3f} | " + " | ".join(cells) + f" | {big:.1f} % |")
