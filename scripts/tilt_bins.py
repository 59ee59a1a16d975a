#!/usr/bin/env python3
"""Per true tilt eta of R21 (z-x-z middle angle, acos(R21[2][2]), from each pair's gt.json): the
median rotation error over all pairs (unresolved = infinite), the pairs under 5 deg and the median
normal-match precision, for one or more `bench match --solve` JSON files of the same pairs
(docs/matching.md, "Warped matching").

Usage: tilt_bins.py PAIRS_DIR RUN.json [RUN.json ...]
"""
import json
import math
import os
import statistics
import sys


def err(p):
    return p["rotation_error_deg"] if p.get("solved") else math.inf


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    pairs_dir, files = sys.argv[1], sys.argv[2:]
    runs = [{p["pair"]: p for p in json.load(open(f))["pairs"]} for f in files]
    keys = [k for k in runs[0] if all(k in r for r in runs)]
    eta = {}
    for k in keys:
        R = json.load(open(os.path.join(pairs_dir, k, "gt.json")))["R21"]
        eta[k] = math.degrees(math.acos(max(-1.0, min(1.0, R[2][2]))))
    print("| tilt eta (pairs) | " + " | ".join(os.path.basename(f) for f in files) + " |")
    print("|---" * (len(files) + 1) + "|")
    for lo, hi in [(0, 15), (15, 25), (25, 35), (35, 45), (45, 90)]:
        ks = [k for k in keys if lo <= eta[k] < hi]
        if not ks:
            continue
        cells = []
        for r in runs:
            e = [err(r[k]) for k in ks]
            cells.append("%.2f / %d / %.2f" % (statistics.median(e), sum(x < 5 for x in e),
                                               statistics.median([r[k]["precision"] for k in ks])))
        print("| %d-%d deg (%d) | %s |" % (lo, hi, len(ks), " | ".join(cells)))


if __name__ == "__main__":
    main()
