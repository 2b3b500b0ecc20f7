"""Pictures of the grain configuration in the split-bottom cell, coloured by the angle to the streamline.

- :func:`streamline_angle`: in-plane angle between each grain axis and the local azimuthal streamline.
- :func:`render_cell_png`: off-screen PNG (pyvista/VTK, no display needed) of the grains as capsules
  (spherocylinders; spheres where length == diameter) or, when the clump members are given (and not
  too many), as their member spheres, coloured with a diverging colormap centred on 0, with circles for the disc edge, the
  container wall and optional band edges.

pyvista is imported lazily, so importing this module never needs it; when rendering is impossible
(pyvista missing, no OpenGL context) :func:`render_cell_png` raises RuntimeError naming the cause.

The grains are drawn as one mesh built with numpy (one template surface transformed per grain), not
with VTK glyph filters: a capsule's caps must keep their radius while its cylinder is stretched, which
a uniformly scaled glyph cannot do, and the numpy build is fast (about 0.2 s for 20,000 grains). The
render time is set by the triangle count (software OpenGL draws about 1e6 triangles/s on 2 cores), so
the template is as coarse as the grains' size on screen allows and the total is kept under a budget;
one headlight is used (VTK's default five-light kit doubles the time).
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from .frames import streamline_angle  # noqa: F401 (re-exported: the old place)

__all__ = ["streamline_angle", "render_cell_png"]

SCALAR_BAR_TITLE = "angle to streamline (deg)"
MEMBER_SPHERE_LIMIT = 60_000    # clump member spheres drawn as such up to this count, else capsules


# --------------------------------------------------------------------------------------------------
# angle to the streamline
# --------------------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------------------
# surface templates and the batched mesh build
# --------------------------------------------------------------------------------------------------


def _capsule_template(n_phi: int, n_cap: int):
    """Unit-radius capsule template: directions n (V,3) on the unit sphere (= unit normals), the
    hemisphere sign s (V,) (+1 for the +x cap, -1 for the -x cap) and triangles (F,3).

    A vertex of a grain of radius r, half cylinder length h, centre c and frame (a, b, e) lies at
    c + r (n_x a + n_y b + n_z e) + s h a; the two equator rings coincide for h = 0 (a sphere) and
    bound the cylinder otherwise.
    """
    phi = 2.0 * np.pi * np.arange(n_phi) / n_phi
    rings_n, rings_s = [], []
    for i in range(1, n_cap + 1):                     # +x cap, from near the tip to the equator
        t = 0.5 * np.pi * i / n_cap
        rings_n.append(np.column_stack([np.full(n_phi, math.cos(t)), math.sin(t) * np.cos(phi),
                                        math.sin(t) * np.sin(phi)]))
        rings_s.append(np.ones(n_phi))
    for i in range(n_cap, 0, -1):                     # -x cap, from the equator to near the tip
        t = 0.5 * np.pi * i / n_cap
        rings_n.append(np.column_stack([np.full(n_phi, -math.cos(t)), math.sin(t) * np.cos(phi),
                                        math.sin(t) * np.sin(phi)]))
        rings_s.append(-np.ones(n_phi))
    n = np.vstack([[[1.0, 0.0, 0.0]], *rings_n, [[-1.0, 0.0, 0.0]]])
    s = np.concatenate([[1.0], *rings_s, [-1.0]])
    n_rings = 2 * n_cap
    last = 1 + n_rings * n_phi
    j = np.arange(n_phi)
    jn = (j + 1) % n_phi
    tris = [np.column_stack([np.zeros(n_phi, int), 1 + jn, 1 + j])]          # +x tip fan
    for k in range(n_rings - 1):
        a0, a1 = 1 + k * n_phi, 1 + (k + 1) * n_phi
        tris.append(np.column_stack([a0 + j, a0 + jn, a1 + j]))
        tris.append(np.column_stack([a0 + jn, a1 + jn, a1 + j]))
    a0 = 1 + (n_rings - 1) * n_phi
    tris.append(np.column_stack([a0 + j, a0 + jn, np.full(n_phi, last)]))  # -x tip fan
    return n, s, np.vstack(tris)


def _frames(axes: np.ndarray):
    """Orthonormal frames (a, b, e) with a the unit axis; zero axes become +x."""
    a = np.asarray(axes, dtype=float).reshape(-1, 3)
    norm = np.linalg.norm(a, axis=1, keepdims=True)
    ok = (norm[:, 0] > 0) & np.all(np.isfinite(a), axis=1)
    a = np.where(ok[:, None], a / np.where(norm > 0, norm, 1.0), np.array([1.0, 0.0, 0.0]))
    helper = np.where((np.abs(a[:, 2]) < 0.9)[:, None], np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    b = np.cross(a, helper)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    e = np.cross(a, b)
    return a, b, e


def _capsule_mesh_arrays(centres, axes, radii, half_cyl, scalars, n_phi, n_cap):
    """Points (N*V,3) float32, normals (N*V,3) float32, triangles (N*F,3) and per-point scalars."""
    n, s, tri = _capsule_template(n_phi, n_cap)
    a, b, e = _frames(axes)
    nv = len(n)
    dirs = (n[None, :, 0:1] * a[:, None, :] + n[None, :, 1:2] * b[:, None, :]
            + n[None, :, 2:3] * e[:, None, :])                                     # (N, V, 3)
    pts = (np.asarray(centres, float)[:, None, :] + radii[:, None, None] * dirs
           + (s[None, :, None] * half_cyl[:, None, None]) * a[:, None, :])
    faces = (tri[None, :, :] + (nv * np.arange(len(a)))[:, None, None]).reshape(-1, 3)
    point_scalars = np.repeat(np.asarray(scalars, float), nv)
    return (pts.reshape(-1, 3).astype(np.float32), dirs.reshape(-1, 3).astype(np.float32),
            faces, point_scalars)


def _polydata(pv, points, normals, faces, scalars):
    cells = np.empty((len(faces), 4), dtype=np.int64)
    cells[:, 0] = 3
    cells[:, 1:] = faces
    mesh = pv.PolyData(points, faces=cells.ravel())
    mesh.point_data["Normals"] = normals
    mesh.point_data.active_normals_name = "Normals"
    mesh.point_data["angle"] = scalars.astype(np.float32)
    return mesh


_TEMPLATES = ((16, 4), (12, 3), (8, 2), (6, 2), (6, 1))   # (n_phi, n_cap), finest first
_TRIANGLE_BUDGET = 3_000_000    # software OpenGL (llvmpipe) draws about 1e6 triangles/s on 2 cores


def _template_triangles(n_phi: int, n_cap: int) -> int:
    return 2 * n_phi + (2 * n_cap - 1) * 2 * n_phi


def _resolution(n_items: int, pixels_per_diameter: float) -> tuple[int, int]:
    """(n_phi, n_cap) of the template: no finer than the grains' size on screen needs, and coarse
    enough to keep the whole mesh under the triangle budget (the render time is set by it)."""
    if pixels_per_diameter >= 40:
        need = 0
    elif pixels_per_diameter >= 16:
        need = 1
    else:
        need = 2
    for k in range(need, len(_TEMPLATES)):
        if n_items * _template_triangles(*_TEMPLATES[k]) <= _TRIANGLE_BUDGET:
            return _TEMPLATES[k]
    return _TEMPLATES[-1]


def _circle_polyline(pv, radius: float, z: float, segments: int = 256):
    t = 2.0 * np.pi * np.arange(segments) / segments
    pts = np.column_stack([radius * np.cos(t), radius * np.sin(t), np.full(segments, z)])
    return pv.lines_from_points(pts, close=True)


# --------------------------------------------------------------------------------------------------
# rendering
# --------------------------------------------------------------------------------------------------


def _import_pyvista():
    try:
        import pyvista as pv
    except Exception as exc:  # ImportError, or a broken VTK install
        raise RuntimeError(f"cannot render the cell picture: pyvista is not importable ({exc!r}); "
                           "pip install pyvista") from exc
    pv.OFF_SCREEN = True
    return pv


def _as_per_grain(x, n: int, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    arr = arr.reshape(-1)
    if len(arr) != n:
        raise ValueError(f"{name} has {len(arr)} entries for {n} grains")
    return arr


def render_cell_png(path, *, centres, axes, radii, lengths, angles_deg, container_radius, disc_radius,
                    band_edges=None, title=None, view="top", size=(1400, 1400), member_points=None,
                    member_radii=None, member_grain=None, clim: float = 45.0) -> pathlib.Path:
    """Off-screen PNG of the cell (pyvista, no display needed): grains drawn as capsules/cylinders
    (or, for spheres, spheres), coloured by angles_deg with a diverging colormap centred on 0 (e.g. 'coolwarm',
    clim symmetric, e.g. [-45, 45]), with a scalar bar titled 'angle to streamline (deg)'. Circles (lines) mark
    the disc edge and the container wall, and optional extra circles at band_edges (radii, m). Camera from above
    (view='top') looking down -z, or an oblique 'iso' view.

    centres (N,3) and axes (N,3) in m (axes need not be unit); radii and lengths (N,) or scalars, the
    grain radius and its tip-to-tip length (a capsule: cylinder of length L - 2r with hemispherical caps;
    L <= 2r draws a sphere of radius r). angles_deg (N,) colours the grains (NaN: grey), on the
    colour range [-clim, clim] (values outside saturate). If member_points (M,3), member_radii (M,) and
    member_grain (M,) (each member's grain index) are given and M <= MEMBER_SPHERE_LIMIT, the clumps'
    member spheres are drawn instead of the capsules (their true, e.g. tapered or beaded, shape),
    coloured by their grain's angle; for more members the capsules are drawn (they look better at
    that density, where the spheres must be coarse, and render twice as fast).
    size is (width, height) in pixels. Returns the path written.

    Raises RuntimeError (naming the cause) when rendering is impossible: pyvista missing, or VTK
    could not create an off-screen OpenGL context.
    """
    if view not in ("top", "iso"):
        raise ValueError(f"view must be 'top' or 'iso', got {view!r}")
    width, height = (int(size[0]), int(size[1]))
    if width <= 0 or height <= 0:
        raise ValueError(f"size must be positive, got {size!r}")
    c = np.asarray(centres, dtype=float).reshape(-1, 3)
    n = len(c)
    ax = np.asarray(axes, dtype=float).reshape(-1, 3)
    if len(ax) != n:
        raise ValueError(f"axes has {len(ax)} rows for {n} grains")
    r = _as_per_grain(radii, n, "radii")
    length = _as_per_grain(lengths, n, "lengths")
    ang = _as_per_grain(angles_deg, n, "angles_deg")
    rc, rp = float(container_radius), float(disc_radius)
    clim = abs(float(clim)) or 45.0

    use_members = member_points is not None
    if use_members:
        if member_radii is None or member_grain is None:
            raise ValueError("member_points needs member_radii and member_grain too")
        mp = np.asarray(member_points, dtype=float).reshape(-1, 3)
        mr = _as_per_grain(member_radii, len(mp), "member_radii")
        mg = np.asarray(member_grain).reshape(-1).astype(np.int64)
        if len(mg) != len(mp):
            raise ValueError(f"member_grain has {len(mg)} entries for {len(mp)} members")
        if len(mg) and (mg.min() < 0 or mg.max() >= n):
            raise ValueError("member_grain indexes outside the grains")
        # many small member spheres must be drawn coarse to stay fast, and then look worse than
        # capsules (and take twice as long); beyond this count the capsules are drawn instead
        use_members = len(mp) <= MEMBER_SPHERE_LIMIT

    pv = _import_pyvista()
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    # ---- view: the world height seen, hence the grains' size on screen ---------------------------
    if view == "top":
        half_h = max(1.20 * rc, 1.08 * rc * height / width)   # room for the title and the bar
    else:
        half_h = 1.22 * rc * max(1.0, height / width)
    px_per_m = height / (2.0 * half_h)

    # ---- geometry --------------------------------------------------------------------------------
    if use_members:
        d_px = 2.0 * float(np.median(mr)) * px_per_m if len(mr) else 0.0
        n_phi, n_cap = _resolution(len(mp), d_px)
        pts, nrm, faces, sc = _capsule_mesh_arrays(mp, np.tile([0.0, 0.0, 1.0], (len(mp), 1)), mr,
                                                   np.zeros(len(mp)), ang[mg] if len(mg) else [],
                                                   n_phi, n_cap)
        z_top = float(np.max(mp[:, 2] + mr)) if len(mp) else 0.0
    else:
        d_px = 2.0 * float(np.median(r)) * px_per_m if n else 0.0
        n_phi, n_cap = _resolution(n, d_px)
        half_cyl = np.maximum(0.5 * length - r, 0.0)
        # spheres: the template's pole along z, so that from above the outline is its finest ring
        mesh_axes = np.where((half_cyl > 0.0)[:, None], ax, np.array([0.0, 0.0, 1.0]))
        pts, nrm, faces, sc = _capsule_mesh_arrays(c, mesh_axes, r, half_cyl, ang, n_phi, n_cap)
        z_top = float(np.max(c[:, 2] + np.maximum(r, 0.5 * length))) if n else 0.0
    z_bot = float(np.min(pts[:, 2])) if len(pts) else 0.0
    z_bot = min(z_bot, 0.0)

    try:
        # one headlight: the default light kit (5 lights) doubles the time of software rendering
        plotter = pv.Plotter(off_screen=True, window_size=(width, height), lighting="none")
        plotter.add_light(pv.Light(light_type="headlight", intensity=1.0))
    except Exception as exc:
        raise RuntimeError(f"cannot render the cell picture: VTK could not open an off-screen render "
                           f"window ({exc!r})") from exc
    try:
        plotter.set_background("#3a3a3a", top="#5a5a5a")
        font = max(10, min(24, height // 60))
        bar_h = min(0.2, max(0.085, 3.6 * font / height))     # bar + labels + title, no overlap
        bar_args = dict(title=SCALAR_BAR_TITLE, vertical=False, position_x=0.25, position_y=0.015,
                        width=0.5, height=bar_h, n_labels=7, fmt="%.0f", color="white",
                        title_font_size=font, label_font_size=max(9, int(0.8 * font)),
                        unconstrained_font_size=True)
        if len(pts):
            mesh = _polydata(pv, pts, nrm, faces, sc)
            plotter.add_mesh(mesh, scalars="angle", cmap="coolwarm", clim=[-clim, clim],
                             nan_color="#9a9a9a", smooth_shading=False, specular=0.3,
                             specular_power=20.0, ambient=0.2, diffuse=0.8,
                             scalar_bar_args=bar_args)
            try:   # labels below the bar, the title above it: they cannot overlap
                bar = plotter.scalar_bar
                bar.SetTextPositionToPrecedeScalarBar()
                bar.SetVerticalTitleSeparation(max(4, font // 2))
            except Exception:
                pass
        # ---- circles: container wall, disc edge, band edges (drawn over the top of the pile) -----
        lw = max(2.0, height / 450.0)
        z_line = z_top + 0.01 * rc
        plotter.add_mesh(_circle_polyline(pv, rc, z_line), color="black", line_width=lw * 1.5)
        plotter.add_mesh(_circle_polyline(pv, rp, z_line), color="#ffd000", line_width=lw * 1.5)
        if view == "iso":                                   # the wall's foot: a cylinder outline
            plotter.add_mesh(_circle_polyline(pv, rc, z_bot), color="black", line_width=lw)
        for be in np.atleast_1d(np.asarray(band_edges if band_edges is not None else [], float)):
            if be > 0:
                plotter.add_mesh(_circle_polyline(pv, float(be), z_line), color="#30ff60",
                                 line_width=lw)
        if title:
            plotter.add_text(str(title), position="upper_edge", font_size=max(8, height // 90),
                             color="white")
        # ---- camera --------------------------------------------------------------------------
        zc = 0.5 * (z_bot + z_top)
        if view == "top":
            plotter.enable_parallel_projection()
            plotter.camera.focal_point = (0.0, -0.10 * rc, zc)
            plotter.camera.position = (0.0, -0.10 * rc, zc + 10.0 * rc)
            plotter.camera.up = (0.0, 1.0, 0.0)
            plotter.camera.parallel_scale = half_h
        else:
            elev = math.radians(50.0)
            dist = half_h / math.tan(math.radians(15.0))
            plotter.camera.focal_point = (0.0, -0.22 * rc, zc)
            plotter.camera.position = (0.0, -dist * math.cos(elev), zc + dist * math.sin(elev))
            plotter.camera.up = (0.0, 0.0, 1.0)
            plotter.camera.view_angle = 30.0
        plotter.reset_camera_clipping_range()
        img = plotter.screenshot(str(path), return_img=True)
    except RuntimeError:
        raise
    except Exception as exc:
        raise RuntimeError(f"cannot render the cell picture: off-screen rendering failed ({exc!r}); "
                           "VTK needs an OpenGL context (EGL, OSMesa or an X display)") from exc
    finally:
        try:
            plotter.close()
        except Exception:
            pass
    if img is None or not path.exists():
        raise RuntimeError("cannot render the cell picture: VTK returned no image "
                           "(no usable OpenGL context?)")
    return path
