"""Issue 15 probe (benchmarks/i15): see the header of the scenes here."""
import sys, h5py, numpy as np
from splitcell.frames import bulk_region
run, d, rc = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
f = h5py.File(f'{run}/run.h5', 'r')
vs = f['measure/fields/volume_sum'][:]; zs = f['measure/rows/surface_height'][:]; g = f['measure/rows/strain'][:]
nr, nz = vs.shape[1:]
phi = []
for i in range(len(zs)):
    _, sel, vol = bulk_region(nr, nz, d / 2, d, d, rc, zs[i]); phi.append(vs[i][sel].sum() / vol)
phi = np.array(phi)
edges = [0, 0.05, 0.1, 0.2, 0.3, 0.45, 0.7, 1.0, 1.5, 2, 3, 4]
print(run, "rows", len(phi), "max nominal strain", g.max().round(3), "z_s", zs[0].round(4), zs[-1].round(4))
print("  phi_bulk by nominal strain (measure/rows/strain): " + "; ".join(f"{a}-{b}: {phi[(g>=a)&(g<b)].mean():.4f}" for a, b in zip(edges[:-1], edges[1:]) if ((g>=a)&(g<b)).any()))
