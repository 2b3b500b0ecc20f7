"""Time to result: one whole scene through the normal runner (as `splitcell run`), by phase.

    python benchmarks/time_to_result.py scenes/paper/rice34.yaml --out runs/ttr_rice34 [--device cuda:0]
    python benchmarks/time_to_result.py tests/data/tiny_rice.yaml --device cpu --out /tmp/ttr \\
        --set outputs.vtk.every=null --set measurements.order=true

Runs the scene into --out, then writes (--json, default OUT/time_to_result.json) the wall time
from the start of this process (imports and Warp start included), the runner's phases
(summary.json "timings_s": setup/fill, preflight, first step = compile and graph capture,
settle, drive transient, drive steady window, sampling, outputs, analysis, picture), and
theta_av and S of the surface and bulk layers with their standard errors from results.json,
with the device name. --set KEY=VALUE (repeatable) overrides a scene key (VALUE read as YAML).
--wall-profile FILE: where the main thread's wall time went, per Python function (GPU waits
charged to the caller; benchmarks/wall_sampler.py).
"""

from __future__ import annotations

import time

T0 = time.perf_counter()

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
from pathlib import Path  # noqa: E402

import warp as wp  # noqa: E402
import sys  # noqa: E402

from splitcell.runner import Runner, resolve_device  # noqa: E402
from splitcell.scene import SceneError, load_scene  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--device", help="cpu, cuda or cuda:N (default: the scene's device)")
    ap.add_argument("--out", help="run folder (default runs/ttr_<scene name>)")
    ap.add_argument("--json", help="output JSON (default OUT/time_to_result.json)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key (VALUE as YAML)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--wall-profile", metavar="FILE", help="sample the main thread's stack every 5 ms during the run "
                    "(benchmarks/wall_sampler.py) and write the wall-time shares per function (self, inclusive) to FILE")
    a = ap.parse_args()
    cache = os.environ.get("WARP_CACHE_PATH")
    cold = cache is not None and not any(Path(cache).glob("**/*.*"))  # an empty cache: every kernel compiles
    try:
        scene = load_scene(a.scene, a.set)  # --set as `splitcell run --set`
    except SceneError as exc:  # the CLI's convention: the problems on stderr, exit status 2
        print(exc, file=sys.stderr)
        sys.exit(2)
    out = Path(a.out or f"runs/ttr_{scene.name}")
    device = resolve_device(a.device or scene.device)
    if a.wall_profile:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from wall_sampler import WallSampler

        with WallSampler() as ws:
            summary = Runner(scene, out, device=device, progress=not a.quiet).run()
        prof = ws.report(top=40)
        prof.update(scene=scene.name, device_name=wp.get_device(device).name, date=datetime.date.today().isoformat())
        Path(a.wall_profile).write_text(json.dumps(prof, indent=1))
    else:
        summary = Runner(scene, out, device=device, progress=not a.quiet).run()
    total = time.perf_counter() - T0
    results = json.loads((out / "results.json").read_text()) if (out / "results.json").is_file() else {}

    def q(sec: str, key: str):
        v = (results.get(sec) or {}).get(key)
        return v if isinstance(v, dict) else None

    rec = {
        "benchmark": "time_to_result",
        "scene": scene.name,
        "device": device,
        "device_name": wp.get_device(device).name,
        "date": datetime.date.today().isoformat(),
        "process_wall_s": total,
        "kernel_cache": "cold (empty WARP_CACHE_PATH)" if cold else "as found (warm unless this is a fresh machine)",
        "stepping": summary.get("stepping"),
        "startup_s (imports, Warp init)": total - summary["timings_s"]["total_s"],
        "phases_s": summary["timings_s"]["phases"],
        "steps": summary["steps"],
        "sphere_steps_per_s (loop)": summary["sphere_steps_per_s"],
        "surface_theta_av_deg": q("surface", "theta_av_deg"),
        "surface_S": q("surface", "S"),
        "bulk_theta_av_deg": q("bulk", "theta_av_deg"),
        "bulk_S": q("bulk", "S"),
    }
    dst = Path(a.json) if a.json else out / "time_to_result.json"
    dst.write_text(json.dumps(rec, indent=2))
    print(json.dumps(rec, indent=2))


if __name__ == "__main__":
    main()
