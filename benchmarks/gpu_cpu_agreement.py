"""GPU results equal CPU results within float32 tolerance on a small scene.

    python benchmarks/gpu_cpu_agreement.py [--json out.json]

The tiny test cell settles on the CPU until its grains are in dense contact (with the disc
turning); the whole state (positions, velocities, springs, neighbour lists) is copied to the
GPU; both devices then take the same 50 steps. Contact dynamics amplifies rounding
differences, so we report the gap after 1, 10 and 50 steps relative to d and to the velocity
scale; float32 rounding alone gives ~1e-7 relative after one step.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import warp as wp

from splitcell.scene import load_scene
from splitcell.simulation import Simulation

TINY = Path(__file__).resolve().parents[1] / "tests" / "data" / "tiny.yaml"


def copy_into(src: Simulation, dst: Simulation) -> None:
    for k in src.state.arrays:
        setattr(dst.state, k, wp.array(getattr(src.state, k).numpy(), dtype=getattr(src.state, k).dtype, device=dst.device))
    dst.contacts.capacity = src.contacts.capacity
    for k in src.contacts.arrays:
        a = getattr(src.contacts, k)
        setattr(dst.contacts, k, wp.array(a.numpy(), dtype=a.dtype, device=dst.device))
    dst.state.step, dst.state.time = src.state.step, src.state.time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    a = ap.parse_args()
    wp.init()
    if not wp.is_cuda_available():
        raise SystemExit("no CUDA device")
    scene = load_scene(TINY)
    cpu = Simulation(scene, "cpu")
    cpu.start_drive(0.0)
    cpu.stepper.step(cpu.state, cpu.contacts, 4000)
    gpu = Simulation(scene, "cuda:0", cpu.layout)
    gpu.start_drive(0.0)
    copy_into(cpu, gpu)
    d = scene.particles.diameter
    rec = {"benchmark": "gpu_cpu_agreement", "device_name": wp.get_device("cuda:0").name, "scene": scene.name}
    done = 0
    for n in (1, 10, 50):
        cpu.stepper.step(cpu.state, cpu.contacts, n - done)
        gpu.stepper.step(gpu.state, gpu.contacts, n - done)
        done = n
        xc, xg = cpu.state.positions(), gpu.state.positions()
        vc, vg = cpu.state.v.numpy(), gpu.state.v.numpy()
        v_scale = float(np.max(np.linalg.norm(vc, axis=1)))
        rec[f"after_{n}"] = {
            "max_dx_over_d": float(np.max(np.abs(xc - xg)) / d),
            "max_dv_over_vmax": float(np.max(np.abs(vc - vg)) / v_scale),
            "contacts_cpu": int(cpu.contacts.pair_count.numpy().sum()),
            "contacts_gpu": int(gpu.contacts.pair_count.numpy().sum()),
        }
    print(json.dumps(rec, indent=2))
    if a.json:
        Path(a.json).write_text(json.dumps(rec, indent=2))


if __name__ == "__main__":
    main()
