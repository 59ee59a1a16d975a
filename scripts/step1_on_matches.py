#!/usr/bin/env python3
"""What limits step 1 on a pair's real normal-map matches (docs/matching.md, "Step 1 on near-perfect matches").

Takes a pair directory of `reflpose dataset` (pair.corrs.json: dense ground-truth pixel + 3D
rows and reflection rows; gt.json: R21) and a corrs.json written by `reflpose match` for that
pair. Every real row is compared with the ground-truth row at the same view-1 pixel (nearest
within 1 px; its view-2 position shifted by the sub-pixel offset of view 1), and `reflpose solve`
is run, always with the pair's ground-truth reflection rows, on:
  the real rows under several RANSAC seeds; the correct rows only (within 3.75 px, as
  `bench match` counts them); the correct rows with their view-2 positions moved onto the truth;
  the same with view 2's normal of the ground-truth row; ground-truth rows of the same count.
Prints the rotation error of each. Needs numpy (/usr/bin/python3 on Debian).

Example:
  build/reflpose match --image1 P/view1.exr --mask1 P/mask1.png --normal1 P/normal1.exr \\
    --image2 P/view2.exr --mask2 P/mask2.png --normal2 P/normal2.exr --out /tmp/m.json --no-rmap
  /usr/bin/python3 scripts/step1_on_matches.py --pair P --corrs /tmp/m.json
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pair", required=True, help="pair directory with pair.corrs.json and gt.json")
    ap.add_argument("--corrs", required=True, help="corrs.json of `reflpose match` for that pair")
    ap.add_argument("--seeds", type=int, default=5, help="RANSAC seeds for the real rows")
    ap.add_argument("--correct-px", type=float, default=3.75, help="a row is correct within this [px]")
    ap.add_argument("--bin", default="build/reflpose")
    a = ap.parse_args()
    for f in (os.path.join(a.pair, "pair.corrs.json"), os.path.join(a.pair, "gt.json"), a.corrs):
        if not os.path.exists(f):
            sys.exit(f"error: {f}: no such file")
    gt = json.load(open(os.path.join(a.pair, "pair.corrs.json")))
    R21 = np.array(json.load(open(os.path.join(a.pair, "gt.json")))["R21"])
    G = np.array(gt["pixel_normal"], dtype=float)
    M = np.array(json.load(open(a.corrs))["pixel_normal"], dtype=float)
    if len(M) < 4 or len(G) < 4:
        sys.exit("error: fewer than 4 pixel + 3D rows")

    d2 = ((M[:, None, :2] - G[None, :, :2]) ** 2).sum(-1)
    k = d2.argmin(1)
    near = np.sqrt(d2[np.arange(len(M)), k]) < 1.0
    truth_uv2 = G[k, 2:4] + (M[:, :2] - G[k, :2])
    err = np.linalg.norm(M[:, 2:4] - truth_uv2, axis=1)
    ok = near & (err <= a.correct_px)
    disp = np.linalg.norm(truth_uv2 - M[:, :2], axis=1)
    print(f"{len(M)} rows, {ok.sum()} correct ({ok.mean():.1%}); correct rows' error mean {err[ok].mean():.2f} px, "
          f"median {np.median(err[ok]):.2f} px; true displacement mean {disp[ok].mean():.2f} px")

    tmp = tempfile.mkdtemp(prefix="step1_")
    cpath, ppath = os.path.join(tmp, "c.json"), os.path.join(tmp, "p.json")

    def solve(rows, name, seed=0):
        json.dump({"pixel_normal": rows.tolist(), "principal_point": gt["principal_point"],
                   "reflection": gt["reflection"]}, open(cpath, "w"))
        r = subprocess.run([a.bin, "solve", "--corrs", cpath, "--out", ppath, "--force", "--seed", str(seed)],
                           capture_output=True, text=True)
        p = json.load(open(ppath)) if os.path.exists(ppath) else {}
        s1 = p.get("step1", {})
        head = f"{name:34s} rows {len(rows):5d}  step 1 (phi, theta) ({s1.get('phi_deg', float('nan')):7.1f}, " \
               f"{s1.get('theta_deg', float('nan')):7.1f}) g1 {s1.get('score_g1', float('nan')):.4f}"
        if r.returncode != 0 or "R21" not in p:
            print(head + "  not solved: " + (r.stderr.strip().splitlines() or ["?"])[-1])
            return
        c = (np.trace(R21.T @ np.array(p["R21"])) - 1.0) / 2.0
        print(head + f"  rotation error {np.degrees(np.arccos(np.clip(c, -1.0, 1.0))):6.2f} deg")
        os.remove(ppath)

    for s in range(a.seeds):
        solve(M, f"real rows, seed {s}", s)
    solve(M[ok], "correct rows")
    snapped = M.copy()
    snapped[ok, 2:4] = truth_uv2[ok]
    solve(snapped[ok], "correct rows, true positions")
    snapped[ok, 7:10] = G[k[ok], 7:10]
    solve(snapped[ok], "  + true view-2 normals")
    rng = np.random.default_rng(0)
    solve(G[rng.choice(len(G), int(ok.sum()), replace=False)], "ground-truth rows, same count")


if __name__ == "__main__":
    main()
