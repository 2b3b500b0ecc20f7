"""The dense bed of benchmarks/scenes/bed_1M.yaml in Chrono DEM-Engine (DEME), for issue 19.

    python benchmarks/peers/deme_bed.py --spheres 1017368 --dt 5.6959e-6 --json OUT/deme_bed_1M.json

Same as splitcell's bed_1M where the two codes allow it: sphere count, material (E 10 MPa,
nu 0.3, restitution 0.5, friction 0.5, no rolling resistance), diameters 2 mm +-5% (uniform,
as five radius classes: DEME bakes one template per radius into its kernels), time step,
gravity, and the start (a jittered face-centred cubic lattice of pitch 1.02 d_max, settled for
the same 0.03 s before timing). What differs: DEME's container is a closed box of the
splitcell cell's floor area (side sqrt(pi) R_c) with plane walls, where splitcell has trimesh
walls and a turning disc with glued grains; both contact models are Hertz-Mindlin with
tangential history. DEME's GetNumContacts() counts its broad-phase pairs (margin-padded), not
touching pairs: reported as such, beside the kinetic energy and the bed height.

Facts on getting DEME to run offline are in ../shared/docs/peers.md: DEME reads its kernel
sources from site.getsitepackages()[0], so --site names the unpacked folder, put first.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import site
import subprocess
import sys
import time

import numpy as np


def gpu_memory_used_mib() -> float | None:
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=memory.used", "--format=csv,noheader,nounits"],
                             capture_output=True, text=True, timeout=20)
        return float(out.stdout.split()[0])
    except (OSError, ValueError, IndexError, subprocess.SubprocessError):
        return None


def fcc_lattice(n: int, side: float, pitch: float, rng: np.random.Generator) -> np.ndarray:
    """n sites of a face-centred cubic lattice (close-packed layers) filling a square of `side`
    from the floor up, jittered by 1% of the pitch (splitcell's fill: method hexagonal)."""
    a = pitch  # nearest-neighbour distance
    dz = a * math.sqrt(2.0 / 3.0)
    dy = a * math.sqrt(3.0) / 2.0
    half = side / 2.0 - a / 2.0
    pts = []
    k = 0
    while sum(len(p) for p in pts) < n:
        ox = (k % 3) * a / 2.0
        oy = (k % 3) * dy / 3.0
        ys = np.arange(-half + oy, half, dy)
        rows = []
        for j, y in enumerate(ys):
            xs = np.arange(-half + ox + (j % 2) * a / 2.0, half, a)
            rows.append(np.column_stack([xs, np.full_like(xs, y)]))
        layer = np.vstack(rows)
        z = a / 2.0 + k * dz
        pts.append(np.column_stack([layer, np.full(len(layer), z)]))
        k += 1
    x = np.vstack(pts)[:n]
    return x + rng.uniform(-0.01, 0.01, x.shape) * a


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spheres", type=int, default=1017368)
    ap.add_argument("--dt", type=float, default=5.6959e-6, help="time step, s (splitcell's bed_1M dt)")
    ap.add_argument("--diameter", type=float, default=0.002, help="mean diameter, m")
    ap.add_argument("--width", type=float, default=0.05, help="relative half-width of the uniform diameter spread")
    ap.add_argument("--classes", type=int, default=5, help="radius classes for the spread")
    ap.add_argument("--density", type=float, default=1200.0, help="kg/m^3")
    ap.add_argument("--container-diameter", type=float, default=0.48, help="splitcell cell diameter, m (box side sqrt(pi) R_c)")
    ap.add_argument("--settle-time", type=float, default=0.03, help="s before timing")
    ap.add_argument("--steps", type=int, default=2048, help="timed steps")
    ap.add_argument("--site", default=None, help="folder holding the unpacked deme and nvidia wheels")
    ap.add_argument("--json", required=True)
    a = ap.parse_args(argv)

    if a.site:
        sys.path.insert(0, a.site)
        site.getsitepackages = lambda *args, **kw: [a.site]
    t_import = time.perf_counter()
    import deme  # noqa: E402
    t_import = time.perf_counter() - t_import

    rng = np.random.default_rng(1)
    d_max = a.diameter * (1 + a.width)
    side = math.sqrt(math.pi) * a.container_diameter / 2.0
    x = fcc_lattice(a.spheres, side, 1.02 * d_max, rng)
    top = float(x[:, 2].max()) + d_max
    height = 2.0 * top

    mem0 = gpu_memory_used_mib()
    s = deme.DEMSolver([0])
    s.SetVerbosity("ERROR")
    mat = s.LoadMaterial({"E": 1.0e7, "nu": 0.3, "CoR": 0.5, "mu": 0.5, "Crr": 0.0})
    s.InstructBoxDomainDimension((-side / 2, side / 2), (-side / 2, side / 2), (0.0, height))
    s.InstructBoxDomainBoundingBC("all", mat)
    # radius classes: midpoints of equal-width bins of the uniform diameter spread
    edges = np.linspace(a.diameter * (1 - a.width), a.diameter * (1 + a.width), a.classes + 1)
    diam = 0.5 * (edges[1:] + edges[:-1])
    types = [s.LoadSphereType(a.density * math.pi / 6 * dd**3, dd / 2, mat) for dd in diam]
    cls = rng.integers(0, a.classes, a.spheres)
    s.AddClumps([types[c] for c in cls], x.tolist())
    s.SetGravitationalAcceleration([0.0, 0.0, -9.81])
    s.SetInitTimeStep(a.dt)
    s.SetMaxVelocity(3.0)
    t0 = time.perf_counter()
    s.Initialize()
    t_init = time.perf_counter() - t0
    mem1 = gpu_memory_used_mib()

    t0 = time.perf_counter()
    s.DoDynamicsThenSync(a.settle_time)
    t_settle = time.perf_counter() - t0
    # a short untimed stretch so the timed region starts in steady stepping
    s.DoDynamicsThenSync(64 * a.dt)
    t_start = s.GetSimTime()
    t0 = time.perf_counter()
    s.DoDynamicsThenSync(a.steps * a.dt)
    wall = time.perf_counter() - t0
    steps_done = (s.GetSimTime() - t_start) / a.dt
    contacts = s.GetNumContacts()
    mem2 = gpu_memory_used_mib()
    rec = {
        "benchmark": "peer_deme_bed",
        "code": "Chrono DEM-Engine (deme, PyPI)",
        "deme_version": getattr(deme, "__version__", None),
        "date": datetime.date.today().isoformat(),
        "device_name": subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"],
                                      capture_output=True, text=True).stdout.strip() or None,
        "spheres": a.spheres,
        "dt_s": a.dt,
        "box_side_m": side,
        "lattice_top_m": top,
        "radius_classes_m": (diam / 2).tolist(),
        "import_s": t_import,
        "initialize_s_incl_jit": t_init,
        "settle_time_s": a.settle_time,
        "settle_wall_s": t_settle,
        "timed_steps": steps_done,
        "wall_s": wall,
        "sphere_steps_per_s": a.spheres * steps_done / wall,
        "broadphase_pairs_at_end": contacts,
        "broadphase_pairs_per_sphere": 2.0 * contacts / a.spheres,
        "gpu_memory_used_mib": {"before": mem0, "after_initialize": mem1, "at_end": mem2},
        "device_bytes_per_sphere": ((mem2 - mem0) * 2**20 / a.spheres) if (mem0 is not None and mem2 is not None) else None,
    }
    with open(a.json, "w") as f:
        json.dump(rec, f, indent=1)
    print(json.dumps(rec, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
