#!/usr/bin/env python3
"""Consensus over `bench match --solve` runs that differ only in the RANSAC seed.

Usage: /usr/bin/python3 scripts/seed_consensus.py RUN0.json RUN1.json ... (same pairs, each run's
per-pair "R21", written by `bench match --solve` for solved pairs).

For K = 1 .. number of runs, per pair, over the first K runs' solved answers:
- medoid: the answer with the smallest sum of geodesic distances to the others (each capped at
  30 deg);
- cluster: the answer with the most others within 5 deg, ties broken by the refinement objective
  (align_objective).
Prints the median rotation error over all pairs (unsolved = infinite) and the counts under 5 and
10 deg, beside the first run alone (docs/matching.md, "Tried this revision").
"""
import json
import math
import statistics
import sys

import numpy as np


def geodesic_deg(a, b):
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def error(p):
    e = p.get("rotation_error_deg")
    return e if p.get("solved") and e is not None else float("inf")


def summary(errs):
    return "%.2f (< 5: %d, < 10: %d)" % (statistics.median(errs), sum(x < 5 for x in errs), sum(x < 10 for x in errs))


def main(files):
    if len(files) < 2:
        sys.exit("usage: seed_consensus.py RUN0.json RUN1.json [...]")
    runs = [{p["pair"]: p for p in json.load(open(f))["pairs"]} for f in files]
    pairs = sorted(runs[0])
    for r, f in zip(runs, files):
        if sorted(r) != pairs:
            sys.exit(f + ": not the same pairs as " + files[0])
    for k in range(1, len(runs) + 1):
        medoid, cluster = [], []
        for name in pairs:
            sol = [r[name] for r in runs[:k] if r[name].get("solved") and "R21" in r[name]]
            if not sol:
                medoid.append(float("inf"))
                cluster.append(float("inf"))
                continue
            rs = [np.array(p["R21"]) for p in sol]
            dist = [[geodesic_deg(a, b) for b in rs] for a in rs]
            i = min(range(len(sol)), key=lambda i: sum(min(x, 30.0) for x in dist[i]))
            medoid.append(error(sol[i]))
            count = [sum(1 for x in dist[i] if x < 5.0) for i in range(len(sol))]
            best = max(count)
            j = max((i for i in range(len(sol)) if count[i] == best), key=lambda i: sol[i].get("align_objective", -1.0))
            cluster.append(error(sol[j]))
        first = [error(runs[0][n]) for n in pairs]
        print("K=%d  medoid %s  cluster %s  first run %s" % (k, summary(medoid), summary(cluster), summary(first)))


if __name__ == "__main__":
    main(sys.argv[1:])
