"""A run folder as the analyses read it: the error for one that cannot be analysed, dotted
access to the scene dict saved in run.h5, and which cell made the run."""

from __future__ import annotations

from pathlib import Path

import h5py
import yaml


class AnalysisError(RuntimeError):
    """A run folder that cannot be analysed (missing run.h5, no scene)."""


def scene_get(d: dict, path: str, default=None):
    cur = d
    for k in path.split("."):
        if not isinstance(cur, dict) or k not in cur:
            return default
        cur = cur[k]
    return default if cur is None else cur


def cell_of_run(run_dir) -> str:
    """geometry.cell of the scene a run was made with (split_bottom for older runs)."""
    h5p = Path(run_dir) / "run.h5"
    if not h5p.exists():
        return "split_bottom"
    with h5py.File(h5p, "r") as f:
        sy = f["provenance"].attrs.get("scene_yaml") if "provenance" in f else None
    if sy is None:
        return "split_bottom"
    scene = yaml.safe_load(sy.decode() if isinstance(sy, bytes) else str(sy))
    return str(scene_get(scene, "geometry.cell", "split_bottom") or "split_bottom")
