"""Chaos run: kill -9 a tiny CPU run at random moments, resume it, compare with the uninterrupted run.

    python benchmarks/chaos.py [--runs 12] [--seed 0] [--out runs/chaos] [--json benchmarks/results/chaos_cpu.json]

Scene: tests/data/tiny.yaml (150 grains, ~5600 steps) with a checkpoint, a VTK frame and an HDF5
snapshot every 0.005 s, so every kind of write happens many times per run. One uninterrupted
reference run, then `--runs` runs each killed once with SIGKILL (no cleanup) at a moment drawn
from the kinds below, then resumed (`splitcell run --resume`; a fresh start when no checkpoint
exists yet) until it finishes:

- time:       an external kill -9 after a random wall delay (lands in settling or driving; where
              it landed is read from the files afterwards)
- hdf5.append: inside HDF5Writer.append, the row's series written but not its step (point n: the
              n-th row)
- hdf5.flush~: a timer thread fires SIGKILL 0-2 ms after the flush of the n-th row starts
- hdf5.backup~: the same, while run.h5 is copied to run.h5.bak with a checkpoint
- checkpoint.written: the new checkpoint written to its temporary name, not yet renamed
- vtk.part:   a VTK part (.vtp) written to its temporary name, not yet renamed
- vtk.frame:  all files of a VTK frame written, cell.pvd not yet rewritten
(the named points are splitcell.chaos hooks, inert unless SPLITCELL_CHAOS is set)

Each finished run is compared with the reference bit for bit: every array of the final
checkpoint (state, contacts, layout), every /series, /snapshots and /static dataset of run.h5,
the frame times of cell.pvd and the point arrays of every particle frame. Readability: run.h5
opens and every dataset reads; cell.pvd parses and every file it lists reads with pyvista.
The JSON record lists the runs, the kills and where they landed, the resumes, the mismatches and
the unreadable files.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
POINTS = ["time", "hdf5.append", "hdf5.flush~", "hdf5.backup~", "checkpoint.written", "vtk.part", "vtk.frame"]


def scene_file(out: Path) -> Path:
    doc = yaml.safe_load((ROOT / "tests" / "data" / "tiny.yaml").read_text())
    doc["name"] = "chaos"
    doc["outputs"] = {"vtk": {"every": 0.005}, "hdf5": {"series_every": 0.002, "snapshot_every": 0.005}, "checkpoint_every": 0.005}
    p = out / "chaos.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def run_cli(scene: Path, out: Path, *, resume: bool = False, chaos: str | None = None, kill_after: float | None = None):
    env = dict(os.environ)
    env.pop("SPLITCELL_CHAOS", None)
    if chaos:
        env["SPLITCELL_CHAOS"] = chaos
    cmd = [sys.executable, "-m", "splitcell.cli", "run", str(scene), "--out", str(out), "--device", "cpu", "--quiet"]
    if resume:
        cmd.append("--resume")
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        so, se = p.communicate(timeout=kill_after)
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGKILL)
        so, se = p.communicate()
    return p.returncode, so, se


def last_step(out: Path) -> tuple[int | None, str]:
    """Last complete series row in run.h5 right after the kill (or in run.h5.bak if run.h5 is unreadable)."""
    for name in ("run.h5", "run.h5.bak"):
        try:
            with h5py.File(out / name, "r") as f:
                s = f["series/step"]
                return (int(s[-1]) if len(s) else 0), name
        except (OSError, KeyError):
            continue
    return None, "none readable"


def read_h5(path: Path) -> dict[str, np.ndarray]:
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[...]
        f.visititems(visit)
        n = min(f["series"][k].shape[0] for k in f["series"])
    return {k: (v[:n] if k.startswith("series/") else v) for k, v in out.items()}


def read_pvd(out: Path) -> tuple[list[float], dict[str, dict[str, np.ndarray]]]:
    import pyvista as pv

    root = ET.parse(out / "cell.pvd").getroot()
    times, frames = [], {}
    for ds in root.find("Collection").iter("DataSet"):
        f = ds.get("file")
        mesh = pv.read(out / f)
        if ds.get("name") == "particles":
            times.append(float(ds.get("timestep")))
            frames[f] = {k: np.asarray(mesh.point_data[k]) for k in mesh.point_data} | {"points": np.asarray(mesh.points)}
    return times, frames


def readable(out: Path) -> list[str]:
    bad = []
    try:
        read_h5(out / "run.h5")
    except Exception as exc:  # noqa: BLE001
        bad.append(f"run.h5: {type(exc).__name__}: {exc}")
    try:
        read_pvd(out)
    except Exception as exc:  # noqa: BLE001
        bad.append(f"cell.pvd: {type(exc).__name__}: {exc}")
    try:
        with np.load(out / "checkpoint.npz") as f:
            [f[k] for k in f.files]
    except Exception as exc:  # noqa: BLE001
        bad.append(f"checkpoint.npz: {type(exc).__name__}: {exc}")
    try:
        json.loads((out / "summary.json").read_text())
    except Exception as exc:  # noqa: BLE001
        bad.append(f"summary.json: {type(exc).__name__}: {exc}")
    return bad


def compare(ref: Path, out: Path) -> list[str]:
    diff = []
    with np.load(ref / "checkpoint.npz") as a, np.load(out / "checkpoint.npz") as b:
        for k in a.files:
            if k in ("scalar.wall_s", "scalar.timings_json"):  # wall times: differ from run to run
                continue
            if k not in b.files or a[k].shape != b[k].shape or not np.array_equal(a[k], b[k]):
                diff.append(f"checkpoint {k}")
    ha, hb = read_h5(ref / "run.h5"), read_h5(out / "run.h5")
    for k in ha:
        if k.startswith(("series/", "snapshots/", "static/")) and (k not in hb or ha[k].shape != hb[k].shape or not np.array_equal(ha[k], hb[k])):
            diff.append(f"run.h5 {k}")
    ta, fa = read_pvd(ref)
    tb, fb = read_pvd(out)
    if ta != tb:
        diff.append(f"cell.pvd times ({len(ta)} vs {len(tb)} frames)")
    for f, arrs in fa.items():
        for k, v in arrs.items():
            if f not in fb or k not in fb[f] or not np.array_equal(v, fb[f][k]):
                diff.append(f"{f} {k}")
    return diff


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=14)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/chaos")
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "chaos_cpu.json"))
    a = ap.parse_args()
    base = Path(a.out)
    shutil.rmtree(base, ignore_errors=True)
    base.mkdir(parents=True)
    scene = scene_file(base)
    rng = random.Random(a.seed)

    t0 = time.perf_counter()
    rc, so, se = run_cli(scene, base / "ref")
    ref_wall = time.perf_counter() - t0
    assert rc == 0, se
    summ = json.loads((base / "ref" / "summary.json").read_text())
    drive_step = int(round(summ["drive_start_s"] / summ["dt_s"]))
    with h5py.File(base / "ref" / "run.h5", "r") as f:
        rows = len(f["series/step"])
    with np.load(base / "ref" / "checkpoint.npz") as f:
        steps = int(f["scalar.step"])
    counts = {"hdf5.append": rows, "hdf5.flush~": rows, "hdf5.backup~": steps // 324 + 2, "checkpoint.written": steps // 324 + 2,
              "vtk.part": 2 * (steps // 324) + 4, "vtk.frame": steps // 324 + 1}
    print(f"reference: {steps} steps, {rows} series rows, drive from step {drive_step}, {ref_wall:.1f} s wall")

    # control: the comparison must be able to fail: a run of another fill seed differs from the reference
    ctrl_scene = base / "control.yaml"
    doc = yaml.safe_load(scene.read_text())
    doc["fill"]["seed"] += 1
    ctrl_scene.write_text(yaml.safe_dump(doc, sort_keys=False))
    rc, so, se = run_cli(ctrl_scene, base / "control")
    assert rc == 0, se
    control = compare(base / "ref", base / "control")
    print(f"control (fill.seed + 1): {len(control)} differing arrays")

    records = []
    for i in range(a.runs):
        kind = POINTS[i % len(POINTS)] if i < len(POINTS) else rng.choice(POINTS)
        out = base / f"run_{i:02d}"
        rec: dict = {"run": i, "kill": kind}
        if kind == "time":
            delay = rng.uniform(0.25, 0.85) * ref_wall
            rec["delay_s"] = round(delay, 3)
            rc, so, se = run_cli(scene, out, kill_after=delay)
        else:
            n = rng.randint(1, counts[kind])
            rec["at_occurrence"] = n
            rc, so, se = run_cli(scene, out, chaos=f"{kind}:{n}")
        rec["killed"] = rc == -9
        rec["exit_status"] = rc
        step, src = last_step(out)
        rec["last_row_step_at_kill"] = step
        rec["last_row_from"] = src
        rec["phase_at_kill"] = "setup" if step is None else ("settle" if step < drive_step else "drive")
        rec["files_after_kill"] = sorted(p.name for p in out.iterdir()) if out.exists() else []
        resumes = 0
        messages = []
        while rc != 0 and resumes < 3:
            has_ckpt = (out / "checkpoint.npz").is_file()
            rc, so, se = run_cli(scene, out, resume=has_ckpt)
            resumes += 1
            messages.append(("resume" if has_ckpt else "fresh start") + f": exit {rc}" + (f": {se.strip()[-300:]}" if rc else ""))
        rec["resumes"] = resumes
        rec["resumed_from_checkpoint"] = bool(messages) and messages[0].startswith("resume")
        rec["resume_log"] = messages
        rec["finished"] = rc == 0
        rec["unreadable"] = readable(out) if rc == 0 else ["run did not finish"]
        rec["mismatches"] = compare(base / "ref", out) if rc == 0 else ["run did not finish"]
        records.append(rec)
        print(f"run {i:2d}: kill {kind:18s} killed={rec['killed']} at step {step} ({rec['phase_at_kill']}, from {src}); "
              f"resumes {resumes}; mismatches {len(rec['mismatches'])}; unreadable {len(rec['unreadable'])}")

    killed = [r for r in records if r["killed"]]
    res = {
        "benchmark": "chaos: kill -9 at random moments, resume, compare bit for bit with the uninterrupted run",
        "device": f"cpu ({platform.processor() or platform.machine()}, {os.cpu_count()} cores)",
        "scene": "tests/data/tiny.yaml, outputs every 0.005 s (checkpoint, VTK, HDF5 snapshot), series every 0.002 s",
        "reference": {"steps": steps, "series_rows": rows, "drive_start_step": drive_step, "wall_s": round(ref_wall, 2)},
        "control_other_seed_differing_arrays": len(control),
        "runs": len(records),
        "kills": len(killed),
        "kills_by_point": {k: sum(1 for r in killed if r["kill"] == k) for k in POINTS},
        "kills_by_phase": {ph: sum(1 for r in killed if r["phase_at_kill"] == ph) for ph in ("setup", "settle", "drive")},
        "resumes": sum(r["resumes"] for r in records),
        "finished": sum(1 for r in records if r["finished"]),
        "runs_with_mismatches": sum(1 for r in records if r["mismatches"]),
        "runs_with_unreadable_files": sum(1 for r in records if r["unreadable"]),
        "records": records,
        "command": "python benchmarks/chaos.py " + " ".join(sys.argv[1:]),
    }
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(res, indent=2, default=str))
    print(json.dumps({k: v for k, v in res.items() if k != "records"}, indent=2, default=str))


if __name__ == "__main__":
    main()
