#!/usr/bin/python3
"""How invariant the normal features' geometry channels (nn/feature_net.h
NormalGeometryChannels) are between the two views of rendered pairs.

usage: geometry_channel_check.py DIR [--pairs N] [--seed S]

For each pair of DIR (reflpose dataset output) both views' ground-truth normals get a random
GBR (mu, nu ~ 0.5 N(0,1), lambda = exp(0.5 N(0,1))) and 3 deg noise, as in the matcher's
tests; the channels are computed as the C++ does (numpy), and compared at the pair's
ground-truth pixel correspondences: the share of correspondences whose det H has the same sign
in both views, and the correlation of the first channel, by the pair's true rotation angle.
Reads the EXR files itself (ZIP or no compression, float or half channels)."""
import json, math, os, struct, sys, zlib
import numpy as np


def read_exr(path):
    d = open(path, 'rb').read()
    pos = 8
    attrs = {}
    while d[pos] != 0:
        e = d.index(b'\0', pos); name = d[pos:e].decode(); pos = e + 1
        e = d.index(b'\0', pos); typ = d[pos:e].decode(); pos = e + 1
        size = struct.unpack('<i', d[pos:pos + 4])[0]; pos += 4
        attrs[name] = (typ, d[pos:pos + size]); pos += size
    pos += 1
    chans = []
    cl = attrs['channels'][1]; p = 0
    while cl[p] != 0:
        e = cl.index(b'\0', p); nm = cl[p:e].decode(); p = e + 1
        pt = struct.unpack('<i', cl[p:p + 4])[0]; p += 16
        chans.append((nm, pt))
    x0, y0, x1, y1 = struct.unpack('<iiii', attrs['dataWindow'][1])
    w, h = x1 - x0 + 1, y1 - y0 + 1
    comp = attrs['compression'][1][0]
    lines = {0: 1, 2: 1, 3: 16}[comp]
    nblocks = (h + lines - 1) // lines
    offs = struct.unpack('<%dQ' % nblocks, d[pos:pos + 8 * nblocks])
    bpp = [4 if t == 2 else 2 for _, t in chans]
    out = {nm: np.zeros((h, w), np.float32) for nm, _ in chans}
    for o in offs:
        y = struct.unpack('<i', d[o:o + 4])[0] - y0
        size = struct.unpack('<i', d[o + 4:o + 8])[0]
        raw = d[o + 8:o + 8 + size]
        n = min(lines, h - y)
        expect = n * w * sum(bpp)
        if comp != 0 and size < expect:
            t = np.frombuffer(zlib.decompress(raw), np.uint8).astype(np.int32)
            t = np.cumsum(np.concatenate([t[:1], t[1:] - 128])) % 256
            t = t.astype(np.uint8)
            half = (len(t) + 1) // 2
            b = np.empty(len(t), np.uint8); b[0::2] = t[:half]; b[1::2] = t[half:]
            raw = b.tobytes()
        p = 0
        for yy in range(n):
            for (nm, t), bp in zip(chans, bpp):
                a = np.frombuffer(raw[p:p + w * bp], np.float32 if t == 2 else np.float16)
                out[nm][y + yy] = a; p += w * bp
    return out


def normals(path):
    e = read_exr(path)
    return np.stack([e['R'], e['G'], e['B']], -1)


def blur(x, sigma=2.0):
    k = np.exp(-0.5 * (np.arange(-4, 5) / sigma) ** 2); k /= k.sum()
    p = np.pad(x, 4)
    y = sum(k[i] * p[4:-4, i:i + x.shape[1]] for i in range(9))
    p = np.pad(y, 4)
    return sum(k[i] * p[i:i + x.shape[0], 4:-4] for i in range(9))


def channels(n):
    inside = (np.linalg.norm(n, axis=-1) > 0.5).astype(float)
    nz = -n[..., 2]
    facing = (nz > 0.15) * inside
    den = np.maximum(nz, 0.15)
    ws = np.maximum(blur(facing), 1e-3)
    p = blur(n[..., 0] / den * facing) / ws
    q = blur(n[..., 1] / den * facing) / ws
    dx = lambda x: 0.5 * (np.pad(x, ((0, 0), (0, 2)))[:, 2:] - np.pad(x, ((0, 0), (2, 0)))[:, :-2])
    dy = lambda x: 0.5 * (np.pad(x, ((0, 2), (0, 0)))[2:] - np.pad(x, ((2, 0), (0, 0)))[:-2])
    fp = np.pad(facing, 1)
    valid = np.min([fp[i:i + facing.shape[0], j:j + facing.shape[1]] for i in range(3) for j in range(3)], 0)
    a, d, b = dx(p), dy(q), 0.5 * (dy(p) + dx(q))
    s = np.sqrt(0.25 * (a + d) ** 2 + 0.25 * (a - d) ** 2 + b * b)
    c0 = 0.5 * (a + d) / (s + 1e-6)
    det = a * d - b * b
    return c0 * valid, det, valid > 0.5, s


def distort(n, rng, noise_deg=3.0):
    mu, nu = 0.5 * rng.standard_normal(2); lam = math.exp(0.5 * rng.standard_normal())
    Ginv_T = np.array([[1, 0, -mu / lam], [0, 1, -nu / lam], [0, 0, 1 / lam]])
    m = np.linalg.norm(n, axis=-1) > 0.5
    out = n @ Ginv_T.T
    out += math.radians(noise_deg) * rng.standard_normal(out.shape)
    out /= np.maximum(np.linalg.norm(out, axis=-1, keepdims=True), 1e-9)
    out[~m] = 0
    return out


def main():
    args = sys.argv[1:]
    if not args:
        sys.exit(__doc__)
    root = args[0]
    npairs = int(args[args.index('--pairs') + 1]) if '--pairs' in args else 100
    seed = int(args[args.index('--seed') + 1]) if '--seed' in args else 1
    rng = np.random.default_rng(seed)
    rows = []
    for name in sorted(os.listdir(root))[:npairs + 5]:
        pd = os.path.join(root, name)
        if not os.path.isfile(os.path.join(pd, 'pair.corrs.json')) or len(rows) >= npairs:
            continue
        gt = json.load(open(os.path.join(pd, 'gt.json')))
        R = np.array(gt['R21'] if 'R21' in gt else gt['rotation']).reshape(3, 3)
        ang = math.degrees(math.acos(max(-1, min(1, (np.trace(R) - 1) / 2))))
        corr = np.array(json.load(open(os.path.join(pd, 'pair.corrs.json')))['pixel_normal'])
        out = []
        for clean in (True, False):
            n1, n2 = normals(os.path.join(pd, 'normal1.exr')), normals(os.path.join(pd, 'normal2.exr'))
            if not clean:
                n1, n2 = distort(n1, rng), distort(n2, rng)
            c1, d1, v1, _ = channels(n1)
            c2, d2, v2, _ = channels(n2)
            u1 = np.clip(corr[:, 0].astype(int), 0, n1.shape[1] - 1); w1 = np.clip(corr[:, 1].astype(int), 0, n1.shape[0] - 1)
            u2 = np.clip(corr[:, 2].astype(int), 0, n2.shape[1] - 1); w2 = np.clip(corr[:, 3].astype(int), 0, n2.shape[0] - 1)
            ok = v1[w1, u1] & v2[w2, u2]
            if ok.sum() < 20:
                out.append((float('nan'), float('nan'), float('nan')))
                continue
            s_agree = np.mean(np.sign(d1[w1, u1][ok]) == np.sign(d2[w2, u2][ok]))
            hyp = np.mean(d1[w1, u1][ok] < 0)
            cc = np.corrcoef(c1[w1, u1][ok], c2[w2, u2][ok])[0, 1]
            out.append((s_agree, cc, hyp))
        rows.append((name, ang, out))
    print('pair  rot[deg]  clean: det-sign agree / c0 corr   distorted+noise: agree / corr   hyperbolic share')
    for name, ang, o in rows:
        print('%s %6.1f   %.3f / %.3f   %.3f / %.3f   %.2f' % (name, ang, o[0][0], o[0][1], o[1][0], o[1][1], o[1][2]))
    for lo, hi in ((0, 25), (25, 40), (40, 50), (50, 90)):
        sel = [r for r in rows if lo <= r[1] < hi and not math.isnan(r[2][1][0])]
        if sel:
            print('rotation %2d-%2d deg (%2d pairs): det-sign agreement clean %.3f, distorted %.3f; c0 correlation clean %.3f, distorted %.3f' % (
                lo, hi, len(sel), np.median([r[2][0][0] for r in sel]), np.median([r[2][1][0] for r in sel]),
                np.median([r[2][0][1] for r in sel]), np.median([r[2][1][1] for r in sel])))


if __name__ == '__main__':
    main()
