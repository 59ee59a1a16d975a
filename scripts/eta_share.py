#!/usr/bin/python3
"""How much of each pair's rotation error is the tilt eta, for `bench match --solve` JSON files
(docs/matching.md, "Where the rotation error is: the tilt").

Each estimated and true R21 is split as Rz(phi) Rx(eta) Rz(-theta) (docs/CONVENTIONS.md; the branch
with eta in [0, 180]). Per file: the median rotation error over the solved pairs, the median
|eta_est - eta_true| and |phi|, |theta| errors, and the median error of two hybrids:
  "eta true":   the estimate's (phi, theta) with the true eta;
  "angles true": the true (phi, theta) with the estimate's eta.
The pairs whose eta is short (eta_est < eta_true - 5 deg) while phi and theta are within 5 deg are
counted. Needs numpy (/usr/bin/python3).

Usage: eta_share.py PAIRS_DIR RUN.json [RUN.json ...]  [--rows]   (--rows: one line per pair)
"""
import json
import math
import os
import statistics
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from silhouette_widths import euler as zxz  # (phi, eta, theta) with eta in [0, 180]


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], float)


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)


def wrap_deg(a):
    return abs(math.degrees((a + math.pi) % (2 * math.pi) - math.pi))


def geodesic_deg(A, B):
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(A.T @ B) - 1) / 2))))


def rows_of(pairs_dir, run):
    """The solved pairs' rows, and the number of pairs in the run."""
    out = []
    pairs = json.load(open(run))["pairs"]
    for p in pairs:
        if not p.get("solved"):
            continue
        R = np.array(p["R21"], float)
        G = np.array(json.load(open(os.path.join(pairs_dir, p["pair"], "gt.json")))["R21"], float)
        pe, ee, te = zxz(R)
        pg, eg, tg = zxz(G)
        out.append(dict(pair=p["pair"], err=p["rotation_error_deg"], eta_true=math.degrees(eg),
                        deta=math.degrees(ee - eg), dphi=wrap_deg(pe - pg), dtheta=wrap_deg(te - tg),
                        eta_true_err=geodesic_deg(rz(pe) @ rx(eg) @ rz(-te), G),
                        angles_true_err=geodesic_deg(rz(pg) @ rx(ee) @ rz(-tg), G)))
    return out, len(pairs)


def median_all(values, total):
    """Median over all pairs, the unsolved ones counted as infinite."""
    return statistics.median(sorted(values) + [math.inf] * (total - len(values)))


def main():
    args = [a for a in sys.argv[1:] if a != "--rows"]
    if len(args) < 2:
        sys.exit(__doc__)
    pairs_dir = args[0]
    for run in args[1:]:
        r, total = rows_of(pairs_dir, run)
        if not r:
            print("%s: no solved pair" % run)
            continue
        med = lambda k: statistics.median(abs(x[k]) for x in r)
        short = sum(1 for x in r if x["deta"] < -5 and x["dphi"] < 5 and x["dtheta"] < 5)
        longer = sum(1 for x in r if x["deta"] > 1)
        shorter = sum(1 for x in r if x["deta"] < -1)
        print("%s: %d of %d solved; median error %.2f deg (all pairs %.2f); |d eta| %.2f, |d phi| %.2f, "
              "|d theta| %.2f; eta true %.2f (all pairs %.2f), angles true %.2f; eta short / long by > 1 deg: "
              "%d / %d; short by > 5 deg with phi, theta within 5 deg: %d"
              % (run, len(r), total, med("err"), median_all([x["err"] for x in r], total), med("deta"), med("dphi"),
                 med("dtheta"), med("eta_true_err"), median_all([x["eta_true_err"] for x in r], total),
                 med("angles_true_err"), shorter, longer, short))
        if "--rows" in sys.argv:
            for x in sorted(r, key=lambda x: x["err"]):
                print("  %s err %6.2f  eta %5.1f  d eta %+6.2f  d phi %6.2f  d theta %6.2f  eta true %6.2f"
                      % (x["pair"], x["err"], x["eta_true"], x["deta"], x["dphi"], x["dtheta"], x["eta_true_err"]))


if __name__ == "__main__":
    main()
