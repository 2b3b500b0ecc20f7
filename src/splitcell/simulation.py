"""From a Scene to a ready Simulation: sizes, fill, glued layers, walls, time step, Model."""

from __future__ import annotations

import gc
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
from .solver import Stepper, check_series_sums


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
        self._graphs = graphs
        self._lz_out = None
        self._template_values: dict = {}  # _per_template (cleared when prepare() rebuilds)
        self.compaction: dict | None = None  # what prepare() did (fill.orientation: isotropic)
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
        # what the cell's columns take from a row's reduction, checked here (not at the first row)
        self.stepper.series_sums = check_series_sums(self.cell.series_sums, f"{type(self.cell).__name__}.series_sums")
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
        """Host copies of the free grains' centres (float64, as State.positions) and velocities
        (clump centres of mass), read with one synchronisation (State.host). The positions are
        a new array; the velocities a view that holds until the next grains() (on the CPU: of
        the state itself, until the next step)."""
        st = self.state
        if self.model.clump_count:
            x, lo, v = st.host("body_x", "body_x_lo", "body_v")
            return x.astype(np.float64) + lo, v
        n = self.model.free_count
        x, lo, v = st.host("x", "x_lo", "v")
        return x[:n].astype(np.float64) + lo[:n], v[:n]

    def grain_volumes(self) -> np.ndarray:
        """Volume of every free grain, m^3."""
        if self.model.clump_count:
            return self._per_template("volume")
        r = self.model.host_radius[self.model.host_kind == KIND_FREE]
        return 4.0 / 3.0 * np.pi * r**3

    def grain_lengths(self) -> np.ndarray | None:
        """Tip-to-tip length of every clump, m; None for spheres."""
        if not self.model.clump_count:
            return None
        return self._per_template("length")

    def _per_template(self, name: str) -> np.ndarray:
        """Template attribute `name` of every clump (float64): one lookup per template, kept
        (a fresh copy each call), as the sampler asks for the lengths at every sample."""
        cache = self._template_values
        if name not in cache:
            per = np.array([float(getattr(t, name)) for t in self.templates])
            cache[name] = per[np.asarray(self.layout.bodies.template_id)]
        return cache[name].copy()

    def grain_axes(self) -> np.ndarray | None:
        """Unit axis (least inertia) of every clump in the world frame; None for spheres."""
        if not self.model.clump_count:
            return None
        q = self.state.host("body_q")[0].astype(np.float64)
        return shapes.rotate_x(q)  # rotate(q, e_x), bit for bit

    def angular_momentum_z(self) -> float:
        """L_z of the free grains about the cell's axis (the z axis), kg m^2/s: sum of m (x v_y -
        y v_x) over the free spheres and clumps' centres of mass, plus their spin about z (I w_z
        for a sphere, I = 2/5 m r^2; the z component of body_l for a clump). A device reduction
        (kernels/observe.py): one number crosses to the host."""
        import warp as wp

        from .kernels.observe import SERIES_THREADS, clump_angular_momentum_z, sphere_angular_momentum_z

        m, st = self.model, self.state
        if getattr(self, "_lz_out", None) is None:
            self._lz_out = wp.zeros(1, dtype=wp.float64, device=m.device)
        out = self._lz_out
        out.zero_()
        if m.free_count:
            n = m.sphere_count
            threads = max(1, min(n, SERIES_THREADS))
            wp.launch(sphere_angular_momentum_z, dim=threads,
                      inputs=[n, threads, st.x, st.x_lo, st.v, st.w, m.inv_mass, m.radius, m.kind, out], device=m.device)
        if m.clump_count:
            threads = min(m.clump_count, SERIES_THREADS)
            wp.launch(clump_angular_momentum_z, dim=threads,
                      inputs=[m.clump_count, threads, st.body_x, st.body_x_lo, st.body_v, st.body_l, m.body_inv_mass, out],
                      device=m.device)
        return float(out.numpy()[0])

    def orientation(self) -> dict | None:
        """Order of the free clumps' axes now (None for spheres): the order tensor T = 3/2 (<l l> -
        I/3) (order.order_tensor_of_axes), its largest eigenvalue S, the biaxiality D (the
        difference of the other two eigenvalues), <l_z^2> (1/3 when isotropic, 0 when every axis
        lies flat) and its standard error over the N clumps."""
        axes = self.grain_axes()
        if axes is None:
            return None
        from .order import order_tensor_of_axes

        t, s, d, _ = order_tensor_of_axes(axes)
        lz2 = (axes[:, 2] / np.linalg.norm(axes, axis=1)) ** 2
        return {"T": [[float(v) for v in row] for row in t], "S": s, "D": d, "lz2": float(np.mean(lz2)),
                "lz2_error": float(np.std(lz2, ddof=1) / math.sqrt(len(lz2))) if len(lz2) > 1 else None,
                "clumps": int(len(lz2))}

    def prepare(self) -> dict | None:
        """The preparation before settling (fill.orientation): isotropic compacts the inserted
        cloud without friction and with the clumps' rotation frozen (compact_isotropic), then
        rebuilds this Simulation from the compacted layout (friction and rotation on, t = 0);
        poured does nothing. Returns the compaction's record (also in self.compaction).
        One Simulation's arrays are on the device at a time (the peak resources.estimate
        counts): this one's are released before the compaction's are built (the compaction
        reads only the host layout), and the compaction's before the rebuild. If the compaction
        fails (SetupError), this Simulation is left without its device arrays."""
        if self.scene.fill.orientation != "isotropic" or self.compaction is not None:
            return None
        before = self.orientation()
        self._release_device()
        lay, rec = compact_isotropic(self.scene, self.layout, self.device, graphs=self._graphs)
        gc.collect()  # the compaction's arrays, should a reference cycle still hold them
        self.__init__(self.scene, self.device, lay, graphs=self._graphs)
        rotation = self.scene.fill.compaction_rotation
        how = f"clump rotation {rotation}" if self.model.clump_count else "spheres"
        rec = {"method": f"frictionless compaction under gravity ({how})", "rotation": rotation, **rec}
        if before is not None:
            after = self.orientation()
            rec.update({"inserted": before, "compacted": after,
                        "isotropy": isotropy_check(after, self.scene.fill.isotropy_tolerance)})
        # the compacted bed's bulk packing (the drive start's definition; the same bins, before settling with friction)
        rec.update(self.cell.drive_start(self))
        self.compaction = rec
        if before is not None:
            refuse_anisotropic(rec["isotropy"], "after the isotropic compaction")
        return rec

    def _release_device(self) -> None:
        """Drop the Model, State, Contacts and Stepper (every device array and captured graph
        of this Simulation) so their memory is free before another Simulation is built;
        __init__ builds them again. The host layout, scene and time step stay."""
        self.model = self.state = self.contacts = self.stepper = self._lz_out = None
        self._template_values = {}
        gc.collect()

    def _schedule(self, t_start: float = math.inf) -> DriveSchedule:
        """The cell's drive (the disc's angular velocity, or the shear plates' speed)."""
        return self.cell.drive(self, t_start)

    def start_drive(self, t_start: float) -> None:
        self.stepper.drive = self._schedule(t_start)


def isotropy_check(order: dict, tolerance: float | None) -> dict:
    """The stated bound on an isotropic start (fill.isotropy_tolerance): the departure from
    isotropy is the largest eigenvalue magnitude of the order tensor T = 3/2 (<l l> - I/3) of the
    N clumps' axes (0 when isotropic; S = 1 for all axes parallel, 1/2 for all lying flat); the
    start is within the bound when departure <= tolerance + 3 / sqrt(N). 3 / sqrt(N) is the
    allowance for an isotropic sample's own scatter (T's entries scatter by about 0.45 / sqrt(N),
    so its largest eigenvalue magnitude by about 2 x that). tolerance None: within is None (recorded only)."""
    t = np.asarray(order["T"], dtype=np.float64)
    departure = float(np.max(np.abs(np.linalg.eigvalsh(t))))
    n = int(order["clumps"])
    out = {"departure": departure, "definition": "max |eigenvalue| of T = 3/2 (<l l> - I/3); bound tolerance + 3/sqrt(N)",
           "tolerance": tolerance, "lz2_minus_third": float(order["lz2"]) - 1.0 / 3.0}
    if tolerance is None:
        out.update({"bound": None, "within": None})
    else:
        bound = float(tolerance) + 3.0 / math.sqrt(max(n, 1))
        out.update({"bound": bound, "within": bool(departure <= bound)})
    return out


def refuse_anisotropic(check: dict, where: str) -> None:
    """SetupError when an isotropy_check is outside its bound (within False)."""
    if check.get("within") is False:
        raise SetupError(
            f"the start is not isotropic {where}: the order tensor's largest eigenvalue magnitude is "
            f"{check['departure']:.4f} (<l_z^2> - 1/3 = {check['lz2_minus_third']:+.4f}), above the bound "
            f"{check['bound']:.4f} (fill.isotropy_tolerance = {check['tolerance']} + 3/sqrt(N)); use "
            "compaction_rotation: frozen (orientations kept exactly), or raise fill.isotropy_tolerance / "
            "preparation.isotropy_tolerance (null: record only)"
        )


FREEZE = 1e20  # factor on the clumps' principal inertia while compacting: their rotation stays below float32's resolution


def compact_isotropic(scene: Scene, lay: Layout, device: str, *, graphs: bool | None = None) -> tuple[Layout, dict]:
    """fill.orientation: isotropic. The inserted cloud (isotropic, uniform random orientations)
    falls under gravity with friction off (material.friction and .wall_friction 0) and, with
    fill.compaction_rotation: frozen (the default), every clump's inertia multiplied by FREEZE,
    so contacts push the clumps but cannot turn them: the orientations stay the inserted ones
    while the bed compacts (rods that cannot turn pack loosely). compaction_rotation: free keeps
    the clumps' inertia: they turn while frictionless and pack denser, and their orientations
    may drift (prepare() bounds the drift: isotropy_check). It ends by the settle rule
    (kinetic energy below fill.settle_energy x m g d per grain, after the cloud's free-fall time
    t_fall) or after fill.compaction_time (default 2 t_fall, at most fill.settle_max_time): a frictionless bed creeps on, denser,
    long after it has landed (tiny rice cell, 150 clumps: its mean height fell 11% between 1 and 3
    t_fall with the kinetic energy still 30 to 130 x the settle limit), so the criterion alone would run
    to settle_max_time. The time step is the run's (the cloud's top and the container are kept,
    so dt and the settle rule are those of the poured fill) unless fill.compaction_dt_fraction
    gives the compaction (and its taps) their own, that fraction x min(t_c, t_R): friction is off
    and the rotation frozen, so the tangential (Rayleigh) limit that sets the drive's dt does not
    bind here. Returns the layout of the compacted clumps and a record (simulated time, steps,
    dt and its fraction, final kinetic energy, whether it settled)."""
    sc = scene.model_copy(deep=True)
    sc.material.friction = 0.0
    sc.material.wall_friction = 0.0
    sc.fill.orientation = "poured"
    cdt = scene.fill.compaction_dt_fraction
    if cdt is not None:  # the compaction's own time step (friction off, rotation frozen: the normal contact binds)
        sc.run.dt_fraction, sc.run.dt = cdt, None
    sim = Simulation(sc, device, lay, graphs=graphs)
    m = sim.model
    if m.clump_count and scene.fill.compaction_rotation == "frozen":  # free: the clumps' own inertia
        m.body_inertia.assign((m.host_clumps["inertia"] * FREEZE).astype(np.float32))
    ke_limit, t_fall = sim.cell.settle_rule(sim)
    dt = sim.dt
    every = max(1, int(round(scene.outputs.hdf5.series_every / dt)))
    n_min = int(math.ceil(t_fall / dt))
    # the default length is capped at fill.settle_max_time (a weak gravity would make 2 t_fall unbounded;
    # validation refuses abs(run.gravity) < scene.ISOTROPIC_GRAVITY_MIN for this preparation)
    t_max = scene.fill.compaction_time if scene.fill.compaction_time is not None else min(2.0 * t_fall, scene.fill.settle_max_time)
    n_max = max(1, int(round(t_max / dt)))
    ke = math.inf
    settled = False
    while sim.state.step < n_max:
        sim.stepper.step(sim.state, sim.contacts, min(every, n_max - sim.state.step))
        ke = sim.stepper.series(sim.state, sim.contacts)["kinetic_energy"]
        if not math.isfinite(ke):
            raise SetupError(f"the isotropic compaction went unstable at t = {sim.state.time:.4g} s (kinetic energy "
                             f"{ke}); try a smaller {_dt_key(scene)} or fill.orientation: poured")
        if sim.state.step >= min(n_min, n_max) and ke < ke_limit:
            settled = True
            break
    taps = _tap(sim, scene, every) if scene.fill.compaction_taps else None
    x = lay.x
    if m.clump_count:
        bq = sim.state.body_orientations()
        bq /= np.linalg.norm(bq, axis=1, keepdims=True)
        bodies = Bodies(sim.state.body_positions(), bq, lay.bodies.template_id)
        z0, z1 = lay.bodies.x[:, 2], bodies.x[:, 2]
    else:  # spheres (no axis): the same frictionless compaction; the free spheres come first in the Model
        bodies = None
        x = lay.x.copy()
        x[lay.free] = sim.state.positions()[: m.free_count]
        z0, z1 = lay.x[lay.free, 2], x[lay.free, 2]
    out = Layout(x, lay.radius, lay.kind, lay.cloud_top, lay.container_height, bodies, lay.fill_height,
                 rebuild=lay.rebuild)
    ts = sim.timestep
    return out, {"time_s": sim.state.time, "steps": sim.state.step, "dt_s": ts.dt,
                 "dt_fraction": ts.fraction if not ts.by_hand else ts.dt / min(ts.contact_time, ts.rayleigh_time),
                 "dt_source": "fill.compaction_dt_fraction" if cdt is not None else ("run.dt" if ts.by_hand else "run.dt_fraction"),
                 "kinetic_energy_J": ke,
                 "settle_limit_J": ke_limit, "settled": settled, "free_fall_time_s": t_fall,
                 "mean_height_m": {"inserted": float(np.mean(z0)), "compacted": float(np.mean(z1))},
                 **({"taps": taps} if taps is not None else {})}


def _dt_key(scene: Scene) -> str:
    """The key that sets the compaction's time step (named in its instability errors)."""
    if scene.fill.compaction_dt_fraction is not None:
        return "fill.compaction_dt_fraction (preparation.compaction_dt_fraction)"
    return "run.dt" if scene.run.dt is not None else "run.dt_fraction"


def _tap(sim: Simulation, scene: Scene, every: int) -> dict:
    """fill.compaction_taps after the compaction (compact_isotropic's Simulation: frictionless, the
    compaction's rotation): each tap adds v = sqrt(2 g A) (A = fill.tap_height d) upward to every
    free grain's velocity (clumps: their centre of mass; spheres: the free ones) and steps
    4 v / g (the flight up and down, then as long again to land). Returns the record (count,
    height, speed, time and the mean height after each tap)."""
    m, st = sim.model, sim.state
    g = abs(scene.run.gravity)
    height = scene.fill.tap_height * scene.particles.diameter
    v_tap = math.sqrt(2.0 * g * height)
    n = max(1, int(math.ceil(4.0 * v_tap / g / sim.dt)))
    t0 = st.time
    heights = []
    for _ in range(scene.fill.compaction_taps):
        if m.clump_count:
            v = st.body_v.numpy()
            v[:, 2] += np.float32(v_tap)
            st.body_v.assign(v)
        else:
            v = st.v.numpy()
            v[: m.free_count, 2] += np.float32(v_tap)
            st.v.assign(v)
        end = st.step + n
        while st.step < end:
            sim.stepper.step(st, sim.contacts, min(every, end - st.step))
        ke = sim.stepper.series(st, sim.contacts)["kinetic_energy"]
        if not math.isfinite(ke):
            raise SetupError(f"a compaction tap went unstable at t = {st.time:.4g} s (kinetic energy {ke}); try a "
                             f"smaller fill.tap_height or {_dt_key(scene)}")
        z = st.body_positions()[:, 2] if m.clump_count else st.positions()[: m.free_count, 2]
        heights.append(float(np.mean(z)))
    return {"count": scene.fill.compaction_taps, "height_m": height, "speed_m_s": v_tap, "time_s": st.time - t0,
            "steps_per_tap": n, "mean_height_m": heights}
