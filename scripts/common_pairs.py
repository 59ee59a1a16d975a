#!/usr/bin/python3
"""`bench match --solve` runs against a base run on the pairs they share (for runs on a subset, e.g.
`--max-pairs 40`): median rotation error of both on those pairs (unsolved = 180 deg), counts under
5 and 10 deg, pairs better / worse by 0.5 deg, mean pixel precision and mean step-1 inlier precision
of both; for rolled-matching runs (tried_rolled_matching.patch) also how many pairs were rolled and kept.
Needs numpy (/usr/bin/python3).

Usage: common_pairs.py BASE.json RUN.json [RUN.json ...]
"""
import json
import sys

import numpy as np


def err(p):
    return p["rotation_error_deg"] if p.get("solved") else 180.0


def inlier_precision(p):
    return p.get("step1_inliers_correct", 0) / p["step1_inliers"]


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    base = {p["pair"]: p for p in json.load(open(argv[1]))["pairs"]}
    for f in argv[2:]:
        run = {p["pair"]: p for p in json.load(open(f))["pairs"]}
        keys = sorted(k for k in run if k in base)
        if not keys:
            sys.exit(f"{f}: no pair in common with {argv[1]}")
        eb = np.array([err(base[k]) for k in keys])
        er = np.array([err(run[k]) for k in keys])
        pb = np.mean([base[k]["precision"] for k in keys])
        pr = np.mean([run[k]["precision"] for k in keys])
        ib = np.mean([inlier_precision(base[k]) for k in keys if base[k].get("step1_inliers", 0) > 0])
        ir = np.mean([inlier_precision(run[k]) for k in keys if run[k].get("step1_inliers", 0) > 0])
        rolled = sum(1 for k in keys if run[k].get("roll_deg", 0) != 0)
        kept = sum(1 for k in keys if run[k].get("roll_kept"))
        print(f"{f.split('/')[-1]:<34} {len(keys)} pairs  median base {np.median(eb):.2f} run {np.median(er):.2f}  "
              f"<5 {(eb < 5).sum()}/{(er < 5).sum()}  <10 {(eb < 10).sum()}/{(er < 10).sum()}  "
              f"better {(er < eb - 0.5).sum()} worse {(er > eb + 0.5).sum()}  precision {pb:.3f}/{pr:.3f}  "
              f"step-1 inlier precision {ib:.3f}/{ir:.3f}" + (f"  rolled {rolled} kept {kept}" if rolled else ""))


if __name__ == "__main__":
    main(sys.argv)
