"""Replay of pdshrink's time-left estimate on existing logs (issue 18): from each log's progress
lines (t, force sweeps S, broken pairs, wall w, the printed estimate E), the estimate with the
cracking term of src/coupling.cpp, max(E, S ((t_end/t)^a - 1) w/S) once a bond is broken, for
several a, against the wall time actually left, at the last line at or before 10, 25 and 50 % of
the run's wall time. The logs were written before the term existed, so E is the former estimate.
Counts the ratios within a factor 1.5.

    /usr/bin/python3 results/time_left/replay.py LOG...
"""
import re
import sys

LINE = re.compile(r"^t\s+(\S+) s \(\s*\S+ %\).*force sweeps (\d+)\s+broken (\d+)\s+wall (\S+) s\s+left (\S+)")


def parse(path):
    text = open(path).read()
    rows = []
    for line in text.splitlines():
        m = LINE.match(line)
        if m:
            t, s, b, w, e = m.groups()
            rows.append((float(t), int(s), int(b), float(w), float(e[1:]) if e.startswith("~") else 0.0))
    run = re.findall(r"^Run: (\S+) s wall", text, re.M)
    return rows, float(run[-1]) if run else rows[-1][3]


def main():
    logs = sys.argv[1:]
    fracs = (0.1, 0.25, 0.5)
    for a in (0.0, 0.4, 0.45, 0.5):
        within = [0, 0, 0]
        lines = []
        for path in logs:
            rows, total = parse(path)
            t_end = rows[-1][0]
            cells = []
            for k, f in enumerate(fracs):
                t, s, b, w, e = [r for r in rows if r[3] <= f * total][-1]
                est = max(e, s * ((t_end / t) ** a - 1) * w / s) if (b > 0 and a > 0) else e
                q = est / (total - w)
                within[k] += 1 / 1.5 <= q <= 1.5
                cells.append("%.2f" % q)
            lines.append("| %s | %s |" % (path, " | ".join(cells)))
        print("a = %g%s: within a factor 1.5 at 10 / 25 / 50 %%: %d / %d / %d of %d" % (a, " (the former estimate)" if a == 0 else "", *within, len(logs)))
        if a == 0.45:
            print("\n| log | 10 % | 25 % | 50 % |\n|---|---|---|---|\n" + "\n".join(lines))


if __name__ == "__main__":
    main()
