#!/usr/bin/python3
"""Where the rotation error of a `bench match --solve` run sits (docs/matching.md, "Scales, rolls and
resolution"): the median error (unsolved = 180 deg) and count under 5 deg per object shape (scene.json),
per true rotation angle, per true in-plane angle |phi - theta| and per step-1 inlier precision (the
share of step 1's inliers within 3 px of the truth); for the last also the median of
max(|d phi|, |d theta|) of step 1 (parsed from the match note) and the "eta true" error (the
answer's phi, theta with the true eta: what a perfect tilt would give). Needs numpy (/usr/bin/python3).

Usage: error_groups.py PAIRS_DIR RUN.json
"""
import json
import math
import os
import re
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from eta_share import rows_of  # noqa: E402
from silhouette_widths import euler as zxz  # noqa: E402


def wrap_deg(a):
    return abs((a + 180.0) % 360.0 - 180.0)


def table(title, groups):
    print(title)
    for name, v in groups:
        if v:
            v = np.array(v)
            print(f"  {name:<22} {len(v):3d} pairs  median {np.median(v):7.2f}  <5 {(v < 5).sum():3d}")


def main(argv):
    if len(argv) != 3:
        sys.exit(__doc__)
    pairs_dir, run = argv[1], argv[2]
    pairs = json.load(open(run))["pairs"]
    by_shape, rot, inplane = {}, [], []
    for p in pairs:
        d = os.path.join(pairs_dir, p["pair"])
        shape = json.load(open(os.path.join(d, "scene.json"))).get("shape", {})
        name = os.path.basename(str(shape.get("mesh") or shape.get("file") or shape.get("primitive", "?")))
        e = p["rotation_error_deg"] if p.get("solved") else 180.0
        by_shape.setdefault(name, []).append(e)
        G = np.array(json.load(open(os.path.join(d, "gt.json")))["R21"], float)
        rot.append((math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(G) - 1) / 2)))), e))
        ph, _, th = zxz(G)
        inplane.append((wrap_deg(math.degrees(ph - th)), e))
    table("by shape", sorted(by_shape.items()))
    table("by true rotation angle", [(f"{lo}-{hi} deg", [e for a, e in rot if lo <= a < hi]) for lo, hi in
                                     [(0, 25), (25, 40), (40, 50), (50, 180)]])
    table("by true |phi - theta|", [(f"{lo}-{hi} deg", [e for a, e in inplane if lo <= a < hi]) for lo, hi in
                                    [(0, 15), (15, 30), (30, 180)]])
    rows = {r["pair"]: r for r in rows_of(pairs_dir, run)[0]}
    print("by step-1 inlier precision (solved pairs): median error / step-1 max(|d phi|, |d theta|) / eta-true error")
    for lo, hi in [(0.0, 0.6), (0.6, 0.8), (0.8, 1.01)]:
        e, s1, et = [], [], []
        for p in pairs:
            if p["pair"] not in rows or p.get("step1_inliers", 0) <= 0:
                continue
            if not lo <= p["step1_inliers_correct"] / p["step1_inliers"] < hi:
                continue
            e.append(p["rotation_error_deg"])
            et.append(rows[p["pair"]]["eta_true_err"])
            m = re.search(r"\(phi, theta\) \(([-\d.]+), ([-\d.]+)\) ->", p.get("match_note", ""))
            if m:
                G = np.array(json.load(open(os.path.join(pairs_dir, p["pair"], "gt.json")))["R21"], float)
                ph, _, th = zxz(G)
                s1.append(max(wrap_deg(float(m.group(1)) - math.degrees(ph)), wrap_deg(float(m.group(2)) - math.degrees(th))))
        if e:
            print(f"  {lo:.1f}-{min(hi, 1.0):.1f}  {len(e):3d} pairs  {np.median(e):6.2f} / "
                  f"{np.median(s1) if s1 else float('nan'):6.2f} / {np.median(et):6.2f}")


if __name__ == "__main__":
    main(sys.argv)
