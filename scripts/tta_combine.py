#!/usr/bin/env python3
"""Combines the answers of test-time variants of one `bench match --solve` run per pair.

Usage: scripts/tta_combine.py PAIRS_DIR BASE.json VARIANT.json [VARIANT.json ...] [--tau DEG]

BASE and every VARIANT are `bench match --solve` outputs on the same pairs and the same
distortion seed, e.g. the default run and runs with --swap-views, --mirror-views or both (their
"R21" is already mapped back to the pair's own frame). Per pair the answers are combined by
  - medoid: the answer with the smallest sum of geodesic distances to the others;
  - consensus: the chordal mean of the answers within TAU deg (default 10) of the medoid;
  - base-unless-outvoted: the chordal mean of the base answer and the others within TAU of it,
    unless at least two others agree with each other within TAU and not with it (then their
    chordal mean).
An unresolved answer is left out; a pair with no resolved answer stays unresolved. Prints the
median over all pairs (unresolved = infinite), the shares under 3 / 5 / 10 deg and the pairs
better / worse than the base by more than 0.5 deg. numpy only (/usr/bin/python3).
"""
import json
import math
import os
import sys

import numpy as np


def geodesic_deg(a, b):
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def chordal_mean(rs):
    u, _, vt = np.linalg.svd(sum(rs))
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def load(path):
    with open(path) as f:
        j = json.load(f)
    out = {}
    for p in j["pairs"]:
        out[p["pair"]] = np.array(p["R21"]) if p.get("solved") and "R21" in p else None
    return out


def truth(pairs_dir, name):
    with open(os.path.join(pairs_dir, name, "gt.json")) as f:
        return np.array(json.load(f)["R21"])


def summary(label, errs, base_errs):
    n = len(errs)
    e = sorted(errs)
    med = e[n // 2] if n % 2 else 0.5 * (e[n // 2 - 1] + e[n // 2])
    better = sum(1 for a, b in zip(errs, base_errs) if a < b - 0.5)
    worse = sum(1 for a, b in zip(errs, base_errs) if a > b + 0.5)
    under = [sum(1 for x in errs if x < t) for t in (3, 5, 10)]
    print(f"{label:24s} median {med:7.2f}  <3 {under[0]:3d}  <5 {under[1]:3d}  <10 {under[2]:3d}  "
          f"better/worse than base {better:3d} / {worse:3d}")


def main(argv):
    tau = 10.0
    if "--tau" in argv:
        k = argv.index("--tau")
        tau = float(argv[k + 1])
        del argv[k:k + 2]
    if len(argv) < 4:
        print(__doc__)
        return 2
    pairs_dir, files = argv[1], argv[2:]
    runs = [load(f) for f in files]
    names = sorted(runs[0])
    inf = float("inf")
    err = {k: [] for k in ["base"] + [f"variant {i}" for i in range(1, len(runs))] + ["medoid", "consensus", "base-unless-outvoted"]}
    for name in names:
        gt = truth(pairs_dir, name)
        ans = [r.get(name) for r in runs]
        e_of = lambda r: inf if r is None else geodesic_deg(r, gt)
        err["base"].append(e_of(ans[0]))
        for i in range(1, len(runs)):
            err[f"variant {i}"].append(e_of(ans[i]))
        ok = [r for r in ans if r is not None]
        if not ok:
            for k in ("medoid", "consensus", "base-unless-outvoted"):
                err[k].append(inf)
            continue
        costs = [sum(geodesic_deg(a, b) for b in ok) for a in ok]
        med = ok[int(np.argmin(costs))]
        err["medoid"].append(e_of(med))
        err["consensus"].append(e_of(chordal_mean([r for r in ok if geodesic_deg(r, med) <= tau])))
        base = ans[0]
        others = [r for r in ans[1:] if r is not None]
        pick = base
        if others:
            om = chordal_mean(others)
            agree = all(geodesic_deg(r, om) <= tau for r in others)
            if base is None or (agree and len(others) >= 2 and geodesic_deg(base, om) > tau):
                pick = om
            elif geodesic_deg(base, om) <= tau:
                pick = chordal_mean([base] + [r for r in others if geodesic_deg(r, base) <= tau])
        err["base-unless-outvoted"].append(e_of(pick))
    print(f"{len(names)} pairs, {len(runs) - 1} variant(s), tau {tau:g} deg")
    for k, v in err.items():
        summary(k, v, err["base"])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
