"""Disc roughness: how fast the grains above the disc turn, smooth against glued.

    python benchmarks/validate_roughness.py [--device cpu] [--json benchmarks/results/roughness.json]

Runs scenes/quick.yaml three times: a smooth disc (bare mesh, friction 0.5), the default glued
disc, and a glued disc with a glued static ring as well (checks that grains do not wedge at the
split: bounded overlap, finite torque). Reports omega/Omega of the free grains in the bottom
layer (centres below 1.5 d) and at the surface over the inner half of the disc, averaged over
the second half of the drive, and the maximum overlap. The glued ring is run with its default
bare band of one diameter next to the split and without it.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import h5py
import numpy as np

from splitcell.runner import Runner
from splitcell.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]


def bottom_ratio(out: Path, scene) -> float:
    """omega/Omega of free grains with centres below 1.5 d and r < R_p/2, final snapshot."""
    with h5py.File(out / "run.h5") as f:
        x = f["snapshots/final/position"][...]
        v = f["snapshots/final/velocity"][...]
        kind = f["static/kind"][...]
    d = scene.particles.diameter
    r = np.hypot(x[:, 0], x[:, 1])
    sel = (kind == 0) & (x[:, 2] < 1.5 * d) & (r < 0.25 * scene.geometry.disc_diameter) & (r > d)
    om = (x[sel, 0] * v[sel, 1] - x[sel, 1] * v[sel, 0]) / r[sel] ** 2
    return float(np.mean(om) / scene.drive.omega), int(sel.sum())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--only", help="comma-separated case names")
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "roughness.json"))
    a = ap.parse_args()
    base = (ROOT / "scenes" / "quick.yaml").read_text().replace("    every: 0.02                # s", "    every: null")
    cases = {
        "smooth_disc": base.replace("disc_roughness: glued", "disc_roughness: smooth"),
        "glued_disc": base,
        "glued_disc_and_ring_no_clearance": base.replace(
            "ring_roughness: smooth", "ring_roughness: glued\n  ring_glue_clearance: 0.0"
        ),
        "glued_disc_and_ring": base.replace("ring_roughness: smooth", "ring_roughness: glued"),
    }
    rec = {"benchmark": "disc_roughness", "scene": "quick", "device": a.device, "cases": {}}
    only = set(a.only.split(",")) if a.only else set(cases)
    for name, text in cases.items():
        if name not in only:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "s.yaml"
            p.write_text(text)
            scene = load_scene(p)
            s = Runner(scene, Path(tmp) / "out", device=a.device, progress=False).run()
            bottom, n_bottom = bottom_ratio(Path(tmp) / "out", scene)
        rec["device_name"] = s["device"]
        rec["cases"][name] = {
            "bottom_omega_over_Omega": bottom,
            "bottom_grains": n_bottom,
            "surface_inner_omega_over_Omega": s["surface_omega_over_Omega"]["inner"],
            "surface_outer_omega_over_Omega": s["surface_omega_over_Omega"]["outer"],
            "drive_torque_Nm": s["drive_torque_Nm"],
            "max_overlap_ratio": s["max_overlap_ratio"],
            "wall_s": s["wall_s"],
        }
        print(name, json.dumps(rec["cases"][name]))
    Path(a.json).write_text(json.dumps(rec, indent=2))


if __name__ == "__main__":
    main()
