"""Numerical stability on stiff and extreme cases: every scene in scenes/stress/ through the Runner.

    python benchmarks/stress_suite.py [--device cpu] [--only a_stiff,e_slow] [--force]

Each scene runs as `splitcell run` would (fill, settle, a short drive), with a monitor wrapped
around the Stepper that looks at every step: the largest overlap of any sphere relative to the
diameter the run-time guard uses (its own; at least d for clump members), non-finite states, and
(every 10 steps) the kinetic energy. A scene is either refused before the start by the pre-run
checks (splitcell.stability; the message is recorded) or runs; a run passes when

- it ends (the run-time guard did not stop it) and no position or velocity became non-finite;
- the largest overlap stays below run.guard.max_overlap (checked every step, not only at the
  guard's own checks);
- the kinetic energy stays bounded: KE_max <= E_bound = PE_0 + U_0 + 1/2 M (Omega R_p)^2, the
  potential energy of the grains' starting heights above the bottom, the elastic energy of any
  initial overlaps and the kinetic energy of all grains moving at the disc's rim speed (no part
  of the cell is driven faster). While settling this bound is exact (energy is only lost); a
  runaway of the integrator exceeds it. KE_max / (N m g H) is recorded too;
- no grain left the cell (centre outside the side wall, below the bottom or above the wall top).

`--force` runs refused scenes anyway (the check is bypassed, for diagnosis only) to show what the
refusal prevents (stress_<device>_forced.json); `--scan-overlap 0.02,0.04` runs h_overlap with
other fill.initial_overlap values, forced (stress_<device>_overlap_scan.json). Writes
benchmarks/results/stress_<device>.json and prints a table.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import warp as wp

from splitcell import stability
from splitcell.runner import RunError, Runner
from splitcell.scene import load_scene
from splitcell.simulation import SetupError
from splitcell.solver import kinetic_energy

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes" / "stress"


class Monitor:
    """Wraps sim.stepper.step: steps one at a time and records the largest overlap (guard's
    measure), non-finite states and the kinetic energy (every `ke_every` steps)."""

    def __init__(self, runner: Runner, ke_every: int = 10):
        sim = self.sim = runner.sim
        self.scene = runner.scene
        self._step = sim.stepper.step
        sim.stepper.step = self.step
        r = sim.model.host_radius
        r_ref = 0.5 * self.scene.particles.diameter if sim.model.clump_count else 0.0
        self.d_ref = (2 * np.maximum(r, r_ref)).astype(np.float64)
        self.ke_every = ke_every
        self.overlap = {"settle": 0.0, "drive": 0.0}
        self.overlap_at = {"settle": None, "drive": None}
        self.ke_max = 0.0
        self.ke_max_time = None
        self.nonfinite_step = None
        self.pe0 = self.potential_energy()

    def potential_energy(self) -> float:
        sim, g = self.sim, abs(self.scene.run.gravity)
        if sim.model.clump_count:
            z = sim.state.body_x.numpy()[:, 2].astype(np.float64)
            return float(np.sum(sim.model.host_clumps["mass"] * g * z))
        free = sim.model.host_kind == 0
        return float(np.sum(sim.model.host_mass[free] * g * sim.state.x.numpy()[free, 2].astype(np.float64)))

    def step(self, state, contacts, n: int = 1) -> None:
        drive = self.sim.stepper.drive
        for _ in range(n):
            self._step(state, contacts, 1)
            phase = "drive" if state.time > drive.t_start else "settle"
            ratio = contacts.max_overlap.numpy() / self.d_ref
            k = int(np.argmax(ratio))
            if ratio[k] > self.overlap[phase]:
                self.overlap[phase] = float(ratio[k])
                self.overlap_at[phase] = {"step": state.step, "time_s": state.time, "sphere": k}
            if state.step % self.ke_every == 0:
                ke = kinetic_energy(self.sim.model, state)
                finite = math.isfinite(ke) and bool(np.all(np.isfinite(state.x.numpy())))
                if not finite and self.nonfinite_step is None:
                    self.nonfinite_step = state.step
                if finite and ke > self.ke_max:
                    self.ke_max, self.ke_max_time = ke, state.time


def escaped(sim, scene) -> int:
    """Free grains whose centre is outside the cell: beyond the side wall, below the bottom or
    above the top of the side wall."""
    x, _ = sim.grains()
    r_c = 0.5 * scene.geometry.container_diameter
    out = (np.hypot(x[:, 0], x[:, 1]) > r_c) | (x[:, 2] < 0) | (x[:, 2] > sim.layout.container_height)
    return int(np.sum(out | ~np.all(np.isfinite(x), axis=1)))


def run_case(path: Path, device: str, out: Path, force: bool = False) -> dict:
    scene = load_scene(path)
    rec: dict = {"case": scene.name, "scene": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)}
    t0 = time.perf_counter()
    real = stability.preflight
    if force:
        def preflight(sim):  # diagnosis only: record the verdict, do not refuse
            rep = stability.check_simulation(sim)
            rec["forced_past"] = [f.message for f in rep.refusals]
            return rep

        stability.preflight = preflight
    try:
        runner = Runner(scene, out, device=device, progress=False)
    except stability.StabilityError as exc:
        rep = exc.report
        rec.update(outcome="refused", message=str(exc), refusals=[vars(f) for f in rep.refusals],
                   warnings=[f.message for f in rep.warnings], estimates=rep.estimates, setup_s=time.perf_counter() - t0)
        rec["passed"] = True  # refused before the start, with a message: the expected behaviour of an unstable scene
        return rec
    except SetupError as exc:
        rec.update(outcome="setup error", message=str(exc), passed=False)
        return rec
    finally:
        stability.preflight = real
    rep = runner.stability
    rec["estimates"] = rep.estimates
    rec["warnings"] = [f.message for f in rep.warnings]
    sim = runner.sim
    mon = Monitor(runner)
    guard_msg = None
    summary = None
    t1 = time.perf_counter()
    try:
        summary = runner.run()
    except RunError as exc:
        guard_msg = str(exc)
    wall = time.perf_counter() - t1
    n = sim.grain_count
    m = sim.grain_mass_mean()
    g = abs(scene.run.gravity)
    h = sim.fill_height
    rim = abs(scene.drive.omega) * 0.5 * scene.geometry.disc_diameter
    u0 = rep.estimates.get("initial_elastic_energy_J", 0.0)
    e_bound = mon.pe0 + u0 + 0.5 * n * m * rim * rim
    limit = scene.run.guard.max_overlap
    ov = max(mon.overlap.values())
    nan = mon.nonfinite_step is not None or (guard_msg is not None and "non-finite" in guard_msg)
    lost = escaped(sim, scene)
    criteria = {
        "ran_to_end": guard_msg is None,
        "no_nan": not nan,
        "overlap_below_limit": ov < limit,
        "energy_bounded": mon.ke_max <= e_bound,
        "no_grain_lost": lost == 0,
    }
    rec.update(
        outcome="ran" if guard_msg is None else "stopped by the guard",
        message=guard_msg,
        passed=all(criteria.values()),
        criteria=criteria,
        steps=sim.state.step,
        dt_s=sim.dt,
        simulated_s=sim.state.time,
        settle_time_s=None if summary is None else summary["settle_time_s"],
        wall_s=wall,
        total_s=time.perf_counter() - t0,
        grains=n,
        spheres=sim.model.sphere_count,
        nan_step=mon.nonfinite_step,
        max_overlap=ov,
        max_overlap_settle=mon.overlap["settle"],
        max_overlap_drive=mon.overlap["drive"],
        max_overlap_where=mon.overlap_at,
        overlap_limit=limit,
        ke_max_J=mon.ke_max,
        ke_max_time_s=mon.ke_max_time,
        NmgH_J=n * m * g * h,
        ke_max_over_NmgH=mon.ke_max / (n * m * g * h),
        energy_bound_J=e_bound,
        ke_max_over_bound=mon.ke_max / e_bound if e_bound > 0 else None,
        grains_lost=lost,
    )
    return rec


def table(records: list[dict]) -> str:
    head = ("| case | outcome | steps | wall s | max overlap / d (settle, drive; limit) | KE_max / N m g H | "
            "KE_max / E_bound | NaN | lost | pass |")
    rows = [head, "| " + " | ".join(["---"] * 10) + " |"]
    for r in records:
        if r["outcome"] in ("refused", "setup error"):
            rows.append(f"| {r['case']} | {r['outcome']} before the start | - | - | - | - | - | - | - | "
                        f"{'yes' if r['passed'] else 'NO'} (refused with a message) |")
            continue
        ov = f"{r['max_overlap_settle']:.3f}, {r['max_overlap_drive']:.3f}; {r['overlap_limit']}"
        rows.append(
            f"| {r['case']} | {r['outcome']} | {r['steps']} | {r['wall_s']:.1f} | {ov} | {r['ke_max_over_NmgH']:.3g} | "
            f"{r['ke_max_over_bound']:.3g} | {'yes' if not r['criteria']['no_nan'] else 'no'} | {r['grains_lost']} | "
            f"{'yes' if r['passed'] else 'NO'} |"
        )
    return "\n".join(rows)


def scan_table(records: list[dict]) -> str:
    rows = ["| fill.initial_overlap | largest initial overlap / d | U_0 / lift energy | refused by the check | "
            "KE_max / U_0 | grains lost | outcome |", "| " + " | ".join(["---"] * 7) + " |"]
    for r in records:
        e = r["estimates"]
        ke = r.get("ke_max_J")
        rows.append(
            f"| {r['case'].rsplit('_', 1)[1]} | {e['initial_overlap_max']:.4f} | {e['initial_energy_over_lift']:.2f} | "
            f"{'yes' if r.get('forced_past') else 'no'} | {ke / e['initial_elastic_energy_J']:.2f} | "
            f"{r.get('grains_lost')} | {r['outcome']} |" if ke is not None else f"| {r['case']} | - | - | - | - | - | {r['outcome']} |"
        )
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--scenes", default=str(SCENES), help="folder of scenes (default scenes/stress)")
    ap.add_argument("--only", help="comma-separated case names (scene file stems)")
    ap.add_argument("--force", action="store_true", help="run refused scenes anyway (diagnosis only)")
    ap.add_argument("--json", help="output JSON (default benchmarks/results/stress_<device>.json)")
    ap.add_argument("--keep", help="keep the run folders under this folder")
    ap.add_argument("--scan-overlap", help="comma-separated fill.initial_overlap values: run h_overlap with each, "
                    "forced (diagnosis of the initial-overlap limit)")
    a = ap.parse_args()
    wp.config.quiet = True
    wp.init()
    paths = sorted(Path(a.scenes).glob("*.yaml"))
    if a.only:
        only = set(a.only.split(","))
        paths = [p for p in paths if p.stem in only]
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(a.keep) if a.keep else Path(tmp)
        if a.scan_overlap:
            a.force = True
            text = (SCENES / "h_overlap.yaml").read_text()
            paths = []
            for ov in a.scan_overlap.split(","):
                p = base / f"h_overlap_{ov}.yaml"
                p.write_text(text.replace("initial_overlap: 0.1 ", f"initial_overlap: {ov} ").replace(
                    "name: h_overlap", f"name: h_overlap_{ov}"))
                paths.append(p)
        for p in paths:
            print(f"== {p.stem}", flush=True)
            rec = run_case(p, a.device, base / p.stem, force=a.force)
            records.append(rec)
            msg = f" {rec['message']}" if rec.get("message") else ""
            print(f"   {rec['outcome']}; passed: {rec['passed']}.{msg}", flush=True)
    dev = wp.get_device(a.device)
    doc = {
        "benchmark": "stress_suite",
        "date": datetime.date.today().isoformat(),
        "device": f"{a.device} ({dev.name})",
        "host": platform.processor() or platform.machine(),
        "warp": wp.config.version,
        "forced": a.force,
        "cases": records,
    }
    name = a.device.replace(":", "")
    tag = "_overlap_scan" if a.scan_overlap else "_forced" if a.force else ""
    out = Path(a.json) if a.json else ROOT / "benchmarks" / "results" / f"stress_{name}{tag}.json"
    out.write_text(json.dumps(doc, indent=2, default=str))
    print(table(records))
    if a.scan_overlap:
        print(scan_table(records))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
