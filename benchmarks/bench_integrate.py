"""The integration kernel alone (kernels/integrate.py, plain variant) on n free spheres: the part
of a step that the two-float positions (issue 16) make read and write more. Prints and writes JSON
with the device name: best and median of --reps launches.

    python benchmarks/bench_integrate.py --device cuda:0 --n 4000000 --json out.json

Runs on trees before issue 16 too (the kernel's arguments are read from its signature), so a
before/after pair can be timed on the same machine.
"""

from __future__ import annotations

import argparse
import inspect
import json
import time
from pathlib import Path

import numpy as np
import warp as wp


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    wp.config.quiet = True
    wp.init()
    from splitcell.kernels.integrate import make_integrate

    k = make_integrate(False)
    n, dev = a.n, a.device
    rng = np.random.default_rng(0)
    with wp.ScopedDevice(dev):
        vec = lambda v: wp.array(v.astype(np.float32), dtype=wp.vec3)  # noqa: E731
        zero = lambda: wp.zeros(n, dtype=wp.vec3)  # noqa: E731
        names = list(inspect.signature(k.func).parameters)
        two_float = "x_lo" in names
        args = dict(
            x=vec(rng.uniform(-0.14, 0.14, (n, 3))), x_lo=zero(), v=vec(rng.normal(0, 1e-3, (n, 3))), w=zero(),
            force=zero(), torque=zero(), inv_mass=wp.ones(n, dtype=float), inv_inertia=wp.ones(n, dtype=float),
            kind=wp.zeros(n, dtype=wp.int32), x_glued=zero(), gravity=wp.vec3(0.0, 0.0, -9.81), dt=9e-6,
            disc_pose=wp.zeros(2, dtype=wp.vec4 if two_float else wp.vec2), pose_index=1,
            torque_acc=wp.zeros(n, dtype=float), x_ref=zero(), half_skin=1.0, rebuild=wp.zeros(1, dtype=wp.int32),
            steps_done=wp.zeros(1, dtype=wp.int32), box=wp.vec3(0.0), plate=wp.zeros(1, dtype=wp.float64),
        )
        inputs = [args[name] for name in names]
        wp.launch(k, dim=n, inputs=inputs)
        wp.synchronize_device(dev)
        times = []
        for _ in range(a.reps):
            t0 = time.perf_counter()
            wp.launch(k, dim=n, inputs=inputs)
            wp.synchronize_device(dev)
            times.append(time.perf_counter() - t0)
    rec = {
        "benchmark": "bench_integrate", "device": dev, "device_name": wp.get_device(dev).name, "spheres": n,
        "two_float_positions": two_float, "reps": a.reps, "best_s": min(times), "median_s": float(np.median(times)),
        "spheres_per_s_best": n / min(times),
    }
    print(json.dumps(rec, indent=2))
    if a.json:
        Path(a.json).write_text(json.dumps(rec, indent=2))


if __name__ == "__main__":
    main()
