"""Rows of a run's crack CSV (<work>/<dir>/pdshrink_cracks.csv) as dicts: shared by the regression scripts."""
import csv


def rows(work, d):
    with open(f"{work}/{d}/pdshrink_cracks.csv") as f:
        return list(csv.DictReader(f))
