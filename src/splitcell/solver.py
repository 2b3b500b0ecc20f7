"""The time stepper: one step of the DEM, and the disc drive schedule.

One step (state at t -> t + dt):

    if any sphere moved more than skin/2 since the last build:
        rebuild the neighbour list from a hash grid, carrying each pair's spring over
        (grow the slot capacity and rebuild again on overflow)
    sphere-sphere contacts   -> force, torque (overwritten), springs
    sphere-wall contacts     -> force, torque (added), wall springs, disc torque (only if walls)
    clump_step (only clumps) -> clump wrench, translation, split free rotation, member poses
    plate_step (plates only)-> forces on the plates, top plate servo along z (one thread)
    integrate                -> free spheres: symplectic Euler with gravity;
                                glued grains: placed at the disc pose of t + dt;
                                rebuild flag from every sphere's displacement
    t += dt

Periodic boxes (the plane shear cell, Model.box): the build, pair, clump and integration
kernels are compiled in a periodic variant (minimum image, wrapped positions, image queries);
a model without a box runs the plain variants, which contain none of that code.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import warp as wp

from splitcell.kernels.clumps import make_clump_members, make_clump_step
from splitcell.kernels.integrate import guard_check, make_integrate
from splitcell.kernels.neighbors import (
    commit_neighbors, finish_build, halt_on_rebuild, make_build_neighbors, wall_candidates,
)
from splitcell.kernels.observe import (
    BUILDS, KE, LL, LZ, OVERLAP, PAIRS, SERIES_SLOTS, SERIES_THREADS, TORQUE, WALLS, make_clump_series, make_sphere_series,
)
from splitcell.kernels.spheres import make_sphere_contacts
from splitcell.kernels.walls import make_wall_cache, make_wall_contacts, wall_pool_reset

from .drive import DriveSchedule  # noqa: F401 (re-exported: the old place)
from .model import Contacts, Model, State


CHUNK = 64  # most steps in one CUDA-graph replay; shorter runs use 32, 16, ..., 1


GRAPH_MODES = ("full", "split")


def graphs_available(device: str) -> bool:
    """Whether graph replay is the default on this device: yes on the CPU and on CUDA (12.4+
    drivers, conditional nodes); SPLITCELL_CUDA_GRAPHS=0 turns it off on CUDA. A graph that
    fails to capture or launch falls back to eager stepping with a warning."""
    d = wp.get_device(device)
    if d.is_cpu:
        return True
    return os.environ.get("SPLITCELL_CUDA_GRAPHS", "") != "0" and wp.is_conditional_graph_supported()


def default_graph_mode(device: str) -> str:
    """How a replay handles the neighbour rebuild (see Stepper): "full" on the CPU, "split" on
    CUDA. On CUDA a conditional body that builds the hash grid fails to instantiate ("invalid
    argument" in wp_cuda_graph_create_exec; Warp 1.19, driver 580, H100, 2026-12-14:
    benchmarks/graph_probe.py), most likely because HashGrid.build copies its descriptor from
    pageable host memory, which CUDA does not allow in a conditional body.
    SPLITCELL_CUDA_GRAPHS=full|split picks one on CUDA."""
    if wp.get_device(device).is_cpu:
        return "full"
    env = os.environ.get("SPLITCELL_CUDA_GRAPHS", "")
    return env if env in GRAPH_MODES else "split"


SERIES_SUMS = ("angular_momentum_z",)  # the optional sums of Stepper.series (a Cell.series_sums names them)


def check_series_sums(sums, where: str = "Stepper.series") -> tuple[str, ...]:
    """`sums` as a tuple; ValueError naming the unknown ones and the known (SERIES_SUMS)."""
    sums = tuple(sums)
    unknown = set(sums) - set(SERIES_SUMS)
    if unknown:
        raise ValueError(f"{where}: unknown sums {sorted(unknown)}; known: {', '.join(SERIES_SUMS)}")
    return sums


class Stepper:
    """Advances a State; holds the kernels' scratch (hash grid, captured graphs) and the drive
    schedule.

    Two ways to run the same kernels in the same order (bit-identical results):
    - eager: the host reads the rebuild flag before every step and launches each kernel;
    - graphs (the default): up to CHUNK steps are captured once as a graph (a CUDA graph on a
      GPU), the rebuild test a conditional node on the device; the host syncs once per replay,
      not once per step, and Python launches nothing in between.
      Two graph modes:
      - "full": the rebuild (hash grid, list, wall candidates) is a conditional node inside the
        graph. A build that runs out of slots clears `go`: the remaining steps of the replay are
        skipped, the host grows the capacity, rebuilds and goes on from that step.
      - "split": the graph holds only the steps' kernels; a step that raises the rebuild flag
        clears `go`, the rest of the replay is skipped and the host rebuilds before the next
        one. One host sync per rebuild or per CHUNK steps, whichever comes first; the
        conditional bodies hold kernel launches only (CUDA: see default_graph_mode).
      Nothing is dropped in either: the same steps, bit for bit.
    """

    def __init__(
        self, model: Model, *, dt: float, skin: float, drive: DriveSchedule | None = None, audit: bool = False,
        graphs: bool | None = None, graph_mode: str | None = None,
    ):
        self.model = model
        self.audit = audit  # energy bookkeeping compiled into the contact kernels
        self.periodic = model.periodic
        self.box = wp.vec3(*model.box)
        self.sphere_contacts = make_sphere_contacts(audit, self.periodic) if self.periodic else make_sphere_contacts(audit)
        self.wall_contacts = make_wall_contacts(audit)
        self.build_neighbors = make_build_neighbors(self.periodic)
        self.integrate = make_integrate(self.periodic)
        self.clump_step = make_clump_step(self.periodic)
        self.clump_members = make_clump_members(self.periodic)
        if self.periodic and model.wall_count:
            raise ValueError("wall meshes in a periodic box are not supported (the shear plates are glued spheres)")
        cut = 2 * model.r_max + skin
        short = [v for v in model.box[:2] if 0 < v <= 2 * cut]
        if short:
            raise ValueError(
                f"periodic box length {short[0]:.4g} m is not more than twice the neighbour cut-off {cut:.4g} m "
                "(2 r_max + skin): a sphere would meet two images of one neighbour"
            )
        self.dt = dt
        self.skin = skin
        self.drive = drive or DriveSchedule(0.0)
        n = model.sphere_count
        dim = int(min(128, max(8, round(n ** (1 / 3)))))
        self.grid = wp.HashGrid(dim, dim, dim, device=model.device)
        self.cell = 2 * model.r_max + skin
        self.gravity = wp.vec3(*model.gravity)
        self.graphs = graphs_available(model.device) if graphs is None else bool(graphs)
        self.graph_mode = graph_mode or default_graph_mode(model.device)
        if self.graph_mode not in GRAPH_MODES:
            raise ValueError(f"graph_mode {self.graph_mode!r}: use one of {GRAPH_MODES}")
        self._graphs: dict = {}
        self._loaded = False
        self._cache_loaded = False
        with wp.ScopedDevice(model.device):
            # disc (cos, sin, omega, angle) at the start of each step of a chunk, and at its end
            self.poses = wp.zeros(CHUNK + 1, dtype=wp.vec4)
        self._poses_host = wp.zeros(CHUNK + 1, dtype=wp.vec4, device="cpu", pinned=wp.get_device(model.device).is_cuda)
        self._no_plate = wp.zeros(1, dtype=wp.float64, device=model.device)  # placeholder argument
        self._series = None  # the sums of series() (SERIES_SLOTS float64), made at its first call
        self._bad = None  # check()'s three first-offender ids, made at its first call
        # device sums a series row adds (SERIES_SUMS; the cell's Cell.series_sums, set by Simulation)
        self.series_sums: tuple[str, ...] = ()

    # ------------------------------------------------------------------ neighbour list

    @staticmethod
    def alert(capacity: int) -> int:
        """A neighbour count above this grows the capacity at the next chance."""
        return capacity - max(2, capacity // 8)

    def _find(self, state: State, contacts: Contacts) -> None:
        """New neighbour list into the spare buffers (need, go: see kernels/neighbors.py)."""
        m = self.model
        cap = contacts.capacity
        _, new_count, new_idx, new_hist, new_live = contacts.spare
        self.grid.build(state.x, self.cell)
        wp.launch(
            self.build_neighbors,
            dim=m.sphere_count,
            inputs=[
                self.grid.id, state.x, m.radius, m.kind, m.body, m.r_max, self.skin, cap,
                contacts.count, contacts.idx, contacts.hist, contacts.live,
                new_count, new_idx, new_hist, new_live, self.alert(cap), contacts.need, contacts.go, self.box,
            ],
            device=m.device,
        )

    def _commit(self, state: State, contacts: Contacts, s: int = 0) -> None:
        """The new list replaces the old one (if complete); walls within reach and their
        candidate faces (in the frame of pose s of the chunk); new reference positions; the
        rebuild flag cleared."""
        m = self.model
        n = m.sphere_count
        _, new_count, new_idx, new_hist, new_live = contacts.spare
        wp.launch(
            commit_neighbors, dim=n,
            inputs=[contacts.go, contacts.capacity, new_count, new_idx, new_hist, new_live,
                    contacts.count, contacts.idx, contacts.hist, contacts.live, state.x, contacts.x_ref],
            device=m.device,
        )
        if m.wall_count:
            wp.launch(
                wall_candidates,
                dim=n,
                inputs=[
                    m.mesh_ids, m.wall_rotating, m.wall_centre, m.wall_bounds, state.x, m.radius, m.kind,
                    self.skin, contacts.wall_mask, contacts.wall_hist, contacts.wall_count,
                ],
                device=m.device,
            )
        if m.wall_count and contacts.wall_pool > 0:
            # the face cache (off with a pool of 0, the default: wall_ntri stays -1 from
            # construction and restore, every wall query a BVH one, and nothing is gathered here)
            wp.launch(wall_pool_reset, dim=1, inputs=[contacts.wall_fill], device=m.device)
            wp.launch(
                make_wall_cache(),
                dim=n,
                inputs=[
                    m.mesh_ids, m.wall_rotating, m.wall_centre, self.poses, s, state.x, m.radius, self.skin,
                    contacts.wall_mask, contacts.wall_pool, contacts.wall_fill, contacts.wall_tri, contacts.wall_off,
                    contacts.wall_ntri, contacts.wall_pose,
                ],
                device=m.device,
            )
        wp.launch(finish_build, dim=1, inputs=[contacts.go, contacts.rebuild, contacts.build_counter], device=m.device)

    def _build_in_graph(self, state: State, contacts: Contacts, s: int) -> None:
        self._find(state, contacts)
        self._commit(state, contacts, s)

    def grow(self, contacts: Contacts, need: int) -> None:
        """Enough slots per sphere that `need` neighbours stay below the alert level; the
        slot-major layout keeps the old entries where they are."""
        m = self.model
        n = m.sphere_count
        cap = contacts.capacity
        while self.alert(cap) < need:
            cap = max(cap + 4, int(math.ceil(cap * 1.25 / 4) * 4))
        if cap != contacts.capacity:
            with wp.ScopedDevice(m.device):
                for name, dtype in (("idx", wp.int32), ("hist", wp.vec3), ("live", wp.uint8)):
                    new = wp.zeros(n * cap, dtype=dtype)
                    old = getattr(contacts, name)
                    wp.copy(new, old, count=old.shape[0])
                    setattr(contacts, name, new)
            contacts.capacity = cap
        self._ensure_spare(contacts)

    def grow_wall_pool(self, contacts: Contacts) -> None:
        """A larger pool of cached wall faces when the last build asked for more than 7/8 of it
        (1.25 x the request; the spheres that did not fit use the BVH until the next build)."""
        if not (self.model.wall_count and contacts.wall_grow):
            return
        asked = int(contacts.wall_fill.numpy()[0])
        if asked > contacts.wall_pool - contacts.wall_pool // 8:
            contacts.wall_pool = int(math.ceil(asked * 1.25 / 256) * 256)
            contacts.wall_tri = wp.zeros(contacts.wall_pool, dtype=wp.int32, device=self.model.device)
            contacts.wall_ntri.fill_(-1)  # the old entries are gone: BVH queries until the next build

    def _ensure_spare(self, contacts: Contacts) -> None:
        """The buffers a build writes, at the current capacity."""
        cap, n = contacts.capacity, self.model.sphere_count
        if contacts.spare is None or contacts.spare[0] != cap:
            with wp.ScopedDevice(self.model.device):  # written before read: no clearing needed
                contacts.spare = (
                    cap, wp.empty(n, dtype=wp.int32), wp.empty(n * cap, dtype=wp.int32),
                    wp.empty(n * cap, dtype=wp.vec3), wp.empty(n * cap, dtype=wp.uint8),
                )

    def rebuild(self, state: State, contacts: Contacts, s: int | None = None) -> None:
        """Neighbour list from the current positions, springs carried over by pair identity,
        growing the capacity until every neighbour fits with room to spare; the walls within
        reach of each sphere. s: the step of the current chunk (its pose in self.poses); None
        (outside a chunk): the pose of state.step is written first."""
        if s is None:
            s = 0
            if self.model.wall_count:
                self._set_poses(state.step, 0)
        self._ensure_spare(contacts)
        while True:
            contacts.need.zero_()
            contacts.go.fill_(1)
            self._find(state, contacts)
            need = int(contacts.need.numpy()[0])
            if need <= self.alert(contacts.capacity):
                break
            self.grow(contacts, need)  # and find again: nothing is dropped
        self._commit(state, contacts, s)
        self.grow_wall_pool(contacts)

    # ------------------------------------------------------------------ stepping

    def _set_poses(self, step0: int, k: int) -> None:
        """Disc poses at the start of steps step0 .. step0 + k, computed in float64 on the host:
        (cos, sin of the angle, omega, the angle wrapped into [0, period)); the kernels rotate
        with the cos and sin, rounded once to float32 (no float32 angle: kernels/integrate.py).
        plates: [2] the wall speed, [3] the plate shift along x."""
        h = self._poses_host.numpy()
        for s in range(k + 1):
            t = (step0 + s) * self.dt
            a = self.drive.angle_at(t)
            h[s] = (math.cos(a), math.sin(a), self.drive.omega_at(t), a)
        wp.copy(self.poses, self._poses_host, count=k + 1)

    def _advance(self, state: State, contacts: Contacts, s: int, halt: bool = False) -> None:
        """Forces, walls, clumps and integration of step s of the chunk (poses s and s + 1);
        halt: clear `go` when the step raised the rebuild flag (graph mode "split")."""
        m = self.model
        dev = m.device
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
                contacts.capacity, contacts.count, contacts.idx, contacts.hist, contacts.live, self.dt,
                state.force, state.torque, contacts.pair_count, contacts.max_overlap,
                m.kind, contacts.e_diss, contacts.e_work, contacts.e_stored,
                contacts.f_prev, contacts.t_prev, m.inv_inertia, self.gravity, self.box,
            ],
            device=dev,
        )
        if m.wall_count:
            wp.launch(
                self.wall_contacts,
                dim=m.sphere_count,
                inputs=[
                    m.mesh_ids, m.wall_rotating, m.wall_centre, self.poses, s, m.wall_index("disc"),
                    state.x, state.v, state.w, m.radius, m.inv_mass, m.kind, m.wall_params,
                    contacts.wall_hist, contacts.wall_mask, self.dt, state.force, state.torque,
                    contacts.wall_count, contacts.max_overlap, contacts.torque_acc,
                    contacts.e_diss, contacts.e_work, contacts.e_stored,
                    contacts.f_prev, contacts.t_prev, m.inv_inertia, self.gravity,
                    self.skin, contacts.wall_tri, contacts.wall_off, contacts.wall_ntri, contacts.wall_pose, contacts.x_ref,
                ],
                device=dev,
            )
        if m.clump_count:  # only clump scenes launch (and so compile) kernels/clumps.py
            wp.launch(
                self.clump_step,
                dim=m.clump_count,
                inputs=[
                    state.body_x, state.body_x_lo, state.body_q, state.body_q_lo, state.body_v, state.body_l, state.body_w,
                    m.body_inv_mass, m.body_inertia, m.member_start, m.member_count, m.member_offset,
                    state.x, state.v, state.w, state.force, state.torque, self.gravity, self.dt, self.box,
                ],
                device=dev,
            )
            wp.launch(
                self.clump_members,
                dim=m.member_total,
                inputs=[m.body, state.body_x, state.body_x_lo, state.body_q, state.body_v, state.body_w, m.member_offset,
                        state.x, state.v, state.w, self.box],
                device=dev,
            )
        plate = self._no_plate
        if m.plates is not None:  # only the plane shear cell launches (and so compiles) kernels/plates.py
            from splitcell.kernels.plates import plate_step

            pl = m.plates
            b0, t0, t1 = m.plate_range
            plate = state.plate
            wp.launch(
                plate_step, dim=1,
                inputs=[state.force, b0, t0, t1, pl.pressure * pl.area, pl.mass, pl.damping, pl.max_speed,
                        float(m.gravity[2]), self.dt, plate],
                device=dev,
            )
        wp.launch(
            self.integrate,
            dim=m.sphere_count,
            inputs=[
                state.x, state.x_lo, state.v, state.w, state.force, state.torque, m.inv_mass, m.inv_inertia,
                m.kind, m.x_glued, self.gravity, self.dt, self.poses, s + 1, contacts.torque_acc,
                contacts.x_ref, 0.5 * self.skin, contacts.rebuild, contacts.steps_done, self.box, plate,
            ],
            device=dev,
        )
        if halt:
            wp.launch(halt_on_rebuild, dim=1, inputs=[contacts.rebuild, contacts.go], device=dev)

    def step(self, state: State, contacts: Contacts, n: int = 1) -> None:
        while n > 0:
            k = min(n, CHUNK)
            if self.graphs:
                k = 1 << (k.bit_length() - 1)  # 64, 32, ..., 1: a few graphs serve any n
            done = self._chunk(state, contacts, k)
            contacts.torque_steps += done
            state.step += done
            state.time = state.step * self.dt  # from the count, so a resumed run keeps the same times
            n -= done

    def _chunk(self, state: State, contacts: Contacts, k: int) -> int:
        """Up to k steps; returns how many were taken."""
        self._set_poses(state.step, k)
        if not self.graphs:
            for s in range(k):
                if int(contacts.rebuild.numpy()[0]):
                    self.rebuild(state, contacts, s)
                self._advance(state, contacts, s)
            return k
        split = self.graph_mode == "split"
        if split:
            if int(contacts.rebuild.numpy()[0]):
                self.rebuild(state, contacts, 0)
            contacts.go.fill_(1)
        contacts.need.zero_()
        d0 = int(contacts.steps_done.numpy()[0])
        try:
            graph = self._graph(state, contacts, k)
            wp.capture_launch(graph)  # the first launch instantiates the graph
        except Exception as exc:  # noqa: BLE001 - a driver or Warp build that cannot capture or instantiate this
            warnings.warn(f"graph replay failed ({type(exc).__name__}: {exc}); stepping eagerly from here on", stacklevel=2)
            self.graphs = False
            self._graphs.clear()
            return self._chunk(state, contacts, k)
        done = int(contacts.steps_done.numpy()[0]) - d0
        if split:
            return done  # a raised rebuild flag is served at the start of the next chunk
        need = int(contacts.need.numpy()[0])
        if not int(contacts.go.numpy()[0]):
            # a build ran out of slots at step `done`: the list was not committed; redo it
            self.rebuild(state, contacts, done)
        elif need > self.alert(contacts.capacity):
            self.grow(contacts, need)  # before the next replay
        self.grow_wall_pool(contacts)
        return done

    def _load_modules(self, contacts: Contacts) -> None:
        """Every module a graph launches must be loaded before capture (capture cannot compile);
        the wall face cache's gather kernel only where the contacts have a pool (wall_pool > 0)."""
        cache = bool(self.model.wall_count and contacts.wall_pool > 0)
        if not self._loaded:
            # commit_neighbors: the plain kernels of kernels/neighbors.py (one module); the series row's
            # kernels (kernels/observe.py make_*_series), launched between replays (loaded here so its compile counts as
            # the first step's)
            kernels = [self.build_neighbors, commit_neighbors, self.sphere_contacts, self.integrate]
            kernels += list(self._series_kernels(self.series_sums)[: 2 if self.model.clump_count else 1])
            kernels += [self.wall_contacts, wall_pool_reset] if self.model.wall_count else []
            kernels += [self.clump_step, self.clump_members] if self.model.clump_count else []
            if self.model.plates is not None:
                from splitcell.kernels.plates import plate_step

                kernels.append(plate_step)
            for kern in kernels:
                wp.load_module(kern.module, device=self.model.device)
            self._loaded = True
        if cache and not self._cache_loaded:
            wp.load_module(make_wall_cache().module, device=self.model.device)
            self._cache_loaded = True

    def _graph(self, state: State, contacts: Contacts, k: int):
        """The captured graph of k steps for the current buffers (recaptured when any changes)."""
        self._load_modules(contacts)
        self._ensure_spare(contacts)  # buffers exist before capture
        names = [getattr(state, a).ptr for a in state.arrays]
        names += [getattr(contacts, a).ptr for a in contacts.arrays]
        names += [a.ptr for a in contacts.spare[1:]]
        names += [contacts.wall_tri.ptr, contacts.wall_off.ptr, contacts.wall_ntri.ptr, contacts.wall_pose.ptr, contacts.wall_fill.ptr]
        key = (k, self.graph_mode, contacts.capacity, contacts.wall_pool > 0, tuple(names))
        graph = self._graphs.get(key)
        if graph is None:
            full = self.graph_mode == "full"
            if full:  # the grid reserves its memory at its first build: not inside a conditional node
                self.grid.build(state.x, self.cell)
            if len(self._graphs) > 16:
                self._graphs.clear()  # buffers changed (growth, restore): old graphs are stale
            with wp.ScopedCapture(device=self.model.device, force_module_load=False) as cap:
                for s in range(k):
                    if full:
                        wp.capture_if(contacts.rebuild, on_true=self._build_in_graph, state=state, contacts=contacts, s=s)
                    wp.capture_if(contacts.go, on_true=self._advance, state=state, contacts=contacts, s=s, halt=not full)
            graph = self._graphs[key] = cap.graph
        return graph

    # ------------------------------------------------------------------ diagnostics

    def check(
        self, state: State, contacts: Contacts, *, overlap_limit: float, speed_limit: float, r_ref: float = 0.0
    ) -> tuple[int, int, int]:
        """First offending sphere ids (or -1): non-finite state, overlap above overlap_limit x the
        sphere's diameter (at least 2 r_ref), speed above speed_limit (m/s)."""
        m = self.model
        n = m.sphere_count
        if self._bad is None:
            self._bad = wp.empty(3, dtype=wp.int32, device=m.device)
        bad = self._bad
        bad.fill_(n)
        wp.launch(
            guard_check, dim=n,
            inputs=[state.x, state.v, m.radius, contacts.max_overlap, overlap_limit, r_ref, speed_limit, bad],
            device=m.device,
        )
        return tuple(int(b) if b < n else -1 for b in bad.numpy())

    def plate_means(self, state: State) -> dict | None:
        """Plates: mean forces (N) on the top and bottom plate, mean z offset (m) and
        RMS z speed (m/s) of the top plate since the last call (which resets the sums), the
        current offset and velocity, and the steps at which the speed limit acted (cumulative)."""
        if self.model.plates is None:
            return None
        p = state.plate.numpy()
        n = p[9]
        out = {"z": float(p[0]), "vz": float(p[1]), "capped_steps": float(p[2]), "steps": float(n)}
        if n > 0:
            out.update(top_fx=p[3] / n, top_fz=p[4] / n, bottom_fx=p[5] / n, bottom_fz=p[6] / n,
                       z_mean=p[7] / n, vz_rms=math.sqrt(max(p[8] / n, 0.0)))
            p[3:10] = 0.0
            state.plate.assign(p)
        return out

    def _series_kernels(self, sums: tuple[str, ...]):
        """The row's reduction kernels (sphere, clump) for the asked sums: L_z is compiled in only
        where asked, and in the sphere kernel only where there are free spheres."""
        lz = "angular_momentum_z" in check_series_sums(sums)
        return make_sphere_series(lz and self.model.free_count > 0), make_clump_series(lz)

    def series(self, state: State, contacts: Contacts, sums: tuple[str, ...] | None = None) -> dict:
        """The time-series quantities from device reductions (kernels/observe.py): one launch for
        the spheres, one for the clumps, one read of SERIES_SLOTS numbers (one sync per row):
        drive_torque_z (as disc_torque, and resetting it), kinetic_energy (J, as
        kinetic_energy()), contacts (pairs), wall_contacts, max_overlap (m), neighbour_builds
        (as Contacts.builds), for clumps
        ll, the 3x3 sum of l l over the clumps' axes, with clumps their number, and the asked
        `sums` (default self.series_sums): angular_momentum_z (kg m^2/s, as
        Simulation.angular_momentum_z, bit for bit on the CPU)."""
        m = self.model
        dev = m.device
        sums = self.series_sums if sums is None else tuple(sums)
        sphere_k, clump_k = self._series_kernels(sums)
        if self._series is None:
            self._series = wp.zeros(SERIES_SLOTS, dtype=wp.float64, device=dev)
        out = self._series
        out.zero_()
        n = m.sphere_count
        threads = max(1, min(n, SERIES_THREADS))
        wp.launch(
            sphere_k, dim=threads,
            inputs=[n, threads, contacts.torque_acc, state.x, state.x_lo, state.v, state.w, m.inv_mass, m.radius, m.kind,
                    contacts.pair_count, contacts.wall_count, contacts.max_overlap, contacts.build_counter, out],
            device=dev,
        )
        if m.clump_count:
            threads = min(m.clump_count, SERIES_THREADS)
            wp.launch(
                clump_k, dim=threads,
                inputs=[m.clump_count, threads, state.body_x, state.body_x_lo, state.body_q, state.body_v, state.body_w,
                        state.body_l, m.body_inv_mass, out],
                device=dev,
            )
        h = out.numpy()  # the row's one device->host copy (SERIES_SLOTS x 8 bytes)
        row = {
            "drive_torque_z": float(h[TORQUE]) / contacts.torque_steps if contacts.torque_steps else 0.0,
            "kinetic_energy": float(h[KE]), "contacts": float(h[PAIRS]) / 2, "wall_contacts": float(h[WALLS]),
            "max_overlap": float(h[OVERLAP]), "neighbour_builds": int(h[BUILDS]),
        }
        if m.clump_count:
            a = h[LL:LL + 6]
            row["ll"] = np.array([[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]])
            row["clumps"] = m.clump_count
        if "angular_momentum_z" in sums:
            row["angular_momentum_z"] = float(h[LZ])
        contacts.torque_acc.zero_()
        contacts.torque_steps = 0
        return row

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
        pe += float(np.sum(model.host_clumps["mass"] * state.body_positions()[:, 2])) * g
    free = model.host_kind == 0
    return pe + float(np.sum(model.host_mass[free] * state.positions()[free, 2])) * g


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
