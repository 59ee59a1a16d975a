#!/usr/bin/python3
"""Per-object breakdown of `reflpose bench shape --out X.json` (docs/shape.md): the mean normal
error raw / after the best-fitting GBR per mesh or primitive type of each pair's scene.json.

  shape_by_object.py X.json [Y.json ...]     one table per file (pairs read from the file's pairs_dir)
"""
import json, os, sys
from collections import defaultdict


def kind(pair_dir):
    s = json.load(open(os.path.join(pair_dir, 'scene.json')))['shape']
    opened = ' (open)' if 'openings' in s else ''
    if 'mesh' in s:
        return os.path.splitext(os.path.basename(s['mesh']))[0] + opened
    if 'compound' in s:
        return 'compound' + opened
    return s['primitive'] + opened


for f in sys.argv[1:]:
    d = json.load(open(f))
    rows = defaultdict(list)
    for v in d['views']:
        rows[kind(v['pair'])].append(v)
    print('%s (%s, %d views): mean raw / after GBR [deg], networks (silhouette)' % (f, d['pairs_dir'], len(d['views'])))
    for k in sorted(rows, key=lambda k: -len(rows[k])):
        r = rows[k]
        m = lambda m, e: sum(v[m][e] for v in r) / len(r)
        print('  %-21s %3d views  %6.2f / %6.2f   (%6.2f / %6.2f)' % (k, len(r), m('network', 'raw_deg'), m('network', 'gbr_deg'),
                                                                   m('silhouette', 'raw_deg'), m('silhouette', 'gbr_deg')))
