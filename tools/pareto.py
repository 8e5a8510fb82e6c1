"""The Pareto front of (cost, error) points, shared by tools/speed_error.py and
tools/speed_error_verify.py: a point is on the front when no other point has at most its cost and at
most its error, one of them smaller (ties on both keep both)."""


def on_front(points, others=()):
    """One bool per (cost, error) of points; others (e.g. a reference at error 0) also dominate."""
    cand = list(points) + list(others)
    return [not any(q[0] <= c and q[1] <= e and (q[0] < c or q[1] < e) for q in cand) for c, e in points]
