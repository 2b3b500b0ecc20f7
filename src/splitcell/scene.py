"""Scene files: the validated configuration of one run.

A scene is a YAML file. Every physical quantity is in SI units (metres, kilograms, seconds,
pascals, radians). Unknown keys are errors. `load_scene` reports *every* problem at once, each
with its key path, the offending value, what is allowed and the line in the YAML file.
"""

from __future__ import annotations

import copy
import enum
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
DtFraction = Annotated[float, Field(gt=0.0, le=0.2)]  # a time step as a fraction of min(t_c, t_R)


class _Strict(BaseModel):
    # allow_inf_nan=False: every number of a scene is finite (.inf and .nan are refused with the key path)
    model_config = ConfigDict(extra="forbid", validate_default=True, use_enum_values=False, allow_inf_nan=False)


class Roughness(str, enum.Enum):
    """How a bottom surface grips the grains."""

    glued = "glued"  # a layer of grains glued to the surface, moving with it (as in the experiment)
    smooth = "smooth"  # the bare frictional mesh


class ExtraWall(_Strict):
    """A static wall mesh read from an STL file (metres after `scale`)."""

    stl: str = Field(description="path to an STL file, relative to the scene file")
    scale: PositiveFloat = Field(1.0, description="factor applied to the STL coordinates to get metres")
    offset: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="translation after scaling, m")
    closed: bool = Field(
        True, description="true: a solid obstacle, the mesh must be watertight and manifold (the fill keeps its inside "
        "clear); false: an open surface (a baffle)"
    )


class CouetteCell(_Strict):
    """Plane Couette cell (the paper's simulations): a box periodic along x (flow) and y
    (vorticity) between two rough plates normal to z (layers of glued spheres of diameter d). The
    bottom plate moves at -V along x, the top plate at +V and, having a finite mass, is
    servo-controlled along z to the normal pressure P (docs/physics.md). Nominal shear rate
    2 V / h, inertial number I = (2 V / h) d sqrt(rho / P)."""

    length: PositiveFloat = Field(description="L_x, periodic length along the flow direction x, m")
    width: PositiveFloat = Field(description="L_y, periodic length along the vorticity direction y, m")
    gap: PositiveFloat | None = Field(
        None,
        description="h, nominal gap between the plates' surfaces, m; converted to a grain count with fill.packing_fraction "
        "(or give geometry.particle_count); the actual gap follows from the pressure",
    )
    pressure: PositiveFloat = Field(description="P, target normal pressure on the top plate, Pa")
    wall_speed: PositiveFloat | None = Field(
        None, description="V, speed of each plate along x, m/s (top +V, bottom -V); or give inertial_number"
    )
    inertial_number: Annotated[float, Field(gt=0.0, le=1.0)] | None = Field(
        None, description="target I = (2 V / h) d sqrt(rho / P) with the nominal gap h; sets V (instead of wall_speed)"
    )
    plate_mass: PositiveFloat | None = Field(None, description="mass M of the top plate, kg (default: the total mass of the free grains)")
    plate_damping: NonNegFloat = Field(
        0.0, description="servo damping rate c, 1/s: the plate feels -M c v_z besides the grains and the pressure"
    )
    plate_max_speed: PositiveFloat | None = Field(
        None,
        description="limit of the top plate's z speed, m/s (default 0.15 sqrt(P / rho)); it caps the compression after "
        "the fill, and the summary counts the steps at which it acted during the drive",
    )
    plate_packing: Literal["hexagonal", "random"] = Field(
        "hexagonal",
        description="the plates' glued layer: hexagonal (spacing plate_pitch d, stretched to tile the box) or random "
        "(random sequential addition, saturated: centres at least plate_pitch d apart and no point of the plate farther "
        "than plate_pitch d from a centre; deep, irregular hollows)",
    )
    plate_pitch: Annotated[float, Field(ge=0.9, le=1.5)] = Field(
        1.0, description="spacing of the plates' glued spheres, in grain diameters d (hexagonal: the lattice spacing; "
        "random: the least distance between centres, at most 0.94 so that no grain fits through)"
    )
    plate_bumps: NonNegFloat = Field(
        0.0, description="spacing, in d, of a sparse second layer of glued spheres (diameter d) resting on the first, "
        "random and saturated at that least spacing (0: none; e.g. 2: bumps about d high, a grain's width apart)"
    )
    plate_jitter: Annotated[float, Field(ge=0.0, le=0.5)] = Field(
        0.1, description="random displacement of each glued plate sphere normal to the plate, in d (roughness)"
    )

    @model_validator(mode="after")
    def _check(self) -> CouetteCell:
        if (self.wall_speed is None) == (self.inertial_number is None):
            raise ValueError("give exactly one of geometry.couette.wall_speed (m/s) or geometry.couette.inertial_number")
        if 0.0 < self.plate_bumps < 1.5:
            raise ValueError(f"geometry.couette.plate_bumps = {self.plate_bumps}: give 0 (none) or a spacing of at least 1.5 d")
        if self.plate_packing == "random" and self.plate_pitch > 0.94:
            raise ValueError(
                f"geometry.couette.plate_pitch = {self.plate_pitch} with plate_packing: random: a saturated random layer "
                "leaves holes up to plate_pitch d wide, through which a grain of width d could pass; give at most 0.94"
            )
        return self


class Geometry(_Strict):
    """The cell. split_bottom: a static container (side wall and bottom ring from D_p to D_c) and a
    rotating disc of diameter D_p at the bottom, all centred on the z axis with the bottom at z = 0.
    couette: the plane Couette cell of geometry.couette."""

    cell: Literal["split_bottom", "couette"] = Field(
        "split_bottom", description="split_bottom (the experiment's cell) or couette (the paper's simulation setup)"
    )
    couette: CouetteCell | None = Field(None, description="the plane Couette cell (cell: couette)")
    container_diameter: PositiveFloat | None = Field(None, description="D_c, inner diameter of the container, m (split_bottom)")
    disc_diameter: PositiveFloat | None = Field(None, description="D_p, diameter of the rotating bottom disc, m (split_bottom)")
    container_height: PositiveFloat | None = Field(
        None, description="height of the side wall, m (default: 3 x the fill height, at least 10 d)"
    )
    fill_height: PositiveFloat | None = Field(
        None, description="H, settled fill height, m; converted to a particle count with fill.packing_fraction"
    )
    particle_count: Annotated[int, Field(gt=0)] | None = Field(None, description="number of free grains (instead of H)")
    wall_segments: Annotated[int, Field(ge=12, le=4096)] = Field(
        128, description="facets around the circumference of the cylinder meshes"
    )
    disc_roughness: Roughness = Field(Roughness.glued, description="glued (grains fixed on the disc) or smooth")
    ring_roughness: Roughness = Field(Roughness.smooth, description="glued or smooth static bottom ring")
    glued_packing: Literal["random", "hexagonal"] = Field(
        "random",
        description="glued layer: random (area fraction glued_fraction), or a dense hexagonal layer of grains of diameter d with no gaps a free grain can sink into",
    )
    glued_fraction: Annotated[float, Field(gt=0.1, le=0.9)] = Field(
        0.55, description="area fraction covered by glued grains when glued_packing is random (seeded; RSA reaches ~0.54)"
    )
    ring_glue_clearance: Annotated[float, Field(ge=0.0, le=10.0)] = Field(
        1.0, description="bare band next to the split on a glued ring, in grain diameters d"
    )
    extra_walls: list[ExtraWall] = Field(default_factory=list, description="additional static STL walls")

    @model_validator(mode="after")
    def _check(self) -> Geometry:
        bad = not_applicable(self)
        if bad:
            raise ValueError("; ".join(bad))
        if self.cell == "couette":
            if self.couette is None:
                raise ValueError("cell: couette needs the geometry.couette section (length, width, gap, pressure, wall_speed or inertial_number)")
            given = [k for k in ("container_diameter", "disc_diameter", "fill_height") if getattr(self, k) is not None]
            if given:
                raise ValueError(
                    f"geometry.{given[0]} belongs to the split-bottom cell; with cell: couette give the box in "
                    "geometry.couette (length, width, gap) and remove it"
                )
            if (self.couette.gap is None) == (self.particle_count is None):
                raise ValueError("give exactly one of geometry.couette.gap (m) or geometry.particle_count")
            return self
        if self.couette is not None:
            raise ValueError("geometry.couette is for cell: couette; set geometry.cell: couette or remove the section")
        missing = [k for k in ("container_diameter", "disc_diameter") if getattr(self, k) is None]
        if missing:
            raise ValueError(f"the split-bottom cell needs geometry.{missing[0]} (m)")
        if (self.fill_height is None) == (self.particle_count is None):
            raise ValueError("give exactly one of geometry.fill_height (m) or geometry.particle_count")
        if self.disc_diameter >= self.container_diameter:
            raise ValueError(
                f"disc_diameter ({self.disc_diameter} m) must be smaller than container_diameter "
                f"({self.container_diameter} m): the static ring lies between them"
            )
        return self


class Material(_Strict):
    """Grain material and contact law parameters (Hertz-Mindlin with Coulomb friction)."""

    density: PositiveFloat = Field(description="grain density rho, kg/m^3")
    youngs_modulus: PositiveFloat = Field(description="Young's modulus E of the grains, Pa")
    poisson_ratio: Annotated[float, Field(ge=0.0, lt=0.5)] = Field(description="Poisson ratio nu of the grains")
    restitution: Annotated[float, Field(ge=0.05, le=1.0)] = Field(
        description="normal coefficient of restitution e of a head-on collision (0.05..1)"
    )
    friction: NonNegFloat = Field(description="grain-grain sliding friction coefficient mu")
    wall_friction: NonNegFloat = Field(description="grain-wall sliding friction coefficient")
    wall_youngs_modulus: PositiveFloat | None = Field(None, description="E of the walls, Pa (default: grains')")
    wall_poisson_ratio: Annotated[float, Field(ge=0.0, lt=0.5)] | None = Field(
        None, description="nu of the walls (default: grains')"
    )


class SizeDistribution(str, enum.Enum):
    mono = "mono"
    uniform = "uniform"  # diameters uniform in [d (1 - width), d (1 + width)]
    normal = "normal"  # Gaussian of relative standard deviation `width`, clipped at +-2.5 sigma
    lognormal = "lognormal"  # log-normal with median d and sigma of ln(d) = `width`, clipped at +-2.5 sigma


class Shape(str, enum.Enum):
    """Grain shape class; every class but sphere is a rigid clump of overlapping spheres."""

    sphere = "sphere"
    rice = "rice"  # spheres inscribed in a prolate spheroid of length L and width d
    cylinder = "cylinder"  # equal spheres: a spherocylinder (flat ends as hemispherical caps)
    peg = "peg"  # a cylinder with end spheres of 0.7 d: chamfered ends
    chain = "chain"  # the paper's simulation grains: random overlap 30-70%, random sphere count
    custom = "custom"  # member spheres given by offsets and radii


class CustomShape(_Strict):
    """Member spheres of a custom clump, in any frame (moved to the centre of mass and principal axes)."""

    offsets: list[tuple[float, float, float]] = Field(description="member sphere centres, m")
    radii: list[PositiveFloat] = Field(description="member sphere radii, m")

    @model_validator(mode="after")
    def _check(self) -> CustomShape:
        if len(self.offsets) != len(self.radii) or not self.radii:
            raise ValueError(f"custom shape needs as many offsets as radii (got {len(self.offsets)} and {len(self.radii)})")
        return self


class Particles(_Strict):
    """The grains: spheres with a size distribution, or elongated grains (clumps) of one shape."""

    shape: Shape = Field(Shape.sphere, description="grain shape class")
    diameter: PositiveFloat = Field(description="grain diameter d (mean or median for spheres; width for clumps), m")
    aspect_ratio: Annotated[float, Field(ge=1.0, le=20.0)] | None = Field(
        None, description="L/d, length over diameter, for rice, cylinder, peg and chain"
    )
    templates: Annotated[int, Field(ge=1, le=1024)] = Field(
        32, description="number of random shape variants (chain only; other classes have one)"
    )
    custom: CustomShape | None = Field(None, description="member spheres of a custom shape")
    distribution: SizeDistribution = Field(SizeDistribution.mono, description="size distribution (spheres)")
    width: Annotated[float, Field(ge=0.0, lt=0.9)] = Field(0.0, description="relative width of the distribution")

    @model_validator(mode="after")
    def _check(self) -> Particles:
        bad = not_applicable(self)
        if bad:
            raise ValueError("; ".join(bad))
        if self.distribution != SizeDistribution.mono and self.width == 0.0:
            raise ValueError(f"distribution '{self.distribution.value}' needs particles.width > 0")
        if self.shape in (Shape.rice, Shape.cylinder, Shape.peg, Shape.chain) and self.aspect_ratio is None:
            raise ValueError(f"shape '{self.shape.value}' needs particles.aspect_ratio (L/d)")
        if self.shape == Shape.custom and self.custom is None:
            raise ValueError("shape 'custom' needs particles.custom.offsets and .radii")
        if self.shape != Shape.sphere and self.distribution != SizeDistribution.mono:
            raise ValueError("elongated grains are monodisperse: set particles.distribution: mono")
        return self

    @property
    def is_clump(self) -> bool:
        return self.shape != Shape.sphere


class FillMethod(str, enum.Enum):
    lattice = "lattice"  # jittered cubic lattice in the cell above the bottom, shuffled sizes: fast, O(N)
    hexagonal = "hexagonal"  # jittered face-centred cubic stacking of triangular layers: starts dense
    random = "random"  # random sequential addition (uniform random positions, no overlaps)


ISOTROPIC_GRAVITY_MIN = 0.1  # m/s^2: fill.orientation: isotropic needs |run.gravity| at least this (1% of Earth's)
ISOTROPY_TOLERANCE = 0.1  # fill.isotropy_tolerance's default: max |eigenvalue of T| <= 0.1 + 3/sqrt(N) at the start


class Fill(_Strict):
    """Random non-overlapping insertion, then settling under gravity."""

    method: FillMethod = Field(FillMethod.random, description="insertion method")
    seed: Annotated[int, Field(ge=0)] = Field(0, description="random seed (positions, sizes, glued grains)")
    packing_fraction: Annotated[float, Field(gt=0.3, lt=0.75)] = Field(
        0.6, description="assumed settled packing fraction, used to turn fill_height into a particle count"
    )
    insert_packing_fraction: Annotated[float, Field(gt=0.01, le=0.35)] = Field(
        0.25, description="packing fraction of the loose inserted cloud (random method)"
    )
    settle_energy: PositiveFloat = Field(
        1e-4,
        description="settling ends when the mean kinetic energy per grain falls below this fraction of m g d",
    )
    settle_max_time: PositiveFloat = Field(2.0, description="longest settling time, s (a warning if reached)")
    initial_overlap: Annotated[float, Field(ge=0.0, lt=0.5)] = Field(
        0.0,
        description="spheres only, with method lattice: lattice pitch d_max (1 - initial_overlap), so neighbours "
        "start overlapping by this fraction of d (a stress test; 0: no overlap)",
    )
    orientation: Literal["poured", "isotropic"] = Field(
        "poured",
        description="initial orientations of elongated grains: poured (inserted at random orientations and let fall "
        "with friction: rods come to lie flat, <l_z^2> well below 1/3) or isotropic (a frictionless compaction under "
        "gravity with the clumps' rotation frozen keeps the inserted, uniform orientations; then friction and "
        "rotation are switched on and the bed settles again; docs/physics.md). Spheres have no axis: isotropic gives "
        "them the same frictionless compaction, so a sphere reference is prepared as its elongated samples",
    )
    compaction_time: PositiveFloat | None = Field(
        None, description="orientation: isotropic: length of the frictionless compaction, s (default 2 x the free-fall "
        "time of the inserted cloud: the fall, then as long again for the frictionless bed to pack, at most "
        "fill.settle_max_time); it ends earlier when the kinetic energy meets the settle criterion. Isotropic needs "
        f"abs(run.gravity) >= {ISOTROPIC_GRAVITY_MIN} m/s^2"
    )
    compaction_rotation: Literal["frozen", "free"] = Field(
        "frozen", description="orientation: isotropic: the clumps' rotation during the frictionless compaction. frozen "
        "(their inertia x 1e20: the inserted uniform orientations are kept exactly, but rods that cannot turn pack "
        "loosely) or free (they turn while frictionless: a denser bed, whose orientations may drift from isotropic; "
        "the drift is recorded and bounded by fill.isotropy_tolerance). Spheres: no difference"
    )
    compaction_dt_fraction: DtFraction | None = Field(
        None, description="orientation: isotropic: the time step of the frictionless compaction and its taps, as a "
        "fraction of min(Hertz contact time t_c, Rayleigh time t_R) like run.dt_fraction (dimensionless, > 0, at most "
        "0.2; the compaction's dt in s is this x min(t_c, t_R), recorded in summary.json compaction.dt_s). A "
        "cost-saving choice: friction is off and the rotation frozen while compacting, so only the normal contact "
        "must be resolved. null: the run's own dt (run.dt_fraction, or run.dt where given). The settling with "
        "friction and the drive keep the run's dt"
    )
    compaction_taps: Annotated[int, Field(ge=0)] = Field(
        0, description="orientation: isotropic: taps after the frictionless compaction (0: none). A tap gives every "
        "free grain an upward velocity sqrt(2 g A) (A = fill.tap_height) and lets the bed fly and land for "
        "4 sqrt(2 g A) / g (the flight, then as long again), still frictionless and with the compaction's rotation: "
        "with frozen rotation a densification that does not orient the grains"
    )
    tap_height: PositiveFloat = Field(
        0.5, description="compaction_taps: the height A of a tap's free flight, in grain diameters d (A = tap_height d)"
    )
    isotropy_tolerance: NonNegFloat | None = Field(
        ISOTROPY_TOLERANCE, description="orientation: isotropic, elongated grains: the bound on the start's order. "
        "The largest eigenvalue magnitude of the order tensor T = 3/2 (<l l> - I/3) of the N clumps' axes, after the "
        "compaction and at the drive's start, must not exceed isotropy_tolerance + 3 / sqrt(N) (3 / sqrt(N): an "
        "isotropic sample's own scatter, entries of T scatter by 0.45 / sqrt(N)); the run is refused otherwise. "
        "null: recorded only, never refused"
    )

    @model_validator(mode="after")
    def _check(self) -> Fill:
        # fill.compaction_time against the orientation: checked by Scene (a preparation block may set it)
        if self.initial_overlap > 0 and self.method != FillMethod.lattice:
            raise ValueError(
                f"fill.initial_overlap = {self.initial_overlap} needs fill.method: lattice (the random fill never overlaps)"
            )
        return self


DEFAULT_RAMP_ANGLE = 0.05  # rad: the disc angle covered during the ramp when preparation gives neither ramp key



def _refuse_compaction_keys(block, name: str, orientation_key: str, fix: str) -> None:
    """ValueError for the first compaction key of `block` (fill or preparation) set away from its
    default while the orientation is poured: those keys act only on the isotropic compaction."""
    shown = {
        "compaction_time": lambda v: f"{v} s" if v is not None else None,
        "compaction_dt_fraction": lambda v: f"{v}" if v is not None else None,
        "compaction_taps": lambda v: f"{v}" if v else None,
        "compaction_rotation": lambda v: (f"{v!r}" + (" (frozen or free)" if name == "fill" else "")) if v != "frozen" else None,
    }
    for key, text in shown.items():
        t = text(getattr(block, key))
        if t is not None:
            raise ValueError(f"{name}.{key} = {t} applies to {orientation_key}: isotropic only (a poured fill is not "
                             f"compacted); remove it or {fix}")

class Preparation(_Strict):
    """One preparation protocol, the same for every sample: insertion as a loose random cloud,
    settling under gravity until a kinetic-energy criterion, a rest, then a linear ramp of the
    disc's rate expressed as the disc angle (or the nominal strain) it covers, so that every rate
    and every sample reaches Omega after the same displacement. Given, it sets fill.orientation,
    fill.compaction_time, fill.compaction_rotation, fill.isotropy_tolerance, fill.compaction_taps,
    fill.compaction_dt_fraction, fill.tap_height, fill.insert_packing_fraction, fill.settle_energy, fill.settle_max_time, drive.start and
    drive.ramp (those keys may then be left out; given, they must agree; fill.compaction_time may give
    the compaction's length where preparation.compaction_time is left out, and likewise
    fill.compaction_dt_fraction, fill.compaction_rotation, fill.isotropy_tolerance, fill.compaction_taps and fill.tap_height). Split-bottom
    cell only."""

    orientation: Literal["poured", "isotropic"] = Field(
        "poured", description="poured (grains fall with friction: rods lie flat) or isotropic (a frictionless compaction "
        "with the clumps' rotation frozen keeps the inserted uniform orientations; spheres get the same compaction); "
        "fill.orientation"
    )
    compaction_time: PositiveFloat | None = Field(
        None, description="orientation: isotropic: length of the frictionless compaction, s (default 2 x the cloud's "
        "free-fall time; fill.compaction_time)"
    )
    compaction_rotation: Literal["frozen", "free"] = Field(
        "frozen", description="orientation: isotropic: frozen (the clumps cannot turn while compacting: orientations "
        "kept exactly, a loose bed) or free (they turn while frictionless: denser, orientations may drift, bounded by "
        "isotropy_tolerance); fill.compaction_rotation"
    )
    compaction_dt_fraction: DtFraction | None = Field(
        None, description="orientation: isotropic: the compaction's (and its taps') time step as a fraction of "
        "min(t_c, t_R), dimensionless, at most 0.2 (null: the run's dt; settling and drive keep the run's dt); "
        "fill.compaction_dt_fraction"
    )
    compaction_taps: Annotated[int, Field(ge=0)] = Field(
        0, description="orientation: isotropic: taps after the frictionless compaction, each an upward velocity "
        "sqrt(2 g tap_height d) to every grain, then flight and landing (0: none); fill.compaction_taps"
    )
    tap_height: PositiveFloat = Field(0.5, description="a tap's flight height, in grain diameters d; fill.tap_height")
    isotropy_tolerance: NonNegFloat | None = Field(
        ISOTROPY_TOLERANCE, description="orientation: isotropic: refuse a start whose order tensor's largest eigenvalue "
        "magnitude exceeds this + 3 / sqrt(N), after the compaction or at the drive's start (null: record only); "
        "fill.isotropy_tolerance"
    )
    insert_packing_fraction: Annotated[float, Field(gt=0.01, le=0.35)] = Field(
        0.15, description="packing fraction of the loose inserted cloud (the same for spheres and clumps)"
    )
    settle_energy: PositiveFloat = Field(
        1e-4, description="settled when the mean kinetic energy per grain falls below this fraction of m g d (after "
        "the free-fall time of the cloud)"
    )
    settle_max_time: PositiveFloat = Field(1.0, description="longest settling time, s (a warning if reached)")
    rest: NonNegFloat = Field(
        0.1, description="rest after the settle criterion is met, before the disc starts, s (drive.start)"
    )
    ramp_angle: NonNegFloat | None = Field(
        None, description=f"disc angle covered during the linear ramp from 0 to Omega, rad (ramp time 2 angle / "
        f"abs(Omega)); default {DEFAULT_RAMP_ANGLE} rad when ramp_strain is not given either"
    )
    ramp_strain: NonNegFloat | None = Field(
        None, description="nominal strain Omega R_p t / H covered during the ramp (instead of ramp_angle; needs "
        "geometry.fill_height): the ramp's disc angle is ramp_strain H / R_p"
    )

    @model_validator(mode="after")
    def _check(self) -> Preparation:
        if self.orientation != "isotropic":
            _refuse_compaction_keys(self, "preparation", "orientation", "set preparation.orientation: isotropic")
        if self.ramp_angle is not None and self.ramp_strain is not None:
            raise ValueError("give at most one of preparation.ramp_angle (rad) or preparation.ramp_strain (nominal "
                             "strain); remove the other")
        return self


class Drive(_Strict):
    """Rotation of the bottom disc (counterclockwise about +z for omega > 0). In the Couette cell the
    plates' speed is geometry.couette's; start and ramp apply to it."""

    omega: float | None = Field(None, description="angular velocity Omega of the disc, rad/s (split_bottom: required; couette: not used)")
    start: NonNegFloat = Field(0.0, description="delay after settling before the disc (plates) start, s")
    ramp: NonNegFloat = Field(0.0, description="linear ramp from 0 to Omega (to V), s (0: a step)")


class Duration(_Strict):
    """How long the disc is driven; give exactly one. The nominal strain is Omega R_p t / H (disc-rim
    displacement over the fill height); in the Couette cell 2 V t / h (relative plate displacement
    over the nominal gap)."""

    time: PositiveFloat | None = Field(None, description="driven time, s")
    turns: PositiveFloat | None = Field(None, description="disc revolutions")
    strain: PositiveFloat | None = Field(None, description="nominal strain Omega R_p t / H (couette: 2 V t / h)")

    @model_validator(mode="after")
    def _check(self) -> Duration:
        given = [k for k in ("time", "turns", "strain") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of run.duration.time, .turns, .strain (got {given or 'none'})")
        return self


class Guard(_Strict):
    """Run-time stability guard: the run stops, keeping the last good checkpoint, when a sphere's
    state is not finite, its overlap exceeds max_overlap x its diameter, or it moves faster than
    max_speed."""

    max_overlap: Annotated[float, Field(gt=0.0, le=1.0)] = Field(
        0.1, description="largest overlap, fraction of the sphere's diameter (of the grain width d for clump members)"
    )
    max_speed: PositiveFloat | None = Field(
        None, description="largest grain speed, m/s (default: 20 x the characteristic speed used for dt)"
    )
    every: Annotated[int, Field(ge=1)] = Field(50, description="steps between checks")


class Run(_Strict):
    """Time integration."""

    duration: Duration = Field(description="driven duration")
    dt: PositiveFloat | None = Field(None, description="time step, s (default: dt_fraction x the smaller of t_c, t_R)")
    dt_fraction: DtFraction = Field(
        0.05, description="dt as a fraction of min(Hertz contact time, Rayleigh time), at most 0.2"
    )
    gravity: float = Field(9.81, description="gravitational acceleration along -z, m/s^2")
    skin: Annotated[float, Field(gt=0.0, le=1.0)] = Field(
        0.2, description="neighbour-list skin as a fraction of the mean diameter"
    )
    guard: Guard = Field(default_factory=Guard, description="run-time stability guard")


class VtkOutput(_Strict):
    every: PositiveFloat | None = Field(None, description="simulated seconds between VTK frames (null: no VTK)")


class Hdf5Output(_Strict):
    series_every: PositiveFloat = Field(
        1e-3, description="simulated seconds between time-series rows (torque, energy, contacts, overlap)"
    )
    snapshot_every: PositiveFloat | None = Field(
        None, description="simulated seconds between full particle snapshots in the HDF5 file (null: final only)"
    )


class Outputs(_Strict):
    vtk: VtkOutput = Field(default_factory=VtkOutput)
    hdf5: Hdf5Output = Field(default_factory=Hdf5Output)
    checkpoint_every: PositiveFloat | None = Field(
        None, description="simulated seconds between checkpoints (null: at the end of each phase only)"
    )
    png: bool = Field(True, description="a picture at the end: split bottom, a top view of the surface grains (elongated grains); couette, a side view coloured by v_x")


class Bands(_Strict):
    """Radial bands at the top surface across the shear zone."""

    count: Annotated[int, Field(ge=1, le=100)] = Field(15, description="number of bands")
    width: PositiveFloat | None = Field(None, description="band width, m (default: the grain diameter d)")


class Measurements(_Strict):
    """What the run measures (docs/measurements.md). A scene without this section measures nothing
    beyond the time series; each part below is off unless given."""

    shear_zone: bool = Field(False, description="coarse-grained omega(r, z) and packing fraction; erf fits of the shear zone")
    bands: Bands | None = Field(None, description="surface shear-rate bands (needs shear_zone)")
    tracers: Annotated[float, Field(gt=0.0, le=1.0)] | None = Field(
        None, description="fraction of grains that are surface tracers (the paper: 0.06); elongated grains only"
    )
    order: bool = Field(False, description="3D order tensor of a surface and a bulk layer in the shear zone (elongated grains)")
    torque_transient: bool = Field(False, description="fit of the drive torque's relaxation after the start")
    energy_audit: bool = Field(
        False,
        description="energy bookkeeping in the contact kernels: work of the disc against dissipation and the change of kinetic, potential and elastic energy",
    )
    torque_reference: str | None = Field(
        None, description="run folder of the mustard-sphere reference, subtracted from the torque transient"
    )
    couette: bool = Field(
        False,
        description="plane Couette cell: velocity profile across the gap (linear fit, shear rate, I), theta_av, S and D "
        "of the grains in the central part of the gap, wall friction mu = shear / normal stress (docs/measurements.md)",
    )
    central_fraction: Annotated[float, Field(gt=0.0, le=1.0)] = Field(
        0.6, description="couette: fraction of the gap, centred, whose grains give theta_av, S and D (the paper: 0.6)"
    )
    sample_every: PositiveFloat | None = Field(
        None, description="simulated seconds between measurement samples (default: outputs.hdf5.series_every)"
    )
    steady_fraction: Annotated[float, Field(gt=0.0, lt=1.0)] = Field(
        0.5, description="the last fraction of the driven time taken as the steady state"
    )
    surface_depth: Annotated[float, Field(gt=0.0, le=10.0)] = Field(
        2.0, description="depth of the surface layer, in grain diameters d (the paper's X-ray: ~2 d)"
    )
    bulk_depth: Annotated[float, Field(gt=0.0, le=20.0)] = Field(
        4.0, description="thickness of the bulk layer below the surface layer, in d (the paper: ~4 d)"
    )

    @model_validator(mode="after")
    def _check(self) -> Measurements:
        if self.bands is not None and not self.shear_zone:
            raise ValueError("measurements.bands needs measurements.shear_zone: true (bands lie across the fitted zone)")
        return self

    @property
    def any(self) -> bool:
        return bool(self.shear_zone or self.bands or self.tracers or self.order or self.torque_transient or self.couette)


class Scene(_Strict):
    """One run of the split-bottom cell (or of the plane Couette cell: geometry.cell)."""

    name: str = Field(description="short name of the scene")
    description: str = Field("", description="what the scene is for")
    assumptions: list[str] = Field(default_factory=list, description="every assumption the scene makes, in words")
    device: str = Field("auto", description="auto (CUDA if present, else CPU), cpu, cuda or cuda:N")
    geometry: Geometry
    material: Material
    particles: Particles
    fill: Fill = Field(default_factory=Fill)
    preparation: Preparation | None = Field(
        None, description="the preparation protocol in one place (split_bottom): insertion, settle criterion, rest, "
        "ramp as a disc angle or strain, initial orientation; sets the matching fill and drive keys"
    )
    drive: Drive = Field(default_factory=Drive, description="the disc's rotation (split_bottom: required, with drive.omega)")
    run: Run
    outputs: Outputs = Field(default_factory=Outputs)
    measurements: Measurements = Field(default_factory=Measurements)

    @field_validator("device")
    @classmethod
    def _device(cls, v: str) -> str:
        if v in ("auto", "cpu", "cuda") or (v.startswith("cuda:") and v[5:].isdigit()):
            return v
        raise ValueError("device must be auto, cpu, cuda or cuda:N")

    @model_validator(mode="after")
    def _check(self) -> Scene:
        d = self.particles.diameter
        g = self.geometry
        orientation = self.preparation.orientation if self.preparation is not None else self.fill.orientation
        if orientation != "isotropic":
            _refuse_compaction_keys(self.fill, "fill", "fill.orientation", "set the orientation to isotropic (fill.orientation, "
                                    "or preparation.orientation where a preparation block is given)")
        if g.cell == "couette":
            return self._check_couette()
        if self.measurements.couette:
            raise ValueError("measurements.couette needs geometry.cell: couette")
        if self.drive.omega is None:
            raise ValueError("drive.omega (rad/s) is required for the split-bottom cell")
        if g.disc_diameter < 4 * d:
            raise ValueError(f"geometry.disc_diameter ({g.disc_diameter} m) must be at least 4 grain diameters ({4 * d} m)")
        if (g.container_diameter - g.disc_diameter) < 2 * d:
            raise ValueError("the static ring (container_diameter - disc_diameter)/2 must be at least one grain diameter")
        if self.run.duration.strain is not None and g.fill_height is None:
            raise ValueError("run.duration.strain needs geometry.fill_height (strain = Omega R_p t / H)")
        m = self.measurements
        if (m.tracers or m.order) and not self.particles.is_clump:
            raise ValueError("measurements.tracers and .order need elongated grains (particles.shape other than sphere)")
        if self.fill.initial_overlap > 0 and self.particles.is_clump:
            raise ValueError("fill.initial_overlap is for spheres (particles.shape: sphere); clumps are filled without overlap")
        if self.drive.omega == 0 and self.run.duration.time is None:
            raise ValueError("drive.omega is 0: give run.duration.time, since turns and strain never elapse")
        if self.preparation is not None:
            self._apply_preparation()
        if self.fill.orientation == "isotropic" and abs(self.run.gravity) < ISOTROPIC_GRAVITY_MIN:
            src = "preparation.orientation" if self.preparation is not None else "fill.orientation"
            raise ValueError(
                f"{src}: isotropic compacts the inserted cloud under gravity, but run.gravity = {self.run.gravity} m/s^2 "
                f"is below {ISOTROPIC_GRAVITY_MIN} m/s^2 in magnitude (the cloud's free-fall time sqrt(2 z_top / g) "
                "would be unbounded and the bed would never compact); give run.gravity (9.81 m/s^2 on Earth) or "
                "orientation: poured"
            )
        return self

    def _apply_preparation(self) -> None:
        """Resolve the preparation block into the fill and drive keys the run reads; a key given
        there as well must agree with it (a resolved scene, which lists both, reads back)."""
        p = self.preparation
        g = self.geometry
        omega = abs(self.drive.omega)
        if p.ramp_strain is not None:
            if g.fill_height is None:
                raise ValueError("preparation.ramp_strain needs geometry.fill_height (strain = Omega R_p t / H); give "
                                 "geometry.fill_height or the ramp as preparation.ramp_angle (rad)")
            angle = p.ramp_strain * g.fill_height / (0.5 * g.disc_diameter)
        else:
            angle = DEFAULT_RAMP_ANGLE if p.ramp_angle is None else p.ramp_angle
        ramp = 2.0 * angle / omega if omega > 0 else 0.0
        wanted = [
            (self.fill, "fill", "orientation", p.orientation, "orientation"),
            (self.fill, "fill", "compaction_time", p.compaction_time, "compaction_time"),
            (self.fill, "fill", "compaction_dt_fraction", p.compaction_dt_fraction, "compaction_dt_fraction"),
            (self.fill, "fill", "compaction_rotation", p.compaction_rotation, "compaction_rotation"),
            (self.fill, "fill", "isotropy_tolerance", p.isotropy_tolerance, "isotropy_tolerance"),
            (self.fill, "fill", "compaction_taps", p.compaction_taps, "compaction_taps"),
            (self.fill, "fill", "tap_height", p.tap_height, "tap_height"),
            (self.fill, "fill", "insert_packing_fraction", p.insert_packing_fraction, "insert_packing_fraction"),
            (self.fill, "fill", "settle_energy", p.settle_energy, "settle_energy"),
            (self.fill, "fill", "settle_max_time", p.settle_max_time, "settle_max_time"),
            (self.drive, "drive", "start", p.rest, "rest"),
            (self.drive, "drive", "ramp", ramp, "ramp_angle / ramp_strain"),
        ]
        if p.compaction_time is None and self.fill.compaction_time is not None:
            # the preparation leaves the compaction's length at its default: fill.compaction_time may give it
            wanted = [w for w in wanted if w[2] != "compaction_time"]
        if p.compaction_dt_fraction is None and self.fill.compaction_dt_fraction is not None:
            # likewise the compaction's time step: fill.compaction_dt_fraction may give it
            wanted = [w for w in wanted if w[2] != "compaction_dt_fraction"]
        for key in ("compaction_rotation", "isotropy_tolerance", "compaction_taps", "tap_height"):  # likewise: the fill key gives it where preparation does not
            if key not in p.model_fields_set and key in self.fill.model_fields_set:
                wanted = [w for w in wanted if w[2] != key]
        for model, sec, key, value, src in wanted:
            if key in model.model_fields_set and getattr(model, key) != value:
                raise ValueError(
                    f"{sec}.{key} = {getattr(model, key)!r} disagrees with preparation.{src} (which gives {value!r}): "
                    f"the preparation block defines the protocol; remove {sec}.{key}"
                )
        for model, _, key, value, _ in wanted:
            setattr(model, key, value)

    def _check_couette(self) -> Scene:
        c = self.geometry.couette
        d = self.particles.diameter
        if self.drive.omega is not None:
            raise ValueError("drive.omega is for the split-bottom cell; the Couette plates move at geometry.couette.wall_speed "
                             "(or .inertial_number): remove drive.omega")
        if self.run.duration.turns is not None:
            raise ValueError("run.duration.turns is for the split-bottom cell; give run.duration.strain (2 V t / h) or .time")
        m = self.measurements
        other = [k for k in ("shear_zone", "bands", "tracers", "order", "torque_transient", "torque_reference")
                 if getattr(m, k) not in (None, False)]
        if other:
            raise ValueError(f"measurements.{other[0]} is a split-bottom measurement; the Couette cell has measurements.couette")
        if m.energy_audit:
            raise ValueError("measurements.energy_audit is not implemented for the Couette cell (the plates' work is not booked)")
        if self.preparation is not None:
            raise ValueError("preparation is for the split-bottom cell (its ramp is a disc angle); the Couette cell is "
                             "prepared by the fill and drive keys: remove preparation")
        if self.fill.orientation != "poured":
            raise ValueError("fill.orientation: isotropic is implemented for the split-bottom cell only; remove it")
        if self.fill.initial_overlap > 0 or self.fill.method != FillMethod.random:
            raise ValueError("the Couette cell is filled by random insertion: use fill.method: random, fill.initial_overlap: 0")
        length = grain_length(self.particles)
        need = max(2 * length, 4 * d)
        for key in ("length", "width"):
            v = getattr(c, key)
            if v < need:
                raise ValueError(
                    f"geometry.couette.{key} = {v} m is shorter than {need:.4g} m = max(2 L, 4 d): a grain would meet "
                    "its own periodic image; make the box longer"
                )
        if c.gap is not None and c.gap < 4 * d:
            raise ValueError(f"geometry.couette.gap = {c.gap} m is below 4 d ({4 * d:.4g} m)")
        return self


# ---------------------------------------------------------------------------------------------
# keys that do not apply: one policy, an error (like an unknown key), naming the key and the fix

_CLUMP_LENGTH_SHAPES = (Shape.rice, Shape.cylinder, Shape.peg, Shape.chain)
_SPLIT_BOTTOM_ONLY = ("container_height", "wall_segments", "disc_roughness", "ring_roughness", "glued_packing",
                      "glued_fraction", "ring_glue_clearance", "extra_walls")


def _given(model: BaseModel) -> set[str]:
    """Keys written in the file with a value other than the default (a resolved scene, which
    lists every key at its default, reads back unchanged)."""
    fields = type(model).model_fields
    return {k for k in model.model_fields_set if getattr(model, k) != fields[k].get_default(call_default_factory=True)}


def not_applicable(p: Particles | Geometry) -> list[str]:
    """Keys written in the scene that the chosen shape, distribution or cell would silently
    ignore. Each is an error (the same policy as unknown keys): a key that has no effect is
    most often a mistake about what the scene does. Only keys given in the file count; the
    defaults never do, nor a key written at its default value."""
    out = []
    if isinstance(p, Geometry):
        return _geometry_not_applicable(p)
    given = _given(p)
    if "aspect_ratio" in given and p.shape not in _CLUMP_LENGTH_SHAPES:
        out.append(f"particles.aspect_ratio does not apply to shape: {p.shape.value} (only to rice, cylinder, peg, chain); "
                   "remove it, or choose one of those shapes")
    if "templates" in given and p.shape != Shape.chain:
        out.append(f"particles.templates does not apply to shape: {p.shape.value} (only chain has random variants); remove it")
    if "custom" in given and p.shape != Shape.custom:
        out.append(f"particles.custom does not apply to shape: {p.shape.value}; set particles.shape: custom or remove it")
    if "width" in given and p.distribution == SizeDistribution.mono and p.width > 0:
        out.append(f"particles.width = {p.width} does not apply to distribution: mono; remove it, or choose "
                   "distribution: uniform, normal or lognormal")
    return out


def _geometry_not_applicable(g: Geometry) -> list[str]:
    out = []
    gg = _given(g)
    if g.cell == "couette":
        for k in _SPLIT_BOTTOM_ONLY:
            if k in gg:
                out.append(f"geometry.{k} belongs to the split-bottom cell; with cell: couette remove it")
    else:
        glued = Roughness.glued in (g.disc_roughness, g.ring_roughness)
        for k in ("glued_packing", "glued_fraction"):
            if k in gg and not glued:
                out.append(f"geometry.{k} does not apply: neither disc_roughness nor ring_roughness is glued; remove it")
        if "glued_fraction" in gg and glued and g.glued_packing == "hexagonal":
            out.append("geometry.glued_fraction applies to glued_packing: random only (the hexagonal layer is dense); remove it")
        if "ring_glue_clearance" in gg and g.ring_roughness != Roughness.glued:
            out.append("geometry.ring_glue_clearance applies to ring_roughness: glued only; remove it")
    return out


# ---------------------------------------------------------------------------------------------
# loading with line numbers and readable errors


class SceneError(Exception):
    """Every problem found in a scene file, one per line, ready to print."""

    def __init__(self, path: str | Path, problems: list[str]):
        self.path = str(path)
        self.problems = problems
        super().__init__(f"{self.path}: {len(problems)} problem(s)\n" + "\n".join(f"  - {p}" for p in problems))


class _LineLoader(yaml.SafeLoader):
    """SafeLoader that remembers the line of every mapping key and sequence item."""


def _construct_mapping(loader: _LineLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out = _LineDict()
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key '{key}'", key_node.start_mark
            )
        out[key] = loader.construct_object(value_node, deep=True)
        out.lines[key] = key_node.start_mark.line + 1
    out.line = node.start_mark.line + 1
    return out


def _construct_sequence(loader: _LineLoader, node: yaml.SequenceNode, deep: bool = False) -> list:
    out = _LineList(loader.construct_object(v, deep=True) for v in node.value)
    out.lines = [v.start_mark.line + 1 for v in node.value]
    out.line = node.start_mark.line + 1
    return out


class _LineDict(dict):
    def __init__(self, *a: Any):
        super().__init__(*a)
        self.lines: dict[Any, int] = {}
        self.line = 0


class _LineList(list):
    lines: list[int]
    line: int = 0


_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)


def _line_of(data: Any, loc: tuple) -> int | None:
    """Line of the deepest existing node along a pydantic error location."""
    line = getattr(data, "line", None)
    node = data
    for part in loc:
        if isinstance(node, _LineDict) and part in node:
            line = node.lines.get(part, line)
            node = node[part]
        elif isinstance(node, _LineList) and isinstance(part, int) and part < len(node):
            line = node.lines[part]
            node = node[part]
        else:
            break
    return line


def _value_at(data: Any, loc: tuple) -> tuple[bool, Any]:
    node = data
    for part in loc:
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            return False, None
    return True, node


def _model_at(loc: tuple) -> type[BaseModel] | None:
    """The pydantic model whose field set applies at a key path (for listing allowed keys)."""
    model: Any = Scene
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(model, "model_fields", None)
        if fields is None or part not in fields:
            return None
        ann = fields[part].annotation
        model = _unwrap_model(ann)
        if model is None:
            return None
    return model


def _unwrap_model(ann: Any) -> type[BaseModel] | None:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for a in getattr(ann, "__args__", ()) or ():
        m = _unwrap_model(a)
        if m is not None:
            return m
    return None


def _looks_numeric(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


_KEY_AT_START = re.compile(r"([a-z_]+(?:\.[a-z_0-9]+)+)\b")


def _describe(err: dict, data: Any) -> str:
    loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and ("[" in p or p.startswith("function-"))))
    path = ".".join(str(p) for p in loc) or "(top level)"
    line = _line_of(data, loc)
    where = f"line {line}: " if line else ""
    kind = err["type"]
    if not loc and kind == "value_error":
        # a check across sections (Scene's own validator) has no location; its message starts with the
        # offending key's path (fill.compaction_time = ..., preparation.orientation: ...): that key's line
        msg = err["msg"].removeprefix("Value error, ")
        key = _KEY_AT_START.match(msg)
        if key:
            parts = tuple(key.group(1).split("."))
            if _value_at(data, parts)[0]:
                return f"line {_line_of(data, parts)}: {msg}"
    found, value = _value_at(data, loc)
    if kind == "extra_forbidden":
        parent = _model_at(loc[:-1])
        allowed = ", ".join(parent.model_fields) if parent else "see docs/scenes.md"
        return f"{where}{path}: unknown key '{loc[-1]}'; allowed keys here: {allowed}"
    if kind == "missing":
        model = _model_at(loc[:-1])
        desc = ""
        if model is not None and loc and loc[-1] in model.model_fields:
            desc = model.model_fields[loc[-1]].description or ""
        return f"{where}{path}: required key is missing" + (f" ({desc})" if desc else "")
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if kind == "finite_number":
        msg = "must be a finite number (.inf, -.inf and .nan are not allowed); give a finite value"
    if found and isinstance(value, str) and _looks_numeric(value):
        msg += (f"; YAML reads {value!r} as text: write the exponent with a sign (1.0e+12) or the number in full")
    shown = f"got {value!r}; " if found and not isinstance(value, dict) else ""
    model = _model_at(loc[:-1]) if loc else None
    desc = ""
    if model is not None and loc and loc[-1] in model.model_fields:
        desc = model.model_fields[loc[-1]].description or ""
    return f"{where}{path}: {shown}{msg}" + (f" [{desc}]" if desc else "")


def set_key(data: Any, path: str, value: Any) -> None:
    """Set the dotted key `path` (list items by index: geometry.extra_walls.0.scale) in a scene's
    loaded YAML data, making the missing mappings on the way; KeyError for a list index that is not
    there. The one override of campaigns (set:, grid:) and of `splitcell run/validate --set`."""
    parts = path.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        key: Any = int(part) if part.isdigit() and isinstance(node, list) else part
        if isinstance(node, list):
            if not isinstance(key, int) or key >= len(node):
                raise KeyError(f"{'.'.join(parts[:i + 1])}: no list item {part}")
            node = node[key]
            continue
        if not isinstance(node.get(key), (dict, list)):
            node[key] = _LineDict()
        node = node[key]
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise KeyError(f"{path}: no list item {last}")
        node[int(last)] = value
    else:
        node[last] = copy.deepcopy(value)


def parse_scene(text: str, path: str | Path = "<scene>", overrides: list[str] | None = None) -> Scene:
    """Validate scene YAML text; raise SceneError listing every problem. overrides: KEY=VALUE
    strings (VALUE read as YAML, e.g. drive.omega=0.52, run.duration={strain: 8}) applied to the
    text's keys before validation; a problem with an overridden key says so."""
    try:
        data = yaml.load(text, Loader=_LineLoader)  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"line {mark.line + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise SceneError(path, [f"{where}YAML syntax error: {problem}"]) from None
    if data is None:
        raise SceneError(path, ["the file holds no keys (empty or only comments); a scene needs at least name, geometry, "
                                "material, particles, drive and run (see scenes/quick.yaml)"])
    if not isinstance(data, dict):
        raise SceneError(path, [f"the file must be a YAML mapping of keys (name, geometry, material, ...), not a "
                                f"{type(data).__name__}"])
    keys = _apply_overrides(data, overrides or [], path)
    try:
        scene = Scene.model_validate(data)
    except ValidationError as exc:
        problems = [_describe(e, data) for e in exc.errors()]
        if keys:  # name the override where a problem is about an overridden key (its line is the file's, if any)
            problems = [p + next((f" (from --set {k}=...)" for k in keys if re.search(rf"(^|\s){re.escape(k)}(\.|:|\s|$)", p)), "")
                        for p in problems]
        raise SceneError(path, problems) from None
    for i, wall in enumerate(scene.geometry.extra_walls):
        stl = Path(wall.stl)
        if not stl.is_absolute():
            stl = Path(path).parent / stl
        if not stl.is_file():
            raise SceneError(path, [f"geometry.extra_walls.{i}.stl: file not found: {stl}"])
        wall.stl = str(stl)
        from .geometry import MeshError, load_wall_mesh

        try:  # every check before anything reaches wp.Mesh (a bad mesh there can crash the process)
            load_wall_mesh(wall.stl, key=f"geometry.extra_walls.{i}.stl", scale=wall.scale, offset=wall.offset,
                           closed=wall.closed, cell_size=scene.geometry.container_diameter,
                           grain_diameter=scene.particles.diameter)
        except MeshError as exc:
            raise SceneError(path, [str(exc)]) from None
    return scene


def _apply_overrides(data: dict, overrides: list[str], path: str | Path) -> list[str]:
    """Apply KEY=VALUE strings to the loaded data (set_key); SceneError naming a malformed one."""
    problems, keys = [], []
    for item in overrides:
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key or not re.fullmatch(r"[A-Za-z_][A-Za-z_0-9]*(\.[A-Za-z_0-9]+)*", key):
            problems.append(f"--set {item!r}: give KEY=VALUE with a dotted scene key, e.g. --set drive.omega=0.52 "
                            "or --set 'run.duration={strain: 8}' (VALUE is read as YAML; keys: `splitcell keys`)")
            continue
        try:
            v = yaml.safe_load(value) if value.strip() else None
        except yaml.YAMLError as exc:
            problems.append(f"--set {key}: VALUE {value!r} is not YAML ({getattr(exc, 'problem', None) or exc}); "
                            "quote a mapping: --set 'run.duration={strain: 8}'")
            continue
        try:
            set_key(data, key, v)
        except (KeyError, AttributeError, TypeError) as exc:
            problems.append(f"--set {key}: cannot set it in this scene ({exc})")
            continue
        keys.append(key)
    if problems:
        raise SceneError(path, problems)
    return keys


def load_scene(path: str | Path, overrides: list[str] | None = None) -> Scene:
    """Read and validate a scene file; overrides as parse_scene's (`--set KEY=VALUE`)."""
    p = Path(path)
    if p.is_dir():
        raise SceneError(p, [f"{p} is a directory; give a scene file (.yaml), e.g. {p / 'scene.yaml'}"])
    if not p.exists():
        raise SceneError(p, [f"scene file not found: {p}"])
    try:
        raw = p.read_bytes()
    except OSError as exc:  # unreadable: permissions, a FIFO gone, an I/O error
        raise SceneError(p, [f"cannot read the scene file: {exc.strerror or exc}; check its permissions (chmod u+r)"]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(p, [
            f"not a UTF-8 text file (byte {exc.start}: 0x{raw[exc.start]:02x}); a scene is YAML text: "
            "save it as UTF-8, or check that this is the scene and not a binary file"
        ]) from None
    if not text.strip():
        raise SceneError(p, ["the file is empty; a scene needs at least name, geometry, material, particles, drive and run "
                             "(see scenes/quick.yaml and docs/scenes.md)"])
    if "\x00" in text:
        raise SceneError(p, ["the file contains NUL bytes: not a YAML text file"])
    return parse_scene(text, p, overrides)


def diff_keys(a, b, prefix: str = "") -> list[str]:
    """The dotted key paths in which two nested mappings (scene dicts) differ, sorted."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += diff_keys(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".")]


def scene_to_yaml(scene: Scene) -> str:
    """The resolved scene (defaults filled in) as YAML text, for provenance and reproduction."""
    return yaml.safe_dump(scene.model_dump(mode="json"), sort_keys=False)


def grain_length(p: Particles) -> float:
    """Nominal tip-to-tip length of a grain, m: L = aspect_ratio x d (d for spheres; the extent of a custom shape)."""
    if p.shape == Shape.custom:
        o, r = p.custom.offsets, p.custom.radii
        return 2 * max(math.sqrt(sum(v * v for v in oi)) + ri for oi, ri in zip(o, r))
    return (p.aspect_ratio or 1.0) * p.diameter


def couette_wall_speed(scene: Scene, gap: float) -> float:
    """V, m/s: geometry.couette.wall_speed, or from the inertial number, V = I h sqrt(P / rho) / (2 d)."""
    c = scene.geometry.couette
    if c.wall_speed is not None:
        return c.wall_speed
    return c.inertial_number * gap * math.sqrt(c.pressure / scene.material.density) / (2 * scene.particles.diameter)


def nominal_strain_rate(scene: Scene, fill_height: float) -> float:
    """Omega R_p / H, 1/s: the nominal strain rate that `run.duration.strain` refers to (Couette:
    2 V / h with the nominal gap h passed as fill_height)."""
    if scene.geometry.cell == "couette":
        return 2 * couette_wall_speed(scene, fill_height) / fill_height
    return abs(scene.drive.omega) * 0.5 * scene.geometry.disc_diameter / fill_height


def driven_time(scene: Scene, fill_height: float) -> float:
    """Driven duration in seconds from run.duration."""
    dur = scene.run.duration
    if dur.time is not None:
        return dur.time
    if dur.turns is not None:  # split-bottom only (validated)
        return dur.turns * 2 * math.pi / abs(scene.drive.omega) + scene.drive.ramp / 2
    return dur.strain / nominal_strain_rate(scene, fill_height) + scene.drive.ramp / 2


def reference_markdown() -> str:
    """Markdown reference of every scene key (type, default, description with units)."""
    lines = ["# Scene file reference", "", "Generated from the schema by `splitcell keys`. Units are SI.", ""]

    def walk(model: type[BaseModel], prefix: str) -> None:
        rows = []
        subs = []
        for name, f in model.model_fields.items():
            path = f"{prefix}{name}"
            sub = _unwrap_model(f.annotation)
            if sub is not None and sub is not model:
                subs.append((sub, f"{path}." if "list" not in str(f.annotation) else f"{path}[]."))
            ann = getattr(f.annotation, "__name__", None) or str(f.annotation).replace("typing.", "")
            if isinstance(f.annotation, type) and issubclass(f.annotation, enum.Enum):
                ann = " / ".join(m.value for m in f.annotation)
            value = None if f.is_required() else f.get_default(call_default_factory=True)
            default = "required" if f.is_required() else repr(value.value if isinstance(value, enum.Enum) else value)
            if sub is not None and not f.is_required():
                default = "(section)"
            rows.append(f"| `{path}` | {ann} | {default} | {f.description or (sub.__doc__ or '').strip()} |")
        lines.append(f"## {prefix.rstrip('.') or 'top level'}")
        lines.append("")
        if model.__doc__:
            lines.append(" ".join(model.__doc__.split()))
            lines.append("")
        lines.append("| key | type | default | meaning |")
        lines.append("| --- | --- | --- | --- |")
        lines.extend(rows)
        lines.append("")
        for sub, p in subs:
            walk(sub, p)

    walk(Scene, "")
    return "\n".join(lines)
