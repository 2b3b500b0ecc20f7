"""Wall meshes of the split-bottom cell, built with trimesh.

The cell is centred on the z axis with its bottom at z = 0:
- `disc`: the rotating bottom disc, radius R_p, a flat triangulated polygon at z = 0;
- `ring`: the static bottom annulus from R_p to R_c at z = 0;
- `side`: the static cylindrical side wall of radius R_c from z = 0 to the container height;
- `extra_<k>`: static meshes from STL files.
The disc and ring are separate meshes so that a grain over the split touches both at once.
Polygons are inscribed: vertices lie on the nominal circle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh


@dataclass
class Wall:
    """One wall mesh and how it moves (rotation about the vertical axis through `centre`)."""

    name: str
    mesh: trimesh.Trimesh
    rotating: bool = False
    centre: tuple[float, float] = (0.0, 0.0)


def _circle(radius: float, segments: int, z: float) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(segments, z)])


def disc_mesh(radius: float, segments: int) -> trimesh.Trimesh:
    """Flat disc at z = 0 (normal +z), triangulated as concentric rings for well-shaped faces."""
    rings = max(1, int(round(segments / (2 * np.pi) / 2)))
    verts = [np.zeros((1, 3))]
    faces = []
    for k in range(1, rings + 1):
        verts.append(_circle(radius * k / rings, segments, 0.0))
    verts = np.vstack(verts)
    # centre fan
    for s in range(segments):
        faces.append([0, 1 + s, 1 + (s + 1) % segments])
    for k in range(1, rings):
        a0 = 1 + (k - 1) * segments
        b0 = 1 + k * segments
        for s in range(segments):
            s1 = (s + 1) % segments
            faces.append([a0 + s, b0 + s, b0 + s1])
            faces.append([a0 + s, b0 + s1, a0 + s1])
    return trimesh.Trimesh(verts, np.asarray(faces), process=False)


def annulus_mesh(r_in: float, r_out: float, segments: int) -> trimesh.Trimesh:
    """Flat annulus at z = 0 (normal +z)."""
    rings = max(1, int(round((r_out - r_in) / (2 * np.pi * r_out / segments))))
    verts = np.vstack([_circle(r_in + (r_out - r_in) * k / rings, segments, 0.0) for k in range(rings + 1)])
    faces = []
    for k in range(rings):
        a0, b0 = k * segments, (k + 1) * segments
        for s in range(segments):
            s1 = (s + 1) % segments
            faces.append([a0 + s, b0 + s, b0 + s1])
            faces.append([a0 + s, b0 + s1, a0 + s1])
    return trimesh.Trimesh(verts, np.asarray(faces), process=False)


def cylinder_side_mesh(radius: float, height: float, segments: int) -> trimesh.Trimesh:
    """Open cylinder side from z = 0 to height, split along z into near-square faces."""
    rows = max(1, int(round(height / (2 * np.pi * radius / segments))))
    verts = np.vstack([_circle(radius, segments, height * k / rows) for k in range(rows + 1)])
    faces = []
    for k in range(rows):
        a0, b0 = k * segments, (k + 1) * segments
        for s in range(segments):
            s1 = (s + 1) % segments
            faces.append([a0 + s, a0 + s1, b0 + s1])
            faces.append([a0 + s, b0 + s1, b0 + s])
    return trimesh.Trimesh(verts, np.asarray(faces), process=False)


def split_bottom_walls(
    *,
    container_diameter: float,
    disc_diameter: float,
    container_height: float,
    segments: int,
    extra: list[tuple[str, float, tuple[float, float, float]]] = (),
) -> list[Wall]:
    """The walls of the cell; `extra` lists (stl path, scale, offset) of additional static walls."""
    r_c = 0.5 * container_diameter
    r_p = 0.5 * disc_diameter
    walls = [
        Wall("disc", disc_mesh(r_p, segments), rotating=True),
        Wall("ring", annulus_mesh(r_p, r_c, segments)),
        Wall("side", cylinder_side_mesh(r_c, container_height, segments)),
    ]
    for k, (path, scale, offset) in enumerate(extra):
        mesh = trimesh.load(path, force="mesh")
        mesh.apply_scale(scale)
        mesh.apply_translation(offset)
        walls.append(Wall(f"extra_{k}", mesh))
    return walls
