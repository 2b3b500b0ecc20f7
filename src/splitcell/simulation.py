"""From a Scene to a ready Simulation: sizes, fill, glued layers, walls, time step, Model."""

from __future__ import annotations

import math

import numpy as np

from . import contact, fill, shapes
from .geometry import Wall
from .model import (
    KIND_DISC, KIND_FREE, KIND_PLATE_BOTTOM, KIND_PLATE_TOP, KIND_STATIC, Contacts, Model, ModelBuilder, State,
)
from .cells import cell_of
from .drive import DriveSchedule
from .grains import Bodies, Layout, SetupError, clump_templates, grain_volume, material_of  # noqa: F401 (also the old place)
from .scene import Scene
from .solver import Stepper


def particle_count(scene: Scene) -> int:
    """Free grains: given, or what the cell's volume holds at fill.packing_fraction."""
    return cell_of(scene).particle_count(scene)


def nominal_fill_height(scene: Scene, count: int) -> float:
    """H, m (the plane shear cell: the nominal gap h): given, or what `count` grains fill."""
    return cell_of(scene).nominal_fill_height(scene, count)


def layout(scene: Scene) -> Layout:
    """Seeded initial positions of glued and free grains (reproducible from fill.seed)."""
    return cell_of(scene).layout(scene)


def walls_of(scene: Scene, container_height: float) -> list[Wall]:
    return cell_of(scene).walls(scene, container_height)


def time_step(scene: Scene, cloud_top: float) -> contact.TimeStep:
    """dt for the scene. The characteristic impact speed is the larger of the cell's (the disc
    rim speed Omega R_p, the shear plates' relative speed) and the free-fall speed from the
    top of the inserted cloud, sqrt(2 g z_top)."""
    m = scene.material
    v_char = cell_of(scene).characteristic_speed(scene, cloud_top)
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
        self.cell = cell_of(scene)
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
        self.wall_speed = self.cell.configure(self, b)  # box and plates (with plates: their speed V, m/s)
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
        """Host copies of the free grains' centres (float64, State.positions) and velocities
        (clump centres of mass)."""
        if self.model.clump_count:
            return self.state.body_positions(), self.state.body_v.numpy()
        n = self.model.free_count
        return self.state.positions()[:n], self.state.v.numpy()[:n]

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
        """The cell's drive (the disc's angular velocity, or the shear plates' speed)."""
        return self.cell.drive(self, t_start)

    def start_drive(self, t_start: float) -> None:
        self.stepper.drive = self._schedule(t_start)
