"""Which operations a CUDA graph with conditional nodes accepts (issue 7: graph replay).

Each probe captures a small graph with wp.capture_if around one kind of operation, launches it
three times and checks the result; each runs in its own process (a failed instantiation can
leave a CUDA error latched). Writes one JSON record:

    python benchmarks/graph_probe.py --json graph_probe.json

Probes: kernel, copy (device-to-device), zero (memset), sort (wp.utils.radix_sort_pairs),
hashgrid (HashGrid.build) inside a conditional body, hashgrid_plain (outside any conditional),
and the Stepper's two graph modes on tests/data/tiny.yaml (stepper_full, stepper_split),
each compared with eager stepping.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

PROBES = ["kernel", "copy", "zero", "sort", "hashgrid", "hashgrid_plain", "stepper_full", "stepper_split"]
REPO = Path(__file__).resolve().parents[1]


@wp.kernel
def _add_one(a: wp.array(dtype=wp.int32)):
    i = wp.tid()
    a[i] = a[i] + 1


def _primitive(name: str, device: str) -> str:
    n = 4096
    cond = wp.ones(1, dtype=wp.int32, device=device)
    a = wp.zeros(n, dtype=wp.int32, device=device)
    b = wp.full(n, 7, dtype=wp.int32, device=device)
    keys = wp.array(np.arange(2 * n, dtype=np.int32)[::-1].copy(), device=device)
    vals = wp.zeros(2 * n, dtype=wp.int32, device=device)
    pts = wp.array(np.random.default_rng(0).random((n, 3), dtype=np.float32), dtype=wp.vec3, device=device)
    grid = wp.HashGrid(16, 16, 16, device=device)
    grid.build(pts, 0.1)  # reserves its memory outside the capture
    wp.load_module(_add_one.module, device=device)
    body = {
        "kernel": lambda: wp.launch(_add_one, dim=n, inputs=[a], device=device),
        "copy": lambda: wp.copy(a, b),
        "zero": lambda: a.zero_(),
        "sort": lambda: wp.utils.radix_sort_pairs(keys, vals, n),
        "hashgrid": lambda: grid.build(pts, 0.1),
        "hashgrid_plain": lambda: grid.build(pts, 0.1),
    }[name]
    wp.synchronize_device(device)
    with wp.ScopedCapture(device=device, force_module_load=False) as cap:
        if name == "hashgrid_plain":
            body()
        else:
            wp.capture_if(cond, on_true=body)
    for _ in range(3):
        wp.capture_launch(cap.graph)
    wp.synchronize_device(device)
    if name == "kernel":
        assert int(a.numpy()[0]) == 3, a.numpy()[:4]
    elif name == "copy":
        assert int(a.numpy()[0]) == 7
    return "ok"


def _stepper(mode: str, device: str) -> str:
    from splitcell.scene import load_scene
    from splitcell.simulation import Simulation

    scene = load_scene(REPO / "tests" / "data" / "tiny.yaml")
    a = Simulation(scene, device, graphs=False)
    a.start_drive(0.0)
    a.stepper.step(a.state, a.contacts, 300)
    b = Simulation(scene, device, a.layout, graphs=True)
    b.stepper.graph_mode = mode
    b.start_drive(0.0)
    for k in a.state.arrays:
        getattr(b.state, k).assign(getattr(a.state, k).numpy())
    for k in a.contacts.arrays:
        getattr(b.contacts, k).assign(getattr(a.contacts, k).numpy())
    b.state.step, b.state.time = a.state.step, a.state.time
    a.contacts.rebuild.fill_(1)
    b.contacts.rebuild.fill_(1)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a fallback to eager stepping is a failure here
        b.stepper.step(b.state, b.contacts, 500)
    a.stepper.step(a.state, a.contacts, 500)
    dx = float(np.max(np.abs(a.state.x.numpy() - b.state.x.numpy())))
    return f"ok: max |x_graph - x_eager| = {dx:.3g} m, builds {b.contacts.builds}"


def child(name: str, device: str) -> None:
    wp.config.quiet = True
    wp.init()
    t0 = time.perf_counter()
    try:
        msg = _stepper(name.split("_", 1)[1], device) if name.startswith("stepper") else _primitive(name, device)
        rec = {"probe": name, "ok": True, "message": msg}
    except Exception as exc:  # noqa: BLE001 - the record says what failed
        rec = {"probe": name, "ok": False, "message": f"{type(exc).__name__}: {exc}"}
    rec["wall_s"] = time.perf_counter() - t0
    print("PROBE " + json.dumps(rec))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--json", help="output JSON path")
    ap.add_argument("--only", nargs="*", choices=PROBES)
    ap.add_argument("--child", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        child(a.child, a.device)
        return
    wp.config.quiet = True
    wp.init()
    dev = wp.get_device(a.device)
    rows = []
    for name in a.only or PROBES:
        p = subprocess.run(
            [sys.executable, __file__, "--child", name, "--device", a.device],
            capture_output=True, text=True, timeout=600,
        )
        line = [ln for ln in p.stdout.splitlines() if ln.startswith("PROBE ")]
        rec = json.loads(line[-1][6:]) if line else {"probe": name, "ok": False, "message": (p.stderr or p.stdout)[-800:]}
        rows.append(rec)
        print(f"{name:15s} {'ok ' if rec['ok'] else 'FAIL'} {rec['message'][:300]}", flush=True)
    out = {
        "benchmark": "graph_probe", "device": a.device, "device_name": dev.name,
        "date": datetime.date.today().isoformat(), "warp_version": wp.config.version,
        "conditional_graphs": bool(dev.is_cuda and wp.is_conditional_graph_supported()), "probes": rows,
    }
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
