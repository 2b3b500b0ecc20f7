"""Elongated grains as rigid clumps of overlapping spheres, and the mass properties of their union.

A template is a set of member spheres in the body frame: offsets (M,3) from the centre of mass
along the principal axes (the grain axis, of least inertia, is body x) and radii (M,). The
generators take the grain length L (tip to tip) and diameter d:

- rice:     spheres on the axis inscribed in a prolate spheroid of width d: the sphere at
            axial position s has the radius of the largest sphere centred there that fits in
            the spheroid, b sqrt(1 - s^2/(a^2 - b^2)) (b = d/2). The row stops where that radius
            falls to d/4 (sharper tips would be soft Hertz contacts that sink deep into their
            neighbours), and a is chosen so the end spheres still reach +-L/2; centres spaced at
            most d/4.
- cylinder: equal spheres of diameter d with centres from -(L-d)/2 to (L-d)/2, spaced at most
            d/4: a spherocylinder of length L. The flat ends of a real cylinder are replaced by
            hemispherical caps of the same diameter (same L, slightly less volume).
- peg:      a cylinder whose two end spheres have diameter 0.7 d, centres placed so the tips stay
            at +-L/2: a chamfered end, as wooden pegs have.
- chain:    the paper's own simulation grains: equal spheres of diameter d, the overlap of each
            neighbouring pair drawn uniformly in 30-70% of d, and the number of spheres chosen
            so that the length comes closest to L; so both the overlap and the count vary from
            grain to grain (less interlocking).
- custom:   offsets and radii given by the scene.

Mass properties are those of the union of the spheres, not the sum. For spheres on one axis the
union is a solid of revolution and is integrated along the axis (fine quadrature); otherwise on
a voxel grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import trapezoid

from .order import order_tensor_from_moment  # noqa: F401 (re-exported: the old place)
from .order import order_tensor_of_axes as order_tensor  # noqa: F401


@dataclass
class Template:
    """One clump shape in its principal body frame (metres, kg/m^3 applied later)."""

    offsets: np.ndarray  # (M,3) member centres relative to the centre of mass, principal frame
    radii: np.ndarray  # (M,)
    volume: float  # m^3 of the union
    inertia: np.ndarray  # (3,) principal moments per unit density, m^5 (x: the grain axis)
    length: float  # tip-to-tip extent along the axis, m

    @property
    def aspect_ratio(self) -> float:
        return self.length / (2 * float(self.radii.max()))

    @property
    def bounding_radius(self) -> float:
        return float(np.max(np.linalg.norm(self.offsets, axis=1) + self.radii))


def _axis_positions(span: float, spacing: float) -> np.ndarray:
    n = 2 * max(1, int(math.ceil(span / (2 * spacing)))) + 1  # odd: a sphere at the centre
    return np.linspace(-0.5 * span, 0.5 * span, n)


RICE_MIN_RADIUS = 0.5  # smallest member sphere of a rice grain, in units of d/2


def rice(aspect: float, d: float) -> tuple[np.ndarray, np.ndarray]:
    b = 0.5 * d
    half = 0.5 * aspect * d
    if aspect <= 1.0:
        return np.zeros((1, 3)), np.array([b])
    rm = RICE_MIN_RADIUS * b
    # spheroid semi-axis a such that the last sphere (radius rm, centre s_end) ends at L/2
    a = math.sqrt((half - rm) ** 2 / (1.0 - RICE_MIN_RADIUS**2) + b * b)
    s_end = math.sqrt((1.0 - RICE_MIN_RADIUS**2) * (a * a - b * b))
    s = _axis_positions(2 * s_end, 0.25 * d)
    r = b * np.sqrt(np.maximum(1.0 - s**2 / (a * a - b * b), 0.0))
    return np.column_stack([s, np.zeros_like(s), np.zeros_like(s)]), r


def cylinder(aspect: float, d: float, end_ratio: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    length = aspect * d
    if length <= d:
        return np.zeros((1, 3)), np.array([0.5 * d])
    s = _axis_positions(length - d, 0.25 * d)
    r = np.full(len(s), 0.5 * d)
    if end_ratio != 1.0:
        re = 0.5 * d * end_ratio
        s[0], s[-1] = -(0.5 * length - re), 0.5 * length - re
        r[0] = r[-1] = re
    return np.column_stack([s, np.zeros_like(s), np.zeros_like(s)]), r


def peg(aspect: float, d: float) -> tuple[np.ndarray, np.ndarray]:
    return cylinder(aspect, d, end_ratio=0.7)


def chain(aspect: float, d: float, rng: np.random.Generator, overlap: tuple[float, float] = (0.3, 0.7)):
    target = aspect * d
    gaps = d * (1.0 - rng.uniform(overlap[0], overlap[1], 64))
    lengths = d + np.concatenate([[0.0], np.cumsum(gaps)])
    n = int(np.argmin(np.abs(lengths - target))) + 1
    s = np.concatenate([[0.0], np.cumsum(gaps[: n - 1])])
    s -= 0.5 * (s[0] + s[-1])
    return np.column_stack([s, np.zeros_like(s), np.zeros_like(s)]), np.full(n, 0.5 * d)


# ------------------------------------------------------------------------------ mass properties


def _union_axial(s: np.ndarray, r: np.ndarray, samples: int = 200_001):
    """Volume, centre and inertia (per unit density) of a union of spheres centred on the x axis."""
    lo, hi = float(np.min(s - r)), float(np.max(s + r))
    x = np.linspace(lo, hi, samples)
    rho2 = np.max(np.maximum(r[None, :] ** 2 - (x[:, None] - s[None, :]) ** 2, 0.0), axis=1)
    area = math.pi * rho2
    vol = trapezoid(area, x)
    xc = trapezoid(area * x, x) / vol
    i_axis = trapezoid(0.5 * math.pi * rho2**2, x)  # disc: (1/2) m rho^2, m = pi rho^2 dx
    i_trans = trapezoid(0.25 * math.pi * rho2**2 + area * (x - xc) ** 2, x)
    return vol, np.array([xc, 0.0, 0.0]), np.diag([i_axis, i_trans, i_trans])


def union_voxels(offsets: np.ndarray, radii: np.ndarray, h: float | None = None):
    """Volume, centre and inertia tensor (per unit density) of a union of spheres on a voxel grid
    of spacing h (default: smallest radius / 40), cell-centre sampling."""
    h = h or float(radii.min()) / 40
    lo = (offsets - radii[:, None]).min(0)
    hi = (offsets + radii[:, None]).max(0)
    axes = [np.arange(lo[k] + 0.5 * h, hi[k], h) for k in range(3)]
    vol = 0.0
    first = np.zeros(3)
    second = np.zeros((3, 3))
    gx, gy = np.meshgrid(axes[0], axes[1], indexing="ij")
    for z in axes[2]:  # slab by slab keeps memory small
        p = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])
        inside = np.zeros(len(p), bool)
        for c, r in zip(offsets, radii):
            inside |= np.sum((p - c) ** 2, 1) <= r * r
        q = p[inside]
        vol += len(q)
        first += q.sum(0)
        second += q.T @ q
    dv = h**3
    vol *= dv
    c = first * dv / vol
    cov = second * dv - vol * np.outer(c, c)  # sum of (x - c)(x - c)^T dV
    inertia = np.trace(cov) * np.eye(3) - cov
    return vol, c, inertia


def make_template(offsets: np.ndarray, radii: np.ndarray) -> Template:
    """Template from member spheres in any frame: moved to the centre of mass of the union and
    rotated to its principal axes (body x = axis of least inertia)."""
    offsets = np.asarray(offsets, float).reshape(-1, 3)
    radii = np.asarray(radii, float).ravel()
    on_axis = np.allclose(offsets[:, 1:], 0.0)
    if len(radii) == 1:
        r = radii[0]
        i = 0.4 * (4.0 / 3.0 * math.pi * r**3) * r * r
        return Template(np.zeros((1, 3)), radii.copy(), 4.0 / 3.0 * math.pi * r**3, np.full(3, i), 2 * r)
    if on_axis:
        vol, c, tensor = _union_axial(offsets[:, 0], radii)
    else:
        vol, c, tensor = union_voxels(offsets, radii)
    w, vecs = np.linalg.eigh(tensor)  # ascending: least inertia first = grain axis
    if np.linalg.det(vecs) < 0:
        vecs[:, 2] *= -1
    body = (offsets - c) @ vecs
    # spheres on an axis: remove rounding so the body frame is exactly axial
    if on_axis:
        body[:, 1:] = 0.0
    proj = body[:, 0]
    length = float(np.max(proj + radii) - np.min(proj - radii))
    return Template(body, radii.copy(), float(vol), w, length)


def generate(shape: str, aspect: float, d: float, rng: np.random.Generator, count: int = 1) -> list[Template]:
    """`count` templates of a named shape class (only chains differ from one another)."""
    if shape == "chain":
        return [make_template(*chain(aspect, d, rng)) for _ in range(count)]
    gen = {"rice": rice, "cylinder": cylinder, "peg": peg}[shape]
    return [make_template(*gen(aspect, d))]


def random_quaternions(n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniformly distributed unit quaternions (x, y, z, w), Shoemake's method."""
    u1, u2, u3 = rng.uniform(0, 1, (3, n))
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    return np.column_stack(
        [a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2), b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)]
    )


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (N,3) by unit quaternions q (N,4) in (x, y, z, w) order."""
    u, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def rotate_x(q: np.ndarray) -> np.ndarray:
    """rotate(q, e_x) for quaternions q (N,4): the body x axis in the world frame, bit for bit
    (signed zeros included) what rotate gives, from the same products and sums in the same order
    (np.cross: c0 = a1 b2 - a2 b1, c1 = a2 b0 - a0 b2, c2 = a0 b1 - a1 b0) on contiguous columns
    instead of (N,3) arrays: ~4x faster (a clump sample asks for it; tests/test_host_loop.py)."""
    q = np.asarray(q, dtype=np.float64)
    u0, u1, u2, w = (np.ascontiguousarray(q[:, k]) for k in range(4))
    # t = 2 cross(u, e_x), e_x = (1.0, 0.0, 0.0)
    t0 = 2.0 * (u1 * 0.0 - u2 * 0.0)
    t1 = 2.0 * (u2 * 1.0 - u0 * 0.0)
    t2 = 2.0 * (u0 * 0.0 - u1 * 1.0)
    out = np.empty((len(q), 3))
    out[:, 0] = (1.0 + w * t0) + (u1 * t2 - u2 * t1)
    out[:, 1] = (0.0 + w * t1) + (u2 * t0 - u0 * t2)
    out[:, 2] = (0.0 + w * t2) + (u0 * t1 - u1 * t0)
    return out

