#!/usr/bin/python3
"""The silhouette-width constraint on rendered pairs (docs/matching.md, "Silhouette widths").

Under orthographic projection the coordinate along the relative rotation's axis is the same in
both views (CONVENTIONS.md: u1 cos(phi) + v1 sin(phi) = u2 cos(theta) + v2 sin(theta)), so the
mask's extent along (cos phi, sin phi) in view 1 equals its extent along (cos theta, sin theta) in
view 2. Pure Python + numpy (reads the 8-bit masks itself).

  silhouette_widths.py truth DIR [N]         the mismatch at the true (phi, theta) of the first N pairs,
                                             and after 10-deg perturbations of (phi, theta)
  silhouette_widths.py offset DIR [N]        the pixel constraint's offset that lines the two masks' extremes
                                             up at the true (phi, theta), against the true offset (principal
                                             point from gt.json; the image centre where it has none)
  silhouette_widths.py select DIR A.json ... per pair, the answer (of `bench match --solve` runs that
                                             differ only in the RANSAC seed) with the smallest mismatch
"""
import json, math, os, statistics, struct, sys, zlib
import numpy as np


def read_png(path):
    b = open(path, 'rb').read()
    if b[:8] != b'\x89PNG\r\n\x1a\n':
        raise SystemExit(path + ': not a PNG')
    i, idat = 8, b''
    while i < len(b):
        n = struct.unpack('>I', b[i:i + 4])[0]
        t, d = b[i + 4:i + 8], b[i + 8:i + 8 + n]
        i += 12 + n
        if t == b'IHDR':
            w, h, bd, ct = struct.unpack('>IIBB', d[:10])
        elif t == b'IDAT':
            idat += d
    if bd != 8:
        raise SystemExit(path + ': only 8-bit PNGs')
    bpp = {0: 1, 2: 3, 4: 2, 6: 4}[ct]
    raw, stride = zlib.decompress(idat), w * bpp
    out, prev, p = np.zeros((h, stride), np.uint8), np.zeros(stride, np.int32), 0
    for y in range(h):
        f = raw[p]
        line = np.frombuffer(raw[p + 1:p + 1 + stride], np.uint8).astype(np.int32)
        p += 1 + stride
        cur = np.zeros(stride, np.int32)
        for x in range(stride):
            a = cur[x - bpp] if x >= bpp else 0
            up, c = prev[x], (prev[x - bpp] if x >= bpp else 0)
            if f == 0: v = line[x]
            elif f == 1: v = line[x] + a
            elif f == 2: v = line[x] + up
            elif f == 3: v = line[x] + ((a + up) >> 1)
            else:
                q = a + up - c
                pa, pb, pc = abs(q - a), abs(q - up), abs(q - c)
                v = line[x] + (a if pa <= pb and pa <= pc else (up if pb <= pc else c))
            cur[x] = v & 255
        out[y], prev = cur, cur
    return out.reshape(h, w, bpp)[:, :, 0]


def mask_points(path):
    ys, xs = np.nonzero(read_png(path) > 127)
    return np.stack([xs + 0.5, ys + 0.5], 1)


def width(P, a):
    c, s = math.cos(a), math.sin(a)
    p = P[:, 0] * c + P[:, 1] * s
    return p.max() - p.min() + abs(c) + abs(s)


def euler(R):
    R = np.array(R)
    return math.atan2(R[0, 2], -R[1, 2]), math.acos(max(-1.0, min(1.0, R[2, 2]))), math.atan2(-R[2, 0], R[2, 1])


def pairs(root):
    return [k for k in sorted(os.listdir(root)) if os.path.isfile(os.path.join(root, k, 'gt.json'))]


def truth(root, n):
    rows = []
    for k in pairs(root)[:n]:
        d = os.path.join(root, k)
        phi, _, th = euler(json.load(open(d + '/gt.json'))['R21'])
        P1, P2 = mask_points(d + '/mask1.png'), mask_points(d + '/mask2.png')
        e0 = abs(width(P1, phi) - width(P2, th))
        es = [abs(width(P1, phi + math.radians(a)) - width(P2, th + math.radians(b)))
              for a, b in ((10, 0), (-10, 0), (0, 10), (0, -10), (7, 7), (-7, -7), (7, -7), (-7, 7))]
        rows.append((e0, float(np.median(es)), min(es), width(P1, phi)))
    r = np.array(rows)
    print('%s, %d pairs: |W1(phi) - W2(theta)| at the truth median %.2f px, 90th percentile %.2f px (width median %.1f px)'
          % (root, len(rows), np.median(r[:, 0]), np.percentile(r[:, 0], 90), np.median(r[:, 3])))
    print('  (phi, theta) moved by 10 deg in 8 directions: median over pairs of the median %.2f px, of the smallest %.2f px'
          % (np.median(r[:, 1]), np.median(r[:, 2])))


def offset(root, n):
    """u1 cos(phi) + v1 sin(phi) - u2 cos(theta) - v2 sin(theta) = offset holds for every surface point;
    the extremes along the axis are the same points (frontier points) in both views, so the offset is
    also centre1(phi) - centre2(theta) of the masks' extents (pixel centres at x + 0.5)."""
    rows = []
    for k in pairs(root)[:n]:
        d = os.path.join(root, k)
        g = json.load(open(d + '/gt.json'))
        phi, _, th = euler(g['R21'])
        P1, P2 = mask_points(d + '/mask1.png'), mask_points(d + '/mask2.png')
        def ext(P, a):
            p = P[:, 0] * math.cos(a) + P[:, 1] * math.sin(a)
            return p.min(), p.max()
        l1, h1 = ext(P1, phi)
        l2, h2 = ext(P2, th)
        W, H = g['image_size']
        cu, cv = g.get('principal_point', [W / 2, H / 2])  # the same in both views
        true = cu * (math.cos(phi) - math.cos(th)) + cv * (math.sin(phi) - math.sin(th))
        rows.append((0.5 * (l1 + h1) - 0.5 * (l2 + h2) - true, l1 - l2 - true, h1 - h2 - true))
    r = np.abs(np.array(rows))
    print('%s, %d pairs: |offset from the extremes centres - true offset| median %.2f px, 90th percentile %.2f px'
          ' (the lower extremes alone %.2f, the upper %.2f)' % (root, len(rows), np.median(r[:, 0]), np.percentile(r[:, 0], 90),
                                                               np.median(r[:, 1]), np.median(r[:, 2])))


def select(root, files):
    runs = [{p['pair']: p for p in json.load(open(f))['pairs']} for f in files]
    err = lambda p: p['rotation_error_deg'] if p['solved'] else float('inf')
    chosen, best, single = [], [], [[] for _ in runs]
    for k in runs[0]:
        d = os.path.join(root, k)
        P1, P2 = mask_points(d + '/mask1.png'), mask_points(d + '/mask2.png')
        cands = []
        for i, r in enumerate(runs):
            p = r[k]
            single[i].append(err(p))
            if p['solved']:
                phi, _, th = euler(p['R21'])
                a, b = width(P1, phi), width(P2, th)
                cands.append((abs(a - b) / (0.5 * (a + b)), err(p)))
            else:
                cands.append((float('inf'), err(p)))
        chosen.append(min(cands)[1])
        best.append(min(c[1] for c in cands))
    s = lambda x: 'median %.2f deg, %d under 5, %d under 10' % (statistics.median(x), sum(v < 5 for v in x), sum(v < 10 for v in x))
    for f, x in zip(files, single):
        print('%s: %s' % (f, s(x)))
    print('smallest mismatch per pair: ' + s(chosen))
    print('best per pair (oracle): ' + s(best))


if __name__ == '__main__':
    if len(sys.argv) >= 3 and sys.argv[1] == 'truth':
        truth(sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 1000)
    elif len(sys.argv) >= 3 and sys.argv[1] == 'offset':
        offset(sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 1000)
    elif len(sys.argv) >= 4 and sys.argv[1] == 'select':
        select(sys.argv[2], sys.argv[3:])
    else:
        raise SystemExit(__doc__)
