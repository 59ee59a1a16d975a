#!/usr/bin/python3
"""How the tilt eta of `bench match --solve` runs changes against a base run, pair by pair
(docs/matching.md, "The family's volume factor"): over the pairs all runs solved, the median
signed and absolute tilt errors of base and run, the pairs whose |d eta| got better / worse by more
than 1 deg, the change of the signed error, and the run's tilt error on the pairs that the base had
short (by > 1 deg), long, or right. Needs numpy (/usr/bin/python3).

Usage: eta_change.py PAIRS_DIR BASE.json RUN.json [RUN.json ...]
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from eta_share import rows_of
import numpy as np
pdir=sys.argv[1]; runs=sys.argv[2:]
R=[{r['pair']:r for r in rows_of(pdir,f)[0]} for f in runs]
common=sorted(set.intersection(*[set(x) for x in R]))
print('common',len(common))
d=np.array([[R[k][p]['deta'] for k in range(len(runs))] for p in common])
e=np.array([[R[k][p]['err'] for k in range(len(runs))] for p in common])
for k in range(1,len(runs)):
    print(runs[k], 'median d eta base %.2f run %.2f; |d eta| base %.2f run %.2f; |deta| better %d worse %d (by >1 deg)'%(np.median(d[:,0]),np.median(d[:,k]),np.median(abs(d[:,0])),np.median(abs(d[:,k])),np.sum(abs(d[:,k])<abs(d[:,0])-1),np.sum(abs(d[:,k])>abs(d[:,0])+1)))
    ch=d[:,k]-d[:,0]
    print('  change in d eta: median %.2f, p25 %.2f p75 %.2f'%(np.median(ch),np.percentile(ch,25),np.percentile(ch,75)))
    # among pairs short in base by >1
    m=d[:,0]<-1; print('  base short pairs %d: run d eta median %.2f, |.| base %.2f run %.2f'%(m.sum(),np.median(d[m,k]),np.median(abs(d[m,0])),np.median(abs(d[m,k]))))
    m=d[:,0]>1; print('  base long pairs %d: run d eta median %.2f, |.| base %.2f run %.2f'%(m.sum(),np.median(d[m,k]),np.median(abs(d[m,0])),np.median(abs(d[m,k]))))
    m=abs(d[:,0])<=1; print('  base right pairs %d: run |d eta| median %.2f'%(m.sum(),np.median(abs(d[m,k]))))
