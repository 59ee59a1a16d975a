#!/usr/bin/env python3
"""The eta sweep on the true G21 against the truth, from `bench match --diagnose` JSON files
(docs/matching.md "Why the sweep's eta is short"). For each file: the pairs where both etas
exist, the median of |eta| - |true eta| (both wrapped to [-180, 180)), the counts of pairs whose |eta| is
below / above the truth's by more than 0.5 deg, the median |error|, and how often the sweep's
score beats the true transfer's; where the files have them, the same for the sweep on the
pair's rendered RMs (distorted by the applied GBRs). With --csv DIR, writes DIR/<name>.csv (pair, sweep eta,
true eta, both scores)."""
import argparse, csv, json, os, statistics as st


def wrap(a):
    return (a + 180.0) % 360.0 - 180.0


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("files", nargs="+")
    ap.add_argument("--csv", default=None)
    a = ap.parse_args()
    for f in a.files:
        try:
            pairs = json.load(open(f))["pairs"]
        except (OSError, ValueError, KeyError) as e:
            raise SystemExit(f"eta_bias: {f}: {e}")
        rows = []
        for p in pairs:
            d = p.get("diagnostics")
            if not d or d.get("true_g21_sweep_eta_deg", -1) < 0 or d.get("true_g21_true_eta_deg", -1) < 0:
                continue
            s, t = d["true_g21_sweep_eta_deg"], d["true_g21_true_eta_deg"]
            rows.append((p["pair"], s, t, wrap(s - t), abs(wrap(s)) - abs(wrap(t)),
                         d["true_g21_sweep_score"], d["true_transfer_score"],
                         d.get("true_g21_gtrm_sweep_eta_deg", -1), d.get("true_g21_gtrm_full_sweep_eta_deg", -1)))
        if not rows:
            print(f"{f}: no pair with both etas (run bench match --diagnose)")
            continue
        mag = [r[4] for r in rows]
        print(f"{os.path.basename(f)}: {len(rows)} pairs, median |eta| - |true eta| {st.median(mag):+.2f} deg, "
              f"|eta| below the truth on {sum(m < -0.5 for m in mag)}, above on {sum(m > 0.5 for m in mag)}, "
              f"median |error| {st.median(abs(r[3]) for r in rows):.2f} deg, "
              f"sweep score above the true transfer's on {sum(r[5] > r[6] + 1e-9 for r in rows)}")
        for key, what in (("true_g21_gtrm_sweep_eta_deg", "rendered RMs, the estimated maps' support"),
                          ("true_g21_gtrm_full_sweep_eta_deg", "rendered RMs, whole disk")):
            g = [(wrap(p["diagnostics"][key] - p["diagnostics"]["true_g21_true_eta_deg"]),
                  abs(wrap(p["diagnostics"][key])) - abs(wrap(p["diagnostics"]["true_g21_true_eta_deg"])))
                 for p in pairs if p.get("diagnostics") and p["diagnostics"].get(key, -1) >= 0
                 and p["diagnostics"].get("true_g21_true_eta_deg", -1) >= 0]
            if g:
                print(f"  same sweep on the {what}: {len(g)} pairs, median |eta| - |true eta| "
                      f"{st.median(m for _, m in g):+.2f} deg, median |error| {st.median(abs(e) for e, _ in g):.2f} deg")
        if a.csv:
            os.makedirs(a.csv, exist_ok=True)
            with open(os.path.join(a.csv, os.path.basename(f).rsplit(".", 1)[0] + ".csv"), "w", newline="") as o:
                w = csv.writer(o)
                w.writerow(["pair", "sweep_eta_deg", "true_eta_deg", "signed_error_deg", "abs_eta_difference_deg",
                            "sweep_score", "true_transfer_score", "rendered_rm_sweep_eta_deg",
                            "rendered_rm_full_disk_sweep_eta_deg"])
                for r in rows:
                    w.writerow([r[0]] + [f"{x:.4f}" for x in r[1:]])


if __name__ == "__main__":
    main()
