import numpy as np,sys,json
for f in sys.argv[1:]:
  rows=[l.split() for l in open(f)]
  a=np.array([[float(x) for x in r[3:]] for r in rows])
  t=a[:,0:3]; s=a[:,3:6]; c=a[:,6:9]
  def err(e):
    dm=e[:,0]-t[:,0]; dn=e[:,1]-t[:,1]; dl=np.log(e[:,2])-np.log(t[:,2])
    return np.sqrt((dm**2).mean()),np.sqrt((dn**2).mean()),np.sqrt((dl**2).mean()), np.median(np.abs(dm)),np.median(np.abs(dl))
  print(f)
  print('  silhouette fit: rms mu %.3f nu %.3f loglam %.3f | med|dmu| %.3f med|dloglam| %.3f'%err(s))
  print('  canonical     : rms mu %.3f nu %.3f loglam %.3f | med|dmu| %.3f med|dloglam| %.3f'%err(c))
  print('  identity      : rms mu %.3f nu %.3f loglam %.3f | med|dmu| %.3f med|dloglam| %.3f'%err(np.tile([0,0,1.0],(len(t),1))))
