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
from pathlib import Path

import numpy as np
import trimesh


@dataclass
class Wall:
    """One wall mesh and how it moves (rotation about the vertical axis through `centre`)."""

    name: str
    mesh: trimesh.Trimesh
    rotating: bool = False
    centre: tuple[float, float] = (0.0, 0.0)



def _band_faces(rows: int, segments: int, cylinder: bool) -> np.ndarray:
    """Faces of `rows` bands between rings of `segments` vertices (ring k starts at k segments):
    per band k and segment s two triangles, in the order k, s (the loops this replaces)."""
    k, s = np.meshgrid(np.arange(rows), np.arange(segments), indexing="ij")
    a, b = (k * segments + s).ravel(), ((k + 1) * segments + s).ravel()
    s1 = ((s + 1) % segments).ravel()
    a1, b1 = (k * segments).ravel() + s1, ((k + 1) * segments).ravel() + s1
    if cylinder:
        t1, t2 = np.stack([a, a1, b1], 1), np.stack([a, b1, b], 1)
    else:
        t1, t2 = np.stack([a, b, b1], 1), np.stack([a, b1, a1], 1)
    return np.stack([t1, t2], 1).reshape(-1, 3)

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
    return trimesh.Trimesh(verts, _band_faces(rings, segments, False), process=False)


def cylinder_side_mesh(radius: float, height: float, segments: int) -> trimesh.Trimesh:
    """Open cylinder side from z = 0 to height, split along z into near-square faces."""
    rows = max(1, int(round(height / (2 * np.pi * radius / segments))))
    verts = np.vstack([_circle(radius, segments, height * k / rows) for k in range(rows + 1)])
    return trimesh.Trimesh(verts, _band_faces(rows, segments, True), process=False)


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
    for k, item in enumerate(extra):
        path, scale, offset = item[:3]
        closed = item[3] if len(item) > 3 else True
        mesh = load_wall_mesh(path, key=f"geometry.extra_walls.{k}.stl", scale=scale, offset=offset, closed=closed)
        walls.append(Wall(f"extra_{k}", mesh))
    return walls


class MeshError(ValueError):
    """A wall mesh file that cannot be used; the message names the scene key and the file."""


MESH_SUFFIXES = (".stl", ".obj", ".ply")


def load_wall_mesh(
    path: str, *, key: str, scale: float = 1.0, offset=(0.0, 0.0, 0.0), closed: bool = True,
    cell_size: float | None = None, grain_diameter: float | None = None,
) -> trimesh.Trimesh:
    """Read and check a static wall mesh (STL, OBJ or PLY) before anything reaches wp.Mesh.

    Refused, with the key and the file named: a missing, empty or unreadable file; a file that
    holds no triangles; non-finite vertices; degenerate (zero-area) triangles; with `closed`
    (a solid obstacle, whose inside the fill keeps clear) an open or non-manifold surface or one
    whose faces point inwards; and, given `cell_size` (m, the container diameter) and
    `grain_diameter` (m), a mesh larger than 20 cells or smaller than a tenth of a grain (a file
    in mm read as m, or the reverse) or one lying wholly outside the cell."""
    where = f"{key}: {path}"
    p = Path(path)
    if not p.is_file():
        raise MeshError(f"{where}: file not found" + (" (it is a directory)" if p.is_dir() else ""))
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"{where}: unknown mesh format '{p.suffix}'; give an STL, OBJ or PLY file")
    try:
        size = p.stat().st_size
        with open(p, "rb"):
            pass
    except OSError as exc:
        raise MeshError(f"{where}: cannot read the file: {exc.strerror or exc}") from None
    if size == 0:
        raise MeshError(f"{where}: the file is empty (0 bytes); export the mesh again")
    try:
        mesh = trimesh.load(str(p), force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds on malformed files
        raise MeshError(f"{where}: not a readable {p.suffix[1:].upper()} mesh ({type(exc).__name__}: {exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or len(mesh.vertices) < 3:
        raise MeshError(f"{where}: the file holds no triangles (not a mesh, or an empty one)")
    v = np.asarray(mesh.vertices, float)
    f = np.asarray(mesh.faces)
    if not np.all(np.isfinite(v)):
        raise MeshError(f"{where}: {int((~np.isfinite(v)).any(1).sum())} vertices are not finite (NaN or inf); repair the mesh")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{where}: faces refer to vertices that do not exist; the file is corrupt")
    v = v * scale + np.asarray(offset, float)
    mesh = trimesh.Trimesh(v, f, process=False)
    mesh.merge_vertices()  # STL repeats each corner per face: share them to see the surface's edges
    extent = float(np.max(mesh.extents))
    area = np.asarray(mesh.area_faces)
    tiny = area <= 1e-12 * max(extent, 1e-300) ** 2
    if tiny.any():
        raise MeshError(
            f"{where}: {int(tiny.sum())} of {len(area)} triangles are degenerate (zero area; first: face {int(np.argmax(tiny))}); "
            "remove them (trimesh: mesh.update_faces(mesh.nondegenerate_faces())) and export again"
        )
    if closed:
        edges = np.sort(mesh.edges, axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        open_edges, nonmanifold = int((counts == 1).sum()), int((counts > 2).sum())
        if open_edges or nonmanifold:
            raise MeshError(
                f"{where}: a closed wall needs a watertight, manifold surface, but {open_edges} edges are open and "
                f"{nonmanifold} are shared by more than two triangles; repair the mesh, or set "
                f"{key.rsplit('.', 1)[0]}.closed: false for an open surface (a baffle, no inside)"
            )
        if not mesh.is_winding_consistent:
            raise MeshError(f"{where}: the triangles' orientation is inconsistent (normals flip across edges); repair the mesh")
        if mesh.volume <= 0:
            raise MeshError(f"{where}: the faces point inwards (volume {mesh.volume:.3g} m^3); invert the mesh (trimesh: mesh.invert())")
    if cell_size is not None and extent > 20 * cell_size:
        raise MeshError(
            f"{where}: the mesh spans {extent:.4g} m after scale = {scale}, {extent / cell_size:.3g} times the cell "
            f"({cell_size:.4g} m); a file in millimetres needs scale: 0.001"
        )
    if grain_diameter is not None and extent < 0.1 * grain_diameter:
        raise MeshError(
            f"{where}: the mesh spans only {extent:.4g} m after scale = {scale}, less than a tenth of a grain "
            f"(d = {grain_diameter:.4g} m); check scale (a file in metres needs scale: 1)"
        )
    if cell_size is not None:
        lo, hi = mesh.bounds
        r = 0.5 * cell_size
        if lo[0] > r or lo[1] > r or hi[0] < -r or hi[1] < -r or hi[2] < 0:
            raise MeshError(
                f"{where}: the mesh lies outside the cell (bounds {np.round(lo, 4).tolist()} to {np.round(hi, 4).tolist()} m; "
                f"the cell spans |x|, |y| <= {r:.4g} m, z >= 0); check offset and scale"
            )
    return mesh
