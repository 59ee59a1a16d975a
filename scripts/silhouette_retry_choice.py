#!/usr/bin/python3
"""Other ways to choose among the silhouette retry's answers, from a `bench match --solve
--silhouette-retry` JSON (its per-pair "silhouette_answers": the refinement's rotation error [deg],
the refinement objective, the width mismatch of every answer tried). The kept answer is scored by
the solver's final error, the others by their refinement's error (docs/matching.md, "Silhouette
widths"). Usage: silhouette_retry_choice.py BENCH.json
"""
import json,sys,statistics as st
d=json.load(open(sys.argv[1]))['pairs']
def e(p): return p['rotation_error_deg'] if p['solved'] else 999
base=[e(p) for p in d]
def summ(x): return 'median %.2f <5 %d <10 %d'%(st.median(x),sum(v<5 for v in x),sum(v<10 for v in x))
# refinement errors of candidates; approximate final error of kept = solver's; for others use refinement error
rules={}
def apply(rule):
    out=[]
    for p in d:
        A=p.get('silhouette_answers',[])
        if not A: out.append(e(p)); continue
        k=rule(A)
        if k==p['silhouette_candidate']: out.append(e(p))
        else: out.append(A[k][0] if A[k][0]>=0 else 999)
    return out
thr=0.02
def maxobj_pass(A):
    ok=[i for i,a in enumerate(A) if a[0]>=0 and 0<=a[2]<=thr]
    if ok: return max(ok,key=lambda i:A[i][1])
    ok=[i for i,a in enumerate(A) if a[0]>=0 and a[2]>=0]
    return min(ok,key=lambda i:A[i][2]) if ok else 0
def maxobj_pass_keepfirst(A):
    ok=[i for i,a in enumerate(A) if a[0]>=0 and 0<=a[2]<=thr]
    return max(ok,key=lambda i:A[i][1]) if ok else 0
def minmm(A):
    ok=[i for i,a in enumerate(A) if a[0]>=0 and a[2]>=0]
    return min(ok,key=lambda i:A[i][2]) if ok else 0
def obj_minus(w):
    def r(A):
        ok=[i for i,a in enumerate(A) if a[0]>=0 and a[2]>=0]
        return max(ok,key=lambda i:A[i][1]-w*A[i][2]) if ok else 0
    return r
def oracle(A):
    ok=[i for i,a in enumerate(A) if a[0]>=0]
    return min(ok,key=lambda i:A[i][0]) if ok else 0
print('as run      ',summ(base))
print('default rule',summ(apply(maxobj_pass)))
print('keep first if none pass',summ(apply(maxobj_pass_keepfirst)))
print('min mismatch',summ(apply(minmm)))
for w in (1,3,10,30):
    print('obj - %g*mm'%w,summ(apply(obj_minus(w))))
print('oracle      ',summ(apply(oracle)))
