"""Host-side contact physics: effective moduli, the dashpot calibration, time scales.

The normal law is F_n = k_n delta^(3/2) + alpha sqrt(m* k_n) delta^(1/4) (-v_n), clamped at
F_n >= 0, with k_n = 4/3 E* sqrt(R*). In the units delta = X x, t = (X/v0) tau with
X = (m* v0^2 / k_n)^(2/5) the collision obeys the parameter-free equation

    x'' = -max(0, x^(3/2) + alpha x^(1/4) x'),  x(0) = 0, x'(0) = 1,

so the restitution depends on alpha alone, not on the impact speed, masses or moduli. We solve
this once for the asked e (`alpha_for_restitution`). The often-quoted closed form
alpha = sqrt(5) |ln e| / sqrt(ln^2 e + pi^2) (beta of the linear spring-dashpot) misses the
asked e by up to several per cent, and clamping shifts it further; calibration removes both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

HERTZ_TIME_COEFF = 2.868  # t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5), elastic Hertz impact


def effective_modulus(e1: float, nu1: float, e2: float, nu2: float) -> float:
    """E* of two bodies, Pa: 1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2."""
    return 1.0 / ((1 - nu1**2) / e1 + (1 - nu2**2) / e2)


def effective_shear_modulus(e1: float, nu1: float, e2: float, nu2: float) -> float:
    """G* of two bodies, Pa: 1/G* = (2 - nu1)/G1 + (2 - nu2)/G2 with G = E / (2 (1 + nu))."""
    g1 = e1 / (2 * (1 + nu1))
    g2 = e2 / (2 * (1 + nu2))
    return 1.0 / ((2 - nu1) / g1 + (2 - nu2) / g2)


def hertz_force(e_star: float, r_eff: float, delta: np.ndarray | float) -> np.ndarray | float:
    """Elastic Hertz normal force, N: 4/3 E* sqrt(R*) delta^(3/2)."""
    return 4.0 / 3.0 * e_star * math.sqrt(r_eff) * np.power(np.maximum(delta, 0.0), 1.5)


def _collision(alpha: float) -> tuple[float, float]:
    """(restitution, dimensionless contact duration) of the clamped Hertz-dashpot impact."""

    def rhs(_t, y):
        x, u = y
        xp = max(x, 0.0)
        f = xp**1.5 + alpha * xp**0.25 * u
        return [u, -max(f, 0.0)]

    def leave(_t, y):
        return y[0]

    leave.terminal = True
    leave.direction = -1
    # start just inside contact to avoid the event at t = 0
    x0 = 1e-9
    sol = solve_ivp(rhs, (0, 50.0), [x0, 1.0], events=leave, rtol=1e-9, atol=1e-12, max_step=0.05)
    if not sol.t_events[0].size:
        return 0.0, math.inf
    return -sol.y_events[0][0][1], float(sol.t_events[0][0])


@lru_cache(maxsize=64)
def alpha_for_restitution(e: float) -> float:
    """Dashpot constant alpha giving restitution e (0.05 <= e <= 1) with the clamped law."""
    if not 0.05 <= e <= 1.0:
        raise ValueError(f"restitution must lie in [0.05, 1], got {e}")
    if e >= 1.0 - 1e-12:
        return 0.0
    return brentq(lambda a: _collision(a)[0] - e, 0.0, 20.0, xtol=1e-10)


def restitution_of_alpha(alpha: float) -> float:
    """Restitution of the clamped law for a given alpha (inverse of alpha_for_restitution)."""
    return _collision(alpha)[0]


def linear_formula_alpha(e: float) -> float:
    """The closed form often used: sqrt(5) |ln e| / sqrt(ln^2 e + pi^2) (for comparison only)."""
    le = math.log(e)
    return math.sqrt(5.0) * abs(le) / math.sqrt(le * le + math.pi**2)


def contact_duration(e_star: float, r_eff: float, m_eff: float, v: float, alpha: float = 0.0) -> float:
    """Duration of a head-on impact at speed v, s (elastic: the Hertz time; damped: from the ODE)."""
    k_n = 4.0 / 3.0 * e_star * math.sqrt(r_eff)
    x_scale = (m_eff * v * v / k_n) ** 0.4
    return _collision(alpha)[1] * x_scale / v


def hertz_contact_time(e_star: float, r_eff: float, m_eff: float, v: float) -> float:
    """Analytic elastic Hertz contact time, s: 2.868 (m*^2 / (R* E*^2 v))^(1/5)."""
    return HERTZ_TIME_COEFF * (m_eff**2 / (r_eff * e_star**2 * v)) ** 0.2


def rayleigh_time(radius: float, density: float, youngs: float, poisson: float) -> float:
    """Rayleigh wave time, s: pi R sqrt(rho / G) / (0.1631 nu + 0.8766)."""
    g = youngs / (2 * (1 + poisson))
    return math.pi * radius * math.sqrt(density / g) / (0.1631 * poisson + 0.8766)


# Largest dt accepted: 0.2 x min(t_c, t_R). The Rayleigh bound of 20% is the usual DEM practice
# (LIGGGHTS warns above it); at 0.2 t_c a collision is still resolved by 5 steps.
STABLE_FRACTION = 0.2


@dataclass(frozen=True)
class TimeStep:
    """The chosen time step and the time scales it derives from (s)."""

    dt: float
    contact_time: float
    rayleigh_time: float
    v_char: float
    fraction: float
    by_hand: bool

    @property
    def bound(self) -> float:
        return STABLE_FRACTION * min(self.contact_time, self.rayleigh_time)

    def describe(self) -> str:
        how = "given in the scene" if self.by_hand else f"{self.fraction:g} x min(t_c, t_R)"
        return (
            f"Hertz contact time t_c = {self.contact_time:.3e} s (at v = {self.v_char:.3g} m/s), "
            f"Rayleigh time t_R = {self.rayleigh_time:.3e} s; dt = {self.dt:.3e} s ({how}; "
            f"stable bound {self.bound:.3e} s)"
        )


class TimeStepError(ValueError):
    pass


def choose_time_step(
    *,
    d_min: float,
    density: float,
    youngs: float,
    poisson: float,
    v_char: float,
    fraction: float,
    dt: float | None,
) -> TimeStep:
    """dt from the smallest grain's contact and Rayleigh times; refuse a hand dt above the bound."""
    r = 0.5 * d_min
    m = density * 4.0 / 3.0 * math.pi * r**3
    e_star = effective_modulus(youngs, poisson, youngs, poisson)
    t_c = hertz_contact_time(e_star, 0.5 * r, 0.5 * m, v_char)
    t_r = rayleigh_time(r, density, youngs, poisson)
    ts = TimeStep(
        dt=dt if dt is not None else fraction * min(t_c, t_r),
        contact_time=t_c,
        rayleigh_time=t_r,
        v_char=v_char,
        fraction=fraction,
        by_hand=dt is not None,
    )
    if dt is not None and dt > ts.bound:
        raise TimeStepError(
            f"run.dt = {dt:.3e} s exceeds the stable bound {ts.bound:.3e} s "
            f"(= {STABLE_FRACTION} x min(t_c = {t_c:.3e} s, t_R = {t_r:.3e} s)); "
            f"remove run.dt to use run.dt_fraction x min(t_c, t_R), or give run.dt <= {ts.bound:.3e}"
        )
    return ts
