"""Error against run time: `splitcell converge SCENE`.

Two levels, each a table (JSON and Markdown) and a plot:

- contact: a head-on impact of two grains of the scene's material and mean size at the scene's
  characteristic speed, for dt from 0.01 to 0.2 of the Hertz contact time: the restitution and
  the contact duration (overlap zero crossings interpolated within a step) against their exact
  values (the calibrated e, and the duration of the dimensionless ODE), with the steps each
  impact cost.
- observables: the scene itself at a ladder of run.dt_fraction values (each half the previous),
  and, from the finest run, shorter sampling windows (the last 1/2, 1/4, 1/8 of the samples):
  every reported observable (theta_av, S of the surface and bulk layers, M_inf, R_c, W, ...)
  with its statistical error and its difference from the finest run, and the wall time and
  sphere-steps each value cost.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from .scene import Scene

OBSERVABLES = [
    ("surface", "theta_av_deg"),
    ("surface", "S"),
    ("bulk", "theta_av_deg"),
    ("bulk", "S"),
    ("torque", "M_inf_Nm"),
    ("shear_zone", "R_c_m"),
    ("shear_zone", "W_m"),
]


def contact_ladder(scene: Scene, fractions=(0.01, 0.02, 0.05, 0.1, 0.2), device: str = "cpu") -> list[dict]:
    """Head-on pair impacts at dt = fraction x t_c; restitution and duration against theory."""

    from .contact import contact_duration
    from .model import Contacts, ModelBuilder, State
    from .simulation import material_of, time_step
    from .solver import Stepper

    mat = material_of(scene)
    r = 0.5 * scene.particles.diameter
    m = mat.density * 4.0 / 3.0 * math.pi * r**3
    v0 = time_step(scene, 0.0).v_char
    t_exact = contact_duration(mat.e_star, 0.5 * r, 0.5 * m, v0, mat.alpha)
    e_exact = scene.material.restitution
    rows = []
    for f in fractions:
        dt = f * t_exact
        b = ModelBuilder(mat, gravity=(0.0, 0.0, 0.0))
        gap = 0.5 * v0 * dt
        b.add_spheres([[-(r + gap), 0, 0], [r + gap, 0, 0]], r)
        model = b.finalize(device)
        s, c = State(model), Contacts(model)
        s.v.assign(np.array([[0.5 * v0, 0, 0], [-0.5 * v0, 0, 0]], np.float32))
        st = Stepper(model, dt=dt, skin=0.2 * r)
        steps = touching = 0
        t_in = t_out = None
        prev = -2 * gap  # overlap at the previous step, m (the pair starts 2 gap apart)
        t0 = time.perf_counter()
        while steps < int(20 / f) and t_out is None:
            st.step(s, c, 1)
            steps += 1
            x = s.x.numpy().astype(np.float64)
            delta = 2 * r - (x[1, 0] - x[0, 0])
            touching += int(c.pair_count.numpy()[0])
            if prev is not None and prev <= 0 < delta:  # entry and exit interpolated within a step
                t_in = (steps - 1 + prev / (prev - delta)) * dt
            if prev is not None and t_in is not None and prev > 0 >= delta:
                t_out = (steps - 1 + prev / (prev - delta)) * dt
            prev = delta
        wall = time.perf_counter() - t0
        v = s.v.numpy().astype(np.float64)
        e = (v[1, 0] - v[0, 0]) / v0
        rows.append(
            {
                "dt_over_tc": f,
                "dt_s": dt,
                "restitution": e,
                "restitution_error": e - e_exact,
                "contact_time_s": t_out - t_in,
                "contact_time_rel_error": (t_out - t_in) / t_exact - 1.0,
                "steps_in_contact": touching,
                "wall_s": wall,
            }
        )
    return rows


def _value(res: dict, section: str, key: str):
    q = res.get(section, {}).get(key) if isinstance(res.get(section), dict) else None
    if isinstance(q, dict) and isinstance(q.get("value"), (int, float)):
        return float(q["value"]), (float(q["error"]) if isinstance(q.get("error"), (int, float)) else None), q.get("unit", "")
    return None


def observable_ladder(scene: Scene, out: Path, *, levels: int = 3, device: str = "cpu", progress: bool = False) -> list[dict]:
    """Runs of the scene at dt_fraction, dt_fraction/2, ... and window ladders from the finest."""
    from .analysis import analyze_run
    from .runner import Runner

    base = scene.run.dt_fraction
    runs = []
    for k in range(levels):
        f = base / 2**k
        sc = scene.model_copy(deep=True)
        sc.run.dt_fraction = f
        sc.outputs.vtk.every = None
        sc.outputs.png = False
        d = out / f"dt_fraction_{f:.4g}"
        s = Runner(sc, d, device=device, progress=progress).run()
        res = analyze_run(d, plots=False)
        runs.append({"kind": "dt_fraction", "dt_fraction": f, "dir": str(d), "wall_s": s["wall_s"], "sphere_steps": s["sphere_steps"], "results": res})
    finest = runs[-1]
    fr = scene.measurements.steady_fraction
    for frac in (fr / 2, fr / 4, fr / 8):
        res = analyze_run(finest["dir"], plots=False, steady_fraction=frac, write=False)
        share = frac / fr
        runs.append(
            {"kind": "window", "dt_fraction": finest["dt_fraction"], "steady_fraction": frac, "dir": finest["dir"],
             "wall_s": None, "sphere_steps": None, "sampling_share": share, "results": res}
        )
    rows = []
    ref = finest["results"]
    for r in runs:
        row = {k: r[k] for k in r if k != "results"}
        for sec, key in OBSERVABLES:
            v = _value(r["results"], sec, key)
            w = _value(ref, sec, key)
            if v is None:
                continue
            row[f"{sec}.{key}"] = {
                "value": v[0],
                "stat_error": v[1],
                "unit": v[2],
                "diff_from_finest": None if w is None else v[0] - w[0],
            }
        rows.append(row)
    return rows


def write_tables(out: Path, contact: list[dict], obs: list[dict] | None, device_name: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "convergence.json").write_text(json.dumps({"device": device_name, "contact": contact, "observables": obs}, indent=1))
    lines = [f"# Error against run time ({device_name})", "", "## Contact level: head-on impact", ""]
    lines.append("| dt / t_c | restitution | error | contact time error | steps in contact |")
    lines.append("| --- | --- | --- | --- | --- |")
    for r in contact:
        lines.append(
            f"| {r['dt_over_tc']:g} | {r['restitution']:.4f} | {r['restitution_error']:+.4f} | "
            f"{100 * r['contact_time_rel_error']:+.2f}% | {r['steps_in_contact']} |"
        )
    if obs:
        keys = [f"{s}.{k}" for s, k in OBSERVABLES if any(f"{s}.{k}" in r for r in obs)]
        lines += ["", "## Observable level", "", "| run | cost | " + " | ".join(keys) + " |", "| --- | --- | " + " | ".join("---" for _ in keys) + " |"]
        for r in obs:
            if r["kind"] == "dt_fraction":
                name = f"dt_fraction {r['dt_fraction']:.4g}"
                cost = f"{r['wall_s']:.0f} s, {r['sphere_steps']:.2e} sphere-steps"
            else:
                name = f"finest, last {r['steady_fraction']:.3g} of samples"
                cost = f"{100 * r['sampling_share']:.0f}% of the finest run's sampling"
            cells = []
            for k in keys:
                q = r.get(k)
                if q is None:
                    cells.append("-")
                    continue
                err = f" +- {q['stat_error']:.2g}" if q["stat_error"] is not None else ""
                diff = f" ({q['diff_from_finest']:+.2g})" if q["diff_from_finest"] is not None else ""
                cells.append(f"{q['value']:.4g}{err}{diff}")
            lines.append(f"| {name} | {cost} | " + " | ".join(cells) + " |")
        lines += ["", "Each cell: value +- statistical error (difference from the finest run)."]
    (out / "convergence.md").write_text("\n".join(lines) + "\n")
    _plot(out, contact, obs)


def _plot(out: Path, contact: list[dict], obs: list[dict] | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = 2 if obs else 1
    fig, axes = plt.subplots(1, n, figsize=(6 * n, 4.2))
    axes = np.atleast_1d(axes)
    f = [r["dt_over_tc"] for r in contact]
    axes[0].loglog(f, [abs(r["restitution_error"]) + 1e-12 for r in contact], "o-", label="|e - e_asked|")
    axes[0].loglog(f, [abs(r["contact_time_rel_error"]) + 1e-12 for r in contact], "s-", label="|t_c / t_exact - 1|")
    axes[0].set_xlabel("dt / t_c")
    axes[0].set_ylabel("error")
    axes[0].legend()
    axes[0].set_title("contact level")
    if obs:
        for sec, key in OBSERVABLES:
            pts = [(r["wall_s"], abs(r[f"{sec}.{key}"]["diff_from_finest"]) / max(abs(r[f"{sec}.{key}"]["value"]), 1e-30))
                   for r in obs if r["kind"] == "dt_fraction" and f"{sec}.{key}" in r]
            pts = [p for p in pts if p[1] > 0]  # the finest run itself has no difference
            if pts:
                axes[1].loglog(*zip(*pts), "o-", label=f"{sec}.{key}")
        axes[1].set_xlabel("wall time of the run (s)")
        axes[1].set_ylabel("relative difference from the finest run")
        axes[1].set_title("observables against cost")
        axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "convergence.png", dpi=110)
    plt.close(fig)
