"""`pdshrink -help` documents every pdshrink option: each numeric option states a unit or [-] in
brackets, each enum lists its choices; -help exits 0 without running a scene and without creating
the output folder; it shows the flow solver's real defaults and the whole -time_outputs default."""
import os
import re
import subprocess
import sys
import tempfile

cwd = tempfile.mkdtemp()
out = subprocess.run([os.path.abspath(sys.argv[1]), "-help"], capture_output=True, text=True, timeout=60, cwd=cwd)
assert not os.listdir(cwd), f"-help created {os.listdir(cwd)}"
os.rmdir(cwd)
assert re.search(r"-flow_pc_type <now jacobi", out.stdout), "-help does not show the flow's Jacobi preconditioner"
assert re.search(r"-flow_ksp_rtol <1e-08", out.stdout), "-help does not show the flow's KSP rtol 1e-8"
assert re.search(r"-time_outputs .*\(default 60,300\)", out.stdout), "-help does not show the -time_outputs default list"
assert out.returncode == 0, out.stderr
n, bad = 0, []
for line in out.stdout.splitlines():
    m = re.match(r"^  -(geom|part|out|paste|agg|itz|meso|flow|mech|time|run)_[a-z_0-9A-Z]+ ", line)
    if not m or re.match(r"^  -(flow|mech_newton)_(ksp|pc|mg)_", line):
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
