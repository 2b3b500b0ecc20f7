"""CPU (or any device) step time of a scene in the settling phase: the pay-for-use check of the
periodic (Couette) kernels on split-bottom scenes. Usage: python benchmarks/step_time.py SCENE [--steps N]"""

import argparse
import json
import time

from splitcell.scene import load_scene
from splitcell.simulation import Simulation


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("scene")
    p.add_argument("--steps", type=int, default=2048)
    p.add_argument("--warm", type=int, default=4096, help="steps before timing (settling into contact)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--device", default="cpu")
    a = p.parse_args()
    sim = Simulation(load_scene(a.scene), a.device)
    sim.stepper.step(sim.state, sim.contacts, a.warm)  # compile, capture, settle into contact
    times = []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        sim.stepper.step(sim.state, sim.contacts, a.steps)
        times.append((time.perf_counter() - t0) / a.steps)
    print(json.dumps({"scene": a.scene, "spheres": sim.model.sphere_count, "device": a.device,
                      "step_s_min": min(times), "step_s_all": times}))


if __name__ == "__main__":
    main()
