"""Checks made before a run starts: will this scene stay numerically stable?

Each check predicts a number from the scene (and from its initial layout when one is built),
compares it with a limit and either REFUSES the scene (the run would trip the run-time guard,
lose grains over the side wall or integrate a contact with too coarse a step) or WARNS (it may
trip, or it runs but a quantity is degraded, e.g. by the float32 state). Every finding names the
problem, the key path, the value, the limit and the fix. `splitcell run` (Runner) refuses before
the first step; `splitcell validate --build` prints the same findings. Measured against the
engine in docs/stability.md and tests/test_stress.py.

The checks (SI; "d" is the diameter the run-time guard compares an overlap with: the sphere's
own, at least the grain width d for clump members; of a pair, the smaller one's):

1. collision: the largest overlap of a head-on Hertz impact at the characteristic speed v (the
   larger of the disc rim speed Omega R_p and the free fall from the top of the cloud, the speed
   the time step is chosen for; or the release speed of an overlapped start, check 3):
   elastic delta = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5) (1/2 m* v^2 = 8/15 E* sqrt(R*) delta^(5/2)),
   times the factor by which the engine's dashpot lowers the peak (the dimensionless impact ODE of
   splitcell.contact: 0.758 for e = 0.5). REFUSED when the typical impact, an equal grain landing
   on the pile (m* = M/2), exceeds run.guard.max_overlap: every grain at the top of the cloud
   makes it. WARNED when the worst impact does (every contact kind: free-glued and free-wall with
   m* = M, smallest and largest sizes and members; for clumps m* is the clump's mass as in the
   engine): an upper bound that real landings rarely reach.
2. static: the overlap of the largest contact force at the bottom of a bed of height H. The
   pressure there is at most hydrostatic, P = phi rho g H (the walls carry part of the weight,
   Janssen: an upper bound); the mean contact force at pressure P is <f> = pi d^2 P / (Z phi)
   (Love-Weber stress with Z = 6 contacts per grain); the largest forces of a packing's
   exponential tail reach about 5 <f> (Radjai et al. 1996, Mueth et al. 1998). REFUSED when the
   overlap at 5 <f> exceeds run.guard.max_overlap (the settled bed would trip the guard); WARNED
   when the mean overlap exceeds 1% of d (the bed is compressed by about that fraction per layer).
3. initial: overlaps present in the initial layout (fill.initial_overlap): the largest one against
   run.guard.max_overlap (the guard would stop the run at its first check); the elastic energy
   they store, U = sum 8/15 E* sqrt(R*) delta^(5/2), is released as kinetic energy: REFUSED when U
   exceeds the energy that lifts every free grain from the top of the cloud over the side wall,
   N m g (container_height - z_top) (no dissipation and even sharing assumed: measured, grains are
   lost from about 2-4 times that). Its mean release speed v = sqrt(2 U / (N m)) then enters check
   1, the guard's speed limit and the time step bound (dt <= 0.2 min(t_c(v), t_R), the bound a hand
   dt is held to).
4. guard: a run.guard.max_speed below the characteristic speed would stop healthy grains: REFUSED.
5. float32 (positions are float32 pairs x + x_lo, kernels/twofloat.py): a displacement per step
   is added to the low part, whose spacing is at most lo_ulp = 2^-24 ulp(R_c) (ulp: the float32
   spacing of the coordinates at R_c); the disc rim advancing Omega R_p dt below lo_ulp / 2 per
   step cannot be followed by any free grain (REFUSED), below 10 lo_ulp its displacements are
   rounded by more than 5% (WARNED): 9e-15 m per step in the paper's cell (R_c = 0.14 m), a rim
   speed of 1e-9 m/s at dt = 9 us, so no practical drive reaches it. The disc pose reaches the kernels as float32 cos and
   sin computed in float64 (no float32 angle), so glued grains are within a few spacings of their
   exact pose at any angular speed: no check. What float32 still limits is contact geometry, read
   from x alone: a static overlap below 10 spacings of the coordinates resolves contact forces to
   worse than 15% (WARNED).
6. jam (spheres, glued disc): a free sphere on the ring next to the split, pushed by a glued disc
   grain whose contact lies at an elevation theta above its equator, is in static balance when the
   grain-grain and the wall friction are both at least tan(45 deg - theta/2) (1 for equal sizes):
   it neither slides nor rolls away and the disc drives into it until the guard stops the run
   (scenes/stress/j_mu1.yaml): REFUSED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp

from . import contact, fill
from .scene import Roughness, Scene
from .grains import SetupError
from .quantities import down, up  # noqa: F401 (stability.up / down: the old place)

REFUSE = "refuse"
WARN = "warn"

# assumptions of the static estimate (check 2), see the module docstring
CONTACTS_PER_GRAIN = 6.0
FORCE_TAIL = 5.0
STATIC_WARN = 0.01  # mean static overlap / d above which a warning is given
# float32 resolution (check 5)
ULP_REFUSE = 0.5  # rim displacement per step, in spacings of the positions' low part, below which nothing follows the disc
ULP_WARN = 10.0  # ... below which a displacement is rounded by more than 5%
LO_BITS = 24  # the low part x_lo (|x_lo| <= ulp/2) is spaced at most 2^-24 ulp (kernels/twofloat.py)
STATIC_ULP_WARN = 10.0  # static overlap in float32 spacings below which F_n is resolved worse than 15%


class StabilityError(SetupError):
    """The scene is refused before the start; `report` holds every finding."""

    def __init__(self, report: Report):
        self.report = report
        super().__init__(report.text(refusals_only=True))


@dataclass
class Finding:
    check: str  # collision, static, initial, guard, jam, float32
    level: str  # REFUSE or WARN
    key: str  # the scene key path the fix concerns
    value: float
    limit: float
    unit: str
    message: str  # problem and fix, in words

    def line(self) -> str:
        return f"[{self.level}] {self.check}: {self.message}"


@dataclass
class Report:
    findings: list[Finding] = field(default_factory=list)
    estimates: dict = field(default_factory=dict)

    @property
    def refusals(self) -> list[Finding]:
        return [f for f in self.findings if f.level == REFUSE]

    @property
    def warnings(self) -> list[Finding]:
        return [f for f in self.findings if f.level == WARN]

    def text(self, refusals_only: bool = False) -> str:
        sel = self.refusals if refusals_only else self.findings
        if refusals_only:
            head = f"refused before the start ({len(sel)} stability problem(s)):"
            return head + "".join(f"\n  - {f.check}: {f.message}" for f in sel)
        return "\n".join(f.line() for f in sel)

    def raise_if_refused(self) -> None:
        if self.refusals:
            raise StabilityError(self)


# ---------------------------------------------------------------------------------- formulas


def hertz_collision_overlap(m_eff: float, v: float, e_star: float, r_eff: float) -> float:
    """Largest overlap of an elastic head-on Hertz impact at relative speed v, m:
    (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)."""
    return (15.0 * m_eff * v * v / (16.0 * e_star * math.sqrt(r_eff))) ** 0.4


def hertz_energy(e_star: float, r_eff, delta):
    """Elastic energy stored in a Hertz contact, J: 8/15 E* sqrt(R*) delta^(5/2)."""
    return 8.0 / 15.0 * e_star * np.sqrt(r_eff) * np.power(np.maximum(delta, 0.0), 2.5)


def hertz_static_overlap(force: float, e_star: float, r_eff: float) -> float:
    """Overlap carrying a normal force, m: (3 F / (4 E* sqrt(R*)))^(2/3)."""
    return (0.75 * force / (e_star * math.sqrt(r_eff))) ** (2.0 / 3.0)


def ulp32(x: float) -> float:
    """Spacing of float32 numbers at |x|, m (or rad)."""
    return float(np.spacing(np.float32(abs(x))))


def guard_speed(scene: Scene, v_char: float) -> float:
    """The run-time guard's speed limit, m/s (as Runner uses it)."""
    return scene.run.guard.max_speed or 20.0 * v_char


# ---------------------------------------------------------------------------------- grains


@dataclass
class _Grain:
    """A kind of free grain for the estimates: mass (kg), the radii of its spheres (m)."""

    mass: float
    radii: tuple[float, ...]


def _free_grains(scene: Scene, templates=None) -> list[_Grain]:
    p = scene.particles
    rho = scene.material.density
    if p.is_clump:
        if templates is None:
            from .grains import clump_templates

            templates = clump_templates(scene)
        out = []
        for t in templates:
            out.append(_Grain(rho * t.volume, (float(t.radii.min()), float(t.radii.max()))))
        return out
    d_lo, d_hi = fill.diameter_range(p)
    return [_Grain(rho * math.pi / 6 * d**3, (0.5 * d,)) for d in sorted({d_lo, d_hi})]


def _glued_radii(scene: Scene) -> list[float]:
    """Radii of the glued grains (simulation.layout): a hexagonal layer of diameter d, or a random
    layer drawn from the size distribution."""
    g = scene.geometry
    if g.disc_roughness != Roughness.glued and g.ring_roughness != Roughness.glued:
        return []
    if getattr(g, "glued_packing", "random") == "hexagonal":
        return [0.5 * scene.particles.diameter]
    d_lo, d_hi = fill.diameter_range(scene.particles)
    return sorted({0.5 * d_lo, 0.5 * d_hi})


def split_jam_friction(scene: Scene) -> float | None:
    """The friction at and above which a free sphere on the static bottom next to the split is
    jammed by a glued disc grain pushing it (None: no glued disc, or clumps).

    A sphere of radius r on a flat floor, pushed by a kinematic sphere whose contact lies at an
    elevation theta above the sphere's equator, is in static balance (it neither slides nor rolls
    away, so the pusher drives into it) when the pusher's friction and the floor's are both at
    least tan(45 deg - theta/2) (torque balance about the centre gives equal tangential forces at
    the two contacts; force balance then needs mu_pusher >= cos(theta)/(1 + sin(theta)) and, for a
    push much larger than the weight, mu_floor >= the same). Glued disc grains rest on the disc at
    z = r_g, free grains on the ring at z = r_f, so sin(theta) = (r_g - r_f)/(r_g + r_f), largest
    for the largest glued and the smallest free grain; 1 for equal sizes.
    """
    if scene.geometry.disc_roughness != Roughness.glued or scene.particles.is_clump:
        return None
    r_g = max(_glued_radii(scene))
    r_f = 0.5 * fill.diameter_range(scene.particles)[0]
    sin_t = max((r_g - r_f) / (r_g + r_f), 0.0)
    return math.sqrt(1 - sin_t**2) / (1 + sin_t)


@lru_cache(maxsize=64)
def damped_overlap_factor(alpha: float) -> float:
    """Largest overlap of the engine's damped head-on impact over the elastic one (dimensionless
    ODE x'' = -max(0, x^(3/2) + alpha x^(1/4) x'), x(0) = 0, x'(0) = 1, exact for any speed, mass
    and modulus: see splitcell.contact). 1 for alpha = 0; 0.758 for the alpha of e = 0.5."""
    if alpha <= 0:
        return 1.0

    def rhs(_t, y):
        x, u = y
        xp = max(x, 0.0)
        return [u, -max(xp**1.5 + alpha * xp**0.25 * u, 0.0)]

    def turn(_t, y):
        return y[1]

    turn.terminal = True
    turn.direction = -1
    sol = solve_ivp(rhs, (0, 50.0), [1e-9, 1.0], events=turn, rtol=1e-10, atol=1e-13, max_step=0.01)
    return float(sol.y_events[0][0][0]) / ELASTIC_PEAK


ELASTIC_PEAK = 1.25**0.4  # x_max of the elastic impact in the units of damped_overlap_factor


def guard_diameter(scene: Scene, r: float) -> float:
    """The diameter the run-time guard compares a sphere's overlap with (Runner._guard): its own,
    at least the grain width d for clump scenes."""
    return max(2 * r, scene.particles.diameter if scene.particles.is_clump else 0.0)


def collision_overlaps(scene: Scene, v: float, templates=None) -> dict:
    """Predicted collision overlaps at relative speed v, relative to the diameter the guard uses
    (the smaller sphere's of the pair), damped as the engine's law damps a head-on impact.

    "typical": a grain landing head-on on an equal one (the pile): m* = M/2, R* = r/2 with M the
    mean grain mass and r the grain's largest sphere (the mean size for polydisperse spheres);
    every grain at the top of the cloud makes about this impact.
    "worst": the largest over every contact kind and size the scene has: free-free,
    free-glued (m* = M: glued grains are kinematic), free-wall (R* = r, the walls' E*), smallest
    and largest sizes and members (for clumps m* is the clump's mass, as in the engine, so an
    end-on landing on a tip is the worst). An upper bound: real impacts are rarely head-on on
    the worst pair at the full speed.
    """
    from .grains import material_of

    mat = material_of(scene)
    damp = damped_overlap_factor(mat.alpha)
    grains = _free_grains(scene, templates)
    glued = _glued_radii(scene)

    def estimate(kind: str, m_eff: float, e_star: float, r1: float, r2: float | None) -> dict:
        r_eff = r1 if r2 is None else r1 * r2 / (r1 + r2)
        elastic = hertz_collision_overlap(m_eff, v, e_star, r_eff)
        d_ref = guard_diameter(scene, r1 if r2 is None else min(r1, r2))
        return dict(ratio=damp * elastic / d_ref, delta=damp * elastic, elastic=elastic, kind=kind, m_eff=m_eff,
                    r_eff=r_eff, d_ref=d_ref, damping_factor=damp, speed=v)

    worst = {"ratio": -1.0}
    for a in grains:
        for ra in a.radii:
            cands = [estimate("grain-wall", a.mass, mat.e_star_wall, ra, None)]
            cands += [estimate("grain-glued grain", a.mass, mat.e_star, ra, rg) for rg in glued]
            cands += [
                estimate("grain-grain", a.mass * b.mass / (a.mass + b.mass), mat.e_star, ra, rb)
                for b in grains
                for rb in b.radii
            ]
            for c in cands:
                if c["ratio"] > worst["ratio"]:
                    worst = c
    p = scene.particles
    m_mean = float(np.mean([gr.mass for gr in grains]))
    if p.is_clump:
        r_typ = max(max(gr.radii) for gr in grains)
    else:
        r_typ = 0.5 * p.diameter
        m_mean = mat.density * math.pi / 6 * p.diameter**3
    typical = estimate("grain-grain (equal grains)", 0.5 * m_mean, mat.e_star, r_typ, r_typ)
    return {"typical": typical, "worst": worst}


# ---------------------------------------------------------------------------------- layout


def initial_overlaps(scene: Scene, lay) -> dict:
    """Overlaps present in an initial layout (free spheres with free or glued spheres and with the
    bottom and side wall): largest overlap / d, contacts, stored elastic energy (J)."""
    from scipy.spatial import cKDTree

    from .grains import material_of

    out = {"max_ratio": 0.0, "pairs": 0, "energy": 0.0}
    if lay.bodies is not None or len(lay.x) == 0:
        return out  # clumps are placed without any overlap by construction (fill_cylinder_clumps)
    mat = material_of(scene)
    x, r, free = lay.x, lay.radius, lay.free
    pairs = cKDTree(x).query_pairs(2 * float(r.max()), output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        keep = free[i] | free[j]
        i, j = i[keep], j[keep]
        delta = r[i] + r[j] - np.linalg.norm(x[i] - x[j], axis=1)
        hit = delta > 0
        i, j, delta = i[hit], j[hit], delta[hit]
        if len(delta):
            out["pairs"] = int(len(delta))
            out["max_ratio"] = float(np.max(delta / (2 * np.minimum(r[i], r[j]))))
            out["energy"] += float(np.sum(hertz_energy(mat.e_star, r[i] * r[j] / (r[i] + r[j]), delta)))
    xf, rf = x[free], r[free]
    r_c = 0.5 * scene.geometry.container_diameter
    for delta in (rf - xf[:, 2], np.hypot(xf[:, 0], xf[:, 1]) + rf - r_c):
        hit = delta > 0
        if np.any(hit):
            out["pairs"] += int(np.sum(hit))
            out["max_ratio"] = max(out["max_ratio"], float(np.max(delta[hit] / (2 * rf[hit]))))
            out["energy"] += float(np.sum(hertz_energy(mat.e_star_wall, rf[hit], delta[hit])))
    return out


# ---------------------------------------------------------------------------------- the checks


def check_scene(scene: Scene, *, timestep: contact.TimeStep, fill_height: float, layout=None, templates=None) -> Report:
    """Every pre-run check of a scene; `layout` (simulation.Layout) adds the initial-overlap checks."""
    rep = Report()
    est = rep.estimates
    add = rep.findings.append
    mat = scene.material
    g = scene.geometry
    guard = scene.run.guard
    limit = guard.max_overlap
    d = scene.particles.diameter
    grav = abs(scene.run.gravity)
    v_char = timestep.v_char
    rim = abs(scene.drive.omega) * 0.5 * g.disc_diameter
    est.update(v_char=v_char, rim_speed=rim, dt=timestep.dt, fill_height=fill_height)
    grains = _free_grains(scene, templates)
    m_grain = float(np.mean([gr.mass for gr in grains]))

    # 4. the guard's own speed limit
    v_guard = guard_speed(scene, v_char)
    est["guard_speed"] = v_guard
    if guard.max_speed is not None and guard.max_speed <= v_char:
        add(Finding(
            "guard", REFUSE, "run.guard.max_speed", guard.max_speed, v_char, "m/s",
            f"run.guard.max_speed = {guard.max_speed:.3g} m/s is not above the characteristic speed "
            f"{v_char:.3g} m/s (disc rim speed or free fall from the top of the cloud), so the guard would stop "
            f"healthy grains; give run.guard.max_speed > {v_char:.3g} m/s or remove it (default 20 x {v_char:.3g} m/s)",
        ))

    # 3. initial overlaps (needs the layout)
    v_coll = v_char
    if layout is not None:
        ini = initial_overlaps(scene, layout)
        est["initial_overlap_max"] = ini["max_ratio"]
        est["initial_overlap_contacts"] = ini["pairs"]
        est["initial_elastic_energy_J"] = ini["energy"]
        key = "fill.initial_overlap"
        asked = scene.fill.initial_overlap
        if ini["max_ratio"] >= limit:
            add(Finding(
                "initial", REFUSE, key, ini["max_ratio"], limit, "of d",
                f"the initial layout has overlaps up to {ini['max_ratio']:.3f} d (fill.initial_overlap = {asked}), "
                f"at or above run.guard.max_overlap = {limit}: the guard would stop the run at its first check; "
                f"give fill.initial_overlap < {limit} (fraction of d) or raise run.guard.max_overlap (fraction of d, at most 1)",
            ))
        n_free = int(np.sum(layout.free)) if layout.bodies is None else len(layout.bodies.x)
        if ini["energy"] > 0 and n_free:
            lift = n_free * m_grain * grav * max(layout.container_height - layout.cloud_top, 0.0)
            est["initial_energy_over_lift"] = ini["energy"] / lift if lift > 0 else math.inf
            v_rel = math.sqrt(2 * ini["energy"] / (n_free * m_grain))
            est["release_speed"] = v_rel
            v_coll = max(v_coll, v_rel)
            if ini["energy"] > lift:
                ok = _overlap_at_lift(scene, layout, asked, ini["energy"], n_free * m_grain * grav) if asked > 0 else 0.0
                fix = f"give fill.initial_overlap <= {ok:.3g} (fraction of d), or " if asked > 0 else ""
                need = layout.cloud_top + ini["energy"] / (n_free * m_grain * grav)
                add(Finding(
                    "initial", REFUSE, key, ini["energy"], lift, "J",
                    f"the initial overlaps (up to {ini['max_ratio']:.3f} d, fill.initial_overlap = {asked}) store "
                    f"{ini['energy']:.3e} J of elastic energy, more than the {lift:.3e} J that lift all {n_free} grains "
                    f"from the top of the cloud (z = {layout.cloud_top:.4g} m) over the side wall "
                    f"(geometry.container_height = {layout.container_height:.4g} m): released, it would throw grains "
                    f"out of the cell; {fix}raise geometry.container_height to at least {up(need)} m",
                ))
            if v_rel > v_guard:
                add(Finding(
                    "initial", REFUSE, key, v_rel, v_guard, "m/s",
                    f"the initial overlaps release their elastic energy as a mean speed of {v_rel:.3g} m/s, above the "
                    f"guard's speed limit {v_guard:.3g} m/s (run.guard.max_speed): lower fill.initial_overlap "
                    f"(now {asked}, fraction of d) or raise run.guard.max_speed (m/s)",
                ))
            if v_rel > v_char:
                from .grains import material_of

                m_small = min(gr.mass for gr in grains)
                r_small = min(min(gr.radii) for gr in grains)
                t_c = contact.hertz_contact_time(material_of(scene).e_star, 0.5 * r_small, 0.5 * m_small, v_rel)
                bound = contact.STABLE_FRACTION * min(t_c, timestep.rayleigh_time)
                est["release_contact_time"] = t_c
                if timestep.dt > bound:
                    fix = (f"give run.dt <= {down(bound, 4)} s" if timestep.by_hand else
                           f"lower run.dt_fraction to {down(timestep.fraction * bound / timestep.dt)}")
                    add(Finding(
                        "initial", REFUSE, "run.dt" if timestep.by_hand else "run.dt_fraction", timestep.dt, bound, "s",
                        f"at the release speed {v_rel:.3g} m/s of the initial overlaps the Hertz contact time is "
                        f"{t_c:.3e} s, so dt = {timestep.dt:.3e} s exceeds the stable bound {bound:.3e} s "
                        f"(= {contact.STABLE_FRACTION} x min(t_c, t_R)); {fix} or lower fill.initial_overlap",
                    ))

    # 1. collision overlap at the characteristic (or release) speed
    coll = collision_overlaps(scene, v_coll, templates)
    typ, worst = coll["typical"], coll["worst"]
    est.update(collision_overlap_typical=typ["ratio"], collision_overlap_worst=worst["ratio"],
               collision_worst_contact=worst["kind"], collision_speed=v_coll)

    def describe(c: dict) -> str:
        return (f"a head-on {c['kind']} impact at {c['speed']:.3g} m/s (m* = {c['m_eff']:.3g} kg, R* = {c['r_eff']:.3g} m) "
                f"overlaps by {c['ratio']:.3f} of the diameter the guard uses ({c['delta']:.3g} m: Hertz "
                f"(15 m* v^2 / (16 E* sqrt(R*)))^(2/5) x {c['damping_factor']:.3f} for the dashpot of "
                f"material.restitution = {mat.restitution})")

    def fixes(c: dict) -> str:
        e_need = mat.youngs_modulus * (c["ratio"] / limit) ** 2.5  # delta ~ E*^(-2/5)
        v_ok = v_coll * (limit / c["ratio"]) ** 1.25  # delta ~ v^(4/5)
        return (f"raise material.youngs_modulus to at least {up(e_need)} Pa, bring the impact speed below {down(v_ok)} m/s "
                f"(a lower cloud: fill.insert_packing_fraction up to 0.35 or fill.method: lattice; drive.omega, rad/s), "
                f"or raise run.guard.max_overlap (fraction of d, at most 1)")

    if typ["ratio"] > limit:
        add(Finding(
            "collision", REFUSE, "material.youngs_modulus", typ["ratio"], limit, "of d",
            describe(typ) + f", above run.guard.max_overlap = {limit}: grains landing on the pile at this speed "
            f"would stop the run; " + fixes(typ),
        ))
    elif worst["ratio"] > limit:
        add(Finding(
            "collision", WARN, "material.youngs_modulus", worst["ratio"], limit, "of d",
            describe(worst) + f" (the worst case; a landing of equal grains: {typ['ratio']:.3f}), above "
            f"run.guard.max_overlap = {limit}: such an impact would stop the run; to be safe, " + fixes(worst),
        ))

    # 6. frictional jam at the split (spheres)
    mu_jam = split_jam_friction(scene)
    if mu_jam is not None:
        est["split_jam_friction"] = mu_jam
        if mat.friction >= mu_jam and mat.wall_friction >= mu_jam:
            add(Finding(
                "jam", REFUSE, "material.friction", min(mat.friction, mat.wall_friction), mu_jam, "1",
                f"material.friction = {mat.friction} and material.wall_friction = {mat.wall_friction} are both at least "
                f"{mu_jam:.3f} = tan(45 deg - theta/2): a free grain on the ring next to the split, pushed by a glued disc "
                f"grain, can neither slide nor roll away (static balance of both frictional contacts), so the disc "
                f"drives into it and the overlap grows until the guard stops the run (seen with mu = 1 in "
                f"scenes/stress/j_mu1.yaml); give material.friction or material.wall_friction below {mu_jam:.3f}, "
                f"or geometry.disc_roughness: smooth",
            ))

    # 2. static overlap at the bottom of the bed
    from .grains import material_of

    m = material_of(scene)
    e_star = min(m.e_star, m.e_star_wall)
    phi = scene.fill.packing_fraction
    pressure = phi * mat.density * grav * fill_height
    f_mean = math.pi * d * d * pressure / (CONTACTS_PER_GRAIN * phi)
    r_small = min(min(gr.radii) for gr in grains)
    r_eff = 0.5 * r_small  # two of the smallest spheres (softest contact)
    d_ref = guard_diameter(scene, r_small)
    mean_ov = hertz_static_overlap(f_mean, e_star, r_eff) / d_ref
    max_ov = hertz_static_overlap(FORCE_TAIL * f_mean, e_star, r_eff) / d_ref
    est.update(bottom_pressure_Pa=pressure, static_overlap_mean=mean_ov, static_overlap_max=max_ov)
    if max_ov > limit:
        e_need = mat.youngs_modulus * (max_ov / limit) ** 1.5
        add(Finding(
            "static", REFUSE, "material.youngs_modulus", max_ov, limit, "of d",
            f"under the weight of the bed (H = {fill_height:.4g} m, bottom pressure at most phi rho g H = {pressure:.3g} Pa) "
            f"the largest contact forces ({FORCE_TAIL:g} x the mean {f_mean:.3g} N) overlap by {max_ov:.3f} d, above "
            f"run.guard.max_overlap = {limit}: the settled bed would trip the guard; raise material.youngs_modulus to at "
            f"least {up(e_need)} Pa, lower the bed (geometry.fill_height or .particle_count) or raise run.guard.max_overlap",
        ))
    elif mean_ov > STATIC_WARN:
        add(Finding(
            "static", WARN, "material.youngs_modulus", mean_ov, STATIC_WARN, "of d",
            f"the mean contact overlap at the bottom of the bed is {mean_ov:.3f} d (pressure {pressure:.3g} Pa): the bed "
            f"is compressed by about that fraction per layer; a material.youngs_modulus of "
            f"{mat.youngs_modulus * (mean_ov / STATIC_WARN) ** 1.5:.3g} Pa brings it to {STATIC_WARN:g} d",
        ))

    # 5. float32 resolution of the state (two-float positions: the low part's spacing)
    r_c = 0.5 * g.container_diameter
    ulp_r = ulp32(r_c)
    lo_ulp = ulp_r * 2.0**-LO_BITS
    dt = timestep.dt
    if scene.drive.omega != 0:
        per_step = rim * dt / lo_ulp
        est["rim_step_ulp"] = rim * dt / ulp_r  # in spacings of the float32 coordinates (kernels' x)
        est["rim_step_lo_ulp"] = per_step  # in spacings of the low part
        if per_step < ULP_REFUSE:
            add(Finding(
                "float32", REFUSE, "drive.omega", rim * dt, ULP_REFUSE * lo_ulp, "m",
                f"the disc rim advances {rim * dt:.3g} m per step (Omega R_p dt), less than half the spacing of the "
                f"positions' low part at R_c ({lo_ulp:.3g} m = 2^-{LO_BITS} x the float32 spacing {ulp_r:.3g} m): no free "
                f"grain can follow the disc; raise drive.omega (rad/s) to at least "
                f"{up(abs(scene.drive.omega) * ULP_REFUSE / per_step)} or run.dt_fraction (at most 0.2)",
            ))
        elif per_step < ULP_WARN:
            add(Finding(
                "float32", WARN, "drive.omega", per_step, ULP_WARN, "ulp",
                f"the disc rim advances only {per_step:.2f} spacings of the positions' low part per step "
                f"({rim * dt:.3g} m of {lo_ulp:.3g} m): grain displacements per step are rounded by up to "
                f"{50 / per_step:.0f}% at the rim speed and more below it (drive.omega >= "
                f"{abs(scene.drive.omega) * ULP_WARN / per_step:.3g} rad/s avoids it)",
            ))
    top = max(r_c, layout.cloud_top if layout is not None else fill_height)
    st_ulp = mean_ov * d_ref / ulp32(top)
    est["static_overlap_ulp"] = st_ulp
    if st_ulp < STATIC_ULP_WARN:
        add(Finding(
            "float32", WARN, "material.youngs_modulus", st_ulp, STATIC_ULP_WARN, "ulp",
            f"the mean static overlap ({mean_ov * d_ref:.3g} m) is only {st_ulp:.1f} float32 spacings of the "
            f"coordinates ({ulp32(top):.3g} m): contact forces are resolved to about {150 / st_ulp:.0f}%",
        ))
    return rep


def _overlap_at_lift(scene: Scene, lay, asked: float, energy: float, weight: float) -> float:
    """The largest fill.initial_overlap (3 significant digits) whose layout stores at most the
    lift energy. First guess: U ~ overlap^(5/2) with the lattice's height scaled by its pitch
    d (1 - overlap) (a smaller overlap raises the cloud and lowers the lift energy weight (H_c -
    z_top)); the contacts with the walls and the jitter make U deviate from that scaling by ~1%,
    so each guess is checked on its rebuilt layout and lowered until it holds."""
    from scipy.optimize import brentq

    z_lo = float(np.min(lay.x[lay.free, 2])) if np.any(lay.free) else 0.0
    span = lay.cloud_top - z_lo

    def excess(ov):
        top = z_lo + span * (1 - ov) / (1 - asked)
        return energy * (ov / asked) ** 2.5 - weight * max(lay.container_height - top, 0.0)

    if not excess(0.0) < 0 < excess(asked):
        return 0.0
    ok = float(down(brentq(excess, 0.0, asked)))
    build_layout = lay.rebuild
    if build_layout is None:  # a layout restored from a checkpoint: the scaling guess only
        return ok
    for _ in range(8):
        sc = scene.model_copy(deep=True)
        sc.fill.initial_overlap = ok
        lay2 = build_layout(sc)
        u2 = initial_overlaps(sc, lay2)["energy"]
        lift2 = weight * max(lay2.container_height - lay2.cloud_top, 0.0)
        if u2 <= lift2:
            return ok
        ok = float(down(ok * min((lift2 / u2) ** 0.4, 0.999)))
    return ok


def check_layout(scene: Scene, lay, timestep: contact.TimeStep) -> Report:
    """The checks for a scene and its built layout (simulation.layout, which sets its nominal
    fill height), as `validate --build` makes them."""
    return check_scene(scene, timestep=timestep, fill_height=lay.fill_height, layout=lay)


def check_simulation(sim) -> Report:
    """The checks for a built simulation.Simulation (its layout, time step and fill height)."""
    return check_scene(sim.scene, timestep=sim.timestep, fill_height=sim.fill_height, layout=sim.layout, templates=sim.templates)


def preflight(sim) -> Report:
    """What Runner does before the first step: run the checks, print the warnings, refuse
    (StabilityError, a SetupError) if any check refuses."""
    rep = check_simulation(sim)
    for f in rep.warnings:
        print(f"warning: {f.check}: {f.message}")
    rep.raise_if_refused()
    return rep
