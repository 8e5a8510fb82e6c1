"""Shared by tools/speed_error.py and tools/speed_error_verify.py: the Pareto front of (cost, error)
points, and matplotlib's pyplot for the plots (None, with a message, where matplotlib is missing)."""
import sys


def on_front(points, others=()):
    """One bool per (cost, error) of points: on the front when no other point (others too, e.g. a
    reference at error 0) has at most its cost and at most its error, one of them smaller (ties on
    both keep both)."""
    cand = list(points) + list(others)
    return [not any(q[0] <= c and q[1] <= e and (q[0] < c or q[1] < e) for q in cand) for c, e in points]


def pyplot_or_none(tool):
    """matplotlib.pyplot on the Agg backend, or None after a one-line note on stderr."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.stderr.write("%s: matplotlib missing: no plot\n" % tool)
        return None
    return plt
