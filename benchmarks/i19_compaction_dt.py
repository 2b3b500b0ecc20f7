"""Issue 19: does the isotropic start depend on preparation.compaction_dt_fraction?

For each fill seed and compaction dt fraction, runs a scene (default benchmarks/scenes/i15_small.yaml,
740 rice clumps) through its preparation (the frictionless, rotation-frozen compaction at that
fraction, then the settling with friction at the run's own dt) and a 2 ms drive, and records from
summary.json: the compaction's steps, dt, simulated time and bulk packing fraction (frames.BULK_DEFINITION,
the drive_start record's measure), and at the drive's start the bulk packing, <l_z^2> (with its
statistical error) and S. Wall seconds of the compaction (timings_s) too. CPU.

    python benchmarks/i19_compaction_dt.py [--scene S] [--seeds 3 4 5] [--fractions 0.1 0.2 0.3] [--out J]
        [--compaction-only]   (stop after the compaction: no settling, no drive)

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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", type=Path, default=ROOT / "benchmarks" / "scenes" / "i15_small.yaml")
    ap.add_argument("--seeds", type=int, nargs="+", default=[3, 4, 5])
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.1, 0.2, 0.3])
    ap.add_argument("--compaction-only", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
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
