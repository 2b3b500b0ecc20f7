"""Frames and surfaces shared by cells, samplers, pictures and analyses (numpy only).

- surface_height: the free-surface height of a heap of grains (median of column tops);
- bulk_region / bulk_packing_fraction: the split-bottom cell's bulk layer on the sampler's
  (r, z) field bins and its packing fraction (results.json shear_zone.packing_fraction_bulk,
  summary.json drive_start.packing_fraction_bulk);
- the split-bottom cell's local frame of a grain at (x, y): e_flow = sign(Omega) e_phi (the
  streamline), e_in = -e_r (toward the axis), e_z; the angle of a grain axis to the streamline
  has one spelling, inplane_angle of the local axis components (local_axes): the sampler uses
  the two, the pictures streamline_angle (the same two, with NaN where the angle is undefined);
- minimum_image: periodic separations (the plane shear cell's box).
"""

from __future__ import annotations

import math

import numpy as np


def surface_height(x: np.ndarray, d: float) -> float:
    """Median over 2d x 2d columns of the highest grain centre: the free-surface height, m."""
    # column by column (x, then y): numpy's reductions over axis 0 of an (n, 2) array are ~10x
    # slower than over a vector; the same keys as np.floor(x[:, :2] / (2 d)), so the same value
    s = 2 * d
    kx = np.floor(x[:, 0] / s).astype(np.int64)
    ky = np.floor(x[:, 1] / s).astype(np.int64)
    kx -= kx.min()
    ky -= ky.min()
    kx *= int(ky.max()) + 1
    kx += ky
    flat = kx
    top = np.full(int(flat.max()) + 1, -np.inf)
    np.maximum.at(top, flat, x[:, 2])  # the highest centre of each column (no sort: 3x faster)
    return float(np.median(top[np.bincount(flat, minlength=len(top)) > 0]))


BULK_DEFINITION = (
    "sum of the free grains' volumes (clump template volumes; spheres 4/3 pi r^3), each in the field bin of its "
    "centre (r bins of width d/2, z bins of width d), over the bins with r from 2 d to R_container - d and z from "
    "dz to 0.5 d below the surface height (frames.surface_height), over the volume of those bins"
)


def bulk_region(nr: int, nz: int, dr: float, dz: float, d: float, r_container: float, z_s: float):
    """The bulk layer on the (r, z) field bins: (ring, sel, vol): the bin volumes per r bin
    (m^3, [k dr, (k+1) dr) x dz), the selected bins (nr, nz) and their total volume (m^3; 0 when
    none): r from 2 d to R_container - d, z from the second bin to 0.5 d below z_s (to z_s when the
    layer is too shallow for that)."""
    ring = np.pi * ((np.arange(nr) + 1) ** 2 - np.arange(nr) ** 2) * dr * dr * dz  # bin volume, m^3
    kr = np.arange(nr)
    jz = np.arange(nz)
    sel_r = (kr * dr >= 2 * d) & ((kr + 1) * dr <= r_container - d)
    sel_z = (jz >= 1) & ((jz + 1) * dz <= z_s - 0.5 * d)
    if not np.any(sel_z):
        sel_z = (jz + 1) * dz <= z_s
    sel = sel_r[:, None] & sel_z[None, :]
    vol = float(np.sum(ring[:, None] * np.ones(nz)[None, :] * sel)) if np.any(sel) else 0.0
    return ring, sel, vol


def bin_volumes(x: np.ndarray, volume, nr: int, nz: int, dr: float, dz: float) -> np.ndarray:
    """Grain volume per (r, z) field bin, (nr, nz), each grain in the bin of its centre (the
    sampler's binning: r bins clamped to the last, grains outside 0 <= z < nz dz left out)."""
    x = np.asarray(x, np.float64)
    r = np.hypot(x[:, 0], x[:, 1])
    ir = np.minimum((r / dr).astype(int), nr - 1)
    iz = (x[:, 2] / dz).astype(int)
    inside = (iz >= 0) & (iz < nz)
    vol = np.broadcast_to(np.asarray(volume, np.float64), len(x))[inside]
    return np.bincount((ir * nz + iz)[inside], vol, minlength=nr * nz).reshape(nr, nz)


def bulk_packing_fraction(x: np.ndarray, volume, d: float, r_container: float, nr: int, nz: int, dr: float, dz: float) -> dict:
    """The bulk packing fraction of one configuration (BULK_DEFINITION), with the surface height
    and the region it used: {"value", "surface_height_m", "bins", "region_volume_m3"}; value None
    when the layer has no bulk bins."""
    z_s = surface_height(np.asarray(x, np.float64), d)
    _, sel, vol = bulk_region(nr, nz, dr, dz, d, r_container, z_s)
    v = bin_volumes(x, volume, nr, nz, dr, dz)
    phi = float(np.sum(v[sel]) / vol) if vol > 0 else None
    return {"value": phi, "surface_height_m": z_s, "bins": int(sel.sum()), "region_volume_m3": vol}


def local_axes(x: np.ndarray, axes: np.ndarray, omega_sign: float) -> np.ndarray:
    """Axis components in the local frame (e_flow, e_in, e_z) of each grain's position."""
    r = np.hypot(x[:, 0], x[:, 1])
    r = np.where(r > 0, r, 1.0)
    cx, cy = x[:, 0] / r, x[:, 1] / r  # e_phi = (-cy, cx), e_in = (-cx, -cy)
    a0, a1 = axes[:, 0], axes[:, 1]
    out = np.empty((len(x), 3))
    # the dot products summed as a sum over the two components would be (from +0.0: the signs of zeros alike)
    out[:, 0] = omega_sign * ((0.0 + a0 * -cy) + a1 * cx)
    out[:, 1] = (0.0 + a0 * -cx) + a1 * -cy
    out[:, 2] = axes[:, 2]
    return out


def inplane_angle(l_local: np.ndarray) -> np.ndarray:
    """Angle of the horizontal projection to the streamline, deg, folded to (-90, 90] (headless);
    positive when the axis, oriented along the flow, tilts toward the axis of rotation."""
    lf, li = l_local[:, 0] + 0.0, l_local[:, 1]  # + 0.0: -0.0 is 0.0 (atan2(0, -0.0) would be 180)
    flip = np.where(lf < 0, -1.0, 1.0)
    th = np.degrees(np.arctan2(li * flip, lf * flip))
    return np.where(th <= -90.0, th + 180.0, th)


def streamline_angle(centres: np.ndarray, axes: np.ndarray, omega_sign: float = 1.0) -> np.ndarray:
    """In-plane angle (degrees, in (-90, 90]) between each grain's axis and the local streamline of the
    split-bottom cell (azimuthal direction about the z axis, oriented with the disc's rotation sign).
    Convention: theta > 0 when the axis, oriented along the flow, is tilted toward the axis of rotation
    (toward the faster-moving inner layers: the flow-aligning direction of sheared nematics, rotated from
    the streamline toward the extensional direction of the local shear, since omega(r) falls with r).
    Axes are headless (l and -l are the same grain). The axis is projected on the horizontal plane first.

    For a grain at (x, y): e_phi = (-y, x)/r, e_flow = sign(omega_sign) e_phi, e_in = -(x, y)/r, and
    theta = atan2(a.e_in, a.e_flow) with a the horizontal projection of the axis, flipped so that
    a.e_flow >= 0: inplane_angle(local_axes(...)), the sampler's spelling. Grains on the rotation
    axis (r = 0) or with a vertical axis (no horizontal projection) get NaN. centres and axes are (N, 2) or (N, 3) (only x and y are used); a single grain
    may be given as 1-D arrays, in which case the result is still an array of shape (1,).
    """
    c = np.atleast_2d(np.asarray(centres, dtype=float))
    a = np.atleast_2d(np.asarray(axes, dtype=float))
    if c.ndim != 2 or c.shape[1] < 2 or a.ndim != 2 or a.shape[1] < 2:
        raise ValueError(f"centres and axes must be (N, 2) or (N, 3), got {c.shape} and {a.shape}")
    if len(c) != len(a):
        raise ValueError(f"centres ({len(c)}) and axes ({len(a)}) differ in length")
    s = float(np.sign(omega_sign))
    if s == 0.0 or not np.isfinite(s):
        raise ValueError(f"omega_sign must be a nonzero number, got {omega_sign!r}")

    a3 = np.zeros((len(a), 3))
    a3[:, : min(a.shape[1], 3)] = a[:, :3]
    theta = inplane_angle(local_axes(c, a3, s))
    r = np.hypot(c[:, 0], c[:, 1])
    horiz = np.hypot(a3[:, 0], a3[:, 1])
    scale = np.maximum(np.linalg.norm(a, axis=1), np.finfo(float).tiny)
    bad = (r <= 0.0) | (horiz <= 1e-12 * scale) | ~np.isfinite(theta)
    return np.where(bad, np.nan, theta)


def minimum_image(dv: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Separations dv (..., k) folded into [-period/2, period/2] per axis (minimum image)."""
    return dv - period * np.round(dv / period)


def field_layout(d: float, r_container: float, fill_height: float) -> tuple[float, float, int, int]:
    """The fields table's bins: (dr, dz, nr, nz): r bins of width d/2 out to the container wall,
    z bins of width d up to H + 4 d."""
    return 0.5 * d, d, int(math.ceil(r_container / (0.5 * d))), int(math.ceil((fill_height + 4 * d) / d))
