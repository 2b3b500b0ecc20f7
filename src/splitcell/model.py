"""Model (static device data), State (dynamic arrays) and Contacts (neighbour buffers).

`ModelBuilder` collects host data; `finalize(device)` is the one place it becomes device arrays.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from splitcell.kernels.contact_law import ContactParams
from splitcell.kernels.walls import MAX_WALL_FACES, WALL_POOL_PER_SPHERE
from splitcell.kernels.kinds import (  # noqa: F401 (one definition for host and kernels)
    KIND_CLUMP, KIND_DISC, KIND_FREE, KIND_PLATE_BOTTOM, KIND_PLATE_TOP, KIND_STATIC,
)

from .geometry import Wall


@dataclass
class Plates:
    """The plane shear cell's plates (SI): the top plate's servo constants."""

    area: float  # m^2, L_x L_y
    pressure: float  # target normal pressure P, Pa
    mass: float  # kg, the top plate
    damping: float  # 1/s, servo damping rate c
    max_speed: float  # m/s, limit of the plate's z speed


@dataclass
class Material:
    """Contact constants (SI)."""

    density: float
    e_star: float  # grain-grain E*, Pa
    g_star: float  # grain-grain G*, Pa
    e_star_wall: float
    g_star_wall: float
    alpha: float  # dashpot constant for the asked restitution
    friction: float
    wall_friction: float


@dataclass
class ModelBuilder:
    """Host-side description of a system of spheres and walls."""

    material: Material
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    positions: list[np.ndarray] = field(default_factory=list)
    radii: list[np.ndarray] = field(default_factory=list)
    kinds: list[np.ndarray] = field(default_factory=list)
    walls: list[Wall] = field(default_factory=list)
    clumps: dict | None = None
    box: tuple[float, float, float] = (0.0, 0.0, 0.0)  # periodic lengths, m (0: not periodic)
    plates: Plates | None = None

    def add_clumps(self, x: np.ndarray, q: np.ndarray, templates: list, template_id: np.ndarray) -> None:
        """Rigid clumps at centres x (B,3), orientations q (B,4, x y z w), shapes templates[template_id].

        Must come before any add_spheres: members are the first spheres, clump after clump."""
        if self.positions:
            raise ValueError("add_clumps must be called before add_spheres")
        from .shapes import rotate

        x = np.asarray(x, float).reshape(-1, 3)
        q = np.asarray(q, float).reshape(-1, 4)
        template_id = np.asarray(template_id, np.int64)
        counts = np.array([len(templates[t].radii) for t in template_id], np.int32)
        offsets = np.vstack([templates[t].offsets for t in template_id])
        radii = np.concatenate([templates[t].radii for t in template_id])
        owner = np.repeat(np.arange(len(x)), counts)
        pos = x[owner] + rotate(q[owner], offsets)
        rho = self.material.density
        self.clumps = dict(
            x=x,
            q=q,
            template_id=template_id,
            mass=np.array([rho * templates[t].volume for t in template_id]),
            inertia=np.array([rho * templates[t].inertia for t in template_id]),
            start=np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int32),
            count=counts,
            offset=offsets,
            owner=owner,
        )
        self.positions.append(pos)
        self.radii.append(radii)
        self.kinds.append(np.full(len(pos), KIND_CLUMP, np.int32))

    def add_spheres(self, positions: np.ndarray, radii: np.ndarray, kind: int = KIND_FREE) -> None:
        positions = np.asarray(positions, float).reshape(-1, 3)
        self.positions.append(positions)
        self.radii.append(np.broadcast_to(np.asarray(radii, float), len(positions)).copy())
        self.kinds.append(np.full(len(positions), kind, np.int32))

    def add_wall(self, wall: Wall) -> None:
        self.walls.append(wall)

    def finalize(self, device: str) -> Model:
        x = np.vstack(self.positions) if self.positions else np.zeros((0, 3))
        r = np.concatenate(self.radii) if self.radii else np.zeros(0)
        kind = np.concatenate(self.kinds) if self.kinds else np.zeros(0, np.int32)
        m = self.material.density * 4.0 / 3.0 * math.pi * r**3
        inv_m = np.where(kind == KIND_FREE, 1.0 / np.maximum(m, 1e-300), 0.0)
        inv_i = np.where(kind == KIND_FREE, 1.0 / np.maximum(0.4 * m * r**2, 1e-300), 0.0)
        body = np.arange(len(r), dtype=np.int32)  # a sphere is its own body ...
        if self.clumps is not None:
            c = self.clumps
            n_mem = len(c["owner"])
            inv_m[:n_mem] = 1.0 / c["mass"][c["owner"]]  # ... members: m* uses the clump mass
            m[:n_mem] = 0.0  # members carry no mass of their own: the clump's is c["mass"]
            body[:n_mem] = c["owner"]
            body[n_mem:] += len(c["x"])  # ids beyond the clumps
        return Model(self, x, r, kind, m, inv_m, inv_i, device, body)


class Model:
    """Static device data of one system: per-sphere constants, walls, contact parameters."""

    def __init__(self, b: ModelBuilder, x0, r, kind, mass, inv_m, inv_i, device: str, body):
        self.device = device
        self.sphere_count = len(r)
        self.free_count = int(np.sum(kind == KIND_FREE))
        self.material = b.material
        self.gravity = b.gravity
        self.host_radius = r
        self.host_mass = mass
        self.host_kind = kind
        self.host_x0 = x0
        with wp.ScopedDevice(device):
            self.radius = wp.array(r.astype(np.float32), dtype=float)
            self.inv_mass = wp.array(inv_m.astype(np.float32), dtype=float)
            self.inv_inertia = wp.array(inv_i.astype(np.float32), dtype=float)
            self.kind = wp.array(kind.astype(np.int32), dtype=wp.int32)
            self.x_glued = wp.array(x0.astype(np.float32), dtype=wp.vec3)
            self.body = wp.array(body.astype(np.int32), dtype=wp.int32)  # spheres of one body never touch
            self.walls = list(b.walls)
            self.wall_count = len(self.walls)
            self.meshes = [
                wp.Mesh(
                    points=wp.array(np.asarray(w.mesh.vertices, np.float32), dtype=wp.vec3),
                    indices=wp.array(np.asarray(w.mesh.faces, np.int32).ravel(), dtype=int),
                )
                for w in self.walls
            ]
            self.mesh_ids = wp.array(np.array([m.id for m in self.meshes], np.uint64), dtype=wp.uint64)
            self.wall_rotating = wp.array(np.array([int(w.rotating) for w in self.walls], np.int32), dtype=wp.int32)
            self.wall_centre = wp.array(
                np.array([[w.centre[0], w.centre[1], 0.0] for w in self.walls], np.float32).reshape(-1, 3),
                dtype=wp.vec3,
            )
            self.wall_bounds = wp.array(np.array([_swept_bounds(w) for w in self.walls], np.float32).reshape(-1, 3), dtype=wp.vec3)
        self.box = tuple(float(v) for v in b.box)
        self.periodic = any(v > 0 for v in self.box)
        self.plates = b.plates
        if self.periodic:
            bad = [k for k in (0, 1, 2) if self.box[k] < 0 or (self.box[k] > 0 and k == 2)]
            if bad:
                raise ValueError(f"box {self.box}: periodic lengths must be >= 0, along x and y only")
        self.plate_range = (0, 0, 0)  # bottom_start, top_start, top_end
        if b.plates is not None:
            bot = np.flatnonzero(kind == KIND_PLATE_BOTTOM)
            top = np.flatnonzero(kind == KIND_PLATE_TOP)
            if not len(bot) or not len(top) or bot[-1] + 1 != top[0] or np.any(np.diff(bot) != 1) or np.any(np.diff(top) != 1):
                raise ValueError("plate spheres must be contiguous: the bottom plate's, then the top plate's")
            self.plate_range = (int(bot[0]), int(top[0]), int(top[-1]) + 1)
        big = [w.name for w in self.walls if len(w.mesh.faces) >= MAX_WALL_FACES]
        if big:
            raise ValueError(f"wall {big[0]!r} has more than {MAX_WALL_FACES} triangles; decimate the mesh")
        if self.wall_count > 32:
            raise ValueError(f"{self.wall_count} walls: at most 32 are supported (geometry.extra_walls adds one per STL)")
        self.r_max = float(r.max()) if len(r) else 0.0
        self.clump_count = 0
        if b.clumps is not None:
            c = b.clumps
            self.clump_count = len(c["x"])
            self.member_total = len(c["owner"])  # member spheres: 0 .. member_total - 1
            self.host_clumps = c
            with wp.ScopedDevice(device):
                self.body_inv_mass = wp.array((1.0 / c["mass"]).astype(np.float32), dtype=float)
                self.body_inertia = wp.array(c["inertia"].astype(np.float32), dtype=wp.vec3)
                self.member_start = wp.array(c["start"], dtype=wp.int32)
                self.member_count = wp.array(c["count"], dtype=wp.int32)
                self.member_offset = wp.array(c["offset"].astype(np.float32), dtype=wp.vec3)
        mat = b.material
        self.pair_params = ContactParams()
        self.pair_params.e_star = mat.e_star
        self.pair_params.g_star = mat.g_star
        self.pair_params.alpha = mat.alpha
        self.pair_params.mu = mat.friction
        self.wall_params = ContactParams()
        self.wall_params.e_star = mat.e_star_wall
        self.wall_params.g_star = mat.g_star_wall
        self.wall_params.alpha = mat.alpha
        self.wall_params.mu = mat.wall_friction

    def wall_index(self, name: str) -> int:
        for k, w in enumerate(self.walls):
            if w.name == name:
                return k
        return -1


def _swept_bounds(w: Wall) -> tuple[float, float, float]:
    """(z_min, z_max, rho_max) of a wall's vertices about its vertical axis: every pose of a
    rotating wall lies in this cylinder."""
    v = np.asarray(w.mesh.vertices, float)
    rho = np.hypot(v[:, 0], v[:, 1])
    return float(v[:, 2].min()), float(v[:, 2].max()), float(rho.max())


def split_float32(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """float64 positions as the two-float pair (hi, lo) of kernels/twofloat.py: hi = fl32(x),
    lo = fl32(x - hi); hi + lo equals x to about 2^-48 |x|."""
    x = np.asarray(x, np.float64)
    hi = x.astype(np.float32)
    return hi, (x - hi.astype(np.float64)).astype(np.float32)


class State:
    """Dynamic arrays of the spheres (positions, velocities, angular velocities, forces).

    Positions are float32 pairs (kernels/twofloat.py): `x`, what every kernel reads, and `x_lo`,
    the remainder the integrators carry for free spheres (0 for glued grains and clump members,
    which are placed afresh each step); likewise `body_x` + `body_x_lo` for clump centres and
    `body_q` + `body_q_lo` for their orientations. `positions()`, `body_positions()` and
    `body_orientations()` give the sums in float64."""

    def __init__(self, model: Model):
        n = model.sphere_count
        hi, lo = split_float32(model.host_x0)
        lo[model.host_kind != KIND_FREE] = 0.0  # only free spheres carry a low part
        with wp.ScopedDevice(model.device):
            self.x = wp.array(hi, dtype=wp.vec3)
            self.x_lo = wp.array(lo, dtype=wp.vec3)
            self.v = wp.zeros(n, dtype=wp.vec3)
            self.w = wp.zeros(n, dtype=wp.vec3)
            self.force = wp.zeros(n, dtype=wp.vec3)
            self.torque = wp.zeros(n, dtype=wp.vec3)
        self.arrays = ["x", "x_lo", "v", "w", "force", "torque"]
        if model.clump_count:
            c = model.host_clumps
            bhi, blo = split_float32(c["x"])
            with wp.ScopedDevice(model.device):
                self.body_x = wp.array(bhi, dtype=wp.vec3)
                self.body_x_lo = wp.array(blo, dtype=wp.vec3)
                qhi, qlo = split_float32(c["q"])
                self.body_q = wp.array(qhi, dtype=wp.quat)
                self.body_q_lo = wp.array(qlo, dtype=wp.quat)
                self.body_v = wp.zeros(model.clump_count, dtype=wp.vec3)
                self.body_l = wp.zeros(model.clump_count, dtype=wp.vec3)  # world angular momentum
                self.body_w = wp.zeros(model.clump_count, dtype=wp.vec3)
            self.arrays += ["body_x", "body_x_lo", "body_q", "body_q_lo", "body_v", "body_l", "body_w"]
        if model.plates is not None:
            from splitcell.kernels.plates import PLATE_SLOTS

            # top plate z offset and velocity, speed-limit counter, force sums (kernels/plates.py)
            self.plate = wp.zeros(PLATE_SLOTS, dtype=wp.float64, device=model.device)
            self.arrays.append("plate")
        self.time = 0.0
        self.step = 0
        self._host_buf: dict[str, wp.array] = {}  # host(): one host buffer per array name (pinned on CUDA)

    def host(self, *names: str, staged: bool | None = None) -> list[np.ndarray]:
        """Host views of the named arrays, with one synchronisation for all of them. On a CUDA
        device each is copied into a pinned host buffer kept per name (reused: a view holds until
        the next host() of that name), then the device is synchronised once (array.numpy() would
        allocate pageable memory and synchronise per array); on the CPU the arrays' own .numpy()
        views. staged=True takes the buffer path on the CPU too (tests)."""
        arrs = [getattr(self, n) for n in names]
        dev = arrs[0].device
        if not (dev.is_cuda if staged is None else staged):
            return [a.numpy() for a in arrs]
        out = []
        for n, a in zip(names, arrs):
            b = self._host_buf.get(n)
            if b is None or b.shape != a.shape or b.dtype != a.dtype:
                b = self._host_buf[n] = wp.empty(a.shape, dtype=a.dtype, device="cpu", pinned=a.device.is_cuda)
            wp.copy(b, a)
            out.append(b.numpy())
        if dev.is_cuda:
            wp.synchronize_device(dev)  # the device-to-host copies are done
        return out

    def positions(self) -> np.ndarray:
        """Host copy of every sphere's position, float64 (n, 3): x + x_lo."""
        x, lo = self.host("x", "x_lo")
        return x.astype(np.float64) + lo

    def body_positions(self) -> np.ndarray:
        """Host copy of the clump centres, float64 (B, 3): body_x + body_x_lo."""
        x, lo = self.host("body_x", "body_x_lo")
        return x.astype(np.float64) + lo

    def body_orientations(self) -> np.ndarray:
        """Host copy of the clump orientations, float64 (B, 4), x y z w: body_q + body_q_lo."""
        q, lo = self.host("body_q", "body_q_lo")
        return q.astype(np.float64) + lo


class SetupError(ValueError):
    """A scene that validates but cannot be built (e.g. the cloud does not fit the container).
    Defined here, the lowest module that raises it; grains (and simulation) re-export it."""


def wall_cache_default() -> float:
    """Cached wall faces per sphere when a caller does not choose: SPLITCELL_WALL_CACHE
    (a number >= 0, e.g. 4 = kernels/walls.py WALL_POOL_PER_SPHERE), else 0 (the BVH query)."""
    raw = os.environ.get("SPLITCELL_WALL_CACHE", "").strip()
    if not raw:
        return 0.0
    try:
        v = float(raw)
    except ValueError:
        v = -1.0
    if not (v >= 0.0 and math.isfinite(v)):
        raise SetupError(
            f"environment variable SPLITCELL_WALL_CACHE={raw!r}: expected cached wall faces per sphere, a number >= 0 "
            f"(e.g. {WALL_POOL_PER_SPHERE}; 0 or unset: the BVH query); unset it or give such a number"
        )
    return v


class Contacts:
    """Neighbour lists with per-slot tangential springs, per-wall springs, diagnostics.

    Slot s of sphere i is entry s * n + i of idx, hist and live (kernels/neighbors.py)."""

    def __init__(
        self, model: Model, capacity: int = 16, *, audit: bool = False, wall_cache: float | None = None,
        wall_grow: bool = True,
    ):
        n = model.sphere_count
        self.n = n
        self.device = model.device
        self.capacity = capacity
        with wp.ScopedDevice(model.device):
            self.count = wp.zeros(n, dtype=wp.int32)
            self.idx = wp.zeros(n * capacity, dtype=wp.int32)
            self.hist = wp.zeros(n * capacity, dtype=wp.vec3)
            self.live = wp.zeros(n * capacity, dtype=wp.uint8)
            self.wall_hist = wp.zeros(max(n * model.wall_count, 1), dtype=wp.vec3)
            self.wall_mask = wp.zeros(n, dtype=wp.int32)
            # candidate wall faces (kernels/walls.py: wall_cache): sphere i's are wall_tri[wall_off[i]
            # + e], e < wall_ntri[i], in a pool of wall_cache entries per sphere, grown (wall_grow)
            # when a build asked for more (wall_fill[0]); -1: none gathered or they did not fit:
            # the wall kernel queries the BVH. Not checkpointed: a restored run queries the BVH
            # until its next build, with the same result. wall_cache = 0: the BVH for every
            # sphere that has a face within reach (the reference in the tests). None: the
            # environment's SPLITCELL_WALL_CACHE (entries per sphere, e.g. 4), else 0: the cache is
            # off by default because it measured slower on a GPU (BENCHMARKS.md, issue 19 session 5:
            # wall_contacts 0.264 ms/step on an H200 against the BVH's 0.129 on an H100, bed_1M).
            if wall_cache is None:
                wall_cache = wall_cache_default()
            self.wall_grow = bool(wall_grow) and wall_cache > 0
            self.wall_pool = int(math.ceil(wall_cache * n)) if model.wall_count else 0
            self.wall_tri = wp.zeros(max(self.wall_pool, 1), dtype=wp.int32)
            self.wall_off = wp.zeros(n if model.wall_count else 1, dtype=wp.int32)
            self.wall_ntri = wp.full(n if model.wall_count else 1, -1, dtype=wp.int32)
            self.wall_fill = wp.zeros(1, dtype=wp.int32)
            self.wall_pose = wp.zeros(1, dtype=wp.vec4)  # the drive pose at the last gather
            self.x_ref = wp.zeros(n, dtype=wp.vec3)
            self.rebuild = wp.ones(1, dtype=wp.int32)  # 1: rebuild the list before the next step
            self.need = wp.zeros(1, dtype=wp.int32)  # largest neighbour count near the capacity
            self.go = wp.ones(1, dtype=wp.int32)  # 0: a build ran out of capacity; steps halt
            self.build_counter = wp.zeros(1, dtype=wp.int32)
            self.steps_done = wp.zeros(1, dtype=wp.int32)
            self.pair_count = wp.zeros(n, dtype=wp.int32)
            self.wall_count = wp.zeros(n, dtype=wp.int32)
            self.max_overlap = wp.zeros(n, dtype=float)
            self.torque_acc = wp.zeros(n, dtype=float)
            # energy audit (cumulative dissipation and wall work per sphere, J; stored elastic energy)
            m = n if audit else 1
            self.e_diss = wp.zeros(m, dtype=wp.float64)
            self.e_work = wp.zeros(m, dtype=wp.float64)
            self.e_stored = wp.zeros(m, dtype=float)
            self.f_prev = wp.zeros(m, dtype=wp.vec3)  # the previous step's force and torque
            self.t_prev = wp.zeros(m, dtype=wp.vec3)
        self.audit = audit
        self.spare = None  # (capacity, count, idx, hist, live): the buffers the next build writes
        self.torque_steps = 0
        self.arrays = ["count", "idx", "hist", "live", "wall_hist", "wall_mask", "x_ref", "rebuild", "torque_acc"]
        if audit:
            self.arrays += ["e_diss", "e_work", "e_stored", "f_prev", "t_prev"]

    @property
    def builds(self) -> int:
        """Neighbour-list builds so far."""
        return int(self.build_counter.numpy()[0])

    @builds.setter
    def builds(self, value: int) -> None:
        self.build_counter.fill_(int(value))

    def table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Host copies, one row per sphere: (count (n,), neighbour ids (n, capacity), springs
        (n, capacity, 3), live flags (n, capacity)); entries beyond count[i] are unused."""
        n, cap = self.n, self.capacity
        idx = self.idx.numpy().reshape(cap, n).T
        hist = self.hist.numpy().reshape(cap, n, 3).transpose(1, 0, 2)
        live = self.live.numpy().reshape(cap, n).T
        return self.count.numpy(), idx, hist, live
