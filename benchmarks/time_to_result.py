"""Time to result: one whole scene through the normal runner (as `splitcell run`), timed by phase.

    python benchmarks/time_to_result.py scenes/paper/rice34.yaml --out runs/ttr_rice34 [--device cuda:0]
    python benchmarks/time_to_result.py tests/data/tiny_rice.yaml --device cpu --out /tmp/ttr \\
        --set outputs.vtk.every=null --set measurements.shear_zone=true --set measurements.order=true

Runs the scene with splitcell.runner.Runner into --out (run.h5, summary.json, results.json), then
reports the total wall time, the phases, and theta_av (surface and bulk layers, value and error)
from results.json, as JSON (--json, default OUT/time_to_result.json) with the device name.

The runner records only the wall time of its step loop (summary.json "wall_s"). The other phases
are measured here from the outside, without changing the runner: timing wrappers are put around
public functions the runner calls (splitcell.simulation.layout, Simulation.__init__,
stability.preflight, HDF5Writer, Sampler.sample, checkpoint.save, analysis.analyze_run,
export.render_png) and around the run's Stepper.step. Each wrapped step call ends with
wp.synchronize() (the runner reads results back after nearly every call anyway), and the first
call is split into 1 step (kernel compile or cache load + one step) and the rest. Steps are
booked to settling or driving by whether the disc has been started (stepper.drive.t_start), and
driven steps to before or inside the steady window (the last measurements.steady_fraction of the
driven time, as the analysis takes it). Wrappers that are missing (renamed code) are skipped and
listed in "hooks_missing".

--set KEY=VALUE (repeatable) overrides a scene key before validation (VALUE read as YAML), e.g.
to switch off VTK on a machine without pyvista or to add measurements to a test scene.
"""

from __future__ import annotations

import time

T_IMPORT0 = time.perf_counter()

import argparse  # noqa: E402
import datetime  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
from pathlib import Path  # noqa: E402

import warp as wp  # noqa: E402
import yaml  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


class Timers:
    """Named wall-time accumulators with call counts."""

    def __init__(self):
        self.s: dict[str, float] = {}
        self.n: dict[str, int] = {}
        self.missing: list[str] = []

    def add(self, name: str, dt: float) -> None:
        self.s[name] = self.s.get(name, 0.0) + dt
        self.n[name] = self.n.get(name, 0) + 1

    def wrap(self, name: str, fn):
        @functools.wraps(fn)
        def inner(*args, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kw)
            finally:
                self.add(name, time.perf_counter() - t0)

        return inner

    def patch(self, obj, attr: str, name: str) -> None:
        """Replace obj.attr by a timed wrapper (module function, class method or instance method)."""
        fn = getattr(obj, attr, None)
        if fn is None:
            self.missing.append(f"{getattr(obj, '__name__', type(obj).__name__)}.{attr}")
            return
        setattr(obj, attr, self.wrap(name, fn))

    def table(self) -> dict:
        return {k: {"s": self.s[k], "calls": self.n[k]} for k in sorted(self.s)}


def set_key(data: dict, dotted: str, value) -> None:
    keys = dotted.split(".")
    d = data
    for k in keys[:-1]:
        if not isinstance(d.get(k), dict):
            d[k] = {}
        d = d[k]
    d[keys[-1]] = value


def git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


class StepLog:
    """Wraps a Stepper's step: syncs after each call, records (phase, t_before, t_after, n, wall, t_wall_start)."""

    def __init__(self, sim):
        self.sim = sim
        self.calls: list[tuple] = []
        self.first_step_s = None
        orig = sim.stepper.step

        def step(state, contacts, n=1):
            drive = getattr(sim.stepper, "drive", None)
            driven = drive is not None and math.isfinite(getattr(drive, "t_start", math.inf))
            if self.first_step_s is None and n > 1:
                t0 = time.perf_counter()
                orig(state, contacts, 1)
                wp.synchronize()
                self.first_step_s = time.perf_counter() - t0
                self.calls.append((int(driven), None, None, 1, self.first_step_s, t0, True))
                n -= 1
            elif self.first_step_s is None:
                self.first_step_s = -1.0  # set below
            tb = state.time
            t0 = time.perf_counter()
            orig(state, contacts, n)
            wp.synchronize()
            w = time.perf_counter() - t0
            if self.first_step_s == -1.0:
                self.first_step_s = w
            self.calls.append((int(driven), tb, state.time, n, w, t0, False))

        sim.stepper.step = step


def phase_times(log: StepLog, summary: dict, steady_fraction: float, t_run_end: float) -> dict:
    """Split the stepping wall time into settle / drive before the steady window / steady window."""
    t_drive = summary.get("drive_start_s")
    t_end = summary.get("end_time_s")
    t_steady = None
    if t_drive is not None and t_end is not None and math.isfinite(t_drive):
        t_steady = t_drive + (1.0 - steady_fraction) * (t_end - t_drive)
    out = {
        "settle": {"step_s": 0.0, "steps": 0, "wall_s": None},
        "drive_before_steady": {"step_s": 0.0, "steps": 0, "wall_s": None},
        "drive_steady_window": {"step_s": 0.0, "steps": 0, "wall_s": None},
    }
    starts: dict[str, float] = {}
    for driven, tb, _ta, n, w, t0, first in log.calls:
        if not driven:
            key = "settle"
        elif t_steady is not None and tb is not None and tb >= t_steady - 1e-12:
            key = "drive_steady_window"
        else:
            key = "drive_before_steady"
        out[key]["step_s"] += w
        out[key]["steps"] += n
        starts.setdefault(key, t0)
    order = [k for k in ("settle", "drive_before_steady", "drive_steady_window") if k in starts]
    for i, k in enumerate(order):  # wall clock from the phase's first step call to the next phase's
        end = starts[order[i + 1]] if i + 1 < len(order) else t_run_end
        out[k]["wall_s"] = end - starts[k]
        out[k]["host_s"] = out[k]["wall_s"] - out[k]["step_s"]
    out["definition"] = (
        "step_s: wall time inside Stepper.step calls (synchronized); wall_s: wall clock from the phase's first step call "
        "to the next phase's (the last phase: to the end of the step loop), so it includes the host work of the phase "
        "(series rows, guard checks, sampling, HDF5, checkpoints); host_s = wall_s - step_s. The steady window starts "
        f"at drive_start + (1 - {steady_fraction}) x the driven time, t = {t_steady} s"
    )
    return out


def theta(res: dict | None, layer: str) -> dict:
    sec = (res or {}).get(layer) or {}
    th, S = sec.get("theta_av_deg") or {}, sec.get("S") or {}
    return {
        "theta_av_deg": th.get("value"),
        "theta_av_err_deg": th.get("error"),
        "S": S.get("value"),
        "S_err": S.get("error"),
        "samples": sec.get("samples"),
        "note": sec.get("note") or th.get("note") or S.get("note"),
    }


def series_facts(h5_path: Path) -> dict:
    try:
        import h5py

        with h5py.File(h5_path, "r") as f:
            s = f["series"]
            ph = s["phase"][...]
            t = s["time"][...]
            out = {"series_rows": int(len(t))}
            if len(t):
                settle = t[ph < 1]
                drive = t[ph >= 1]
                out["settle_sim_s"] = float(settle[-1]) if len(settle) else None
                out["drive_sim_s"] = float(drive[-1] - drive[0]) if len(drive) > 1 else None
                out["end_sim_s"] = float(t[-1])
            prov = f["provenance"].attrs if "provenance" in f else {}
            for k in ("device", "git_hash", "warp_version"):
                if k in prov:
                    v = prov[k]
                    out[f"provenance_{k}"] = v.decode() if isinstance(v, bytes) else str(v)
            return out
    except Exception as exc:  # informative only
        return {"note": f"run.h5 not read: {type(exc).__name__}: {exc}"}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--device", help="cpu, cuda or cuda:N (default: the scene's device)")
    ap.add_argument("--out", help="run folder (default runs/ttr_<scene name>)")
    ap.add_argument("--json", help="output JSON (default OUT/time_to_result.json)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key (VALUE as YAML)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    a = ap.parse_args()
    wp.config.quiet = True

    import splitcell.simulation as simmod
    from splitcell import analysis, checkpoint, measure, stability
    from splitcell.io import hdf5
    from splitcell.runner import Runner, format_summary
    from splitcell.scene import load_scene, parse_scene

    t_imports = time.perf_counter() - T_IMPORT0
    T = Timers()
    t0 = time.perf_counter()
    wp.init()
    t_init = time.perf_counter() - t0

    if a.set:
        data = yaml.safe_load(Path(a.scene).read_text())
        for kv in a.set:
            k, _, v = kv.partition("=")
            set_key(data, k.strip(), yaml.safe_load(v))
        scene = parse_scene(yaml.safe_dump(data, sort_keys=False), a.scene)
    else:
        scene = load_scene(a.scene)
    out = Path(a.out) if a.out else Path("runs") / f"ttr_{scene.name}"
    device = a.device or scene.device

    # timing wrappers around what the runner calls (from the outside; nothing in src/ changes)
    T.patch(simmod, "layout", "fill_layout")  # Simulation.__init__ calls the module's layout()
    T.patch(simmod.Simulation, "__init__", "simulation_build")  # includes fill_layout, Model upload, contacts
    T.patch(stability, "preflight", "stability_preflight")
    T.patch(hdf5.HDF5Writer, "__init__", "hdf5_create")  # static arrays and provenance
    T.patch(hdf5.HDF5Writer, "append", "hdf5_series_append")
    T.patch(hdf5.HDF5Writer, "write_snapshot", "hdf5_snapshot")
    T.patch(measure.Sampler, "sample", "measure_sample")  # includes its HDF5 table writes
    T.patch(checkpoint, "save", "checkpoint_save")
    T.patch(analysis, "analyze_run", "analysis")  # includes plots
    try:
        from splitcell import export

        T.patch(export, "render_png", "render_png")
    except ImportError:
        T.missing.append("export.render_png")

    t0 = time.perf_counter()
    runner = Runner(scene, out, device=device, progress=not a.quiet)
    t_runner_init = time.perf_counter() - t0
    for meth, name in (("_series_row", "series_row"), ("_guard", "guard"), ("_vtk_frame", "vtk_frame")):
        T.patch(runner, meth, name)
    log = StepLog(runner.sim)
    t0 = time.perf_counter()
    summary = runner.run()
    t_run = time.perf_counter() - t0
    t_loop_end = time.perf_counter()  # refined below: end of the last step call + its host work is in wall_s
    total = time.perf_counter() - T_IMPORT0
    dev = wp.get_device(runner.device)

    # the step loop ends before the final snapshot, checkpoint, summary, PNG and analysis
    loop_end = log.calls[0][5] + summary.get("wall_s", 0.0) if log.calls else t_loop_end
    sf = float(scene.measurements.steady_fraction)
    phases = phase_times(log, summary, sf, loop_end)

    res = None
    rj = out / "results.json"
    if rj.is_file():
        res = json.loads(rj.read_text())
    sj = out / "summary.json"
    saved_summary = json.loads(sj.read_text()) if sj.is_file() else {}
    steps = summary.get("steps") or 0
    n = summary.get("spheres") or 0
    rec = {
        "benchmark": "time_to_result",
        "scene": scene.name,
        "scene_file": str(a.scene),
        "overrides": a.set,
        "device": runner.device,
        "device_name": dev.name,
        "host": platform.node(),
        "date": datetime.date.today().isoformat(),
        "git_commit": git_commit(),
        "warp_version": wp.config.version,
        "run_dir": str(out),
        "spheres": n,
        "free_grains": summary.get("free_grains"),
        "glued_grains": summary.get("glued_grains"),
        "dt_s": summary.get("dt_s"),
        "steps": steps,
        "drive_steps": summary.get("drive_steps"),
        "settle_time_sim_s": summary.get("settle_time_s"),
        "drive_start_sim_s": summary.get("drive_start_s"),
        "end_time_sim_s": summary.get("end_time_s"),
        "total_wall_s": total,
        "wall": {
            "python_imports_s": t_imports,
            "warp_init_s": t_init,
            "runner_init_s": t_runner_init,
            "run_s": t_run,
            "runner_loop_wall_s": summary.get("wall_s"),
            "after_loop_s": t_run - (summary.get("wall_s") or 0.0),
            "first_step_s_incl_compile": log.first_step_s,
            "note": (
                "total_wall_s: from this script's start (imports included) to the end of runner.run(); runner_init_s: "
                "Runner(...) = Simulation build (fill layout, Model upload, contacts) + stability preflight; run_s: "
                "runner.run() = before-loop setup (HDF5 static data) + step loop (runner_loop_wall_s, the runner's own "
                "summary wall_s) + final snapshot, checkpoint, summary, PNG and analysis (after_loop_s)"
            ),
        },
        "phases": phases,
        "hooks": T.table(),
        "hooks_missing": T.missing,
        "hooks_note": "nested: simulation_build includes fill_layout; measure_sample includes its HDF5 table writes; analysis includes plots",
        "sphere_steps_per_s_loop": n * steps / summary["wall_s"] if summary.get("wall_s") else None,
        "sphere_steps_per_s_total": n * steps / total if total > 0 else None,
        "series": series_facts(out / "run.h5"),
        "surface": theta(res, "surface"),
        "bulk": theta(res, "bulk"),
        "results_json": str(rj) if res is not None else None,
        "summary_json": str(sj) if saved_summary else None,
    }
    if res is None:
        rec["results_note"] = "no results.json: the scene lists no measurements (add them with --set measurements.KEY=...)"
    if dev.is_cuda and hasattr(wp, "get_mempool_used_mem_high"):
        try:
            rec["mempool_used_bytes"] = int(wp.get_mempool_used_mem_high(dev))
        except (RuntimeError, ValueError):
            rec["mempool_used_bytes"] = None
    js = Path(a.json) if a.json else out / "time_to_result.json"
    js.parent.mkdir(parents=True, exist_ok=True)
    js.write_text(json.dumps(rec, indent=2, default=float))
    if not a.quiet:
        print(format_summary(summary))
    w = rec["wall"]
    print(f"time to result: {total:.2f} s total on {runner.device} ({dev.name}); runner init {t_runner_init:.2f} s "
          f"(fill layout {T.s.get('fill_layout', float('nan')):.2f} s), first step {log.first_step_s or float('nan'):.3f} s, "
          f"step loop {w['runner_loop_wall_s'] or float('nan'):.2f} s, after the loop {w['after_loop_s']:.2f} s")
    for k in ("settle", "drive_before_steady", "drive_steady_window"):
        p = phases[k]
        if p["steps"]:
            print(f"  {k:20s} {p['steps']:8d} steps  step {p['step_s']:8.2f} s  wall {p['wall_s']:8.2f} s")
    for layer in ("surface", "bulk"):
        th = rec[layer]
        print(f"  theta_av {layer}: {th['theta_av_deg']} +- {th['theta_av_err_deg']} deg (S {th['S']})")
    print(f"wrote {js}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
