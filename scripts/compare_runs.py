#!/usr/bin/env python3
"""Compare `bench match --solve` runs pair by pair against a base run.

Usage: compare_runs.py BASE.json RUN.json [RUN.json ...]
For the base and each run, over the pairs both hold (unresolved pairs count as infinite error):
the median rotation error, the pairs under 3 / 5 / 10 deg, the mean of min(error, 30 deg), the
geometric mean of the error clipped to [0.1, 90] deg, and the pairs better / worse than the base by
more than 0.5 deg (docs/matching.md).
"""
import json
import math
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from where_errors import err  # the rotation error, unresolved = infinite


def load(path):
    try:
        pairs = json.load(open(path))["pairs"]
    except (OSError, ValueError, KeyError) as e:
        raise SystemExit(f"compare_runs: {path}: {e}")
    return {p["pair"]: err(p) for p in pairs}


def main():
    if len(sys.argv) < 3:
        raise SystemExit(__doc__.strip())
    base = load(sys.argv[1])
    for path in sys.argv[1:]:
        run = load(path)
        keys = sorted(set(base) & set(run))
        if not keys:
            raise SystemExit(f"compare_runs: {path} has no pair in common with {sys.argv[1]}")
        v = [run[k] for k in keys]
        geo = math.exp(statistics.mean(math.log(min(max(x, 0.1), 90.0)) for x in v))
        print(f"{path.split('/')[-1]:<34} {len(keys):3d} pairs  median {statistics.median(v):6.2f}  "
              f"<3 {sum(x < 3 for x in v):3d}  <5 {sum(x < 5 for x in v):3d}  <10 {sum(x < 10 for x in v):3d}  "
              f"mean(min(e,30)) {statistics.mean(min(x, 30.0) for x in v):6.2f}  geo {geo:6.2f}  "
              f"better {sum(run[k] < base[k] - 0.5 for k in keys):3d}  worse {sum(run[k] > base[k] + 0.5 for k in keys):3d}")


if __name__ == "__main__":
    main()
