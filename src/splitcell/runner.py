"""One run of a scene, from the random fill to the results summary.

    load scene (fail fast) -> build Simulation (fill, walls, dt) -> write static data, provenance
    settle: step until the mean kinetic energy per grain < fill.settle_energy x m g d
            (checked at every series row, after at least the free-fall time of the cloud)
    drive:  the disc turns for run.duration
    at every due step: series row (HDF5), VTK frame, checkpoint
    end:    final snapshot, checkpoint, summary.json, printed summary

Everything due is scheduled in steps, so a resumed run takes the same steps as an
uninterrupted one; on the CPU it reproduces the trajectory exactly.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import math
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import warp as wp
import yaml

from . import __version__, checkpoint
from .cells import CELLS
from .drive import effective_time
from .io.hdf5 import HDF5Writer
from .scene import Scene, SceneError, diff_keys, driven_time, nominal_strain_rate, parse_scene, scene_to_yaml
from .order import order_parameters, order_tensor
from .simulation import Bodies, Layout, SetupError, Simulation, isotropy_check, refuse_anisotropic
from .solver import energy_terms, potential_energy
from .stability import guard_speed
from .frames import surface_height  # noqa: F401 (re-exported: the old place)
from .stats import block_error  # noqa: F401 (re-exported: the old place)

SERIES = {
    "time": "s",
    "phase": "1",  # 0 settling, 1 driven
    "disc_angle": "rad",  # the drive's displacement (unit from the cell's DriveSchedule: plates m)
    "disc_omega": "rad/s",  # the drive's rate (plates: m/s)
    "drive_torque": "N m",  # mean axial torque the motor applies to keep the disc at Omega, since the previous row
    "kinetic_energy": "J",
    "contacts": "1",
    "wall_contacts": "1",
    "max_overlap": "m",
    "max_overlap_ratio": "1",  # max overlap / mean diameter
    "neighbour_builds": "1",
    "neighbour_capacity": "1",
}

PHASE_SETTLE, PHASE_DRIVE, PHASE_DONE = 0, 1, 2


class RunError(RuntimeError):
    pass


class PhaseTimers:
    """Wall seconds by phase, in the order first seen: `with timers("name"): ...` or add()."""

    def __init__(self):
        self.s: dict[str, float] = {}

    def add(self, name: str, seconds: float) -> None:
        self.s[name] = self.s.get(name, 0.0) + seconds

    @contextlib.contextmanager
    def __call__(self, name: str):
        t = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - t)


def resolve_device(requested: str) -> str:
    """auto -> cuda:0 when a CUDA device is present, else cpu; check that a named one exists."""
    wp.init()
    if requested == "auto":
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if requested == "cuda":
        requested = "cuda:0"
    names = [d.alias for d in wp.get_devices()]
    if requested not in names:
        raise RunError(f"device '{requested}' is not available here; available: {', '.join(names)}")
    return requested


def _git_hash() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


@dataclass
class Schedule:
    """Due steps of every periodic task (absolute step numbers)."""

    series_every: int
    vtk_every: int | None
    ckpt_every: int | None
    snap_every: int | None
    sample_every: int | None
    guard_every: int

    def next_after(self, step: int, every: int | None) -> int | None:
        return None if every is None else (step // every + 1) * every


@dataclass
class _Loop:
    """The run loop's state between its operations (Runner.run)."""

    sched: Schedule
    steps_of: object  # seconds -> steps
    guard_speed: float
    sampler: object
    prof: SurfaceProfile
    ke_limit: float
    settle_max: int
    settle_min: int
    budget: int | None
    phase: int = PHASE_SETTLE
    t_drive: float = math.inf
    settle_time: float = math.nan
    wall_before: float = 0.0
    drive_steps: int = 0
    drive_total: int = 0  # driven steps
    t_end: int = 0  # last step of the run
    target: int = 0  # last step of the current phase
    torque_rows: list = field(default_factory=list)
    h5: object = None
    vtk: object = None
    ckpt: object = None  # checkpoint.CheckpointWriter: checkpoints written in the background
    bar: object = None
    t0: float = 0.0
    first_call: bool = True


class SurfaceProfile:
    """Time-averaged azimuthal angular velocity omega(r) of the free grains in the top layer
    (centres above the surface height minus 2 d), in radial bins of width d."""

    def __init__(self, r_max: float, d: float):
        self.edges = np.arange(0.0, r_max + d, d)
        self.sum = np.zeros(len(self.edges) - 1)
        self.count = np.zeros(len(self.edges) - 1)
        self.d = d

    def observe(self, x: np.ndarray, v: np.ndarray, z_top: float | None = None) -> None:
        """Add the top layer of grains at x (float64) moving at v; z_top: surface_height(x, d),
        where the caller has it."""
        if z_top is None:
            z_top = surface_height(x, self.d)
        sel = x[:, 2] > z_top - 2 * self.d
        xs, ys = (np.ascontiguousarray(c) for c in x[sel, :2].T)  # one gather of the top layer
        vx, vy = (np.ascontiguousarray(c) for c in v[sel, :2].T)
        r = np.hypot(xs, ys)
        ok = r > 0
        omega = (xs * vy - ys * vx)[ok] / r[ok] ** 2
        k = np.digitize(r[ok], self.edges) - 1
        good = (k >= 0) & (k < len(self.sum))
        np.add.at(self.sum, k[good], omega[good])
        self.count += np.bincount(k[good], minlength=len(self.count))  # counts: exact in float64 either way

    @property
    def profile(self) -> tuple[np.ndarray, np.ndarray]:
        c = 0.5 * (self.edges[1:] + self.edges[:-1])
        with np.errstate(invalid="ignore", divide="ignore"):
            return c, self.sum / self.count


def scene_differences(saved_yaml: str, scene: Scene) -> list[str]:
    """The key paths in which a checkpoint's resolved scene (its scene YAML) differs from `scene`;
    [] when they are the same. The saved text is read back through the current schema first, so a
    key added to the schema since the checkpoint was written (its default filled in) is no
    difference; a saved scene the schema no longer reads differs as a whole ("the whole scene: ...")."""
    now = scene_to_yaml(scene)
    if saved_yaml == now:
        return []
    try:
        saved = scene_to_yaml(parse_scene(saved_yaml, "<the checkpoint's scene>"))
    except SceneError as exc:
        return [f"the whole scene: the checkpoint's no longer reads ({str(exc).splitlines()[0]})"]
    return diff_keys(yaml.safe_load(saved), yaml.safe_load(now))


class Runner:
    """Runs one scene into an output folder (run.h5, cell.pvd + vtk/, checkpoint.npz, summary.json)."""

    def __init__(
        self, scene: Scene, out_dir: Path, *, device: str, resume: bool = False, progress: bool = True,
        graphs: bool | None = None,
    ):
        self.scene = scene
        self.graphs = graphs  # None: graph replay where available (solver.graphs_available)
        self.out = Path(out_dir)
        self.device = resolve_device(device)
        self.progress = progress
        self.ckpt_path = self.out / "checkpoint.npz"
        self.h5_path = self.out / "run.h5"
        self.resume_data = None
        if resume:
            if not self.ckpt_path.is_file():
                raise RunError(f"--resume: no checkpoint in {self.out} (expected {self.ckpt_path}); run without --resume")
            try:
                self.resume_data = checkpoint.load(self.ckpt_path)
            except checkpoint.CheckpointError as exc:
                raise RunError(f"--resume: {exc}") from None
            saved = str(self.resume_data["scalar.scene_yaml"])
            differ = scene_differences(saved, scene)
            if differ:
                raise RunError(
                    f"--resume: the scene differs from the one the checkpoint in {self.out} was made with "
                    f"({', '.join(differ[:6])}{', ...' if len(differ) > 6 else ''}); "
                    "resume with the same scene file (and the same --set overrides), or start a new run in another --out folder"
                )
        if scene.outputs.vtk.every is not None:
            try:
                import pyvista  # noqa: F401
            except ImportError:
                raise RunError(
                    "outputs.vtk.every asks for VTK output, but pyvista is not installed: "
                    "pip install pyvista, or set outputs.vtk.every: null for HDF5 output only"
                ) from None
        lay = None
        if self.resume_data is not None:
            r = self.resume_data
            bodies = Bodies(r["layout.body_x"], r["layout.body_q"], r["layout.body_template"]) if "layout.body_x" in r else None
            lay = Layout(
                r["layout.x"], r["layout.radius"], r["layout.kind"], float(r["scalar.cloud_top"]),
                float(r["scalar.container_height"]), bodies,
            )
        t_setup = time.perf_counter()
        self.sim = Simulation(scene, self.device, lay, graphs=self.graphs)
        self.timings = PhaseTimers()
        self.timings.add("setup (fill, model, walls)", time.perf_counter() - t_setup)
        # the wall seconds by phase of the invocations before a resume (the checkpoint's, cumulative);
        # None: a checkpoint written before they were stored (counted as 0, said in timings_s.note)
        self._timings_before: dict[str, float] | None = {}
        if self.resume_data is not None:
            tj = self.resume_data.get("scalar.timings_json")
            self._timings_before = {k: float(v) for k, v in json.loads(str(tj)).items()} if tj is not None else None
        self.stability = None
        self.cell = self.sim.cell  # what differs between cells (cells/)
        if self.resume_data is None:  # refuse an unstable scene before the first step (docs/stability.md)
            printed: set[str] = set()
            self.stability = self._preflight(printed)
            if scene.fill.orientation == "isotropic":  # the frictionless, rotation-frozen compaction (t restarts at 0)
                with self.timings("compaction (fill.orientation: isotropic)"):
                    rec = self.sim.prepare()
                if rec is not None and progress:
                    lz = f", <l_z^2> {rec['compacted']['lz2']:.4f} (inserted {rec['inserted']['lz2']:.4f})" if "compacted" in rec else ""
                    own = f" at dt {rec['dt_s']:.3e} s ({rec['dt_source']} {rec['dt_fraction']:g})" if rec.get("dt_source") == "fill.compaction_dt_fraction" else ""
                    print(f"isotropic compaction (frictionless, rotation {rec['rotation']}): {rec['time_s']:.4g} s, {rec['steps']} steps{own}{lz}")
                # the compacted bed is what settles and is driven: checked again (its overlaps, its elastic energy)
                self.stability = self._preflight(printed, where="the compacted bed (fill.orientation: isotropic)")
        self.out.mkdir(parents=True, exist_ok=True)  # only once the scene is known to be runnable
        # the resolved scene (defaults and --set overrides in) beside the results, for a folder kept
        # without its run.h5 (runfolder.run_scene reads it; run.h5 /provenance holds the same text)
        if self.resume_data is None or not (self.out / "scene_as_run.yaml").exists():  # a resumed run keeps its start's (= /provenance)
            checkpoint.write_text_atomic(self.out / "scene_as_run.yaml", scene_to_yaml(self.scene))
        self._sampled = False
        self._at: dict = {}  # host copies of the current step, shared by its observers (_grains)
        self._members = len(self.sim.model.host_clumps["owner"]) if self.sim.model.clump_count else 0
        self.series = dict(SERIES)
        drive = self.sim.stepper.drive  # the cell's schedule names its units (plates: their shift m, speed m/s)
        self.series.update({"disc_angle": drive.unit, "disc_omega": drive.rate_unit})
        if self.sim.model.clump_count:
            self.series["order_S"] = "1"  # largest eigenvalue of the order tensor of all grain axes
        if scene.measurements.energy_audit:
            self.series.update({"wall_work": "J", "dissipated": "J", "elastic_energy": "J", "potential_energy": "J"})
        self.series.update(self.cell.series)
        self._driven_rows: list[dict] = []
        # the preparation's records: the compaction (isotropic) and the state at the start of the drive
        self.compaction = self.sim.compaction
        self.drive_start: dict | None = None
        if self.resume_data is not None:
            for key in ("compaction", "drive_start"):
                if f"scalar.{key}_json" in self.resume_data:
                    setattr(self, key, json.loads(str(self.resume_data[f"scalar.{key}_json"])) or None)

    # ------------------------------------------------------------------ setup

    def _preflight(self, printed: set[str], where: str | None = None):
        """The cell's preflight of self.sim (a stability.Report or None; SetupError refuses).
        Its warning lines already printed by an earlier preflight of this run are not printed
        again; `where` (the compacted bed) prefixes the new ones and a refusal."""
        import io

        buf = io.StringIO()
        try:
            with self.timings("preflight"), contextlib.redirect_stdout(buf):
                return self.cell.preflight(self.sim)
        except SetupError as exc:
            if where is not None:
                exc.args = (f"{where}: {exc}",)
            raise
        finally:
            for line in buf.getvalue().splitlines():
                if line not in printed:
                    print(line if where is None else f"{where}: {line}")
                    printed.add(line)

    def _provenance(self) -> dict[str, str]:
        return {
            "scene_yaml": scene_to_yaml(self.scene),
            "splitcell_version": __version__,
            "warp_version": wp.config.version,
            "device": f"{self.device} ({wp.get_device(self.device).name})",
            "git_hash": _git_hash(),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "time_step": self.sim.timestep.describe(),
        }

    def _static(self) -> dict:
        m = self.sim.model
        st = {
            "radius": (m.host_radius.astype(np.float32), "m"),
            "mass": (m.host_mass.astype(np.float32), "kg (0 for clump members: see clump_mass)"),
            "kind": (m.host_kind.astype(np.uint8), "1 (0 free, 1 glued to disc, 2 glued static, 3 clump member)"),
            "initial_position": (m.host_x0[self._members:].astype(np.float32),
                                 "m (spheres that are not clump members, in order after the members)"),
            "dt": (np.array(self.sim.dt), "s"),
            "container_height": (np.array(self.sim.layout.container_height), "m"),
        }
        if m.clump_count:
            c = m.host_clumps
            st["clump_mass"] = (c["mass"], "kg")
            st["clump_inertia"] = (c["inertia"], "kg m^2 (principal, body x = grain axis)")
            st["clump_template"] = (c["template_id"], "1")
            st["clump_member_start"] = (c["start"], "1")
            st["clump_member_offset"] = (c["offset"].astype(np.float32), "m (body frame)")
        for w in self.sim.walls:
            st[f"wall_{w.name}_vertices"] = (np.asarray(w.mesh.vertices), "m")
            st[f"wall_{w.name}_faces"] = (np.asarray(w.mesh.faces), "1")
        return st

    def _vtk_writer(self, resume_time: float | None):
        from .io.vtk import VTKWriter

        walls = {w.name: (np.asarray(w.mesh.vertices), np.asarray(w.mesh.faces)) for w in self.sim.walls}
        rotating = {w.name: w.centre for w in self.sim.walls if w.rotating}
        return VTKWriter(self.out, walls, rotating, resume_time=resume_time, asynchronous=True)

    # ------------------------------------------------------------------ the loop

    def run(self, *, max_steps: int | None = None) -> dict:
        """Run to the end (or stop after `max_steps` more steps, leaving a checkpoint).

        Each pass of the loop advances to the next step at which something is due (_advance),
        then runs what is due there, always in this order:

            guard          every run.guard.every steps and at the phase's last step
            series row     every series_every steps and at the phase's last step (with the
                           energy rows, the driven rows and, in the drive's second half, the
                           top-layer profile)
            VTK frame      every outputs.vtk.every steps
            snapshot       every outputs.hdf5.snapshot_every steps
            sample         every sample_every steps while driven
            settle switch  settled (or settle_max reached): the drive starts, a checkpoint is
                           written and the pass ends there
            drive end      the driven time is reached: the run is done
            checkpoint     every outputs.checkpoint_every steps
            budget         max_steps used up: a checkpoint, and the run stops

        Every exit (done, budget, interrupt, guard failure) closes the writers in _close.
        """
        lp = self._start(max_steps)
        try:
            while lp.phase != PHASE_DONE:
                self._advance(lp)
                step = self.sim.state.step
                if step % lp.sched.guard_every == 0 or step == lp.target:
                    self._guard(step, self.scene.run.guard.max_overlap, lp.guard_speed, lp)
                row = self._op_series(lp, step)
                self._op_outputs(lp, step)
                self._op_sample(lp, step)
                if self._op_settle_switch(lp, step, row):
                    continue
                if lp.phase == PHASE_DRIVE and step >= lp.t_end:
                    lp.phase = PHASE_DONE
                    self._close_bar(lp)
                if lp.sched.ckpt_every and step % lp.sched.ckpt_every == 0:
                    with self.timings("outputs (VTK, snapshots, checkpoints)"):
                        self._save(lp)
                if lp.budget is not None and lp.budget <= 0 and lp.phase != PHASE_DONE:
                    self._save(lp)
                    self._close(lp)
                    return {"stopped_at_step": self.sim.state.step}
        except KeyboardInterrupt:
            self._close(lp)
            raise RunError(
                f"interrupted at step {self.sim.state.step}; continue with --resume from the last checkpoint in {self.out}"
            ) from None
        except BaseException:
            # any other exit (a guard stop, a full disk, a bug): the writers are closed too, so
            # run.h5 is flushed and closed and no worker thread outlives the run; a second error
            # from closing does not hide the first
            try:
                self._close(lp)
            except BaseException:  # noqa: BLE001
                pass
            raise
        return self._finish(lp)

    # ------------------------------------------------------------------ the loop's parts

    def _start(self, max_steps: int | None) -> _Loop:
        """The loop's state: schedule, settle rule, restored checkpoint, open writers."""
        sim, sc = self.sim, self.scene
        dt = sim.dt
        steps_of = lambda s: max(1, int(round(s / dt)))  # noqa: E731
        sched = Schedule(
            steps_of(sc.outputs.hdf5.series_every),
            steps_of(sc.outputs.vtk.every) if sc.outputs.vtk.every else None,
            steps_of(sc.outputs.checkpoint_every) if sc.outputs.checkpoint_every else None,
            steps_of(sc.outputs.hdf5.snapshot_every) if sc.outputs.hdf5.snapshot_every else None,
            steps_of(sc.measurements.sample_every or sc.outputs.hdf5.series_every) if sc.measurements.any else None,
            sc.run.guard.every,
        )
        ke_limit, t_fall = self.cell.settle_rule(sim)
        lp = _Loop(
            sched=sched, steps_of=steps_of, guard_speed=guard_speed(sc, sim.timestep.v_char),
            sampler=self.cell.sampler(sc, sim) if sc.measurements.any else None,
            prof=SurfaceProfile(self.cell.profile_radius(sc), sc.particles.diameter),
            ke_limit=ke_limit, settle_max=max(steps_of(sc.fill.settle_max_time), steps_of(t_fall)), settle_min=steps_of(t_fall),
            budget=max_steps,
        )
        self._energy_rows: list[tuple] = []  # (phase, work, dissipated, elastic, kinetic, potential)
        if self.resume_data is not None:
            r = self.resume_data
            try:
                checkpoint.restore(r, state=sim.state, contacts=sim.contacts)
            except ValueError as exc:
                raise RunError(f"cannot resume from {self.ckpt_path}: {exc}") from None
            lp.phase = int(r["scalar.phase"])
            lp.t_drive = float(r["scalar.t_drive"])
            lp.settle_time = float(r["scalar.settle_time"])
            lp.wall_before = float(r["scalar.wall_s"])
            lp.drive_steps = int(r["scalar.drive_steps"])
            lp.prof.sum, lp.prof.count = r["profile.sum"].copy(), r["profile.count"].copy()
            lp.torque_rows = list(r["profile.torque_rows"])
            if lp.phase >= PHASE_DRIVE:
                sim.start_drive(lp.t_drive)
            lp.h5 = HDF5Writer(self.h5_path, static=self._static(), provenance=self._provenance(), series=self.series, resume_step=sim.state.step,
                               asynchronous=True)
            lp.vtk = self._vtk_writer(sim.state.time) if sched.vtk_every else None
        else:
            lp.h5 = HDF5Writer(self.h5_path, static=self._static(), provenance=self._provenance(), series=self.series, asynchronous=True)
            lp.vtk = self._vtk_writer(None) if sched.vtk_every else None
        lp.ckpt = checkpoint.CheckpointWriter(asynchronous=True)
        if lp.phase >= PHASE_DRIVE:
            self._set_drive_end(lp)
        if self.resume_data is None:
            print(sim.timestep.describe())
            what = f"{sim.grain_count} free grains"
            if sim.model.clump_count:
                what += f" ({sc.particles.shape.value}, {sim.model.sphere_count - sim.glued_count} member spheres)"
            print(f"{what}, {sim.glued_count} glued; fill height H = {sim.fill_height:.4g} m; device {self.device}")
        lp.t0 = time.perf_counter()
        return lp

    def _set_drive_end(self, lp: _Loop) -> None:
        lp.drive_total = lp.steps_of(driven_time(self.scene, self.sim.fill_height))
        lp.t_end = int(round(lp.t_drive / self.sim.dt)) + lp.drive_total

    def _save(self, lp: _Loop) -> None:
        """Checkpoint: the state copied to host buffers here, the file written in the background
        (checkpoint.CheckpointWriter) and renamed only once the VTK frames queued so far are on
        disk and run.h5.bak (queued behind the rows so far, io/hdf5.py backup_ticket) holds every
        row up to this step: a kill at any moment leaves a checkpoint whose rows and frames are on disk."""
        sim = self.sim
        after = [lp.vtk.ticket()] if lp.vtk is not None else []
        after.append(lp.h5.backup_ticket())  # run.h5.bak: what resuming falls back to if run.h5 is left unreadable
        lp.ckpt.submit(
            self.ckpt_path,
            state=sim.state,
            contacts=sim.contacts,
            after=after,
            arrays={
                **self._layout_arrays(),
                "profile.sum": lp.prof.sum,
                "profile.count": lp.prof.count,
                "profile.torque_rows": np.asarray(lp.torque_rows, float),
            },
            extra={
                "phase": lp.phase,
                "t_drive": lp.t_drive,
                "settle_time": lp.settle_time,
                "wall_s": lp.wall_before + (time.perf_counter() - lp.t0),
                "timings_json": json.dumps(self._timings(time.perf_counter() - lp.t0)["phases"]),  # the whole run's so far
                "drive_steps": lp.drive_steps,
                "cloud_top": sim.layout.cloud_top,
                "container_height": sim.layout.container_height,
                "scene_yaml": scene_to_yaml(self.scene),
                "compaction_json": json.dumps(self.compaction),
                "drive_start_json": json.dumps(self.drive_start),
            },
        )

    def _advance(self, lp: _Loop) -> None:
        """Step to the next due step (or as far as the budget allows)."""
        sim, sc = self.sim, self.scene
        sched = lp.sched
        step = sim.state.step
        lp.target = lp.settle_max if lp.phase == PHASE_SETTLE else lp.t_end
        if lp.bar is None and self.progress:
            from tqdm import tqdm

            label = "settle" if lp.phase == PHASE_SETTLE else "drive"
            lp.bar = tqdm(total=lp.target, initial=step, desc=label, unit="step", dynamic_ncols=True, mininterval=1.0)
        due = [lp.target, sched.next_after(step, sched.series_every)]
        for every in (sched.vtk_every, sched.ckpt_every, sched.snap_every, sched.sample_every, sched.guard_every):
            nxt = sched.next_after(step, every)
            if nxt is not None:
                due.append(nxt)
        nxt = min(x for x in due if x is not None)
        n = nxt - step
        if lp.budget is not None:
            n = min(n, lp.budget)
        if n <= 0:
            return
        if lp.phase == PHASE_SETTLE:
            what = "settle"
        else:
            steady_from = lp.t_end - int(sc.measurements.steady_fraction * lp.drive_total)
            what = "drive, transient" if step < steady_from else "drive, steady window"
        k = n
        if lp.first_call:  # kernel compile (or cache load) and graph capture
            with self.timings("first step (compile, capture)"):
                sim.stepper.step(sim.state, sim.contacts, 1)
                wp.synchronize_device(sim.device)
            k -= 1
            lp.first_call = False
        if k:
            with self.timings(what):
                sim.stepper.step(sim.state, sim.contacts, k)
                wp.synchronize_device(sim.device)
        if lp.budget is not None:
            lp.budget -= n
        if lp.phase == PHASE_DRIVE:
            lp.drive_steps += n
        if lp.bar is not None:
            lp.bar.update(n)
            lp.bar.set_postfix(t=f"{sim.state.time:.4f}s", refresh=False)

    def _op_series(self, lp: _Loop, step: int) -> dict | None:
        """The series row, when due; the energy rows, torque and driven rows, the top-layer profile."""
        sim, sc = self.sim, self.scene
        if not (step % lp.sched.series_every == 0 or step == lp.target):
            return None
        row = self._series_row(lp.phase)
        lp.h5.append(step, row)
        if sc.measurements.energy_audit:
            self._energy_rows.append(
                (lp.phase, row["wall_work"], row["dissipated"], row["elastic_energy"], row["kinetic_energy"], row["potential_energy"])
            )
        if lp.phase == PHASE_DRIVE and sim.state.time >= lp.t_drive:
            if self.drive_start is None:
                self.drive_start = self._drive_start_record(row)
            lp.torque_rows.append(row["drive_torque"])
            self._driven_rows.append(row)
            if self.cell.surface_profile and step >= lp.t_end - lp.drive_total // 2:
                x, v = self._grains()
                lp.prof.observe(x, v, z_top=self._surface_height(x))
        return row

    def _grains(self) -> tuple[np.ndarray, np.ndarray]:
        """sim.grains() (the host copy of the free grains' centres and velocities), made once per
        step: the profile row and the sample of one step share it (read-only). Keyed on the state
        and its step: this assumes nothing changes the state without advancing state.step."""
        key = (id(self.sim.state), self.sim.state.step)
        if self._at.get("grains_key") != key:
            self._at = {"grains_key": key, "grains": self.sim.grains()}
        return self._at["grains"]

    def _surface_height(self, x: np.ndarray) -> float:
        """frames.surface_height of the step's grains (x from _grains), once per step."""
        if "surface_height" not in self._at:
            self._at["surface_height"] = surface_height(x, self.scene.particles.diameter)
        return self._at["surface_height"]

    def _drive_start_record(self, row: dict) -> dict:
        """The state the drive starts from (the first series row at or after the disc's start):
        time, the free grains' L_z and, for clumps, their order (Simulation.orientation: T, S, D,
        <l_z^2>), and the cell's record (Cell.drive_start: the split-bottom bed's bulk packing fraction)."""
        sim = self.sim
        out = {"time_s": sim.state.time, "kinetic_energy_J": row["kinetic_energy"]}
        if "angular_momentum_z" in row:
            out["angular_momentum_z"] = row["angular_momentum_z"]
        order = sim.orientation()
        if order is not None:
            out["order"] = order
        out.update(self.cell.drive_start(sim))  # split-bottom: the bed's bulk packing fraction
        if order is not None and self.scene.fill.orientation == "isotropic":  # the stated bound (fill.isotropy_tolerance)
            out["isotropy"] = isotropy_check(order, self.scene.fill.isotropy_tolerance)
            refuse_anisotropic(out["isotropy"], "at the drive's start (after settling with friction)")
        return out

    def _op_outputs(self, lp: _Loop, step: int) -> None:
        """VTK frame, then snapshot, when due."""
        sched = lp.sched
        if sched.vtk_every and step % sched.vtk_every == 0:
            with self.timings("outputs (VTK, snapshots, checkpoints)"):
                self._vtk_frame(lp.vtk)
        if sched.snap_every and step % sched.snap_every == 0:
            with self.timings("outputs (VTK, snapshots, checkpoints)"):
                self._snapshot(lp.h5, f"step_{step:09d}")

    def _op_sample(self, lp: _Loop, step: int) -> None:
        sim, sc = self.sim, self.scene
        if lp.sampler is None or lp.phase != PHASE_DRIVE or step % lp.sched.sample_every != 0 or not sim.state.time > lp.t_drive:
            return
        if not self._sampled:
            lp.h5.set_attrs("measure", {**lp.sampler.attrs(), "fill_height": sim.fill_height, "drive_start_s": lp.t_drive})
            self._sampled = True
        x, v = self._grains()
        strain = float(effective_time(sim.state.time, lp.t_drive, sc.drive.ramp)) * nominal_strain_rate(sc, sim.fill_height)
        lengths = sim.grain_lengths()
        # the surface height, where this step's profile row computed it already (the same x)
        z = {"surface_height": self._at["surface_height"]} if "surface_height" in self._at else {}
        with self.timings("sampling (measurements)"):
            lp.sampler.sample(lp.h5, step, sim.state.time, abs(strain), x, v, sim.grain_axes(), lengths, **z)

    def _op_settle_switch(self, lp: _Loop, step: int, row: dict | None) -> bool:
        """Settled (or out of settling time): start the drive and checkpoint; True ends the pass."""
        sim, sc = self.sim, self.scene
        if lp.phase != PHASE_SETTLE or row is None:
            return False
        settled = step >= lp.settle_min and self.cell.settle_energy(sim, row) < lp.ke_limit
        if not (settled or step >= lp.settle_max):
            return False
        if not settled:
            print(
                f"warning: settling stopped at fill.settle_max_time = {sc.fill.settle_max_time} s "
                f"with kinetic energy {row['kinetic_energy']:.3e} J above the threshold {lp.ke_limit:.3e} J"
            )
        lp.settle_time = sim.state.time
        lp.t_drive = lp.settle_time + sc.drive.start
        sim.start_drive(lp.t_drive)
        lp.phase = PHASE_DRIVE
        self._set_drive_end(lp)
        self._close_bar(lp)
        self._save(lp)
        return True

    def _close_bar(self, lp: _Loop) -> None:
        if lp.bar is not None:
            lp.bar.close()
            lp.bar = None

    def _close(self, lp: _Loop, final: bool = False) -> None:
        """The one close-out of the writers; `final` adds the final snapshot and VTK frame and
        leaves the checkpoint writer open for the final checkpoint (_finish closes it)."""
        self._close_bar(lp)
        try:
            try:
                try:
                    if final:
                        self._snapshot(lp.h5, "final")
                finally:
                    lp.h5.close()  # drains the background writes; a failed one raises here
            except BaseException:
                if lp.vtk is not None:
                    lp.vtk.close()  # its queued frames still written, then the error goes on
                raise
            if lp.vtk is not None:
                if final and lp.sched.vtk_every and self.sim.state.step % lp.sched.vtk_every != 0:
                    self._vtk_frame(lp.vtk)
                lp.vtk.close()
        finally:
            if not final:
                lp.ckpt.close()  # waits for the pending checkpoint (its tickets are done: the writers closed)

    def _finish(self, lp: _Loop) -> dict:
        """Final outputs, checkpoint, summary.json, picture and analysis."""
        sim, sc = self.sim, self.scene
        wall = lp.wall_before + (time.perf_counter() - lp.t0)
        loop_s = time.perf_counter() - lp.t0
        t_end_wall = time.perf_counter()
        self._close(lp, final=True)
        self._save(lp)  # written in the background while the summary is computed
        self.timings.add("final outputs", time.perf_counter() - t_end_wall)
        summary = self._summary(wall, lp.settle_time, lp.t_drive, lp.drive_steps, lp.torque_rows, lp.prof)
        t_drive = lp.t_drive
        rows = self._driven_rows
        if self.resume_data is not None:  # the rows before the restart are in the HDF5 series
            with h5py.File(self.h5_path, "r") as f:
                sr = f["series"]
                ph = sr["phase"][...]
                t = sr["time"][...]
                keep = (ph >= PHASE_DRIVE) & (t >= t_drive)
                rows = [dict(zip(self.series, vals)) for vals in zip(*(sr[k][...][keep] for k in self.series))]
        self.cell.finish_summary(sim, summary, rows, t_drive)
        if sc.measurements.energy_audit:
            summary["energy_audit"] = self._energy_audit()
        if sc.outputs.png and self.cell.draws_picture(sim):
            try:
                with self.timings("picture (PNG)"):
                    summary["picture"] = str(self.cell.picture(self.out))
            except RuntimeError as exc:  # no pyvista or no OpenGL here: the data are all saved
                summary["picture"] = f"not rendered: {exc}"
        with self.timings("final outputs"):
            lp.ckpt.close()  # the final checkpoint is in place before summary.json says the run is done
        summary["timings_s"] = self._timings(loop_s)
        checkpoint.write_text_atomic(self.out / "summary.json", json.dumps(summary, indent=2))
        if sc.measurements.any:
            from .analysis import AnalysisError, analyze_run
            from .report import format_results

            try:
                with self.timings("analysis and plots"):
                    summary["results"] = format_results(analyze_run(self.out))
            except AnalysisError as exc:  # the raw tables are saved: `splitcell analyze` can retry
                summary["results"] = f"analysis failed: {exc}; the data are in {self.h5_path}"
            summary["timings_s"] = self._timings(loop_s)
            saved = {k: v for k, v in summary.items() if k != "results"}
            checkpoint.write_text_atomic(self.out / "summary.json", json.dumps(saved, indent=2))
        return summary

    def _timings(self, loop_s: float) -> dict:
        """Wall seconds by phase of the whole run: this invocation's plus, for a resumed run, those
        of the invocations before (carried by the checkpoint, before_resume_s; the time between the
        last checkpoint and a stop is not in any checkpoint and is not counted)."""
        ph = dict(self.timings.s)
        in_loop = [k for k in ph if k.startswith(("first step", "settle", "drive", "sampling", "outputs"))]
        ph["host in the loop (series rows, guard, progress)"] = max(0.0, loop_s - sum(ph[k] for k in in_loop))
        before = self._timings_before or {}
        whole = dict(before)
        for k, v in ph.items():
            whole[k] = whole.get(k, 0.0) + v
        out = {"phases": whole, "total_s": sum(whole.values()), "before_resume_s": sum(before.values())}
        if self._timings_before is None:
            out["note"] = ("resumed from a checkpoint without stored timings (an older splitcell): the invocations before "
                           "the resume count as 0 here; wall_s counts the stepping of the whole run")
        return out

    def _energy_audit(self) -> dict:
        """Energy balance over the driven phase: W_disc = D + dKE + dPE + dE_elastic."""
        rows = self._energy_rows
        if self.resume_data is not None:
            with h5py.File(self.h5_path, "r") as f:
                s = f["series"]
                rows = list(zip(*(s[k][...] for k in ("phase", "wall_work", "dissipated", "elastic_energy", "kinetic_energy", "potential_energy"))))
        drive = [r for r in rows if r[0] >= PHASE_DRIVE]
        settle = [r for r in rows if r[0] < PHASE_DRIVE]
        if not drive or not settle:
            return {"note": "no driven rows"}
        a, b = np.array(settle[-1][1:]), np.array(drive[-1][1:])
        w, dis, d_el, d_ke, d_pe = b - a
        resid = w - (dis + d_el + d_ke + d_pe)
        return {
            "window": "from the last settling row to the end of the drive",
            "wall_work_J": w,
            "dissipated_J": dis,
            "delta_elastic_J": d_el,
            "delta_kinetic_J": d_ke,
            "delta_potential_J": d_pe,
            "residual_J": resid,
            "residual_over_work": resid / w if w else None,
        }

    def _guard(self, step: int, overlap_limit: float, speed_limit: float, lp: _Loop) -> None:
        """Stop with the step and sphere ids when the state is not finite, an overlap runs away
        or a grain flies off; no checkpoint is written after that, so the last good one stays."""
        sim = self.sim
        r_ref = 0.5 * self.scene.particles.diameter if sim.model.clump_count else 0.0
        nan_id, ov_id, fast_id = sim.stepper.check(
            sim.state, sim.contacts, overlap_limit=overlap_limit, speed_limit=speed_limit, r_ref=r_ref
        )
        if nan_id < 0 and ov_id < 0 and fast_id < 0:
            return
        what = []
        if nan_id >= 0:
            what.append(f"sphere {nan_id} has a non-finite position or velocity")
        if ov_id >= 0:
            ov = float(sim.contacts.max_overlap.numpy()[ov_id])
            d = 2 * max(float(sim.model.host_radius[ov_id]), r_ref)
            of = "of the grain diameter d" if r_ref else "of its diameter"
            what.append(f"sphere {ov_id} overlaps by {ov / d:.3f} {of} (limit run.guard.max_overlap = {overlap_limit})")
        if fast_id >= 0:
            sp = float(np.linalg.norm(sim.state.v.numpy()[fast_id]))
            what.append(f"sphere {fast_id} moves at {sp:.3g} m/s (limit {speed_limit:.3g} m/s, run.guard.max_speed)")
        self._close(lp)
        kept = f"The last good checkpoint in {self.ckpt_path} is kept" if self.ckpt_path.is_file() else "No checkpoint was written before"
        raise RunError(
            f"unstable at step {step} (t = {sim.state.time:.6g} s): " + "; ".join(what) + f". {kept}; "
            f"the HDF5 series up to this step are in {self.h5_path}. If the overlap grew over many steps, "
            f"a grain is jammed (at the split, in a glued layer): see docs/stability.md (glued ring, "
            f"geometry.glued_packing: hexagonal, lower friction); if it jumped, try a smaller run.dt_fraction "
            f"(now {self.scene.run.dt_fraction}), a stiffer material.youngs_modulus or a gentler start (drive.ramp)"
        )

    def _layout_arrays(self) -> dict:
        lay = self.sim.layout
        out = {"layout.x": lay.x, "layout.radius": lay.radius, "layout.kind": lay.kind}
        if lay.bodies is not None:
            out.update({"layout.body_x": lay.bodies.x, "layout.body_q": lay.bodies.q, "layout.body_template": lay.bodies.template_id})
        return out

    # ------------------------------------------------------------------ observers

    def _series_row(self, phase: int) -> dict[str, float]:
        sim = self.sim
        c = sim.contacts
        t = sim.state.time
        extra = self.cell.series_row(sim)  # before the reductions: it reads (and resets) the cell's own sums
        sums = sim.stepper.series(sim.state, c)  # one device reduction, one read (with the cell's series_sums)
        ov = sums["max_overlap"]
        row = {
            "time": t,
            "phase": float(phase),
            "disc_angle": sim.stepper.drive.angle_at(t),
            "disc_omega": sim.stepper.drive.omega_at(t),
            "drive_torque": -sums["drive_torque_z"],
            "kinetic_energy": sums["kinetic_energy"],
            "contacts": sums["contacts"],
            "wall_contacts": sums["wall_contacts"],
            "max_overlap": ov,
            "max_overlap_ratio": ov / self.scene.particles.diameter,
            "neighbour_builds": float(sums["neighbour_builds"]),
            "neighbour_capacity": float(c.capacity),
        }
        if sim.model.clump_count:
            row["order_S"] = order_parameters(order_tensor(sums["ll"] / sums["clumps"]))["S"]
        row.update(extra)
        row.update({k: sums[k] for k in self.cell.series_sums})
        if self.scene.measurements.energy_audit:
            w, dis, el = energy_terms(c)
            row.update({"wall_work": w, "dissipated": dis, "elastic_energy": el,
                        "potential_energy": potential_energy(sim.model, sim.state, abs(self.scene.run.gravity))})
        return row

    def _snapshot(self, h5: HDF5Writer, name: str) -> None:
        """Grain state into /snapshots/<name>: spheres' positions and velocities, or for clumps
        the clump poses (members follow from /static/clump_member_offset). Positions in float64
        and orientations in float64 (the two-float state summed: State.positions), the rest float32."""
        st = self.sim.state
        if self.sim.model.clump_count:
            snap = {"clump_x": st.body_positions(), "clump_q": st.body_orientations(),
                    "clump_v": st.body_v.numpy(), "clump_w": st.body_w.numpy()}
        else:
            snap = {"position": st.positions(), "velocity": st.v.numpy(), "angular_velocity": st.w.numpy()}
        h5.write_snapshot(name, snap, {"time": st.time, "step": st.step, "disc_angle": self.sim.stepper.drive.angle_at(st.time)})

    def _vtk_frame(self, vtk) -> None:
        sim = self.sim
        m = sim.model
        data = {
            "velocity": sim.state.v.numpy(),
            "angular_velocity": sim.state.w.numpy(),
            "id": np.arange(m.sphere_count, dtype=np.int64),
            "kind": m.host_kind.astype(np.uint8),
        }
        if m.clump_count:
            owner = m.host_clumps["owner"]
            n_mem = len(owner)
            grain = np.full(m.sphere_count, -1, np.int64)
            grain[:n_mem] = owner
            axis = np.zeros((m.sphere_count, 3))
            axis[:n_mem] = sim.grain_axes()[owner]
            quat = np.zeros((m.sphere_count, 4))
            quat[:n_mem] = sim.state.body_q.numpy()[owner]
            data.update({"grain_id": grain, "axis": axis, "orientation": quat})
        vtk.write_frame(
            sim.state.time,
            sim.state.positions(),
            m.host_radius,
            point_data=data,
            wall_angles={w.name: sim.stepper.drive.angle_at(sim.state.time) for w in sim.walls if w.rotating},
        )

    def _summary(self, wall, settle_time, t_drive, drive_steps, torque_rows, prof) -> dict:
        sim, sc = self.sim, self.scene
        steps = sim.state.step
        n = sim.model.sphere_count
        half = np.asarray(torque_rows[len(torque_rows) // 2 :], float)
        r_c, om = prof.profile
        omega = sc.drive.omega or 0.0  # None in the plane shear cell: no disc
        r_p = 0.5 * (sc.geometry.disc_diameter or 0.0)
        inner = (r_c < 0.5 * r_p) & np.isfinite(om)
        outer = (r_c > r_p + 0.5 * (0.5 * (sc.geometry.container_diameter or 0.0) - r_p)) & np.isfinite(om)

        def ratio(sel):
            if not np.any(sel) or omega == 0:
                return None
            w = prof.count[sel]
            return float(np.sum(om[sel] * w) / np.sum(w) / omega)

        return {
            "scene": sc.name,
            "device": f"{self.device} ({wp.get_device(self.device).name})",
            "free_grains": sim.grain_count,
            "glued_grains": sim.glued_count,
            "spheres": n,
            "dt_s": sim.dt,
            "contact_time_s": sim.timestep.contact_time,
            "rayleigh_time_s": sim.timestep.rayleigh_time,
            "settle_time_s": settle_time,
            "drive_start_s": t_drive,
            "preparation": {
                "orientation": sc.fill.orientation,
                **({"compaction_rotation": sc.fill.compaction_rotation,
                    "compaction_dt_fraction": sc.fill.compaction_dt_fraction} if sc.fill.orientation == "isotropic" else {}),
                "insert_packing_fraction": sc.fill.insert_packing_fraction,
                "settle_energy": sc.fill.settle_energy,
                "rest_s": sc.drive.start,
                "ramp_s": sc.drive.ramp,
                **({"ramp_angle_rad": 0.5 * abs(sc.drive.omega) * sc.drive.ramp} if sc.drive.omega is not None else {}),
                **({"compaction": self.compaction} if self.compaction else {}),
            },
            "drive_start": self.drive_start,
            "end_time_s": sim.state.time,
            "steps": steps,
            "drive_steps": drive_steps,
            "wall_s": wall,
            "sphere_steps": steps * n,
            "sphere_steps_per_s": steps * n / wall if wall > 0 else None,
            "drive_torque_Nm": {
                "value": float(np.mean(half)) if len(half) else None,
                "error": block_error(half) if len(half) >= 4 else None,
                "unit": "N m",
                "window": "second half of the driven time",
            },
            "surface_omega_over_Omega": {
                "inner": ratio(inner),
                "outer": ratio(outer),
                "note": "mean omega/Omega of top-layer grains at r < R_p/2 (inner) and beyond the middle of the ring (outer), second half of the drive",
                "r_m": [float(v) for v in r_c],
                "omega_over_Omega": [None if not np.isfinite(v) or omega == 0 else float(v / omega) for v in om],
            },
            "max_overlap_ratio": float(np.max(sim.contacts.max_overlap.numpy())) / sc.particles.diameter,
            "neighbour_builds": sim.contacts.builds,
            "stepping": f"graph replay ({sim.stepper.graph_mode})" if sim.stepper.graphs else "eager",
            "output": str(self.out),
        }


def format_summary(s: dict) -> str:
    """A short human-readable table of a summary dict."""
    t = s["drive_torque_Nm"]
    so = s["surface_omega_over_Omega"]
    lines = [
        f"scene {s['scene']} on {s['device']}",
        f"  grains: {s['free_grains']} free + {s['glued_grains']} glued; dt = {s['dt_s']:.3e} s",
        f"  settled at t = {s['settle_time_s']:.4f} s; driven until t = {s['end_time_s']:.4f} s ({s['steps']} steps)",
        f"  wall time {s['wall_s']:.1f} s, {s['sphere_steps_per_s'] or 0:.3e} sphere-steps/s ({s.get('stepping', 'eager')})",
    ]
    if t["value"] is not None:
        err = f" +- {t['error']:.2e}" if t["error"] is not None else ""
        lines.append(f"  drive torque {t['value']:.3e}{err} N m ({t['window']})")
    if so["inner"] is not None:
        lines.append(f"  surface omega/Omega: {so['inner']:.3f} over the disc centre, {so['outer']:.3f} over the outer ring")
    ds = s.get("drive_start") or {}
    if "order" in ds:
        o = ds["order"]
        lines.append(f"  order at the drive's start ({s.get('preparation', {}).get('orientation', '?')} fill): "
                     f"<l_z^2> = {o['lz2']:.3f} +- {o['lz2_error'] or 0:.3f} (isotropic 1/3), S = {o['S']:.3f}, D = {o['D']:.3f}")
    pf = ds.get("packing_fraction_bulk") or {}
    if pf.get("value") is not None:
        lines.append(f"  bulk packing fraction at the drive's start: {pf['value']:.4f} (surface height {pf['surface_height_m']:.4g} m)")
    for cell in CELLS.values():  # each cell's own part of the summary
        lines += cell.summary_lines(s)
    lines.append(f"  max overlap / d = {s['max_overlap_ratio']:.2e}; neighbour builds {s['neighbour_builds']}")
    if "picture" in s:
        lines.append(f"  picture: {s['picture']}")
    ea = s.get("energy_audit")
    if ea and "residual_over_work" in ea and ea["residual_over_work"] is not None:
        lines.append(
            f"  energy audit (drive): disc work {ea['wall_work_J']:.4e} J = dissipated {ea['dissipated_J']:.4e} "
            f"+ dKE {ea['delta_kinetic_J']:.2e} + dPE {ea['delta_potential_J']:.2e} + dE_el {ea['delta_elastic_J']:.2e} "
            f"(residual {100 * ea['residual_over_work']:+.3f}% of the work)"
        )
    if "results" in s:
        lines.append(s["results"])
    tm = s.get("timings_s")
    if tm:
        parts = ", ".join(f"{k} {v:.1f}" for k, v in tm["phases"].items() if v >= 0.05)
        lines.append(f"  wall time by phase, s: {parts}; total {tm['total_s']:.1f}")
    lines.append(f"  output in {s['output']}")
    return "\n".join(lines)
