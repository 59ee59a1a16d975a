#!/usr/bin/python3
"""Which of the silhouette retry's answers carry its gain, from a `bench match --solve
--silhouette-retry` JSON whose retry tried every variant (its per-pair "silhouette_answers": the
refinement's rotation error [deg], objective and width mismatch of every answer tried, in the
order first, silhouette term, [rotation search,] seeds 1..S, [warp]).

For every subset of the retries it applies the retry's own rule (of the answers within the
threshold the largest objective, else the smallest mismatch) as if only that subset had been
tried. The kept answer is scored by the solver's final error when it is the run's own choice,
else by its refinement's error (a proxy: the solver moves an answer by little), and unresolved
pairs count as infinite. Usage: silhouette_retry_subsets.py BENCH.json NAME,NAME,... [THRESHOLD]
where the names label the answers in order, e.g. first,silw,rsearch,seed1,seed2,warp
(docs/matching.md, "Silhouette widths").
"""
import itertools
import json
import math
import statistics
import sys


def main():
    if len(sys.argv) < 3:
        raise SystemExit(__doc__.strip())
    try:
        pairs = json.load(open(sys.argv[1]))["pairs"]
    except (OSError, ValueError, KeyError) as e:
        raise SystemExit(f"silhouette_retry_subsets: {sys.argv[1]}: {e}")
    names = sys.argv[2].split(",")
    thr = float(sys.argv[3]) if len(sys.argv) > 3 else 0.02

    def final(p):
        return p["rotation_error_deg"] if p.get("solved") else math.inf

    for p in pairs:
        a = p.get("silhouette_answers") or []
        if a and len(a) != len(names):
            raise SystemExit(f"pair {p['pair']}: {len(a)} answers, {len(names)} names")

    def choose(a, allowed):
        keep = -1
        for k in allowed:
            err, obj, mm = a[k]
            if err < 0 or mm < 0 or mm > thr:
                continue
            if keep < 0 or obj > a[keep][1]:
                keep = k
        if keep < 0:
            for k in allowed:
                err, obj, mm = a[k]
                if err < 0 or mm < 0:
                    continue
                if keep < 0 or mm < a[keep][2]:
                    keep = k
        return max(keep, 0)

    for r in range(len(names)):
        for sub in itertools.combinations(range(1, len(names)), r):
            allowed = [0, *sub]
            errs, wins = [], [0] * len(names)
            for p in pairs:
                a = p.get("silhouette_answers")
                if not a:
                    errs.append(final(p))
                    continue
                k = choose(a, allowed)
                wins[k] += 1
                if k == p["silhouette_candidate"]:
                    errs.append(final(p))
                else:
                    errs.append(a[k][0] if a[k][0] >= 0 else math.inf)
            label = "+".join(names[k] for k in allowed)
            print(f"{label:45s} median {statistics.median(errs):6.2f}  <5 {sum(e < 5 for e in errs):3d}"
                  f"  <10 {sum(e < 10 for e in errs):3d}  kept per answer {wins}")


if __name__ == "__main__":
    main()
