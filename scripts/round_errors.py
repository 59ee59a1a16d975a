#!/usr/bin/python3
"""The error after every joint-refinement round of a `bench pairs` run (docs/estimate.md), per
method: median over all pairs (a failed round or pair counts as infinite), pairs under 3 / 5 /
10 deg, and the pairs better / worse than round 0 by more than 0.5 deg; then the answer each rule
for the kept round would give: the last round that solved (`--keep-round last`), the round with the
largest score on round 0's RMs (`best-rm`; runs that wrote round0_rm_scores), and the oracle (the
round with the smallest error: the bound of any rule). "final" is the run's own answer.

Usage: round_errors.py RUN/pairs.json
"""
import json
import math
import sys


def median(v):
    v = sorted(v)
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip().splitlines()[-1])
    rows = json.load(open(sys.argv[1]))["rows"]
    for method in sorted({r["method"] for r in rows}):
        rs = [r for r in rows if r["method"] == method]
        rounds = max((len(r["round_errors_deg"]) for r in rs), default=0)
        per_round = []
        for k in range(rounds):
            errs = []
            for r in rs:
                e = r["round_errors_deg"]
                # A failed round keeps the previous pose; a pair with no pose at all is infinite.
                kept = [x for x in e[:k + 1] if x >= 0]
                errs.append(kept[-1] if kept else math.inf)
            per_round.append(errs)
        final = [r["error_deg"] if r["ok"] else math.inf for r in rs]
        # The answers of the rules for the kept round, from the per-round errors and scores:
        # "last" (the last round that solved), "best-rm" (the largest round0_rm_score), and the
        # oracle (the smallest error; not a rule, the bound of any choice among the rounds).
        def chosen(rule):
            out = []
            for r in rs:
                e = r["round_errors_deg"]
                ok = [k for k, x in enumerate(e) if x >= 0]
                if not ok:
                    out.append(math.inf)
                    continue
                if rule == "last":
                    k = max(ok)
                elif rule == "oracle":
                    k = min(ok, key=lambda i: e[i])
                else:
                    sc = r.get("round0_rm_scores") or []
                    if len(sc) != len(e):
                        return None
                    k = max(ok, key=lambda i: (sc[i], -i))
                out.append(e[k])
            return out
        rules = [(n, chosen(n)) for n in ("last", "best-rm", "oracle")]
        print(f"{method}: {len(rs)} pairs")
        for k, errs in enumerate(per_round + [final] + [v for _, v in rules if v is not None]):
            names = [f"round {i}" for i in range(rounds)] + ["final"] + [f"kept: {n}" for n, v in rules if v is not None]
            label = names[k]
            base = per_round[0] if per_round else final
            better = sum(1 for a, b in zip(errs, base) if a < b - 0.5)
            worse = sum(1 for a, b in zip(errs, base) if a > b + 0.5)
            under = [sum(1 for x in errs if x < t) for t in (3, 5, 10)]
            print(f"  {label:14s} median {median(errs):7.2f}  <3 {under[0]:3d}  <5 {under[1]:3d}  <10 {under[2]:3d}"
                  f"  better / worse than round 0: {better} / {worse}")


if __name__ == "__main__":
    main()
