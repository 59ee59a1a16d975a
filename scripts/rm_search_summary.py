#!/usr/bin/python3
"""Summary of `bench pairs` runs (docs/estimate.md, "The RM search on the silhouettes' width curve"):
per run directory and method, mean / median over all pairs (a failure counts as 180 deg) and the
pairs under 5 / 10 / 20 deg. For `full` runs with `--rm-search-candidate`, also the answer of the
rounds alone (the best-rm rule on the per-round errors and scores), the candidate alone, how often
the candidate was kept, and the pairs better / worse than the rounds by more than 0.5 deg.

Usage: rm_search_summary.py RUN/pairs.json [RUN/pairs.json ...]
"""
import json,sys
def med(v): v=sorted(v); n=len(v); return v[n//2] if n%2 else .5*(v[n//2-1]+v[n//2])
def line(name,v):
    n=len(v); return '%-34s %3d  mean %6.2f  median %6.2f  <5 %3d  <10 %3d  <20 %3d'%(name,n,sum(v)/n,med(v),sum(x<5 for x in v),sum(x<10 for x in v),sum(x<20 for x in v))
if len(sys.argv) < 2:
    sys.exit(__doc__.strip().splitlines()[-1])
for f in sys.argv[1:]:
    rows=json.load(open(f))['rows']
    for m in sorted({r['method'] for r in rows}):
        rs=[r for r in rows if r['method']==m]
        v=[r['error_deg'] if r['ok'] else 180.0 for r in rs]
        print(line(f.split('/')[-2]+' '+m, v))
        if m=='full' and any(r.get('rm_search_error_deg',-1)>=0 for r in rs):
            br=[]
            for r in rs:
                e=r['round_errors_deg']; sc=r['round0_rm_scores']; ok=[k for k,x in enumerate(e) if x>=0]
                br.append(e[max(ok,key=lambda i:(sc[i],-i))] if ok else 180.0)
            print(line('   the rounds alone (best-rm)',br))
            print(line('   the candidate alone',[r['rm_search_error_deg'] if r['rm_search_error_deg']>=0 else 180.0 for r in rs]))
            print('   candidate kept on %d of %d; better than the rounds by > 0.5 deg: %d, worse: %d'%(sum(r['rm_search_kept'] for r in rs),len(rs),
                  sum(a<b-0.5 for a,b in zip(v,br)), sum(a>b+0.5 for a,b in zip(v,br))))
