"""`splitcell sweep`: run the scenes of one cell (e.g. one folder scenes/<folder>/*.yaml) and gather
theta_av, S, D, I and mu against L/d into a table (sweep.csv, sweep.json), plots (theta_vs_aspect.png,
S_vs_aspect.png, theta_vs_S.png, mu_vs_I.png) and a README.md with the commands, the device
and the wall times.

It is a campaign (campaign.py) of these scenes without overrides: each scene runs as one Dask
task (up to --jobs worker processes at once) into RUNS/<name>; a finished run folder is reused
unless --rerun, a killed one continues from its checkpoint. The rows come from the cell
(Cell.sweep_row of the cell whose analysis wrote results.json); a cell without one is refused.
The default folders are docs/<folder> and runs/<folder>, <folder> the scenes' folder.
"""

from __future__ import annotations

import csv
import json
import math
import platform
import sys
import time
from pathlib import Path

from .cells import CELLS, cell_of_results

COLUMNS = [
    "scene", "aspect_ratio", "grains", "theta_av_deg", "theta_av_err", "S", "S_err", "D", "D_err",
    "inertial_number", "inertial_number_err", "inertial_number_nominal", "mu_wall", "mu_wall_err",
    "shear_rate_per_s", "shear_rate_over_nominal", "profile_R2_central", "pressure_deviation_top",
    "strain_nominal_reached", "strain_measured_reached", "window_strain_span", "window_strain_span_measured",
    "steady_drift_test", "drift_theta_deg", "drift_theta_err", "drift_S", "drift_S_err",
    "wall_s", "sphere_steps", "device",
]


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run_scenes(scenes: list[Path], runs: Path, *, device: str | None, jobs: int, rerun: bool) -> dict[str, float]:
    """Run every scene not yet done, as a campaign of these scenes (campaign.py: one Dask task per
    scene on a LocalCluster of `jobs` worker processes, into RUNS/<scene name>, resumed from a
    checkpoint where one exists); returns the wall time (s) of each run launched here."""
    from .campaign import execute, plan

    data = {"name": "sweep", "scenes": [str(Path(s).resolve()) for s in scenes]}
    p = plan(Path("splitcell sweep"), out=runs, device=device, data=data)
    results = execute(p, workers=max(1, jobs), rerun=rerun)
    return {rid: r["wall_s"] for rid, r in results.items() if "wall_s" in r}


class SweepError(ValueError):
    """A run of a cell without a sweep table, or runs of several cells."""


def sweep_cell(results: list[dict]):
    """The one Cell of these results.json, with a sweep row; SweepError otherwise."""
    cells = {cell_of_results(res).name: cell_of_results(res) for res in results}
    able = [c.name for c in CELLS.values() if c.sweep_row is not None]
    if len(cells) != 1:
        raise SweepError(f"sweep: the runs are of several cells ({', '.join(sorted(cells))}); sweep the scenes of one cell at a time")
    cell = next(iter(cells.values()))
    if cell.sweep_row is None:
        raise SweepError(f"sweep: geometry.cell = {cell.name!r} has no sweep table (cells with one: {', '.join(able)}); "
                         "use `splitcell campaign` for its scenes")
    return cell


def gather(run_dirs: list[Path], out: Path) -> list[dict]:
    from .analysis import analyze_run

    results = []
    for rd in run_dirs:
        rj = rd / "results.json"
        results.append(json.loads(rj.read_text()) if rj.exists() else analyze_run(rd))
    cell = sweep_cell(results)
    rows = [cell.sweep_row(res) for res in results]
    rows.sort(key=lambda r: (r["aspect_ratio"] or 0))
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "sweep.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r[k]) for k in COLUMNS})
    units = {"theta_av_deg": "deg", "S": "1", "D": "1", "inertial_number": "1", "mu_wall": "1", "shear_rate_per_s": "1/s",
             "wall_s": "s", "aspect_ratio": "1 (L/d)"}
    (out / "sweep.json").write_text(json.dumps({"columns": COLUMNS, "units": units, "rows": rows}, indent=1))
    plot_sweep(rows, out, cell.title)
    return rows


def plot_sweep(rows: list[dict], out: Path, title: str = "") -> None:
    import numpy as np

    from .plots import _fig

    def arr(k):
        return np.array([np.nan if r.get(k) is None else float(r[k]) for r in rows], float)

    ld, th, the, S, Se = arr("aspect_ratio"), arr("theta_av_deg"), arr("theta_av_err"), arr("S"), arr("S_err")
    for name, x, xe, y, ye, xl, yl in (
        ("theta_vs_aspect", ld, None, th, the, "L/d", "theta_av (deg)"),
        ("S_vs_aspect", ld, None, S, Se, "L/d", "S"),
        ("theta_vs_S", S, Se, th, the, "S", "theta_av (deg)"),
        ("mu_vs_I", arr("inertial_number"), arr("inertial_number_err"), arr("mu_wall"), arr("mu_wall_err"), "inertial number I", "mu = shear / normal stress"),
    ):
        fig, ax = _fig(4.8, 3.8)
        a = ax[0, 0]
        a.errorbar(x, y, xerr=xe, yerr=ye, fmt="x", color="tab:red", ms=7, capsize=3, label=f"splitcell, {title} (CPU)")
        if name == "mu_vs_I":
            for xi, yi, li in zip(x, y, ld):
                if np.isfinite(xi) and np.isfinite(yi):
                    a.annotate(f"L/d {li:g}", (xi, yi), fontsize=7, xytext=(3, 3), textcoords="offset points")
        a.set_xlabel(xl)
        a.set_ylabel(yl)
        a.legend(fontsize=7)
        fig.savefig(out / f"{name}.png", dpi=120)


def _fmt(v, e=None, digits=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    s = f"{v:.{digits}g}"
    return s + (f" +- {e:.2g}" if e is not None else "")


def scene_folder(scenes: list[Path]) -> Path:
    """The scenes' common folder (their first one's when they lie in several)."""
    parents = {Path(s).parent for s in scenes}
    return parents.pop() if len(parents) == 1 else Path(scenes[0]).parent


def write_readme(rows: list[dict], out: Path, *, command: str, walls: dict, total_wall: float, device: str,
                 title: str = "", scenes: str = "") -> None:
    lines = [
        f"# {title[:1].upper() + title[1:]} sweep: theta_av, S against L/d",
        "",
        f"Produced by `{command}` (splitcell sweep; the scenes are {scenes}).",
        f"Device: {device}; CPU: {cpu_model()}. Wall time of this invocation: {total_wall:.0f} s "
        "(runs reused from an earlier invocation cost nothing here; each run's own wall time is in the table).",
        "",
        "| L/d | grains | theta_av (deg) | S | D | I (measured) | mu = tau/sigma | gamma_dot / (2V/h) | strain reached (nominal / measured) | window strain (nominal / measured) | drift test (dtheta deg, dS) | wall (s) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['aspect_ratio']:g} | {r['grains']} | {_fmt(r['theta_av_deg'], r['theta_av_err'])} | {_fmt(r['S'], r['S_err'])} | "
            f"{_fmt(r['D'], r['D_err'])} | {_fmt(r['inertial_number'], r['inertial_number_err'])} | {_fmt(r['mu_wall'], r['mu_wall_err'])} | "
            f"{_fmt(r['shear_rate_over_nominal'])} | "
            f"{_fmt(r['strain_nominal_reached'])} / {_fmt(r['strain_measured_reached'])} | "
            f"{_fmt(r['window_strain_span'])} / {_fmt(r.get('window_strain_span_measured'))} | "
            f"{'steady' if r['steady_drift_test'] else ('drifting' if r['steady_drift_test'] is False else 'n/a')}"
            + (f" ({_fmt(r.get('drift_theta_deg'), r.get('drift_theta_err'), 2)}, {_fmt(r.get('drift_S'), r.get('drift_S_err'), 2)})"
               if r.get("drift_S") is not None else "")
            + f" | {_fmt(r['wall_s'], None, 4)} |"
        )
    lines += [
        "",
        "Files: sweep.csv and sweep.json (every column, with the errors), theta_vs_aspect.png, S_vs_aspect.png, "
        "theta_vs_S.png, mu_vs_I.png; each run's results.json and plots (velocity profile, order against strain, wall "
        "stresses) are in its run folder, which is not committed.",
    ]
    (out / "README.md").write_text("\n".join(lines) + "\n")


def main_sweep(scenes: list[str], out: str | None, runs: str | None, device: str | None, jobs: int, rerun: bool, command: str) -> int:
    t0 = time.perf_counter()
    paths = [Path(s) for s in scenes]
    folder = scene_folder(paths)
    out = out or str(Path("docs") / folder.name)
    runs_p = Path(runs or Path("runs") / folder.name)
    from .campaign import CampaignError

    try:
        walls = run_scenes(paths, runs_p, device=device, jobs=jobs, rerun=rerun)
    except CampaignError as exc:  # a bad scene, or Dask distributed missing: nothing ran
        print(str(exc), file=sys.stderr)
        return 2
    from .scene import load_scene

    dirs = [runs_p / load_scene(p).name for p in paths]
    missing = [d for d in dirs if not (d / "results.json").exists()]
    if missing:
        print(f"sweep: no results in {', '.join(map(str, missing))} (see run.log there)", file=sys.stderr)
    done = [d for d in dirs if (d / "results.json").exists()]
    if not done:
        return 1
    try:
        rows = gather(done, Path(out))
    except SweepError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    dev = rows[0].get("device") or "?"
    title = cell_of_results(json.loads((done[0] / "results.json").read_text())).title
    write_readme(rows, Path(out), command=command, walls=walls, total_wall=time.perf_counter() - t0, device=dev,
                 title=title, scenes=f"{folder}/*.yaml" if len({p.parent for p in paths}) == 1 else ", ".join(map(str, paths)))
    print(f"sweep: {len(rows)} runs gathered into {out}")
    return 0 if not missing else 1
