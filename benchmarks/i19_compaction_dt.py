"""Issue 19: does the isotropic start depend on preparation.compaction_dt_fraction?

For each fill seed and compaction dt fraction, runs a scene (default benchmarks/scenes/i15_small.yaml,
740 rice clumps) through its preparation (the frictionless, rotation-frozen compaction at that
fraction, then the settling with friction at the run's own dt) and a 2 ms drive, and records from
summary.json: the compaction's steps, dt, simulated time and bulk packing fraction (frames.BULK_DEFINITION,
the drive_start record's measure), and at the drive's start the bulk packing, <l_z^2> (with its
statistical error) and S. Wall seconds of the compaction (timings_s) too. CPU.

    python benchmarks/i19_compaction_dt.py [--scene S] [--seeds 3 4 5] [--fractions 0.1 0.2 0.3] [--out J]
        [--compaction-only]   (stop after the compaction: no settling, no drive)
    python benchmarks/i19_compaction_dt.py --summary RESULT.json [...]   (the table of docs/physics.md)

Results (2026-12-15, CPU): benchmarks/results/i19_compaction_dt_small_cpu.json (tests/data/rice_iso_small.yaml,
seeds 1-16, compaction only) and i19_compaction_dt_i15small_cpu.json (i15_small, seeds 3-11, to the drive start).

A fraction above the schema's 0.2 (the stable bound contact.STABLE_FRACTION of a hand dt) is set
past validation, to see whether the compaction is still stable there; the option itself refuses it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from splitcell.scene import load_scene  # noqa: E402


def scene_for(path: Path, seed: int, fraction: float):
    over = [f"fill.seed={seed}", "run.duration={time: 0.002}", "measurements.shear_zone=false", "measurements.order=false",
            "measurements.torque_transient=false", "outputs.png=false", "outputs.checkpoint_every=100.0"]
    sc = load_scene(path, over)
    # past validation (0.3 > the schema's 0.2): both places, as the preparation block resolves them
    sc.fill.compaction_dt_fraction = fraction
    if sc.preparation is not None:
        sc.preparation.compaction_dt_fraction = fraction
    return sc


def one(path: Path, seed: int, fraction: float, compaction_only: bool) -> dict:
    sc = scene_for(path, seed, fraction)
    t0 = time.perf_counter()
    if compaction_only:
        from splitcell.simulation import Simulation

        sim = Simulation(sc, "cpu", graphs=False)
        comp = sim.prepare()
        return {"seed": seed, "fraction": fraction, "wall_s": time.perf_counter() - t0, "run_dt_s": sim.dt,
                "compaction": _comp(comp)}
    from splitcell.runner import Runner

    with tempfile.TemporaryDirectory() as tmp:
        try:
            s = Runner(sc, Path(tmp) / "run", device="cpu", progress=False).run()
        except Exception as exc:  # an unstable compaction (SetupError): recorded, not fatal
            return {"seed": seed, "fraction": fraction, "error": str(exc)}
        s = json.loads((Path(tmp) / "run" / "summary.json").read_text())
    ds = s["drive_start"]
    return {"seed": seed, "fraction": fraction, "wall_s": time.perf_counter() - t0, "run_dt_s": s.get("dt_s"),
            "compaction_wall_s": ((s.get("timings_s") or {}).get("phases") or {}).get("compaction (fill.orientation: isotropic)"),
            "compaction": _comp(s["preparation"]["compaction"]),
            "drive_start": {"time_s": ds["time_s"], "phi_bulk": ds["packing_fraction_bulk"]["value"],
                            "lz2": ds["order"]["lz2"], "lz2_error": ds["order"]["lz2_error"], "S": ds["order"]["S"]}}


def _comp(c: dict) -> dict:
    return {"steps": c["steps"], "dt_s": c["dt_s"], "dt_fraction": c["dt_fraction"], "time_s": c["time_s"],
            "settled": c["settled"], "phi_bulk": c["packing_fraction_bulk"]["value"],
            "mean_height_m": c["mean_height_m"]["compacted"], "lz2": (c.get("compacted") or {}).get("lz2"),
            "S": (c.get("compacted") or {}).get("S")}


def summarize(paths: list[Path]) -> None:
    """Per fraction: mean, seed-to-seed sd and standard error over the seeds, and the seed-paired
    difference to the smallest fraction (mean +- its standard error, sd, largest |difference|)."""
    import math

    rows = [r for p in paths for r in json.loads(Path(p).read_text())["rows"] if "error" not in r]
    fr = sorted({r["fraction"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    by = {(r["seed"], r["fraction"]): r for r in rows}
    parts = [("compaction", "phi_bulk", 1.0), ("compaction", "mean_height_m", 1e3)]  # the height in mm
    if all("drive_start" in r for r in rows):
        parts += [("drive_start", "phi_bulk", 1.0), ("drive_start", "lz2", 1.0), ("drive_start", "S", 1.0)]
    print(f"seeds {seeds}")
    for part, k, sc in parts:
        for f in fr:
            v = [by[(s, f)][part][k] * sc for s in seeds if (s, f) in by]
            line = (f"{part}.{k}{' (mm)' if sc != 1 else ''} at {f:g}: mean {statistics.mean(v):.4f}, sd {statistics.stdev(v):.4f}, "
                    f"s.e. {statistics.stdev(v) / math.sqrt(len(v)):.4f} (n = {len(v)})")
            if f != fr[0]:
                dd = [(by[(s, f)][part][k] - by[(s, fr[0])][part][k]) * sc for s in seeds if (s, f) in by and (s, fr[0]) in by]
                line += (f"; minus {fr[0]:g}, paired: {statistics.mean(dd):+.4f} +- {statistics.stdev(dd) / math.sqrt(len(dd)):.4f} "
                         f"(sd {statistics.stdev(dd):.4f}, largest {max(abs(x) for x in dd):.4f})")
            print(line)
    for f in fr:
        w = [by[(s, f)].get("compaction_wall_s") for s in seeds if (s, f) in by]
        w = [x for x in w if x is not None]
        steps = [by[(s, f)]["compaction"]["steps"] for s in seeds if (s, f) in by]
        print(f"at {f:g}: compaction steps {statistics.mean(steps):.0f}" + (f", wall {statistics.mean(w):.1f} s (n = {len(w)})" if w else ""))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", type=Path, default=ROOT / "benchmarks" / "scenes" / "i15_small.yaml")
    ap.add_argument("--seeds", type=int, nargs="+", default=[3, 4, 5])
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.1, 0.2, 0.3])
    ap.add_argument("--compaction-only", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--summary", type=Path, nargs="+", default=None, help="summarize these result files (no runs)")
    a = ap.parse_args()
    if a.summary:
        summarize(a.summary)
        return 0
    rows = []
    for seed in a.seeds:
        for f in a.fractions:
            r = one(a.scene, seed, f, a.compaction_only)
            rows.append(r)
            print(json.dumps(r), flush=True)
            if a.out:
                a.out.write_text(json.dumps({"scene": str(a.scene), "rows": rows}, indent=1))
    # the difference to the smallest fraction, seed by seed, against the seed-to-seed spread at it
    base = min(a.fractions)
    for part, keys in (("compaction", ("phi_bulk", "mean_height_m")), ("drive_start", ("phi_bulk", "lz2", "S"))):
        for k in keys:
            at = {f: {r["seed"]: r[part][k] for r in rows if r["fraction"] == f and part in r and r[part].get(k) is not None}
                  for f in a.fractions}
            if len(at[base]) < 2:
                continue
            sd = statistics.stdev(at[base].values())
            for f in a.fractions:
                diffs = [at[f][s] - at[base][s] for s in at[f] if s in at[base]]
                if f != base and diffs:
                    print(f"{part}.{k}: f={f:g} minus f={base:g}, by seed: {[round(d, 5) for d in diffs]}, mean "
                          f"{statistics.mean(diffs):+.5f}; seed-to-seed sd at {base:g}: {sd:.5f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
