#!/usr/bin/python3
"""The tilt eta of the sweep and of the refinement against the truth, for `bench match --solve` JSON
files (docs/matching.md, "The rim and the texels' confidence").

Each refined pair's match_note holds "eta A -> B deg" (the sweep's eta, then the refined one); the true
eta is that of gt.json's R21 split as Rz(phi) Rx(eta) Rz(-theta) (scripts/eta_share.py). Prints, per
file, the medians of |eta| - |true eta| and of their absolute values for both, how many pairs are
short / long by more than 1 deg, and on how many the refinement shortens / lengthens the sweep's tilt.
Needs numpy (/usr/bin/python3).

Usage: eta_sweep_refine.py PAIRS_DIR RUN.json [RUN.json ...]
"""
import json
import os
import re
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from eta_share import rows_of  # noqa: E402


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    pairs_dir = argv[1]
    for run in argv[2:]:
        rows, _ = rows_of(pairs_dir, run)
        true_eta = {r["pair"]: r["eta_true"] for r in rows}
        ds, dr = [], []
        c = dict(sweep_short=0, sweep_long=0, refined_short=0, refined_long=0, shortens=0, lengthens=0)
        for p in json.load(open(run))["pairs"]:
            m = re.search(r"eta (-?[\d.]+) -> (-?[\d.]+) deg", p.get("match_note", ""))
            if p["pair"] not in true_eta or not m:
                continue
            es, er, et = abs(float(m.group(1))), abs(float(m.group(2))), true_eta[p["pair"]]
            ds.append(es - et)
            dr.append(er - et)
            c["sweep_short"] += es < et - 1
            c["sweep_long"] += es > et + 1
            c["refined_short"] += er < et - 1
            c["refined_long"] += er > et + 1
            c["shortens"] += er < es - 1
            c["lengthens"] += er > es + 1
        if not ds:
            print(f"{run}: no refined pair")
            continue
        print(f"{run}: {len(ds)} refined pairs; median |eta| - |true eta| sweep {statistics.median(ds):.2f}, "
              f"refined {statistics.median(dr):.2f} deg; median absolute sweep "
              f"{statistics.median(map(abs, ds)):.2f}, refined {statistics.median(map(abs, dr)):.2f} deg")
        print("  short / long by > 1 deg: sweep {sweep_short} / {sweep_long}, refined {refined_short} / "
              "{refined_long}; the refinement shortens {shortens}, lengthens {lengthens}".format(**c))


if __name__ == "__main__":
    main(sys.argv)
