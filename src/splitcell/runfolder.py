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


# the runner's resolved scene (every run writes it), then a campaign's resolved scene.yaml: a user's own,
# unresolved scene.yaml kept in a run folder does not win over what the run was made with
SCENE_FILES = ("scene_as_run.yaml", "scene.yaml")


def run_scene(run_dir, *, h5: bool = True) -> dict | None:
    """The scene a run was made with: run.h5's /provenance scene_yaml (h5=False: never opened),
    else the folder's scene_as_run.yaml or scene.yaml (a folder kept without its run.h5, e.g.
    docs/examples); None where there is none."""
    d = Path(run_dir)
    sy = None
    if h5 and (d / "run.h5").exists():
        with h5py.File(d / "run.h5", "r") as f:
            sy = f["provenance"].attrs.get("scene_yaml") if "provenance" in f else None
    if sy is not None:
        return yaml.safe_load(sy.decode() if isinstance(sy, bytes) else str(sy))
    for name in SCENE_FILES:
        if (d / name).is_file():
            return yaml.safe_load((d / name).read_text())
    return None


def cell_of_run(run_dir) -> str:
    """geometry.cell of the scene a run was made with (split_bottom for older runs)."""
    scene = run_scene(run_dir)
    return str(scene_get(scene or {}, "geometry.cell", "split_bottom") or "split_bottom")
