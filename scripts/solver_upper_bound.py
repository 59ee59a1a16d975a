#!/usr/bin/python3
"""The solver on ground-truth correspondences of rendered pairs, perturbed like matches.

Reads each pair's pair.corrs.json (ground-truth pixel + 3D and reflection rows of
`reflpose dataset`), distorts both views' normals by a random GBR (mu, nu ~ 0.5 N(0,1),
lambda = exp(0.5 N(0,1)), as `bench match`), adds pixel noise, normal noise, pixel outliers
and reflection-normal noise, runs `reflpose solve` and prints per pair the error of step 1's
(phi, theta) and the final rotation error against gt.json. It separates what the solver can
do from what the matcher gives it (docs/matching.md, "Refined alignment").

Usage: /usr/bin/python3 scripts/solver_upper_bound.py --pairs data/test_v2 [--count 12]
       [--pixel-noise 1.5] [--normal-noise 3] [--reflection-noise 5] [--outliers 0.5]
       [--no-reflections] [--no-gbr] [--seed 0] [--bin build/reflpose]
Needs numpy (Debian python3-numpy, installed by scripts/setup.sh).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np


def perturb_normal(n, deg, rng):
    n = np.asarray(n, dtype=float)
    v = rng.normal(size=3)
    v -= v.dot(n) * n
    v /= np.linalg.norm(v)
    a = np.radians(deg) * abs(rng.normal())
    m = np.cos(a) * n + np.sin(a) * v
    return m / np.linalg.norm(m)


def distort(n, g):
    mu, nu, lam = g  # n' = Norm(G^-T n), CONVENTIONS.md
    m = np.array([[1, 0, -mu / lam], [0, 1, -nu / lam], [0, 0, 1 / lam]]) @ np.asarray(n, dtype=float)
    return m / np.linalg.norm(m)


def wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


def run_pair(pair, args, seed, tmp):
    rng = np.random.default_rng(seed)
    c = json.load(open(os.path.join(pair, "pair.corrs.json")))
    gbr = lambda: (0.5 * rng.normal(), 0.5 * rng.normal(), float(np.exp(0.5 * rng.normal())))
    g1, g2 = (gbr(), gbr()) if not args.no_gbr else ((0, 0, 1), (0, 0, 1))
    rows = []
    for r in c["pixel_normal"]:
        r = list(r)
        if rng.random() < args.outliers:
            r[2] += rng.uniform(-30, 30)
            r[3] += rng.uniform(-30, 30)
        r[2] += rng.normal() * args.pixel_noise
        r[3] += rng.normal() * args.pixel_noise
        r[4:7] = perturb_normal(distort(r[4:7], g1), args.normal_noise, rng).tolist()
        r[7:10] = perturb_normal(distort(r[7:10], g2), args.normal_noise, rng).tolist()
        rows.append(r)
    c["pixel_normal"] = rows
    if args.no_reflections:
        c["reflection"] = []
    else:
        c["reflection"] = [perturb_normal(distort(r[0:3], g1), args.reflection_noise, rng).tolist() +
                           perturb_normal(distort(r[3:6], g2), args.reflection_noise, rng).tolist() for r in c["reflection"]]
    corrs, pose = os.path.join(tmp, "c.json"), os.path.join(tmp, "p.json")
    json.dump(c, open(corrs, "w"))
    if os.path.exists(pose):
        os.remove(pose)
    subprocess.run([args.bin, "solve", "--corrs", corrs, "--out", pose, "--force", "--quiet"], capture_output=True)
    if not os.path.exists(pose):
        return None, None
    p = json.load(open(pose))
    gt = json.load(open(os.path.join(pair, "gt.json")))
    e = gt["euler_zxz_deg"]
    s1 = p.get("step1", {})
    step1_err = None
    if s1.get("ok"):
        step1_err = min(max(abs(wrap_deg(s1["phi_deg"] - e[0] - 180 * b)), abs(wrap_deg(s1["theta_deg"] - e[2] - 180 * b)))
                        for b in (0, 1))
    rot_err = None
    if p.get("eta_resolved"):
        R, G = np.array(p["R21"]), np.array(gt["R21"])
        rot_err = float(np.degrees(np.arccos(np.clip((np.trace(R.T @ G) - 1) / 2, -1, 1))))
    return step1_err, rot_err


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", required=True)
    ap.add_argument("--count", type=int, default=12)
    ap.add_argument("--pixel-noise", type=float, default=1.5)
    ap.add_argument("--normal-noise", type=float, default=3.0)
    ap.add_argument("--reflection-noise", type=float, default=5.0)
    ap.add_argument("--outliers", type=float, default=0.5)
    ap.add_argument("--no-reflections", action="store_true")
    ap.add_argument("--no-gbr", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bin", default="build/reflpose")
    args = ap.parse_args()
    pairs = sorted(d for d in os.listdir(args.pairs) if os.path.exists(os.path.join(args.pairs, d, "pair.corrs.json")))
    if not pairs:
        sys.exit(f"error: {args.pairs}: no pair directory with pair.corrs.json")
    s1s, rots = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i, name in enumerate(pairs[: args.count]):
            d = os.path.join(args.pairs, name)
            eta = json.load(open(os.path.join(d, "gt.json")))["euler_zxz_deg"][1]
            s1, rot = run_pair(d, args, args.seed * 100003 + i, tmp)
            s1s.append(s1 if s1 is not None else float("inf"))
            rots.append(rot if rot is not None else float("inf"))
            fmt = lambda x: "failed" if x is None else f"{x:7.2f}"
            print(f"{name}  eta {eta:6.1f} deg  step-1 (phi, theta) error {fmt(s1)}  rotation error {fmt(rot)}", flush=True)
    print(f"{len(rots)} pairs: median step-1 angle error {np.median(s1s):.2f} deg, median rotation error "
          f"{np.median(rots):.2f} deg (failures count as infinite), {sum(r < 5 for r in rots)} under 5 deg")


if __name__ == "__main__":
    main()
