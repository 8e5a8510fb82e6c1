"""`pdshrink -help` documents every pdshrink option: each numeric option states a unit or [-] in
brackets, each enum lists its choices; -help exits 0 without running a scene."""
import re
import subprocess
import sys

out = subprocess.run([sys.argv[1], "-help"], capture_output=True, text=True, timeout=60)
assert out.returncode == 0, out.stderr
n, bad = 0, []
for line in out.stdout.splitlines():
    m = re.match(r"^  -(geom|part|out|paste|agg|itz|meso|flow|mech|time|run)_[a-z_0-9A-Z]+ ", line)
    if not m or re.match(r"^  -flow_(ksp|pc|mg)_", line):
        continue
    n += 1
    if "choose" in line or re.search(r"<(TRUE|FALSE)", line) or re.search(r"-out_(dir|prefix)|_file |_restart |_sizes|_fractions|_outputs|_shapes ", line):
        continue
    if not re.search(r"\[[^\]]*\]", line):
        bad.append(line)
print(f"{n} pdshrink options in -help")
for b in bad:
    print("no unit:", b)
assert "Lattice: dx" not in out.stdout, "-help ran a scene"
sys.exit(1 if bad or n < 60 else 0)
