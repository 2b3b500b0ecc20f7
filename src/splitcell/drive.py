"""The drive: one schedule for every cell, and the driven time.

A DriveSchedule is a value (the disc's angular velocity in rad/s, or the shear plates' speed in
m/s) switched on at t_start and ramped linearly over `ramp`; its integral (the disc angle, or
the plate displacement) is wrapped into [0, period) for the float32 kernels. The schedule names
its units (`unit` of the displacement, `rate_unit` of the value).

effective_time(t) is the driven time the displacement corresponds to, displacement / value
(s): t - t_start - ramp/2 after the ramp, s^2 / (2 ramp) during it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DriveSchedule:
    """Disc angular velocity against time: 0 before t_start, a linear ramp over `ramp`, then omega."""

    omega: float  # rad/s (plates: the wall speed V, m/s)
    t_start: float = math.inf  # s
    ramp: float = 0.0  # s
    period: float = 2 * math.pi  # the angle is wrapped into [0, period) (plates: L_x, the plate shift)
    unit: str = "rad"  # of the displacement angle_at (plates: m)
    rate_unit: str = "rad/s"  # of omega and omega_at (plates: m/s)

    def omega_at(self, t: float) -> float:
        if t <= self.t_start:
            return 0.0
        if self.ramp > 0 and t < self.t_start + self.ramp:
            return self.omega * (t - self.t_start) / self.ramp
        return self.omega

    def angle_at(self, t: float) -> float:
        """Disc angle, rad, wrapped into [0, 2 pi) in float64 (the kernels get its cos and sin;
        plates: the top plate's displacement along x, m, wrapped into [0, L_x))."""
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
        return math.fmod(a, self.period) % self.period


def effective_time(t, t_start: float, ramp: float) -> np.ndarray:
    """Driven time equivalent of the displacement, s: angle / Omega (ramp accounted for)."""
    s = np.clip(np.asarray(t, float) - t_start, 0.0, None)
    if ramp > 0:
        return np.where(s < ramp, 0.5 * s * s / ramp, s - 0.5 * ramp)
    return s
