"""Issue 15 probe (benchmarks/i15): see the header of the scenes here."""
import sys, h5py, numpy as np
run, H, Rp, om = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
ref = sys.argv[5] if len(sys.argv) > 5 else None  # nominal-strain window for M_inf, "a-b"
f = h5py.File(f'{run}/run.h5', 'r')
t = f['series/time'][:]; M = f['series/drive_torque'][:]; L = f['series/angular_momentum_z'][:]; ph = f['series/phase'][:]
mo = f['series/max_overlap_ratio'][:]; om_d = f['series/disc_omega'][:]
i0 = np.argmax(np.abs(om_d) > 0) - 1  # the last row before the disc moves
t0 = t[i0]
dL = np.r_[np.nan, np.diff(L) / np.diff(t)]
Mc = M - dL
ang = f['series/disc_angle'][:]
g = ang * Rp / H  # nominal strain from the disc angle
sel = np.arange(len(t)) > i0
print(run, f"drive from t {t0:.4f}; rows {sel.sum()}; nominal strain reached {g.max():.2f}; max overlap/d first > 0.03 at strain {g[sel][np.argmax(mo[sel] > 0.03)] if (mo[sel] > 0.03).any() else None}")
a, b = map(float, ref.split('-'))
w = sel & (g >= a) & (g < b) & (mo < 0.03)
minf = np.nanmean(Mc[w])
edges = [0, 0.1, 0.25, 0.5, 1, 1.5, 2, 3]
print(f"  M_inf := mean of M - dL/dt over nominal strain {ref} ({w.sum()} rows): {minf:.4g} N m; by nominal strain: " + "; ".join(
    f"{a}-{b}: {np.nanmean(Mc[sel & (g>=a)&(g<b)&(mo<0.03)])/minf:.2f}" for a, b in zip(edges[:-1], edges[1:]) if (sel & (g>=a)&(g<b)&(mo<0.03)).any()))
