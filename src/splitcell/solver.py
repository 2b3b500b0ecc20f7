"""The time stepper: one step of the DEM, and the disc drive schedule.

One step (state at t -> t + dt):

    if any sphere moved more than skin/2 since the last build:
        rebuild the neighbour list from a hash grid, carrying each pair's spring over
        (grow the slot capacity and rebuild again on overflow)
    sphere-sphere contacts   -> force, torque (overwritten), springs
    sphere-wall contacts     -> force, torque (added), wall springs, disc torque (only if walls)
    clump_step (only clumps) -> clump wrench, translation, split free rotation, member poses
    integrate                -> free spheres: symplectic Euler with gravity;
                                glued grains: placed at the disc pose of t + dt;
                                rebuild flag from every sphere's displacement
    t += dt
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from splitcell.kernels.clumps import clump_step
from splitcell.kernels.integrate import guard_check, integrate_spheres
from splitcell.kernels.neighbors import build_neighbors
from splitcell.kernels.spheres import make_sphere_contacts
from splitcell.kernels.walls import make_wall_contacts

from .model import Contacts, Model, State


@dataclass(frozen=True)
class DriveSchedule:
    """Disc angular velocity against time: 0 before t_start, a linear ramp over `ramp`, then omega."""

    omega: float  # rad/s
    t_start: float = math.inf  # s
    ramp: float = 0.0  # s

    def omega_at(self, t: float) -> float:
        if t <= self.t_start:
            return 0.0
        if self.ramp > 0 and t < self.t_start + self.ramp:
            return self.omega * (t - self.t_start) / self.ramp
        return self.omega

    def angle_at(self, t: float) -> float:
        """Disc angle, rad, wrapped into [0, 2 pi) for float32 kernels."""
        if t <= self.t_start:
            return 0.0
        s = t - self.t_start
        if self.ramp > 0:
            if s < self.ramp:
                a = 0.5 * self.omega * s * s / self.ramp
            else:
                a = 0.5 * self.omega * self.ramp + self.omega * (s - self.ramp)
        else:
            a = self.omega * s
        return math.fmod(a, 2 * math.pi) % (2 * math.pi)


class Stepper:
    """Advances a State; holds only the kernels' scratch (hash grid) and the drive schedule."""

    def __init__(self, model: Model, *, dt: float, skin: float, drive: DriveSchedule | None = None, audit: bool = False):
        self.model = model
        self.audit = audit  # energy bookkeeping compiled into the contact kernels
        self.sphere_contacts = make_sphere_contacts(audit)
        self.wall_contacts = make_wall_contacts(audit)
        self.dt = dt
        self.skin = skin
        self.drive = drive or DriveSchedule(0.0)
        n = model.sphere_count
        dim = int(min(128, max(8, round(n ** (1 / 3)))))
        self.grid = wp.HashGrid(dim, dim, dim, device=model.device)
        self.cell = 2 * model.r_max + skin
        self.gravity = wp.vec3(*model.gravity)

    def rebuild(self, state: State, contacts: Contacts) -> None:
        """Neighbour list from the current positions, springs carried over by pair identity."""
        m = self.model
        n = m.sphere_count
        self.grid.build(state.x, self.cell)
        cap = contacts.capacity
        while True:
            with wp.ScopedDevice(m.device):
                new_count = wp.zeros(n, dtype=wp.int32)
                new_idx = wp.zeros(n * cap, dtype=wp.int32)
                new_hist = wp.zeros(n * cap, dtype=wp.vec3)
            contacts.overflow.zero_()
            wp.launch(
                build_neighbors,
                dim=n,
                inputs=[
                    self.grid.id, state.x, m.radius, m.kind, m.body, m.r_max, self.skin, cap,
                    contacts.count, contacts.idx, contacts.hist, contacts.capacity,
                    new_count, new_idx, new_hist, contacts.overflow,
                ],
                device=m.device,
            )
            need = int(contacts.overflow.numpy()[0])
            if need <= cap:
                break
            cap = int(math.ceil(need * 1.25 / 4) * 4)  # grow and rebuild; nothing is dropped
        contacts.capacity = cap
        contacts.count, contacts.idx, contacts.hist = new_count, new_idx, new_hist
        wp.copy(contacts.x_ref, state.x)
        contacts.rebuild.zero_()
        contacts.builds += 1

    def step(self, state: State, contacts: Contacts, n: int = 1) -> None:
        m = self.model
        dev = m.device
        half_skin = 0.5 * self.skin
        for _ in range(n):
            if int(contacts.rebuild.numpy()[0]):
                self.rebuild(state, contacts)
            t = state.time
            if self.audit:
                if not contacts.audit:
                    raise ValueError("an auditing Stepper needs Contacts(..., audit=True)")
                wp.copy(contacts.f_prev, state.force)
                wp.copy(contacts.t_prev, state.torque)
            wp.launch(
                self.sphere_contacts,
                dim=m.sphere_count,
                inputs=[
                    state.x, state.v, state.w, m.radius, m.inv_mass, m.pair_params,
                    contacts.capacity, contacts.count, contacts.idx, contacts.hist, self.dt,
                    state.force, state.torque, contacts.pair_count, contacts.max_overlap,
                    m.kind, contacts.e_diss, contacts.e_work, contacts.e_stored,
                    contacts.f_prev, contacts.t_prev, m.inv_inertia, self.gravity,
                ],
                device=dev,
            )
            if m.wall_count:
                wp.launch(
                    self.wall_contacts,
                    dim=m.sphere_count,
                    inputs=[
                        m.mesh_ids, m.wall_rotating, m.wall_centre,
                        self.drive.angle_at(t), self.drive.omega_at(t), m.wall_index("disc"),
                        state.x, state.v, state.w, m.radius, m.inv_mass, m.kind, m.wall_params,
                        contacts.wall_hist, self.dt, state.force, state.torque,
                        contacts.wall_count, contacts.max_overlap, contacts.torque_acc,
                        contacts.e_diss, contacts.e_work, contacts.e_stored,
                        contacts.f_prev, contacts.t_prev, m.inv_inertia, self.gravity,
                    ],
                    device=dev,
                )
            t1 = t + self.dt
            if m.clump_count:  # only clump scenes launch (and so compile) kernels/clumps.py
                wp.launch(
                    clump_step,
                    dim=m.clump_count,
                    inputs=[
                        state.body_x, state.body_q, state.body_v, state.body_l, state.body_w,
                        m.body_inv_mass, m.body_inertia, m.member_start, m.member_count, m.member_offset,
                        state.x, state.v, state.w, state.force, state.torque, self.gravity, self.dt,
                    ],
                    device=dev,
                )
            wp.launch(
                integrate_spheres,
                dim=m.sphere_count,
                inputs=[
                    state.x, state.v, state.w, state.force, state.torque, m.inv_mass, m.inv_inertia,
                    m.kind, m.x_glued, self.gravity, self.dt,
                    self.drive.angle_at(t1), self.drive.omega_at(t1), contacts.torque_acc,
                    contacts.x_ref, half_skin, contacts.rebuild,
                ],
                device=dev,
            )
            contacts.torque_steps += 1
            state.step += 1
            state.time = state.step * self.dt  # from the count, so a resumed run keeps the same times

    # ------------------------------------------------------------------ diagnostics

    def check(
        self, state: State, contacts: Contacts, *, overlap_limit: float, speed_limit: float, r_ref: float = 0.0
    ) -> tuple[int, int, int]:
        """First offending sphere ids (or -1): non-finite state, overlap above overlap_limit x the
        sphere's diameter (at least 2 r_ref), speed above speed_limit (m/s)."""
        m = self.model
        n = m.sphere_count
        bad = wp.full(3, n, dtype=wp.int32, device=m.device)
        wp.launch(
            guard_check, dim=n,
            inputs=[state.x, state.v, m.radius, contacts.max_overlap, overlap_limit, r_ref, speed_limit, bad],
            device=m.device,
        )
        return tuple(int(b) if b < n else -1 for b in bad.numpy())

    def disc_torque(self, contacts: Contacts) -> float:
        """Mean axial torque on the disc since the last call, N m (from grains on the mesh and
        from glued grains); resets the accumulator."""
        if contacts.torque_steps == 0:
            return 0.0
        tz = float(np.sum(contacts.torque_acc.numpy(), dtype=np.float64)) / contacts.torque_steps
        contacts.torque_acc.zero_()
        contacts.torque_steps = 0
        return tz


def potential_energy(model: Model, state: State, g: float) -> float:
    """Gravitational potential energy m g z of the free spheres and clumps, J."""
    pe = 0.0
    if model.clump_count:
        pe += float(np.sum(model.host_clumps["mass"] * state.body_x.numpy()[:, 2].astype(np.float64))) * g
    free = model.host_kind == 0
    return pe + float(np.sum(model.host_mass[free] * state.x.numpy()[free, 2].astype(np.float64))) * g


def energy_terms(contacts: Contacts) -> tuple[float, float, float]:
    """(work done by the moving walls, energy dissipated in contacts, elastic energy stored), J;
    the first two cumulative since the start."""
    return (
        float(np.sum(contacts.e_work.numpy())),
        float(np.sum(contacts.e_diss.numpy())),
        float(np.sum(contacts.e_stored.numpy(), dtype=np.float64)),
    )


def kinetic_energy(model: Model, state: State) -> float:
    """Translational plus rotational kinetic energy of the free spheres and clumps, J."""
    ke = 0.0
    if model.clump_count:
        c = model.host_clumps
        v = state.body_v.numpy().astype(np.float64)
        w = state.body_w.numpy().astype(np.float64)
        lw = state.body_l.numpy().astype(np.float64)
        ke += float(0.5 * np.sum(c["mass"] * np.sum(v * v, 1)) + 0.5 * np.sum(w * lw))
    free = model.host_kind == 0
    v = state.v.numpy()[free].astype(np.float64)
    w = state.w.numpy()[free].astype(np.float64)
    m = model.host_mass[free]
    r = model.host_radius[free]
    return ke + float(0.5 * np.sum(m * np.sum(v * v, 1)) + 0.5 * np.sum(0.4 * m * r * r * np.sum(w * w, 1)))
