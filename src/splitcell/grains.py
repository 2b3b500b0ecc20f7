"""What a scene's grains are before any cell places them: the Layout a cell's fill produces
(single spheres and clumps), the clump templates, grain volumes, the contact material, and the
error for a scene that validates but cannot be built."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from . import contact, fill, shapes
from .model import KIND_FREE, Material, SetupError  # noqa: F401 (SetupError: defined in model, re-exported here)
from .scene import Scene, Shape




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
    fill_height: float | None = None  # m, the nominal H (plates: gap h) of its free grains, set by the cell
    # the cell's layout function that made it (Scene -> Layout), for checks that rebuild it with
    # another setting (stability: the initial overlap that is enough); None for a restored layout
    rebuild: Callable[[Scene], Layout] | None = field(default=None, repr=False, compare=False)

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
    if p.shape == Shape.custom:
        return [shapes.make_template(np.asarray(p.custom.offsets), np.asarray(p.custom.radii))]
    return list(_generated_templates(p.shape.value, p.aspect_ratio, p.diameter, scene.fill.seed, p.templates))


@lru_cache(maxsize=32)
def _generated_templates(shape: str, aspect_ratio: float, diameter: float, seed: int, count: int) -> tuple:
    """Cached (read-only templates): counting the grains, choosing dt and filling one scene each ask
    for them, and a campaign validates many combinations of one shape (seconds per chain set)."""
    return tuple(shapes.generate(shape, aspect_ratio, diameter, np.random.default_rng([seed, 7]), count))


def grain_volume(scene: Scene) -> float:
    """Mean volume of one free grain, m^3 (a sphere or the union of a clump's spheres)."""
    if scene.particles.is_clump:
        return float(np.mean([t.volume for t in clump_templates(scene)]))
    return fill.mean_volume(scene.particles)
