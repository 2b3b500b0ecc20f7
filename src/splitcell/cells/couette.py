"""The plane Couette cell (the paper's simulation setup): layout, plates, box, pre-run check.

Frame: x is the flow direction (periodic, length L_x), y the vorticity direction (periodic,
L_y), z the gradient direction. The bottom plate is a layer of glued spheres of diameter d with
centres near z = 0 (surface at z = d/2): hexagonal (tiling the periodic box exactly, its
spacing stretched to fit) or a saturated random layer (plate_packing: random); the top plate a
layer of the same kind (drawn independently) above the inserted cloud. Each sphere is displaced
along z by up to plate_jitter d toward the grains (roughness).

The bottom plate moves at -V along x, the top plate at +V; the top plate has a mass M and is
servo-controlled along z to the pressure P (kernels/couette.py). Positions of every sphere are
kept wrapped into [0, L_x) x [0, L_y).
"""

from __future__ import annotations

import math

import numpy as np

from ..fill import insert_clumps
from ..frames import minimum_image
from ..model import KIND_FREE, KIND_PLATE_BOTTOM, KIND_PLATE_TOP, Plates
from ..scene import Scene


NAME = "couette"
REPORT_ROWS = [  # (section, key, label) of the printed results (report.py)
    ("couette", "theta_av_deg", "theta_av (central part of the gap)"),
    ("couette", "S", "S (central part of the gap)"),
    ("couette", "D", "D (central part of the gap)"),
    ("couette", "shear_rate_per_s", "shear rate (central linear fit)"),
    ("couette", "profile_R2_central", "velocity profile R^2 (central)"),
    ("couette", "inertial_number", "inertial number I"),
    ("couette", "normal_stress_Pa", "normal stress at the walls"),
    ("couette", "pressure_deviation_top", "top plate stress / P - 1"),
    ("couette", "mu_wall", "mu = shear / normal stress"),
]


def particle_count(scene: Scene) -> int:
    """Free grains: given, or L_x L_y h phi / <V>."""
    from ..grains import grain_volume

    g = scene.geometry
    if g.particle_count is not None:
        return g.particle_count
    c = g.couette
    return max(1, int(round(c.length * c.width * c.gap * scene.fill.packing_fraction / grain_volume(scene))))


def nominal_fill_height(scene: Scene, count: int) -> float:
    """The nominal gap h between the plates' surfaces, m: given, or what `count` grains fill."""
    from ..grains import grain_volume

    c = scene.geometry.couette
    return c.gap if c.gap is not None else count * grain_volume(scene) / scene.fill.packing_fraction / (c.length * c.width)


def box_of(scene: Scene) -> tuple[float, float, float]:
    c = scene.geometry.couette
    return (c.length, c.width, 0.0)


def random_layer(lx: float, ly: float, s: float, rng: np.random.Generator, grid: float) -> np.ndarray:
    """Saturated random sequential addition of points in the periodic rectangle lx x ly, at
    least s apart (minimum image): random candidates first, then the remaining holes from a
    grid of spacing `grid` (a random eligible grid point at a time) until no grid point lies
    s or more from every centre. Returns (n, 2) points."""
    pts: list[np.ndarray] = []
    per = np.array([lx, ly])

    def free(p):
        if not pts:
            return True
        dv = np.asarray(pts) - p
        dv = minimum_image(dv, per)
        return bool(np.min(np.einsum("ij,ij->i", dv, dv)) >= s * s)

    misses = 0
    while misses < 2000:  # random phase: stop after 2000 rejections in a row
        p = rng.uniform(0.0, 1.0, 2) * per
        if free(p):
            pts.append(p)
            misses = 0
        else:
            misses += 1
    gx, gy = np.meshgrid(np.arange(0.0, lx, grid), np.arange(0.0, ly, grid), indexing="ij")
    g = np.column_stack([gx.ravel(), gy.ravel()])
    d2 = np.full(len(g), np.inf)
    for p in pts:
        dv = g - p
        dv = minimum_image(dv, per)
        np.minimum(d2, np.einsum("ij,ij->i", dv, dv), out=d2)
    while True:  # saturation: fill every hole that a grid point resolves
        ok = np.flatnonzero(d2 >= s * s)
        if len(ok) == 0:
            return np.asarray(pts)
        p = g[rng.choice(ok)]
        pts.append(p)
        dv = g - p
        dv = minimum_image(dv, per)
        np.minimum(d2, np.einsum("ij,ij->i", dv, dv), out=d2)


def plate_layer(scene: Scene, z0: float, sign: float, rng: np.random.Generator) -> np.ndarray:
    """Centres (m) of one plate's glued spheres: a hexagonal layer tiling L_x x L_y (spacing
    plate_pitch d, stretched to fit) or a saturated random layer (plate_packing: random; centres
    at least plate_pitch d apart, saturated on a grid of 0.02 d), centres at z0 + sign * jitter,
    jitter uniform in [0, plate_jitter d] (toward the grains: sign +1 for the bottom plate, -1
    for the top)."""
    c = scene.geometry.couette
    d = scene.particles.diameter
    if c.plate_packing == "random":
        xy = random_layer(c.length, c.width, c.plate_pitch * d, rng, 0.02 * d)
        z = z0 + sign * rng.uniform(0.0, c.plate_jitter * d, len(xy))
        return add_bumps(scene, np.column_stack([xy, z]), sign, rng)
    return add_bumps(scene, hexagonal_layer(scene, z0, sign, rng), sign, rng)


def add_bumps(scene: Scene, base: np.ndarray, sign: float, rng: np.random.Generator) -> np.ndarray:
    """The base layer plus, with plate_bumps > 0, a saturated random layer of spheres of diameter
    d at least plate_bumps d apart, each resting on the base (touching its highest neighbour
    toward the grains, overlapping none)."""
    c = scene.geometry.couette
    if not c.plate_bumps:
        return base
    d = scene.particles.diameter
    per = np.array([c.length, c.width])
    xy = random_layer(c.length, c.width, c.plate_bumps * d, rng, 0.05 * d)
    dv = xy[:, None, :] - base[None, :, :2]
    dv = minimum_image(dv, per)
    r2 = np.einsum("ijk,ijk->ij", dv, dv)
    lift = np.where(r2 < d * d, np.sqrt(np.maximum(d * d - r2, 0.0)), -np.inf)
    z = np.max(sign * base[None, :, 2] + lift, axis=1) * sign
    return np.vstack([base, np.column_stack([xy, z])])


def hexagonal_layer(scene: Scene, z0: float, sign: float, rng: np.random.Generator) -> np.ndarray:
    c = scene.geometry.couette
    d = scene.particles.diameter
    a = c.plate_pitch * d
    nx = max(1, int(round(c.length / a)))
    ny = max(2, 2 * int(round(c.width / (a * math.sqrt(3)) )))  # even: rows alternate and tile
    ax, ay = c.length / nx, c.width / ny
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x = (ax * (i + 0.5 * (j % 2)) + rng.uniform(0, c.length)) % c.length
    y = (ay * j + rng.uniform(0, c.width)) % c.width
    z = z0 + sign * rng.uniform(0.0, c.plate_jitter * d, x.size)
    return np.column_stack([x.ravel(), y.ravel(), z])


def fill_box(
    templates: list, template_id: np.ndarray, *, box: tuple[float, float], z_lo: float, height: float,
    rng: np.random.Generator, clumps: bool, max_rounds: int = 3000,
):
    """Random sequential addition of grains (clumps, or spheres as one-sphere templates) in the
    periodic box L_x x L_y between z_lo and z_lo + height (every member inside), isotropic random
    orientations; a candidate is accepted when no member overlaps a placed member (periodic
    minimum image along x and y). Returns (centres wrapped into the box (N,3), quaternions (N,4),
    top of the cloud, m)."""
    from ..shapes import random_quaternions

    lx, ly = box
    r_bound = max(t.bounding_radius for t in templates)
    z_box = 4 * (z_lo + height + 2 * r_bound) + 1.0  # the k-d tree's z period: never wraps
    per = np.array([lx, ly, z_box])

    def sample(m):
        cx = np.column_stack([rng.uniform(0, lx, m), rng.uniform(0, ly, m), rng.uniform(z_lo, z_lo + height, m)])
        cq = random_quaternions(m, rng) if clumps else np.tile([0.0, 0.0, 0.0, 1.0], (m, 1))
        return cx, cq

    def wrapped(p):
        q = p.copy()
        q[:, 0] %= lx
        q[:, 1] %= ly
        q[:, :2] = np.where(q[:, :2] >= per[:2], 0.0, q[:, :2])  # float rounding at the upper face
        return q

    return insert_clumps(
        templates, template_id, sample=sample,
        out_of_bounds=lambda p, rr: (p[:, 2] - rr < z_lo) | (p[:, 2] + rr > z_lo + height),
        wrap=wrapped, boxsize=per, z_empty=z_lo, max_rounds=max_rounds, where=" in the Couette box",
    )


def layout(scene: Scene):
    """Seeded initial layout of the Couette cell: free grains (or clumps) between the plates, the
    bottom plate's and the top plate's glued spheres (kinds 4 and 5, in that order after the
    free grains). Layout.container_height is the top plate's reference surface height (m)."""
    from .. import fill, shapes
    from ..grains import Bodies, Layout, SetupError, clump_templates, grain_volume

    c = scene.geometry.couette
    d = scene.particles.diameter
    rng = np.random.default_rng(scene.fill.seed)
    n = particle_count(scene)
    bottom = plate_layer(scene, 0.0, 1.0, rng)
    z_lo = max(0.5 * d + c.plate_jitter * d, float(bottom[:, 2].max()) + 0.5 * d)  # above every bottom plate sphere
    vol = n * grain_volume(scene)
    height = vol / (scene.fill.insert_packing_fraction * c.length * c.width)
    bodies = None
    try:
        if scene.particles.is_clump:
            templates = clump_templates(scene)
            tid = rng.integers(len(templates), size=n)
            bx, bq, top = fill_box(templates, tid, box=(c.length, c.width), z_lo=z_lo, height=height, rng=rng, clumps=True)
            o = fill.spatial_order(bx, 2 * d)
            bodies = Bodies(bx[o], bq[o], tid[o])
            xs, rs = np.zeros((0, 3)), np.zeros(0)
        else:
            dia = fill.sample_diameters(scene.particles, n, rng)
            templates = [shapes.make_template(np.zeros((1, 3)), np.array([0.5 * di])) for di in dia]
            px, _, top = fill_box(templates, np.arange(n), box=(c.length, c.width), z_lo=z_lo, height=height, rng=rng, clumps=False)
            o = fill.spatial_order(px, 2 * d)
            xs, rs = px[o], 0.5 * dia[o]
    except fill.FillError as exc:
        raise SetupError(str(exc)) from None
    top_plate = plate_layer(scene, 0.0, -1.0, rng)
    reach = -float(top_plate[:, 2].min())  # the top layer's extent below its reference plane
    z_top_surface = max(top, z_lo + height) + max(c.plate_jitter * d, reach)
    top_plate[:, 2] += z_top_surface + 0.5 * d
    x = np.vstack([xs, bottom, top_plate])
    r = np.concatenate([rs, np.full(len(bottom) + len(top_plate), 0.5 * d)])
    kind = np.concatenate([
        np.full(len(xs), KIND_FREE, np.int32),
        np.full(len(bottom), KIND_PLATE_BOTTOM, np.int32),
        np.full(len(top_plate), KIND_PLATE_TOP, np.int32),
    ])
    return Layout(x, r, kind, z_top_surface, z_top_surface, bodies, nominal_fill_height(scene, n), rebuild=layout)


def plates_of(scene: Scene, grain_mass_total: float) -> Plates:
    c = scene.geometry.couette
    v_max = c.plate_max_speed or 0.15 * math.sqrt(c.pressure / scene.material.density)
    return Plates(
        area=c.length * c.width, pressure=c.pressure, mass=c.plate_mass or grain_mass_total,
        damping=c.plate_damping, max_speed=v_max,
    )


def characteristic_speed(scene: Scene, gap: float) -> float:
    """Largest relative speed expected at a contact, m/s: 2 V (plate against the far side) or the
    plate's speed limit during the compression."""
    c = scene.geometry.couette
    from ..scene import couette_wall_speed

    v_max = c.plate_max_speed or 0.15 * math.sqrt(c.pressure / scene.material.density)
    return max(2 * couette_wall_speed(scene, gap), v_max)


def pressure_overlap(scene: Scene) -> float:
    """Hertz overlap / d of a contact carrying P d^2 (one grain's share of the plate load; grains
    of width d, R* = d/4): the static compression the pressure imposes."""
    from ..contact import effective_modulus

    m = scene.material
    d = scene.particles.diameter
    e_star = effective_modulus(m.youngs_modulus, m.poisson_ratio, m.youngs_modulus, m.poisson_ratio)
    k_n = 4.0 / 3.0 * e_star * math.sqrt(0.25 * d)
    return (scene.geometry.couette.pressure * d * d / k_n) ** (2.0 / 3.0) / d


def preflight(scene: Scene) -> None:
    """Refuse a Couette scene whose pressure alone would overlap contacts beyond the guard's limit."""
    from ..grains import SetupError
    from ..quantities import up

    ov = pressure_overlap(scene)
    lim = scene.run.guard.max_overlap
    if ov > 0.5 * lim:
        raise SetupError(
            f"geometry.couette.pressure: a contact carrying P d^2 overlaps by {ov:.3f} d, more than half of "
            f"run.guard.max_overlap = {lim}; lower the pressure or raise material.youngs_modulus "
            f"(to at least {up(scene.material.youngs_modulus * (ov / (0.25 * lim)) ** 1.5)} Pa for a quarter of the limit)"
        )
    if ov > 0.02:
        print(f"warning: couette: a contact carrying P d^2 overlaps by {ov:.3f} d (E/P is small; the grains are soft)")


# ------------------------------------------------------------------------------ run time

SERIES = {
    "gap": "m",  # mean distance between the plates' surfaces since the previous row
    "plate_vz_rms": "m/s",  # RMS z speed of the top plate since the previous row
    "normal_stress_top": "Pa",  # F_z of the grains on the top plate / A (mean since the previous row)
    "normal_stress_bottom": "Pa",  # -F_z on the bottom plate / A
    "shear_stress_top": "Pa",  # -F_x on the top plate / A (the grains hold the top plate back)
    "shear_stress_bottom": "Pa",  # F_x on the bottom plate / A
    "plate_capped_steps": "1",  # steps so far at which the plate's speed limit acted
}


def settle_energy_scale(scene: Scene) -> float:
    """Energy per grain, J, that fill.settle_energy multiplies in the Couette cell: P d^3."""
    return scene.geometry.couette.pressure * scene.particles.diameter**3


def series_row(sim) -> dict[str, float]:
    """The Couette columns of a series row (means since the previous row; resets the sums)."""
    pm = sim.stepper.plate_means(sim.state)
    area = sim.model.plates.area
    zb, _ = plate_surfaces(sim)
    d = sim.scene.particles.diameter
    kind = sim.model.host_kind
    zt_ref = float(np.mean(sim.model.host_x0[kind == KIND_PLATE_TOP, 2])) - 0.5 * d
    if pm.get("steps", 0) > 0 and "top_fz" in pm:
        return {
            "gap": zt_ref + pm["z_mean"] - zb,
            "plate_vz_rms": pm["vz_rms"],
            "normal_stress_top": pm["top_fz"] / area,
            "normal_stress_bottom": -pm["bottom_fz"] / area,
            "shear_stress_top": -pm["top_fx"] / area,
            "shear_stress_bottom": pm["bottom_fx"] / area,
            "plate_capped_steps": pm["capped_steps"],
        }
    return {"gap": zt_ref + pm["z"] - zb, "plate_vz_rms": abs(pm["vz"]), "normal_stress_top": 0.0, "normal_stress_bottom": 0.0,
            "shear_stress_top": 0.0, "shear_stress_bottom": 0.0, "plate_capped_steps": pm["capped_steps"]}


class Sampler:
    """Couette measurements per sample (docs/measurements.md), into /measure:

    - rows:     time, strain (nominal 2 V t_eff / h), gap (m, instantaneous), surface_height
                (the top plate's surface, m; the split-bottom column name)
    - profile:  bins of width d/2 in z above the bottom plate's surface (up to 2 h): grain count,
                sums of v_x and v_x^2 (grain centres of mass)
    - corder:   count and sums of l l^T (components ff, fg, fv, gg, gv, vv in the frame flow x,
                gradient z, vorticity y) of the grains whose centre lies in the central
                measurements.central_fraction of the instantaneous gap; and the same per z bin
                of width d (order against height)
    """

    def __init__(self, scene: Scene, sim):
        self.scene = scene
        self.sim = sim
        self.d = scene.particles.diameter
        self.dz = 0.5 * self.d
        self.h_nom = sim.fill_height
        self.nz = int(math.ceil(2 * self.h_nom / self.dz))
        self.nz_o = int(math.ceil(2 * self.h_nom / self.d))
        self.central = scene.measurements.central_fraction
        self.wall_speed = sim.wall_speed

    def attrs(self) -> dict:
        return {"profile_dz": self.dz, "order_dz": self.d, "central_fraction": self.central,
                "wall_speed": self.wall_speed, "nominal_gap": self.h_nom, "cell": "couette",
                "box_length": self.scene.geometry.couette.length, "box_width": self.scene.geometry.couette.width}

    def sample(self, h5, step, time, strain, x, v, axes, length, surface_height=None) -> None:  # surface: the top plate
        zb, zt = plate_surfaces(self.sim)
        gap = zt - zb
        x = x.astype(np.float64)
        v = v.astype(np.float64)
        h5.append_table("rows", step, {"time": [time], "strain": [strain], "gap": [gap], "surface_height": [zt]},
                        {"time": "s", "strain": "1", "gap": "m", "surface_height": "m"})
        z = x[:, 2] - zb
        iz = np.floor(z / self.dz).astype(int)
        ok = (iz >= 0) & (iz < self.nz)
        k = iz[ok]

        def binned(w=None, n=self.nz, idx=k):
            return np.bincount(idx, w, minlength=n)[None, :n].astype(np.float64)

        h5.append_table(
            "profile", step,
            {"count": binned(), "vx_sum": binned(v[ok, 0]), "vx2_sum": binned(v[ok, 0] ** 2)},
            {"count": "1", "vx_sum": "m/s", "vx2_sum": "m^2/s^2"},
        )
        if axes is None:
            return
        ell = np.column_stack([axes[:, 0], axes[:, 2], axes[:, 1]])  # (flow, gradient, vorticity)
        comps = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
        lo, hi = 0.5 * (1 - self.central) * gap, 0.5 * (1 + self.central) * gap
        mid = (z >= lo) & (z < hi)
        q = np.array([[np.sum(ell[mid, a] * ell[mid, b]) for a, b in comps]])
        io = np.floor(z / self.d).astype(int)
        oko = (io >= 0) & (io < self.nz_o)
        qz = np.stack([np.bincount(io[oko], ell[oko, a] * ell[oko, b], minlength=self.nz_o)[: self.nz_o] for a, b in comps], -1)
        h5.append_table(
            "corder", step,
            {"count": np.array([float(np.sum(mid))]), "ll_sum": q,
             "z_count": binned(None, self.nz_o, io[oko]), "z_ll_sum": qz[None]},
            {"count": "1", "ll_sum": "1 (ff, fg, fv, gg, gv, vv)", "z_count": "1", "z_ll_sum": "1 (ff, fg, fv, gg, gv, vv)"},
        )


def summary(sim, series_rows: list[dict], steady_fraction: float) -> dict:
    """The Couette part of summary.json: means over the last steady_fraction of the driven rows."""
    sc = sim.scene
    c = sc.geometry.couette
    out = {
        "box_m": [c.length, c.width], "nominal_gap_m": sim.fill_height, "wall_speed_m_s": sim.wall_speed,
        "pressure_Pa": c.pressure, "plate_mass_kg": sim.model.plates.mass,
        "nominal_shear_rate_per_s": 2 * sim.wall_speed / sim.fill_height,
        "nominal_inertial_number": 2 * sim.wall_speed / sim.fill_height * sc.particles.diameter * math.sqrt(sc.material.density / c.pressure),
    }
    if not series_rows:
        return out
    from ..stats import block_error, contiguous_blocks, ratio_of_means
    from .couette_analysis import MU_METHOD

    rows = series_rows[len(series_rows) - max(1, int(round(steady_fraction * len(series_rows)))):]
    for key in ("gap", "normal_stress_top", "normal_stress_bottom", "shear_stress_top", "shear_stress_bottom"):
        a = np.array([r[key] for r in rows], float)
        out[key] = {"value": float(np.mean(a)), "error": block_error(a) if len(a) >= 4 else None,
                    "unit": SERIES[key], "window": f"last {steady_fraction:g} of the driven rows"}
    sig = np.array([0.5 * (r["normal_stress_top"] + r["normal_stress_bottom"]) for r in rows])
    tau = np.array([0.5 * (r["shear_stress_top"] + r["shear_stress_bottom"]) for r in rows])
    mu, mu_err = ratio_of_means(tau, sig, contiguous_blocks(len(rows)) if len(rows) >= 4 else [np.arange(len(rows))])
    out["mu_wall"] = {"value": mu if np.isfinite(mu) else None, "error": mu_err, "unit": "1", "method": MU_METHOD}
    out["pressure_error_top"] = float(np.mean([r["normal_stress_top"] for r in rows]) / c.pressure - 1)
    out["plate_capped_steps"] = float(series_rows[-1]["plate_capped_steps"])
    return out


def plate_surfaces(sim) -> tuple[float, float]:
    """Couette: z of the bottom and the top plate's surfaces (m): the mean height of the glued
    spheres' centres plus (bottom) or minus (top) d / 2."""
    d = sim.scene.particles.diameter
    kind = sim.model.host_kind
    z0 = sim.model.host_x0[:, 2]
    zb = float(np.mean(z0[kind == KIND_PLATE_BOTTOM])) + 0.5 * d
    zt = float(np.mean(z0[kind == KIND_PLATE_TOP])) - 0.5 * d + float(sim.state.plate.numpy()[0])
    return zb, zt


PICTURE_SIZE = (6.4, 4.0)  # inches
PICTURE_DPI = 120
PICTURE_CMAP = "coolwarm"  # v_x / V: blue -1 (the bottom plate), red +1 (the top plate)


def picture(run_dir, path=None) -> "Path":
    """Side view (x, z) of the periodic box at the last snapshot, written to RUN_DIR/cell_side.png:
    every sphere of the free grains as a disc of its radius coloured by its grain's x-velocity
    over the wall speed V (blue -1 = the bottom plate's velocity, red +1 = the top plate's),
    nearer spheres (smaller y) over farther ones, with their periodic images across x = 0 and
    x = L; the plates' surfaces as grey bands (bottom: the plate spheres' centres + d/2; top:
    bottom + the gap of the series row nearest the snapshot). Returns the path."""
    from pathlib import Path

    import h5py
    import yaml
    from matplotlib.collections import EllipseCollection

    from ..export import read_frames
    from ..plots import _fig

    run_dir = Path(run_dir)
    h5 = run_dir / "run.h5"
    frames = read_frames(h5)
    if not frames:
        raise ValueError(f"{h5} holds no snapshots")
    fr = frames[-1]
    with h5py.File(h5, "r") as f:
        scene = yaml.safe_load(f["provenance"].attrs["scene_yaml"])
        kind0 = f["static"]["kind"][...]
        sr = f["series"]
        t, gap, rate, phase = sr["time"][...], sr["gap"][...], sr["disc_omega"][...], sr["phase"][...]
    c = scene["geometry"]["couette"]
    L = float(c["length"])
    d = float(scene["particles"]["diameter"])
    driven = np.nonzero(phase >= 1)[0]
    V = float(abs(rate[driven[-1]])) if len(driven) else 0.0
    if not V > 0:
        V = float(np.max(np.abs(fr.grain_v[:, 0]))) if len(fr.grain_v) else 1.0
    # the bottom plate's surface (it does not move along z) and the top plate's from the gap
    z_bottom = float(np.mean(fr.x[kind0 == KIND_PLATE_BOTTOM, 2])) + 0.5 * d
    z_top = z_bottom + float(gap[int(np.argmin(np.abs(t - fr.time)))])
    g = fr.grain
    free = (g >= 0) & (g < len(fr.grain_v)) & (kind0 != KIND_PLATE_BOTTOM) & (kind0 != KIND_PLATE_TOP)
    x, r = fr.x[free], fr.radius[free]
    u = np.clip(fr.grain_v[g[free], 0] / V, -1.0, 1.0)
    order = np.argsort(-x[:, 1], kind="stable")  # farthest (largest y) first
    x, r, u = x[order], r[order], u[order]
    xs = np.concatenate([x[:, 0] - L, x[:, 0], x[:, 0] + L])
    zs = np.tile(x[:, 2], 3)
    rs, us = np.tile(r, 3), np.tile(u, 3)
    keep = (xs + rs > 0) & (xs - rs < L)
    fig, ax = _fig(*PICTURE_SIZE)
    a = ax[0, 0]
    coll = EllipseCollection(2 * rs[keep], 2 * rs[keep], np.zeros(int(keep.sum())), units="xy",
                             offsets=np.column_stack([xs[keep], zs[keep]]), offset_transform=a.transData,
                             cmap=PICTURE_CMAP, edgecolors="none")
    coll.set_array(us[keep])
    coll.set_clim(-1.0, 1.0)
    a.add_collection(coll)
    a.axhspan(z_bottom - d, z_bottom, color="0.6", zorder=0)
    a.axhspan(z_top, z_top + d, color="0.6", zorder=0)
    a.set_xlim(0.0, L)
    a.set_ylim(z_bottom - d, z_top + d)
    a.set_aspect("equal")
    a.set_xlabel("x (m), flow (periodic)")
    a.set_ylabel("z (m), gradient")
    a.set_title(f"{scene.get('name')}: side view at t = {fr.time:.3f} s (plates grey)", fontsize=9)
    fig.colorbar(coll, ax=a, orientation="horizontal", shrink=0.6, label="v_x / V")
    out = Path(path) if path else run_dir / "cell_side.png"
    fig.savefig(out, dpi=PICTURE_DPI)
    return out


class Couette:
    """The plane Couette cell as a splitcell.cells.Cell (see cells/__init__.py)."""

    name = NAME
    title = "plane Couette cell"
    report_columns = [
        ("couette_theta_av_deg", "couette_theta_av_err"), ("couette_S", "couette_S_err"), ("couette_D", "couette_D_err"),
        ("inertial_number", "inertial_number_err"), ("mu_wall", "mu_wall_err"),
    ]
    report_layers = {"couette": "D"}

    @staticmethod
    def sweep_row(res: dict) -> dict:
        from .couette_analysis import row_of

        return row_of(res)

    @staticmethod
    def report_row(res: dict) -> dict:
        """Its columns of the campaign table (couette_theta_av_deg, ..., I, mu_wall)."""
        if not res.get("couette"):
            return {}
        from .couette_analysis import row_of

        sw = row_of(res)
        return dict(aspect_ratio=sw["aspect_ratio"], couette_theta_av_deg=sw["theta_av_deg"], couette_theta_av_err=sw["theta_av_err"],
                    couette_S=sw["S"], couette_S_err=sw["S_err"], couette_D=sw["D"], couette_D_err=sw["D_err"],
                    inertial_number=sw["inertial_number"], inertial_number_err=sw["inertial_number_err"],
                    mu_wall=sw["mu_wall"], mu_wall_err=sw["mu_wall_err"])
    series = SERIES
    series_sums = ()  # its columns come from the plate sums (series_row)
    report_rows = REPORT_ROWS
    surface_profile = False  # no free surface: the driven rows go to the summary instead

    particle_count = staticmethod(particle_count)
    nominal_fill_height = staticmethod(nominal_fill_height)
    layout = staticmethod(layout)

    @staticmethod
    def glued_estimate(scene: Scene) -> float:
        """Plate spheres at most, without building them: two plates of L x W at one sphere per
        0.75 (plate_pitch d)^2, denser than hexagonal (1.5 times that with plate_bumps) (resources.py)."""
        c = scene.geometry.couette
        pitch = c.plate_pitch * scene.particles.diameter
        return 2 * c.length * c.width / (0.75 * pitch**2) * (1.5 if c.plate_bumps else 1.0)

    @staticmethod
    def walls(scene: Scene, container_height: float) -> list:
        return []  # the plates are glued spheres

    @staticmethod
    def characteristic_speed(scene: Scene, cloud_top: float) -> float:
        return max(characteristic_speed(scene, nominal_fill_height(scene, particle_count(scene))),
                   math.sqrt(2 * abs(scene.run.gravity) * cloud_top), 1e-3)

    @staticmethod
    def configure(sim, b) -> float:
        """The periodic box and the plates on the ModelBuilder; returns the wall speed V, m/s."""
        from ..scene import couette_wall_speed

        scene = sim.scene
        b.box = box_of(scene)
        n_free = len(sim.layout.bodies.x) if sim.layout.bodies is not None else int(np.sum(sim.layout.free))
        wall_speed = couette_wall_speed(scene, nominal_fill_height(scene, n_free))
        if sim.layout.bodies is not None:
            mass = scene.material.density * sum(sim.templates[t].volume for t in sim.layout.bodies.template_id)
        else:
            mass = scene.material.density * float(np.sum(4.0 / 3.0 * np.pi * sim.layout.radius[sim.layout.free] ** 3))
        b.plates = plates_of(scene, mass)
        return wall_speed

    @staticmethod
    def drive(sim, t_start: float):
        """The plates' schedule: speed V, displacement wrapped into [0, L_x)."""
        from ..drive import DriveSchedule

        return DriveSchedule(sim.wall_speed, t_start=t_start, ramp=sim.scene.drive.ramp,
                             period=sim.scene.geometry.couette.length, unit="m", rate_unit="m/s")

    @staticmethod
    def settle_rule(sim) -> tuple[float, float]:
        """Settled: grains and plate below settle_energy x P d^3 per grain, after the compression
        (kinetic-energy limit J, shortest settling time s)."""
        sc = sim.scene
        ke_limit = sc.fill.settle_energy * settle_energy_scale(sc) * sim.grain_count
        t_fall = (sim.layout.cloud_top - sim.fill_height) / sim.model.plates.max_speed
        return ke_limit, t_fall

    @staticmethod
    def settle_energy(sim, row: dict) -> float:
        return row["kinetic_energy"] + 0.5 * sim.model.plates.mass * float(sim.state.plate.numpy()[1]) ** 2

    @staticmethod
    def preflight(sim):
        preflight(sim.scene)
        return None

    @staticmethod
    def validate(scene: Scene, lay, timestep) -> tuple[list[str], str | None]:
        """`splitcell validate --build`: lines to print and the refusal (None: runnable)."""
        from ..grains import SetupError

        lines = [f"{len(lay.x) - int(lay.free.sum())} plate spheres; a contact carrying P d^2 overlaps by {pressure_overlap(scene):.4f} d"]
        try:
            preflight(scene)
        except SetupError as exc:
            return lines, str(exc)
        return lines, None

    series_row = staticmethod(series_row)

    @staticmethod
    def drive_start(sim) -> dict:
        return {}  # the gap is in summary["couette"]; no free surface, no bulk-layer packing

    @staticmethod
    def sampler(scene: Scene, sim):
        return Sampler(scene, sim)

    @staticmethod
    def profile_radius(scene: Scene) -> float:
        return scene.particles.diameter

    @staticmethod
    def finish_summary(sim, out: dict, rows: list[dict], t_drive: float) -> None:
        """summary["couette"] from the driven series rows; no disc torque, no surface."""
        from ..drive import effective_time
        from ..scene import nominal_strain_rate

        sc = sim.scene
        out["couette"] = summary(sim, rows, sc.measurements.steady_fraction)
        t_eff = float(effective_time(sim.state.time, t_drive, sc.drive.ramp))
        out["couette"]["nominal_strain_reached"] = t_eff * nominal_strain_rate(sc, sim.fill_height)
        out["drive_torque_Nm"] = {"value": None, "error": None, "unit": "N m", "window": "no disc (couette)"}
        out["surface_omega_over_Omega"] = {"inner": None, "outer": None, "note": "no disc (couette)"}

    @staticmethod
    def summary_lines(s: dict) -> list[str]:
        """The Couette line of the printed summary (runner.format_summary)."""
        cc = s.get("couette")
        if not (cc and "normal_stress_top" in cc):
            return []
        sig, tau, mu = cc["normal_stress_top"], cc["shear_stress_top"], cc["mu_wall"]
        return [
            f"  couette: gap {cc['gap']['value']:.4g} m, normal stress (top) {sig['value']:.4g} +- {sig['error'] or 0:.2g} Pa "
            f"(target {cc['pressure_Pa']:.4g}, {100 * cc['pressure_error_top']:+.2f}%), shear stress {tau['value']:.4g} Pa, "
            f"mu_wall {mu['value'] or 0:.3f} +- {mu['error'] or 0:.3f}, nominal strain {cc['nominal_strain_reached']:.3g}"
        ]

    picture = staticmethod(picture)

    @staticmethod
    def draws_picture(sim) -> bool:
        return True  # spheres and clumps alike: coloured by v_x

    @staticmethod
    def analyze(run_dir, *, plots: bool = True, steady_fraction: float | None = None, write: bool = True, **_ignored) -> dict:
        from .couette_analysis import analyze_couette

        return analyze_couette(run_dir, plots=plots, steady_fraction=steady_fraction, write=write)


CELL = Couette()
