#!/usr/bin/python3
"""`bench pairs` runs pair by pair against a base run (docs/estimate.md): per method, the pairs whose
rotation error got better / worse by more than 0.5 deg (pairs answered by both runs).

Usage: pairs_change.py BASE/pairs.json RUN/pairs.json
"""
import json
import sys


def load(path):
    return {(r["pair"], r["method"]): r for r in json.load(open(path))["rows"]}


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__.strip().splitlines()[-1])
    base, run = load(sys.argv[1]), load(sys.argv[2])
    for method in sorted({k[1] for k in base}):
        better = worse = 0
        for key, a in base.items():
            b = run.get(key)
            if key[1] != method or b is None or not a["ok"] or not b["ok"]:
                continue
            if b["error_deg"] < a["error_deg"] - 0.5:
                better += 1
            elif b["error_deg"] > a["error_deg"] + 0.5:
                worse += 1
        print(f"{method}: better {better}, worse {worse} (by > 0.5 deg)")


if __name__ == "__main__":
    main()
