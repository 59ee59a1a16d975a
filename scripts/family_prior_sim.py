#!/usr/bin/python3
"""Where do the GBR priors alone put the tilt eta along step 1's family? (docs/matching.md,
"The family's volume factor"). No images: random relative rotations (eta uniform in 10-50 deg,
phi and theta uniform) and random GBRs of the training distribution (mu, nu ~ 0.5 N(0, 1),
lambda = exp(0.5 N(0, 1))) give a combined transform G21 = G1^-T R21 G2^T (docs/CONVENTIONS.md);
every eta on a 0.25-deg grid decomposes it (supplement B, as solver/decomposition.cc) into GBRs,
and the eta that maximises a prior alone is compared with the true eta.

Printed: the median of (argmax - true eta), the share of draws where it is shorter, the median
absolute difference, for
  - the s_reg prior's log, -(|G1 - I|_F^2 + |G2 - I|_F^2), with f x log(sin^2 eta) for f in 0, 0.5, 1, 2
    (f: RmAlignOptions::family_measure at the prior's temperature);
  - the training distribution's log density of both GBRs, without and with the family's volume
    factor log(1 / |J|) = log(sin^2 eta) + const (J: the Jacobian of (R21, G1, G2) -> (G21 / |G21|, eta), by central
    differences; the script also checks that 1 / |J| is proportional to sin^2 eta along a family).
Needs numpy (/usr/bin/python3). Usage: family_prior_sim.py [--draws N] [--seed S]
"""
import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from eta_share import rx, rz  # noqa: E402


def gbr(g):
    return np.array([[1, 0, 0], [0, 1, 0], [g[0], g[1], g[2]]], float)


def combined(R, g1, g2):
    return np.linalg.inv(gbr(g1)).T @ R @ gbr(g2).T


def normalize_g21(G):
    """As solver/combined_transform.cc NormalizeG21: the sign, scale and (phi, theta)."""
    G = G.copy()
    if np.linalg.det(G) < 0:
        G = -G
    theta = math.atan2(-G[2, 0], G[2, 1])
    y = G @ np.array([math.cos(theta), math.sin(theta), 0.0])
    G /= math.hypot(y[0], y[1])
    return G, math.atan2(y[1], y[0]), theta


def decompose(G21, phi, eta, theta):
    """As solver/decomposition.cc DecomposeG21: (g1, g2) or None."""
    R = rz(phi) @ rx(eta) @ rz(-theta)
    g3 = G21[2, 0] ** 2 + G21[2, 1] ** 2
    r3 = R[2, 0] ** 2 + R[2, 1] ** 2
    if g3 <= 0 or r3 <= 1e-16:
        return None
    l1 = math.sqrt(r3 / g3)
    l2 = np.linalg.det(G21) * l1
    if l2 <= 0:
        return None
    g33 = G21[2, 2]
    A = np.zeros((7, 4))
    b = np.zeros(7)
    A[0, 0] = R[2, 0] / l1; b[0] = R[0, 0] - G21[0, 0]
    A[1, 0] = R[2, 1] / l1; b[1] = R[0, 1] - G21[0, 1]
    A[2, 1] = R[2, 0] / l1; b[2] = R[1, 0] - G21[1, 0]
    A[3, 1] = R[2, 1] / l1; b[3] = R[1, 1] - G21[1, 1]
    A[4, 0] = -g33; A[4, 2] = R[0, 0]; A[4, 3] = R[0, 1]; b[4] = G21[0, 2] - R[0, 2] * l2
    A[5, 1] = -g33; A[5, 2] = R[1, 0]; A[5, 3] = R[1, 1]; b[5] = G21[1, 2] - R[1, 2] * l2
    A[6, 2] = R[2, 0]; A[6, 3] = R[2, 1]; b[6] = l1 * g33 - R[2, 2] * l2
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    g1, g2 = (x[0], x[1], l1), (x[2], x[3], l2)
    if np.sum((combined(R, g1, g2) - G21) ** 2) > 1e-3:
        return None
    return g1, g2


def dev(g):
    return g[0] ** 2 + g[1] ** 2 + (g[2] - 1) ** 2


def log_density(g, s=0.5):
    """The training distribution's density of one GBR (mu, nu normal; lambda log-normal)."""
    return -(g[0] ** 2 + g[1] ** 2) / (2 * s * s) - math.log(g[2]) ** 2 / (2 * s * s) - math.log(g[2])


def log_jacobian(p):
    """log |det d(G21 / |G21| in tangent coordinates, eta) / d(phi, eta, theta, mu1, nu1, l1, mu2, nu2, l2)|."""
    def unit(q):
        M = combined(rz(q[0]) @ rx(q[1]) @ rz(-q[2]), q[3:6], q[6:9])
        if np.linalg.det(M) < 0:
            M = -M
        return (M / np.linalg.norm(M)).ravel()
    p = np.array(p, float)
    f0 = unit(p)
    Q, _ = np.linalg.qr(np.column_stack([f0, np.eye(9)]))
    P = Q[:, 1:9].T
    D = np.zeros((9, 9))
    h = 1e-6
    for k in range(9):
        a, b = p.copy(), p.copy()
        a[k] += h
        b[k] -= h
        D[:8, k] = P @ (unit(a) - unit(b)) / (2 * h)
    D[8, 1] = 1.0
    return np.linalg.slogdet(D)[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--draws", type=int, default=300)
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    etas = np.radians(np.arange(1, 89, 0.25))
    log_s2 = 2 * np.log(np.sin(etas))
    fs = (0.0, 0.5, 1.0, 2.0)
    names = [f"s_reg prior, f = {f:g}" for f in fs] + ["training GBR density", "training GBR density / |J|"]
    diffs = [[] for _ in names]
    worst = 0.0
    for _ in range(args.draws):
        eta = math.radians(rng.uniform(10, 50))
        phi, theta = rng.uniform(-math.pi, math.pi, 2)
        g1 = (0.5 * rng.normal(), 0.5 * rng.normal(), math.exp(0.5 * rng.normal()))
        g2 = (0.5 * rng.normal(), 0.5 * rng.normal(), math.exp(0.5 * rng.normal()))
        G21, ph, th = normalize_g21(combined(rz(phi) @ rx(eta) @ rz(-theta), g1, g2))
        sreg = np.full(len(etas), np.nan)
        dens = np.full(len(etas), np.nan)
        jac = np.full(len(etas), np.nan)  # log(1 / |J|), sampled
        for i, e in enumerate(etas):
            d = decompose(G21, ph, e, th)
            if d is None:
                continue
            sreg[i] = -(dev(d[0]) + dev(d[1]))
            dens[i] = log_density(d[0]) + log_density(d[1])
            if i % 40 == 0:  # the check, on every 10th degree
                jac[i] = -log_jacobian((ph, e, th) + tuple(d[0]) + tuple(d[1]))
        ok = ~np.isnan(sreg)
        if not ok.any():
            continue
        # 1 / |J| = c sin^2(eta) along the family: the spread of the difference is the check.
        c = ~np.isnan(jac)
        if c.sum() >= 2:
            r = jac[c] - log_s2[c]
            worst = max(worst, float(np.max(r) - np.min(r)))
        t = math.degrees(eta)
        for k, f in enumerate(fs):
            diffs[k].append(math.degrees(etas[np.nanargmax(sreg + f * log_s2)]) - t)
        diffs[len(fs)].append(math.degrees(etas[np.nanargmax(dens)]) - t)
        diffs[len(fs) + 1].append(math.degrees(etas[np.nanargmax(dens + log_s2)]) - t)
    print(f"{args.draws} draws; along every family log(1/|J|) - log(sin^2 eta) varies by at most {worst:.2e}")
    for name, d in zip(names, diffs):
        d = np.array(d)
        print(f"  {name:30s} argmax - true eta: median {np.median(d):+6.2f} deg, shorter in {np.mean(d < 0):.2f}, "
              f"median |.| {np.median(np.abs(d)):5.2f} deg")


if __name__ == "__main__":
    main()
