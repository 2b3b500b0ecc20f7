"""From a Scene to a ready Simulation: sizes, fill, glued layers, walls, time step, Model."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import contact, fill, shapes
from .geometry import Wall, split_bottom_walls
from .model import (
    KIND_DISC, KIND_FREE, KIND_PLATE_BOTTOM, KIND_PLATE_TOP, KIND_STATIC, Contacts, Material, Model, ModelBuilder, State,
)
from .scene import Roughness, Scene, Shape, couette_wall_speed
from .drive import DriveSchedule
from .solver import Stepper


class SetupError(ValueError):
    """A scene that validates but cannot be built (e.g. the cloud does not fit the container)."""


@dataclass
class Bodies:
    """Initial clumps: centres (B,3) m, quaternions (B,4) x y z w, template index (B,)."""

    x: np.ndarray
    q: np.ndarray
    template_id: np.ndarray


@dataclass
class Layout:
    """Host arrays before the run: the single spheres (free or glued: positions m, radii m,
    kinds) and, for elongated grains, the clumps."""

    x: np.ndarray
    radius: np.ndarray
    kind: np.ndarray
    cloud_top: float  # m, top of the inserted cloud
    container_height: float  # m
    bodies: Bodies | None = None

    @property
    def free(self) -> np.ndarray:
        return self.kind == KIND_FREE


def material_of(scene: Scene) -> Material:
    m = scene.material
    e_w = m.wall_youngs_modulus or m.youngs_modulus
    nu_w = m.wall_poisson_ratio if m.wall_poisson_ratio is not None else m.poisson_ratio
    return Material(
        density=m.density,
        e_star=contact.effective_modulus(m.youngs_modulus, m.poisson_ratio, m.youngs_modulus, m.poisson_ratio),
        g_star=contact.effective_shear_modulus(m.youngs_modulus, m.poisson_ratio, m.youngs_modulus, m.poisson_ratio),
        e_star_wall=contact.effective_modulus(m.youngs_modulus, m.poisson_ratio, e_w, nu_w),
        g_star_wall=contact.effective_shear_modulus(m.youngs_modulus, m.poisson_ratio, e_w, nu_w),
        alpha=contact.alpha_for_restitution(m.restitution),
        friction=m.friction,
        wall_friction=m.wall_friction,
    )


def clump_templates(scene: Scene) -> list[shapes.Template]:
    """The scene's clump shapes, reproducible from fill.seed (a random stream of their own)."""
    p = scene.particles
    rng = np.random.default_rng([scene.fill.seed, 7])
    if p.shape == Shape.custom:
        return [shapes.make_template(np.asarray(p.custom.offsets), np.asarray(p.custom.radii))]
    return shapes.generate(p.shape.value, p.aspect_ratio, p.diameter, rng, p.templates)


def grain_volume(scene: Scene) -> float:
    """Mean volume of one free grain, m^3 (a sphere or the union of a clump's spheres)."""
    if scene.particles.is_clump:
        return float(np.mean([t.volume for t in clump_templates(scene)]))
    return fill.mean_volume(scene.particles)


def particle_count(scene: Scene) -> int:
    """Free grains: given, or pi R_c^2 H phi / <V> from the fill height."""
    g = scene.geometry
    if g.particle_count is not None:
        return g.particle_count
    if g.cell == "couette":
        c = g.couette
        return max(1, int(round(c.length * c.width * c.gap * scene.fill.packing_fraction / grain_volume(scene))))
    vol = math.pi * (0.5 * g.container_diameter) ** 2 * g.fill_height * scene.fill.packing_fraction
    return max(1, int(round(vol / grain_volume(scene))))


def nominal_fill_height(scene: Scene, count: int) -> float:
    """H, m: given, or the height `count` grains fill at fill.packing_fraction."""
    g = scene.geometry
    if g.cell == "couette":  # the nominal gap h between the plates' surfaces
        c = g.couette
        return c.gap if c.gap is not None else count * grain_volume(scene) / scene.fill.packing_fraction / (c.length * c.width)
    if g.fill_height is not None:
        return g.fill_height
    vol = count * grain_volume(scene) / scene.fill.packing_fraction
    return vol / (math.pi * (0.5 * g.container_diameter) ** 2)


def layout(scene: Scene) -> Layout:
    """Seeded initial positions of glued and free grains (reproducible from fill.seed)."""
    g = scene.geometry
    if g.cell == "couette":
        from . import couette

        return couette.layout(scene)
    rng = np.random.default_rng(scene.fill.seed)
    r_c, r_p = 0.5 * g.container_diameter, 0.5 * g.disc_diameter
    xs, rs, ks = [], [], []

    def draw(k: int) -> np.ndarray:
        return fill.sample_diameters(scene.particles, k, rng)

    def glued(r_in: float, r_out: float):
        if g.glued_packing == "hexagonal":
            return fill.glued_hex_layer(scene.particles.diameter, r_in=r_in, r_out=r_out, rng=rng)
        return fill.glued_layer(draw, r_in=r_in, r_out=r_out, area_fraction=g.glued_fraction, rng=rng)

    if g.disc_roughness == Roughness.glued:
        p, d = glued(0.0, r_p)
        xs.append(p), rs.append(0.5 * d), ks.append(np.full(len(p), KIND_DISC, np.int32))
    if g.ring_roughness == Roughness.glued:
        # a band of one diameter next to the split stays bare: glued grains on both sides of it
        # wedge free grains between them (measured: overlaps of 0.36 d, see docs/physics.md)
        r_in = r_p + g.ring_glue_clearance * scene.particles.diameter
        p, d = glued(r_in, r_c)
        xs.append(p), rs.append(0.5 * d), ks.append(np.full(len(p), KIND_STATIC, np.int32))
    z_bottom = float(max((2 * r.max() for r in rs), default=0.0))
    n = particle_count(scene)
    extra = [w for w in walls_of(scene, 1.0) if w.name.startswith("extra_")]
    reject = wall_blocker(extra) if extra else None
    bodies = None
    try:
        if scene.particles.is_clump:
            templates = clump_templates(scene)
            tid = rng.integers(len(templates), size=n)
            bx, bq, top = fill.fill_cylinder_clumps(
                templates, tid, radius=r_c, z_bottom=z_bottom,
                packing_fraction=scene.fill.insert_packing_fraction, rng=rng, reject=reject,
            )
            o = fill.spatial_order(bx, 2 * scene.particles.diameter)
            bodies = Bodies(bx[o], bq[o], tid[o])
        else:
            p, d_free, top = fill.fill_cylinder(
                draw(n),
                radius=r_c,
                z_bottom=z_bottom,
                method=scene.fill.method,
                packing_fraction=scene.fill.insert_packing_fraction,
                rng=rng,
                reject=reject,
                overlap=scene.fill.initial_overlap,
            )
            o = fill.spatial_order(p, 2 * scene.particles.diameter)
            xs.append(p[o]), rs.append(0.5 * d_free[o]), ks.append(np.full(n, KIND_FREE, np.int32))
    except fill.FillError as exc:
        raise SetupError(str(exc)) from None
    d_max = fill.diameter_range(scene.particles)[1]
    h_nom = nominal_fill_height(scene, n)
    height = g.container_height or max(3 * h_nom, top + d_max, 10 * scene.particles.diameter)
    if top > height:
        raise SetupError(
            f"the inserted cloud reaches z = {top:.4g} m, above geometry.container_height = {height:.4g} m; "
            f"raise geometry.container_height to at least {top + d_max:.4g} m or fill.insert_packing_fraction "
            f"(now {scene.fill.insert_packing_fraction})"
        )
    kind = np.concatenate(ks) if ks else np.zeros(0, np.int32)
    order = np.argsort(kind, kind="stable")  # free grains first, then glued: the Model's order
    x = np.vstack(xs)[order] if xs else np.zeros((0, 3))
    r = np.concatenate(rs)[order] if rs else np.zeros(0)
    return Layout(x, r, kind[order], top, height, bodies)


def wall_blocker(walls: list[Wall]):
    """reject(centres, radii) -> mask of spheres touching (or inside closed) walls; Warp on the CPU."""
    import warp as wp

    from splitcell.kernels.walls import mesh_blocked

    meshes = [
        (
            wp.Mesh(
                points=wp.array(np.asarray(w.mesh.vertices, np.float32), dtype=wp.vec3, device="cpu"),
                indices=wp.array(np.asarray(w.mesh.faces, np.int32).ravel(), dtype=int, device="cpu"),
            ),
            int(w.mesh.is_watertight),
        )
        for w in walls
    ]

    def reject(p: np.ndarray, r: np.ndarray) -> np.ndarray:
        pts = wp.array(p.astype(np.float32), dtype=wp.vec3, device="cpu")
        rad = wp.array(r.astype(np.float32), dtype=float, device="cpu")
        out = wp.zeros(len(p), dtype=wp.int32, device="cpu")
        for mesh, closed in meshes:
            wp.launch(mesh_blocked, dim=len(p), inputs=[mesh.id, pts, rad, closed, out], device="cpu")
        return out.numpy().astype(bool)

    return reject


def walls_of(scene: Scene, container_height: float) -> list[Wall]:
    g = scene.geometry
    if g.cell == "couette":
        return []  # the plates are glued spheres
    return split_bottom_walls(
        container_diameter=g.container_diameter,
        disc_diameter=g.disc_diameter,
        container_height=container_height,
        segments=g.wall_segments,
        extra=[(w.stl, w.scale, tuple(w.offset)) for w in g.extra_walls],
    )


def time_step(scene: Scene, cloud_top: float) -> contact.TimeStep:
    """dt for the scene. The characteristic impact speed is the larger of the disc rim speed
    Omega R_p and the free-fall speed from the top of the inserted cloud, sqrt(2 g z_top)."""
    m = scene.material
    if scene.geometry.cell == "couette":
        from .couette import characteristic_speed

        v_char = max(characteristic_speed(scene, nominal_fill_height(scene, particle_count(scene))),
                     math.sqrt(2 * abs(scene.run.gravity) * cloud_top), 1e-3)
    else:
        v_char = max(abs(scene.drive.omega) * 0.5 * scene.geometry.disc_diameter, math.sqrt(2 * abs(scene.run.gravity) * cloud_top), 1e-3)
    try:
        return contact.choose_time_step(
            d_min=fill.diameter_range(scene.particles)[0],
            density=m.density,
            youngs=min(m.youngs_modulus, m.wall_youngs_modulus or m.youngs_modulus),
            poisson=m.poisson_ratio,
            v_char=v_char,
            fraction=scene.run.dt_fraction,
            dt=scene.run.dt,
        )
    except contact.TimeStepError as exc:
        raise SetupError(str(exc)) from None


class Simulation:
    """Everything a run needs, built from a scene: Model, State, Contacts, Stepper, dt."""

    def __init__(self, scene: Scene, device: str, lay: Layout | None = None, *, graphs: bool | None = None):
        self.scene = scene
        self.device = device
        self.layout = lay if lay is not None else layout(scene)
        self.timestep = time_step(scene, self.layout.cloud_top)
        self.walls = walls_of(scene, self.layout.container_height)
        b = ModelBuilder(material_of(scene), gravity=(0.0, 0.0, -scene.run.gravity))
        self.couette = scene.geometry.cell == "couette"
        self.templates = None
        if self.layout.bodies is not None:
            self.templates = clump_templates(scene)
            bd = self.layout.bodies
            b.add_clumps(bd.x, bd.q, self.templates, bd.template_id)
        for k in (KIND_FREE, KIND_DISC, KIND_STATIC, KIND_PLATE_BOTTOM, KIND_PLATE_TOP):
            sel = self.layout.kind == k
            if np.any(sel):
                b.add_spheres(self.layout.x[sel], self.layout.radius[sel], kind=k)
        for w in self.walls:
            b.add_wall(w)
        self.wall_speed = 0.0
        if self.couette:
            from . import couette

            b.box = couette.box_of(scene)
            n_free = len(self.layout.bodies.x) if self.layout.bodies is not None else int(np.sum(self.layout.free))
            self.wall_speed = couette_wall_speed(scene, nominal_fill_height(scene, n_free))
            if self.layout.bodies is not None:
                mass = scene.material.density * sum(self.templates[t].volume for t in self.layout.bodies.template_id)
            else:
                mass = scene.material.density * float(np.sum(4.0 / 3.0 * np.pi * self.layout.radius[self.layout.free] ** 3))
            b.plates = couette.plates_of(scene, mass)
        self.model: Model = b.finalize(device)
        self.state = State(self.model)
        audit = scene.measurements.energy_audit
        self.contacts = Contacts(self.model, audit=audit)
        self.stepper = Stepper(
            self.model, dt=self.timestep.dt, skin=scene.run.skin * scene.particles.diameter,
            drive=self._schedule(), audit=audit, graphs=graphs,
        )
        self.fill_count = self.model.clump_count or int(np.sum(self.layout.free))
        self.fill_height = nominal_fill_height(scene, self.fill_count)

    @property
    def dt(self) -> float:
        return self.timestep.dt

    @property
    def grain_count(self) -> int:
        """Free grains: clumps, or free spheres."""
        return self.model.clump_count or self.model.free_count

    @property
    def glued_count(self) -> int:
        k = self.model.host_kind
        return int(np.sum((k == KIND_DISC) | (k == KIND_STATIC) | (k == KIND_PLATE_BOTTOM) | (k == KIND_PLATE_TOP)))

    def grain_mass_mean(self) -> float:
        """Mean mass of a free grain, kg."""
        if self.model.clump_count:
            return float(np.mean(self.model.host_clumps["mass"]))
        return float(np.mean(self.model.host_mass[self.model.host_kind == KIND_FREE]))

    def grains(self) -> tuple[np.ndarray, np.ndarray]:
        """Host copies of the free grains' centres and velocities (clump centres of mass)."""
        if self.model.clump_count:
            return self.state.body_x.numpy(), self.state.body_v.numpy()
        n = self.model.free_count
        return self.state.x.numpy()[:n], self.state.v.numpy()[:n]

    def grain_volumes(self) -> np.ndarray:
        """Volume of every free grain, m^3."""
        if self.model.clump_count:
            return np.array([self.templates[t].volume for t in self.layout.bodies.template_id])
        r = self.model.host_radius[self.model.host_kind == KIND_FREE]
        return 4.0 / 3.0 * np.pi * r**3

    def grain_lengths(self) -> np.ndarray | None:
        """Tip-to-tip length of every clump, m; None for spheres."""
        if not self.model.clump_count:
            return None
        return np.array([self.templates[t].length for t in self.layout.bodies.template_id])

    def grain_axes(self) -> np.ndarray | None:
        """Unit axis (least inertia) of every clump in the world frame; None for spheres."""
        if not self.model.clump_count:
            return None
        q = self.state.body_q.numpy().astype(np.float64)
        return shapes.rotate(q, np.tile([1.0, 0.0, 0.0], (len(q), 1)))

    def _schedule(self, t_start: float = math.inf) -> DriveSchedule:
        """The disc's schedule, or (Couette) the plates': speed V, displacement wrapped into [0, L_x)."""
        if self.couette:
            return DriveSchedule(self.wall_speed, t_start=t_start, ramp=self.scene.drive.ramp,
                                 period=self.scene.geometry.couette.length, unit="m", rate_unit="m/s")
        return DriveSchedule(self.scene.drive.omega, t_start=t_start, ramp=self.scene.drive.ramp)

    def start_drive(self, t_start: float) -> None:
        self.stepper.drive = self._schedule(t_start)

    def plate_surfaces(self) -> tuple[float, float]:
        """Couette: z of the bottom and the top plate's surfaces (m): the mean height of the glued
        spheres' centres plus (bottom) or minus (top) d / 2."""
        d = self.scene.particles.diameter
        kind = self.model.host_kind
        z0 = self.model.host_x0[:, 2]
        zb = float(np.mean(z0[kind == KIND_PLATE_BOTTOM])) + 0.5 * d
        zt = float(np.mean(z0[kind == KIND_PLATE_TOP])) - 0.5 * d + float(self.state.plate.numpy()[0])
        return zb, zt
