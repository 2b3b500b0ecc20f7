"""The split-bottom cell (the experiment, Boersoenyi et al.): a cylinder of diameter D_c whose
bottom is a disc of diameter D_p turning at Omega inside a static ring; rough disc and ring as
glued grain layers; free grains poured in by random sequential addition.

Frame: z up from the bottom, the disc's axis is the z axis; a grain's flow direction is the
azimuth e_phi with the sign of Omega (frames.py).
"""

from __future__ import annotations

import math

import numpy as np

from .. import fill
from ..drive import DriveSchedule
from ..geometry import Wall, split_bottom_walls
from ..grains import Bodies, Layout, SetupError, clump_templates, grain_volume
from ..model import KIND_DISC, KIND_FREE, KIND_STATIC
from ..scene import Roughness, Scene

NAME = "split_bottom"
# besides the common columns (runner.SERIES: disc angle, rate, torque): the free grains' angular
# momentum about the cell's axis, so that the torque's inertial part dL_z/dt can be taken out
SERIES: dict[str, str] = {"angular_momentum_z": "kg m^2/s"}


def particle_count(scene: Scene) -> int:
    """Free grains: given, or pi R_c^2 H phi / <V> from the fill height."""
    g = scene.geometry
    if g.particle_count is not None:
        return g.particle_count
    vol = math.pi * (0.5 * g.container_diameter) ** 2 * g.fill_height * scene.fill.packing_fraction
    return max(1, int(round(vol / grain_volume(scene))))


def nominal_fill_height(scene: Scene, count: int) -> float:
    """H, m: given, or the height `count` grains fill at fill.packing_fraction."""
    g = scene.geometry
    if g.fill_height is not None:
        return g.fill_height
    vol = count * grain_volume(scene) / scene.fill.packing_fraction
    return vol / (math.pi * (0.5 * g.container_diameter) ** 2)


def layout(scene: Scene) -> Layout:
    """Seeded initial positions of glued and free grains (reproducible from fill.seed)."""
    g = scene.geometry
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
    extra = [w for w in walls(scene, 1.0) if w.name.startswith("extra_")] if g.extra_walls else []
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
        from ..quantities import up as _up

        raise SetupError(
            f"the inserted cloud reaches z = {top:.4g} m, above geometry.container_height = {height:.4g} m; "
            f"raise geometry.container_height to at least {_up(top + d_max, 4)} m or fill.insert_packing_fraction "
            f"(now {scene.fill.insert_packing_fraction})"
        )
    kind = np.concatenate(ks) if ks else np.zeros(0, np.int32)
    order = np.argsort(kind, kind="stable")  # free grains first, then glued: the Model's order
    x = np.vstack(xs)[order] if xs else np.zeros((0, 3))
    r = np.concatenate(rs)[order] if rs else np.zeros(0)
    return Layout(x, r, kind[order], top, height, bodies, h_nom, rebuild=layout)


def wall_blocker(walls: list[Wall]):
    """reject(centres, radii) -> mask of spheres touching (or inside closed) walls; Warp on the CPU."""
    import warp as wp

    from ..kernels.walls import make_mesh_blocked

    mesh_blocked = make_mesh_blocked()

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


def walls(scene: Scene, container_height: float) -> list[Wall]:
    g = scene.geometry
    return split_bottom_walls(
        container_diameter=g.container_diameter,
        disc_diameter=g.disc_diameter,
        container_height=container_height,
        segments=g.wall_segments,
        extra=[(w.stl, w.scale, tuple(w.offset), w.closed) for w in g.extra_walls],
    )


def glued_estimate(scene: Scene) -> float:
    """Glued spheres at most, without building the fill: one dense hexagonal layer (area
    fraction 0.907) of spheres of diameter d on each glued surface (resources.py)."""
    g = scene.geometry
    d = scene.particles.diameter
    area = 0.0
    if g.disc_roughness.value == "glued":
        area += math.pi * (0.5 * g.disc_diameter) ** 2
    if g.ring_roughness.value == "glued":
        area += math.pi * ((0.5 * g.container_diameter) ** 2 - (0.5 * g.disc_diameter) ** 2)
    return area * 0.907 / (math.pi * (0.5 * d) ** 2)


def characteristic_speed(scene: Scene, cloud_top: float) -> float:
    """Largest impact speed expected, m/s: the disc rim Omega R_p or the free fall from the cloud top."""
    return max(abs(scene.drive.omega) * 0.5 * scene.geometry.disc_diameter, math.sqrt(2 * abs(scene.run.gravity) * cloud_top), 1e-3)


class SplitBottom:
    """The split-bottom cell as a splitcell.cells.Cell (see cells/__init__.py)."""

    name = NAME
    title = "split-bottom cell"
    # the campaign table's surface, bulk and band-mean columns come from analysis._compare_row
    report_columns = [
        ("surface_theta_av_deg", "surface_theta_av_err"), ("surface_S", "surface_S_err"),
        ("bulk_theta_av_deg", "bulk_theta_av_err"), ("bulk_S", "bulk_S_err"),
        ("bands_theta_av_deg", "bands_theta_av_err"), ("bands_S", "bands_S_err"),
    ]
    report_layers = {"surface": "o", "bulk": "s", "bands": "^"}
    sweep_row = None  # `splitcell sweep` tabulates cells with a sweep row

    @staticmethod
    def report_row(res: dict) -> dict:
        return {}  # analysis._compare_row's columns are all
    series = SERIES
    series_sums = ("angular_momentum_z",)  # from Stepper.series: one reduction, one read per row
    report_rows: list = []  # report.ROWS are the split-bottom rows
    surface_profile = True  # omega(r) of the top layer over the second half of the drive

    particle_count = staticmethod(particle_count)
    nominal_fill_height = staticmethod(nominal_fill_height)
    layout = staticmethod(layout)
    walls = staticmethod(walls)
    characteristic_speed = staticmethod(characteristic_speed)
    glued_estimate = staticmethod(glued_estimate)

    @staticmethod
    def configure(sim, b) -> float:
        return 0.0  # the walls are all it needs (added by Simulation)

    @staticmethod
    def drive(sim, t_start: float) -> DriveSchedule:
        """The disc's schedule: Omega, rad/s; angle wrapped into [0, 2 pi)."""
        return DriveSchedule(sim.scene.drive.omega, t_start=t_start, ramp=sim.scene.drive.ramp)

    @staticmethod
    def settle_rule(sim) -> tuple[float, float]:
        """Settled: mean kinetic energy per grain below fill.settle_energy x m g d, after the free-fall
        time of the cloud (kinetic-energy limit J, shortest settling time s)."""
        sc = sim.scene
        ke_limit = sc.fill.settle_energy * sim.grain_mass_mean() * abs(sc.run.gravity) * sc.particles.diameter * sim.grain_count
        t_fall = math.sqrt(2 * sim.layout.cloud_top / max(abs(sc.run.gravity), 1e-9))
        return ke_limit, t_fall

    @staticmethod
    def settle_energy(sim, row: dict) -> float:
        return row["kinetic_energy"]

    @staticmethod
    def preflight(sim):
        """Refuse an unstable scene before the first step (docs/stability.md): a stability.Report."""
        from .. import stability

        return stability.preflight(sim)

    @staticmethod
    def validate(scene: Scene, lay, timestep) -> tuple[list[str], str | None]:
        """`splitcell validate --build`: the pre-run stability checks that `run` makes."""
        from ..stability import check_layout

        rep = check_layout(scene, lay, timestep)
        return [f.line() for f in rep.findings], (rep.text(refusals_only=True) if rep.refusals else None)

    @staticmethod
    def series_row(sim) -> dict[str, float]:
        """Nothing of its own: its column, L_z of the free grains about the z axis (kg m^2/s),
        comes from the row's one device reduction (series_sums; the sum of
        Simulation.angular_momentum_z)."""
        return {}

    @staticmethod
    def drive_start(sim) -> dict:
        """The cell's part of summary.json drive_start: the bed's bulk packing fraction at the start of the
        drive, on the same bins and bulk layer as results.json shear_zone.packing_fraction_bulk
        (frames.BULK_DEFINITION; one configuration here, the steady window's samples there)."""
        from ..frames import BULK_DEFINITION, bulk_packing_fraction, field_layout

        sc = sim.scene
        d, r_c = sc.particles.diameter, 0.5 * sc.geometry.container_diameter
        dr, dz, nr, nz = field_layout(d, r_c, sim.fill_height)
        x, _ = sim.grains()
        rec = bulk_packing_fraction(x, sim.grain_volumes(), d, r_c, nr, nz, dr, dz)
        return {"packing_fraction_bulk": {**rec, "unit": "1", "definition": BULK_DEFINITION}}

    @staticmethod
    def sampler(scene: Scene, sim):
        from ..measure import Sampler

        return Sampler(
            scene, grain_count=sim.grain_count, grain_volume=sim.grain_volumes(), fill_height=sim.fill_height,
            container_height=sim.layout.container_height,
        )

    @staticmethod
    def profile_radius(scene: Scene) -> float:
        return 0.5 * scene.geometry.container_diameter

    @staticmethod
    def finish_summary(sim, out: dict, rows: list[dict], t_drive: float) -> None:
        pass  # the runner's summary is the split-bottom one

    @staticmethod
    def summary_lines(s: dict) -> list[str]:
        return []  # the common lines are the split-bottom ones

    @staticmethod
    def draws_picture(sim) -> bool:
        return bool(sim.model.clump_count)  # coloured by the angle to the streamline: elongated grains only

    @staticmethod
    def picture(run_dir):
        from ..export import render_png

        return render_png(run_dir)

    @staticmethod
    def analyze(run_dir, *, reference=None, bands=None, plots: bool = True, steady_fraction: float | None = None,
                write: bool = True) -> dict:
        """results.json of a split-bottom run (cells/split_bottom_analysis.py)."""
        from .split_bottom_analysis import analyze

        return analyze(run_dir, reference=reference, bands=bands, plots=plots, steady_fraction=steady_fraction, write=write)


CELL = SplitBottom()
