"""Host cost of the drive loop's observers, per operation (issue 19): guard, series row, surface
profile row, measurement sample, on the scene's own Simulation on any device.

    python benchmarks/host_loop.py scenes/paper/rice34.yaml --device cuda:0 --json host_loop_rice34.json
    python benchmarks/host_loop.py scenes/paper/mustard.yaml --device cpu --repeat 10

Builds the scene through the Runner (fill.orientation forced to poured: the isotropic compaction
is skipped, it changes where the grains are, not what an observer costs), opens the run's own
writers (run.h5 in a temporary folder, asynchronous as in a run) with Runner._start, takes
--steps steps so the contact arrays are live, starts the drive, and then calls the loop's own
methods (Runner._guard, Runner._op_series, Runner._op_sample) --repeat times each, advancing the
step counter between calls (no dynamics: the cost of an observer does not depend on them). For
each operation: median and min wall ms, and what it asked of the device: kernel launches,
host reads (wp.array.numpy calls and their bytes: of a CUDA array a synchronising device->host
copy into fresh pageable memory, of a host array or on the CPU a view), wp.copy calls (State.host
on CUDA: into pinned buffers), explicit synchronisations, allocations (wp.zeros/full/empty). Writes JSON (--json) with the device's name and the git commit.

Operations (what Runner.run does at a due step):
  guard        every run.guard.every steps (50 by default)
  series row   every outputs.hdf5.series_every: the row's reductions, the cell's columns, h5.append
  profile row  a series row in the second half of the drive (adds SurfaceProfile.observe)
  sample       every measurements.sample_every while driven (grains, axes, lengths, Sampler.sample)
  row+sample   guard + series row with profile + sample at one step (every other row of the
               paper scenes' second half)
Per run: multiply by the counts of the run (docs: BENCHMARKS.md, open predictions).
--profile prints cProfile's top functions of each operation.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import json
import pstats
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import warp as wp
import yaml


class Counter:
    """Counts what the host asks of the device while installed (patched warp entry points)."""

    def __init__(self):
        self.c = {"launches": 0, "host_reads": 0, "host_read_bytes": 0, "copies": 0, "syncs": 0, "allocations": 0, "fills": 0}
        self._saved = []

    def _wrap(self, owner, name, key, nbytes=False):
        orig = getattr(owner, name)
        c = self.c

        def f(*a, **k):
            out = orig(*a, **k)
            c[key] += 1
            if nbytes and isinstance(out, np.ndarray):
                c["host_read_bytes"] += out.nbytes
            return out

        self._saved.append((owner, name, orig))
        setattr(owner, name, f)

    def __enter__(self):
        self._wrap(wp, "launch", "launches")
        self._wrap(wp, "copy", "copies")  # State.host on CUDA: device->host into pinned buffers
        self._wrap(wp.array, "numpy", "host_reads", nbytes=True)
        for name in ("synchronize", "synchronize_device", "synchronize_stream"):
            self._wrap(wp, name, "syncs")
        for name in ("zeros", "full", "empty", "ones"):
            self._wrap(wp, name, "allocations")
        for name in ("zero_", "fill_", "assign"):
            self._wrap(wp.array, name, "fills")
        return self

    def __exit__(self, *exc):
        for owner, name, orig in reversed(self._saved):
            setattr(owner, name, orig)
        self._saved.clear()


def load(path: str, sets: list[str]):
    """The scene with --set applied. Written out here rather than load_scene(path, sets) so that
    the before tree of an A/B (PYTHONPATH=<tree>/src, older than load_scene's overrides) runs too."""
    from splitcell.scene import parse_scene

    data = yaml.safe_load(Path(path).read_text())
    for item in sets:
        key, _, value = item.partition("=")
        d = data
        *head, last = key.split(".")
        for k in head:
            d = d.setdefault(k, {})
        d[last] = yaml.safe_load(value)
    return parse_scene(yaml.safe_dump(data), path)


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent).stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key (VALUE as YAML)")
    ap.add_argument("--steps", type=int, default=2, help="steps taken before timing (contacts live)")
    ap.add_argument("--repeat", type=int, default=20, help="calls of each operation")
    ap.add_argument("--json", help="output JSON")
    ap.add_argument("--profile", action="store_true", help="cProfile each operation, print the top functions")
    ap.add_argument("--ops", help="comma-separated subset of: guard, series row, profile row, sample, row+sample")
    a = ap.parse_args()

    wp.config.quiet = True
    from splitcell.runner import PHASE_DRIVE, Runner
    from splitcell.sweep import cpu_model

    sc = load(a.scene, a.set)
    sc.fill.orientation = "poured"  # the compaction is skipped (see the docstring)
    tmp = tempfile.TemporaryDirectory(prefix="host_loop_")
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        r = Runner(sc, Path(tmp.name) / "run", device=a.device, progress=False)
        lp = r._start(None)
    sim = r.sim
    sim.stepper.step(sim.state, sim.contacts, a.steps)
    wp.synchronize_device(sim.device)
    build_s = time.perf_counter() - t0
    # driven from here: the drive started one step ago, the profile's half of the drive on or off by t_end
    lp.phase = PHASE_DRIVE
    lp.t_drive = sim.state.time - sim.dt
    sim.start_drive(lp.t_drive)
    lp.drive_total = 10**9
    big = 10**12
    sched = lp.sched
    sched.sample_every = 1
    sched.series_every = 1
    guard = (sc.run.guard.max_overlap, lp.guard_speed)

    def advance():
        sim.state.step += 1
        sim.state.time = sim.state.step * sim.dt
        lp.target = sim.state.step
        return sim.state.step

    def op_guard():
        r._guard(advance(), *guard, lp)

    def op_row():
        s = advance()
        lp.t_end = s + big  # first half: no profile
        r._op_series(lp, s)

    def op_profile_row():
        s = advance()
        lp.t_end = s  # second half: the profile is observed
        r._op_series(lp, s)

    def op_sample():
        r._op_sample(lp, advance())

    def op_all():
        s = advance()
        lp.t_end = s
        r._guard(s, *guard, lp)
        r._op_series(lp, s)
        r._op_sample(lp, s)

    ops = {"guard": op_guard, "series row": op_row, "profile row": op_profile_row, "sample": op_sample,
           "row+sample": op_all}
    if lp.sampler is None:
        del ops["sample"], ops["row+sample"]
    if not sim.cell.surface_profile:
        del ops["profile row"]
    if a.ops:
        ops = {k: f for k, f in ops.items() if k in a.ops.split(",")}
    for f in ops.values():  # warm: modules loaded, the drive-start record and /measure attributes written
        f()
    out = {}
    for name, f in ops.items():
        ts = []
        with Counter() as cnt:
            for _ in range(a.repeat):
                t = time.perf_counter()
                f()
                ts.append(time.perf_counter() - t)
        per = {k: v / a.repeat for k, v in cnt.c.items()}
        out[name] = {"median_ms": 1e3 * float(np.median(ts)), "min_ms": 1e3 * float(np.min(ts)), **per}
        print(f"{name:12s} median {out[name]['median_ms']:8.3f} ms  min {out[name]['min_ms']:8.3f} ms  "
              f"launches {per['launches']:.0f}  host reads {per['host_reads']:.0f} ({per['host_read_bytes'] / 1e6:.3f} MB)  "
              f"copies {per['copies']:.0f}  syncs {per['syncs']:.0f}  allocations {per['allocations']:.0f}  fills {per['fills']:.0f}")
        if a.profile:
            pr = cProfile.Profile()
            pr.enable()
            for _ in range(a.repeat):
                f()
            pr.disable()
            s = io.StringIO()
            pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(12)
            out[name]["profile"] = s.getvalue()
            print(s.getvalue())
    with contextlib.redirect_stdout(io.StringIO()):
        r._close(lp)
    m = sim.model
    rec = {
        "scene": sc.name, "set": a.set, "device": f"{sim.device} ({wp.get_device(sim.device).name})",
        "host_cpu": cpu_model(), "commit": git_commit(), "spheres": m.sphere_count, "clumps": m.clump_count, "grains": sim.grain_count,
        "splitcell": str(Path(__import__("splitcell").__file__).parent), "repeat": a.repeat, "build_s": build_s, "ops": out,
        "note": "per call of each operation; fill.orientation forced to poured; no dynamics between calls",
    }
    if a.json:
        Path(a.json).write_text(json.dumps(rec, indent=1))
        print("wrote", a.json)
    tmp.cleanup()


if __name__ == "__main__":
    main()
