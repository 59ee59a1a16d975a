#!/usr/bin/env python3
"""Summarise scripts/where_errors.sh's runs (docs/matching.md, "Where the errors are").

Usage: where_errors.py DIR   (DIR holds base.json and the other configurations' bench match JSON)
Per configuration: the median rotation error over all pairs (unresolved = infinite), pairs under 5 /
10 deg, pairs better / worse than base by more than 0.5 deg, and the median error of the eta sweep
on the true G21 (--diagnose), over all pairs and per material (scene.json's type, as bench match
writes it); the signed bias of that sweep's eta per material (base); then, over the RANSAC-seed runs
(base, seed*), the per-pair minimum / median / maximum.
"""
import glob
import json
import math
import os
import sys


def load(path):
    return {p["pair"]: p for p in json.load(open(path))["pairs"]}


def err(p):
    return p["rotation_error_deg"] if p.get("solved") else math.inf


def sweep(p):
    v = p.get("diagnostics", {}).get("true_g21_sweep_rotation_error_deg", -1)
    return math.inf if v is None or v < 0 else v


def med(x):
    x = sorted(x)
    n = len(x)
    return (x[(n - 1) // 2] + x[n // 2]) / 2 if n else float("nan")


def fmt(v):
    return "unres." if math.isinf(v) else "%.2f" % v


def main():
    d = sys.argv[1]
    base = load(os.path.join(d, "base.json"))
    names = ["base"] + sorted(os.path.basename(f)[:-5] for f in glob.glob(os.path.join(d, "*.json")) if not f.endswith("/base.json"))
    mats = sorted({p.get("material", "") for p in base.values()})
    print("| run | median all | < 5 | < 10 | better / worse than base | true-G21 sweep, all | " + " | ".join(mats) + " |")
    print("|---" * (6 + len(mats)) + "|")
    runs = {}
    for n in names:
        r = load(os.path.join(d, n + ".json"))
        runs[n] = r
        ks = [k for k in base if k in r]
        e = [err(r[k]) for k in ks]
        b = sum(err(r[k]) < err(base[k]) - 0.5 for k in ks)
        w = sum(err(r[k]) > err(base[k]) + 0.5 for k in ks)
        per = [fmt(med([sweep(r[k]) for k in ks if r[k].get("material", "") == m])) for m in mats]
        print("| %s | %s | %d | %d | %d / %d | %s | %s |" % (n, fmt(med(e)), sum(x < 5 for x in e), sum(x < 10 for x in e), b, w,
                                                          fmt(med([sweep(r[k]) for k in ks])), " | ".join(per)))
    print()
    print("End to end per material (base): " + "; ".join(
        "%s %d pairs, median %s, %d under 5" % (m, sum(1 for p in base.values() if p.get("material", "") == m),
                                                fmt(med([err(p) for p in base.values() if p.get("material", "") == m])),
                                                sum(err(p) < 5 for p in base.values() if p.get("material", "") == m)) for m in mats))
    # Signed bias of the true-G21 sweep's eta (|eta| - |true eta|, both wrapped to (-180, 180]).
    def wrap(a):
        return (a + 180.0) % 360.0 - 180.0
    bias = {}
    for p in base.values():
        dg = p.get("diagnostics", {})
        e, g = dg.get("true_g21_sweep_eta_deg", -1), dg.get("gt_eta_deg")
        if e is None or e < 0 or g is None:
            continue
        bias.setdefault(p.get("material", ""), []).append(abs(wrap(e)) - abs(wrap(g)))
    print("True-G21 sweep, median of |eta| - |true eta| (base): " + "; ".join(
        "%s %+.2f deg (%d pairs, range %+.1f to %+.1f)" % (m, med(v), len(v), min(v), max(v)) for m, v in sorted(bias.items())))
    seeds = [n for n in names if n == "base" or n.startswith("seed")]
    if len(seeds) > 1:
        rows = [sorted(err(runs[n][k]) for n in seeds) for k in base if all(k in runs[n] for n in seeds)]
        for lab, f in (("minimum", lambda r: r[0]), ("median", lambda r: r[len(r) // 2]), ("maximum", lambda r: r[-1])):
            v = [f(r) for r in rows]
            print("Over the RANSAC seeds %s, per-pair %s: median %s, %d under 5, %d under 10" % (", ".join(seeds), lab, fmt(med(v)), sum(x < 5 for x in v), sum(x < 10 for x in v)))
        print("Pairs whose error spans more than 5 deg over the seeds: %d of %d" % (sum(r[-1] - r[0] > 5 for r in rows), len(rows)))


if __name__ == "__main__":
    main()
