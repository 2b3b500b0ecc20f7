"""Throughput of the sphere DEM on a scene: sphere-steps per second after warm-up.

    python benchmarks/bench_throughput.py scenes/mustard.yaml --steps 2000 --device cuda:0

Builds the scene (fill included), lets the cloud settle for `--settle-time` s into a dense bed,
starts the disc, then times `--steps` steps with wp.synchronize() around them. Writes a JSON record (device name,
counts, timings, memory) to benchmarks/results/ or --json.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import time
from pathlib import Path

import numpy as np
import warp as wp

from splitcell.scene import load_scene
from splitcell.simulation import Simulation


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--device", default="cuda:0" if wp.is_cuda_available() else "cpu")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--settle-time", type=float, default=0.15, help="untimed settling before timing, s")
    ap.add_argument("--json", help="output JSON path")
    a = ap.parse_args()
    wp.config.quiet = True
    wp.init()
    scene = load_scene(a.scene)
    t0 = time.perf_counter()
    sim = Simulation(scene, a.device)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.stepper.step(sim.state, sim.contacts, 1)
    wp.synchronize()
    t_compile = time.perf_counter() - t0
    settle_steps = int(a.settle_time / sim.dt)
    t0 = time.perf_counter()
    sim.stepper.step(sim.state, sim.contacts, settle_steps)
    wp.synchronize()
    t_settle = time.perf_counter() - t0
    sim.start_drive(sim.state.time)  # the disc turns during the timed steps
    builds0 = sim.contacts.builds
    t0 = time.perf_counter()
    sim.stepper.step(sim.state, sim.contacts, a.steps)
    wp.synchronize()
    wall = time.perf_counter() - t0
    n = sim.model.sphere_count
    contacts = int(np.sum(sim.contacts.pair_count.numpy())) // 2 + int(np.sum(sim.contacts.wall_count.numpy()))
    dev = wp.get_device(a.device)
    rec = {
        "benchmark": "throughput",
        "scene": scene.name,
        "device": a.device,
        "device_name": dev.name,
        "host": platform.node(),
        "date": datetime.date.today().isoformat(),
        "spheres": n,
        "free_spheres": sim.model.free_count,
        "dt_s": sim.dt,
        "timed_steps": a.steps,
        "untimed_steps": settle_steps + 1,
        "settle_wall_s": t_settle,
        "wall_s": wall,
        "sphere_steps_per_s": n * a.steps / wall,
        "steps_per_s": a.steps / wall,
        "neighbour_builds_in_timed": sim.contacts.builds - builds0,
        "neighbour_capacity": sim.contacts.capacity,
        "contacts_at_end": contacts,
        "build_s": t_build,
        "first_step_s_incl_compile": t_compile,
    }
    if dev.is_cuda:
        rec["mempool_used_bytes"] = int(wp.get_mempool_used_mem_high(dev)) if hasattr(wp, "get_mempool_used_mem_high") else None
    out = Path(a.json) if a.json else Path(__file__).parent / "results" / f"throughput_{scene.name}_{a.device.replace(':', '')}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rec, indent=2))
    print(json.dumps(rec, indent=2))


if __name__ == "__main__":
    main()
