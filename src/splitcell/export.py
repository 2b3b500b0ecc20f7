"""Rebuild ParaView files and pictures from a run's HDF5 snapshots.

A run on a machine without pyvista (a GPU server) writes HDF5 only; `splitcell export RUN_DIR`
turns its snapshots (outputs.hdf5.snapshot_every, and the final one) into cell_export.pvd +
vtk_export/ and a PNG of the last snapshot, on any machine that has pyvista.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .model import KIND_DISC
from .shapes import rotate


@dataclass
class Frame:
    """Every sphere of the cell at one instant, and the grain-level data of clumps."""

    time: float
    disc_angle: float
    x: np.ndarray  # (N,3) sphere centres, m
    radius: np.ndarray  # (N,)
    kind: np.ndarray  # (N,)
    grain: np.ndarray  # (N,) clump index of each sphere (-1 if none), or the sphere's own index
    grain_x: np.ndarray  # (G,3) grain centres
    grain_v: np.ndarray  # (G,3)
    grain_axis: np.ndarray | None  # (G,3) unit axes of clumps (None for spheres)
    grain_length: np.ndarray  # (G,) tip-to-tip length along the axis, m
    grain_radius: np.ndarray  # (G,) largest member radius, m


def _rotated_about_z(x0: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * x0[:, 0] - s * x0[:, 1], s * x0[:, 0] + c * x0[:, 1], x0[:, 2]])


def read_frames(h5_path: Path) -> list[Frame]:
    """All snapshots of a run, in time order."""
    frames = []
    with h5py.File(h5_path, "r") as f:
        st = f["static"]
        radius = st["radius"][...]
        kind = st["kind"][...]
        clumps = "clump_member_offset" in st
        x0 = np.zeros((len(radius), 3))
        x0[len(radius) - len(st["initial_position"]):] = st["initial_position"][...]  # members: from the poses
        if clumps:
            start = st["clump_member_start"][...]
            offset = st["clump_member_offset"][...]
            n_mem = len(offset)
            counts = np.diff(np.append(start, n_mem))
            owner = np.repeat(np.arange(len(start)), counts)
            proj = offset[:, 0]
            lo = np.minimum.reduceat(proj - radius[:n_mem], start)
            hi = np.maximum.reduceat(proj + radius[:n_mem], start)
            g_len = hi - lo
            g_rad = np.maximum.reduceat(radius[:n_mem], start)
        snaps = f.get("snapshots", {})
        for name in snaps:
            g = snaps[name]
            t = float(g.attrs["time"])
            angle = float(g.attrs.get("disc_angle", 0.0))
            if clumps:
                bx = g["clump_x"][...].astype(np.float64)
                bq = g["clump_q"][...].astype(np.float64)
                x = x0.copy()
                x[:n_mem] = bx[owner] + rotate(bq[owner], offset)
                glued = kind == KIND_DISC
                x[glued] = _rotated_about_z(x0[glued], angle)
                axes = rotate(bq, np.tile([1.0, 0.0, 0.0], (len(bq), 1)))
                grain = np.full(len(kind), -1, np.int64)  # -1: not part of a clump (glued spheres)
                grain[:n_mem] = owner
                frames.append(Frame(t, angle, x, radius, kind, grain, bx, g["clump_v"][...], axes, g_len, g_rad))
            else:
                x = g["position"][...].astype(np.float64)
                free = kind == 0
                frames.append(
                    Frame(t, angle, x, radius, kind, np.arange(len(kind)), x[free], g["velocity"][...][free], None,
                          2 * radius[free], radius[free])
                )
    frames.sort(key=lambda fr: fr.time)
    return frames


def walls_of_run(h5_path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    with h5py.File(h5_path, "r") as f:
        st = f["static"]
        names = sorted(k[len("wall_"):-len("_vertices")] for k in st if k.startswith("wall_") and k.endswith("_vertices"))
        return {n: (st[f"wall_{n}_vertices"][...], st[f"wall_{n}_faces"][...]) for n in names}


def export_vtk(run_dir: Path) -> Path:
    """Write run_dir/export/cell.pvd from the snapshots; returns the .pvd path."""
    from .io.vtk import VTKWriter

    h5 = Path(run_dir) / "run.h5"
    frames = read_frames(h5)
    if not frames:
        raise ValueError(f"{h5} holds no snapshots: set outputs.hdf5.snapshot_every, or let the run finish")
    walls = walls_of_run(h5)
    out = Path(run_dir) / "export"
    w = VTKWriter(out, walls, {"disc": (0.0, 0.0)} if "disc" in walls else {})
    for fr in frames:
        data = {"id": np.arange(len(fr.kind), dtype=np.int64), "kind": fr.kind.astype(np.uint8)}
        if fr.grain_axis is not None:
            data["grain_id"] = fr.grain
            axis = np.zeros_like(fr.x)
            n_mem = int(np.sum(fr.kind == 3))
            axis[:n_mem] = fr.grain_axis[fr.grain[:n_mem]]
            data["axis"] = axis
        w.write_frame(fr.time, fr.x, fr.radius, point_data=data, wall_angles={"disc": fr.disc_angle} if "disc" in walls else None)
    w.close()
    return out / "cell.pvd"


def render_png(run_dir: Path, path: Path | None = None, *, layer_depth: float = 2.0) -> Path:
    """Top view of the last snapshot: the surface grains (centres within `layer_depth` grain
    diameters of the free surface) coloured by their angle to the streamline (render.py)."""
    import yaml

    from .render import render_cell_png, streamline_angle
    from .frames import surface_height

    h5 = Path(run_dir) / "run.h5"
    frames = read_frames(h5)
    if not frames:
        raise ValueError(f"{h5} holds no snapshots")
    fr = frames[-1]
    if fr.grain_axis is None:
        raise ValueError("the run has spheres only: there is no grain axis to colour by")
    walls = walls_of_run(h5)
    r_p = float(np.max(np.hypot(*walls["disc"][0][:, :2].T)))
    r_c = float(np.max(np.hypot(*walls["ring"][0][:, :2].T)))
    with h5py.File(h5, "r") as f:
        scene = yaml.safe_load(f["provenance"].attrs["scene_yaml"])
    d = float(scene["particles"]["diameter"])
    omega = float(scene["drive"]["omega"]) or 1.0
    top = surface_height(fr.grain_x, d)
    sel = fr.grain_x[:, 2] > top - layer_depth * d
    angles = streamline_angle(fr.grain_x[sel], fr.grain_axis[sel], np.sign(omega))
    out = Path(path) if path else Path(run_dir) / "cell_top.png"
    return render_cell_png(
        out,
        centres=fr.grain_x[sel],
        axes=fr.grain_axis[sel],
        radii=fr.grain_radius[sel],
        lengths=fr.grain_length[sel],
        angles_deg=angles,
        container_radius=r_c,
        disc_radius=r_p,
        title=f"{scene['name']}: surface grains at t = {fr.time:.3f} s",
    )
