"""Host time of a scene without its dynamics (issue 19): the layout (scene file -> Layout: glued
layers, random insertion) with a hash of it, and optionally (--sample) the host work of one
measurement sample and one surface-profile row on the inserted cloud (Simulation on the CPU:
grains(), grain_axes(), grain_lengths(), Sampler.sample; SurfaceProfile.observe) with a hash of
what they produce. CPU only; run it with PYTHONPATH=<other tree>/src to time another tree.

    python benchmarks/host_time.py scenes/paper/rice34.yaml [--sample]
"""

import argparse
import hashlib
import time

import numpy as np


def layout_hash(lay) -> str:
    h = hashlib.sha256()
    for a in (lay.x, lay.radius, lay.kind):
        h.update(np.ascontiguousarray(a).tobytes())
    if lay.bodies is not None:
        for a in (lay.bodies.x, lay.bodies.q, lay.bodies.template_id):
            h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr((lay.cloud_top, lay.container_height)).encode())
    return h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--sample", action="store_true", help="also time one sample and one profile row")
    a = ap.parse_args()
    from splitcell import simulation
    from splitcell.scene import load_scene

    sc = load_scene(a.scene)
    t, w = time.process_time(), time.perf_counter()
    lay = simulation.layout(sc)
    print(f"layout: {time.perf_counter() - w:.2f} s wall, {time.process_time() - t:.2f} s CPU; "
          f"{len(lay.x)} spheres, {0 if lay.bodies is None else len(lay.bodies.x)} clumps; hash {layout_hash(lay)}")
    if not a.sample:
        return
    import warp as wp

    wp.config.quiet = True
    from splitcell.runner import SurfaceProfile

    sim = simulation.Simulation(sc, "cpu", lay)
    samp = sim.cell.sampler(sc, sim)
    h = hashlib.sha256()

    class H5:
        def append_table(self, name, step, d, units):
            for k in sorted(d):
                h.update(np.ascontiguousarray(np.asarray(d[k])).tobytes())

    h5 = H5()
    prof = SurfaceProfile(sim.cell.profile_radius(sc), sc.particles.diameter)
    jitter = np.random.default_rng(0).normal(0, 0.01, sim.grains()[1].shape)  # the cloud is at rest

    def one_sample():
        x, v = sim.grains()
        samp.sample(h5, 0, 0.0, 0.0, x, v + jitter, sim.grain_axes(), sim.grain_lengths())

    def one_row():
        x, v = sim.grains()
        prof.observe(x, v + jitter)

    for name, f in (("sample (grains, axes, lengths, Sampler.sample)", one_sample),
                    ("profile row (grains, SurfaceProfile.observe)", one_row)):
        f()
        ts = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(10):
                f()
            ts.append((time.perf_counter() - t0) / 10)
        print(f"{name}: median {1e3 * np.median(ts):.2f} ms, min {1e3 * min(ts):.2f} ms")
    print("hash of the samples", h.hexdigest()[:16], "of the profile",
          hashlib.sha256(prof.sum.tobytes() + prof.count.tobytes()).hexdigest()[:16])


if __name__ == "__main__":
    main()
