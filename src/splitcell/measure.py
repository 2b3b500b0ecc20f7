"""On-the-fly sampling of the measurements, written to /measure in run.h5.

The sampler records raw, binned statistics of every sample during the drive; `splitcell
analyze` (analysis.py) turns them into the paper's quantities afterwards, so a result can be
recomputed with another steady window or band layout without rerunning.

Frames: for a grain at (x, y) the local frame is e_flow = sign(Omega) e_phi (the streamline),
e_in = -e_r (toward the axis: the faster-moving side, since omega(r) falls with r) and e_z.
Depth is measured down from the free-surface height z_s (median of the column tops).

Tables (docs/measurements.md):
- rows:    time, strain (nominal Omega R_p t_eff / H, t_eff = disc angle / Omega: drive.effective_time), surface height
- fields:  per sample, on r bins of width d/2 and z bins of width d (up to H + 4 d): grain
           count, sum of the angular velocity omega = v_phi / r, sum of omega^2, sum of grain volume
           (float32)
- order:   per sample, on r bins of width d and 2 layers (surface: depth < surface_depth d;
           bulk: the bulk_depth d below it): count and sum of l l^T in the local frame
           (components ff, fi, fz, ii, iz, zz), l the grain axis
- tracers: one row per tracer grain (a fixed random fraction of the grains) per sample with
           depth < surface_depth d: r, depth, in-plane angle theta (deg), in-plane length over L,
           the local axis components (l_f, l_i, l_z)
"""

from __future__ import annotations

import math

import numpy as np

from .frames import field_layout, inplane_angle, local_axes  # noqa: F401 (the old place)
from .scene import Scene


class Sampler:
    """Accumulates the measurements a scene asks for, one sample at a time."""

    def __init__(self, scene: Scene, *, grain_count: int, grain_volume: np.ndarray, fill_height: float, container_height: float):
        self.scene = scene
        m = scene.measurements
        self.d = scene.particles.diameter
        self.r_c = 0.5 * scene.geometry.container_diameter
        self.omega_sign = 1.0 if scene.drive.omega >= 0 else -1.0
        self.fill_height = fill_height
        self.grain_volume = grain_volume
        self.fields = m.shear_zone
        self.order = m.order
        _, _, self.nr_f, self.nz_f = field_layout(self.d, self.r_c, fill_height)  # grains above nz_f d are not binned
        self.nr_o = int(math.ceil(self.r_c / self.d))
        self.tracer_ids = None
        if m.tracers:
            rng = np.random.default_rng([scene.fill.seed, 11])
            k = max(1, int(round(m.tracers * grain_count)))
            self.tracer_ids = np.sort(rng.choice(grain_count, size=k, replace=False))
        self.surface_depth = m.surface_depth * self.d
        self.bulk_depth = m.bulk_depth * self.d

    def attrs(self) -> dict:
        """Bin layout, stored with the tables."""
        return {
            "field_dr": 0.5 * self.d,
            "field_dz": self.d,
            "order_dr": self.d,
            "surface_depth": self.surface_depth,
            "bulk_depth": self.bulk_depth,
            "omega_sign": self.omega_sign,
            "tracer_count": 0 if self.tracer_ids is None else len(self.tracer_ids),
        }

    def sample(self, h5, step: int, time: float, strain: float, x: np.ndarray, v: np.ndarray, axes: np.ndarray | None,
               length: np.ndarray | None, surface_height: float | None = None) -> None:
        """One sample of the grains at x moving at v (read only); surface_height: frames.surface_height(x, d)
        where the caller has it (the runner's profile row of the same step)."""
        from .frames import surface_height as surface_height_of

        x = np.asarray(x, dtype=np.float64)  # no copy of float64 positions (State.positions)
        v = v.astype(np.float64)
        z_s = surface_height_of(x, self.d) if surface_height is None else surface_height
        h5.append_table("rows", step, {"time": [time], "strain": [strain], "surface_height": [z_s]},
                        {"time": "s", "strain": "1", "surface_height": "m"})
        r = np.hypot(x[:, 0], x[:, 1])
        depth = z_s - x[:, 2]
        if self.fields:
            ok = r > 0
            omega = np.where(ok, (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) / np.where(ok, r, 1.0) ** 2, 0.0)
            ir = np.minimum((r / (0.5 * self.d)).astype(int), self.nr_f - 1)
            iz = (x[:, 2] / self.d).astype(int)
            inside = (iz >= 0) & (iz < self.nz_f)
            flat = (ir * self.nz_f + iz)[inside]
            size = self.nr_f * self.nz_f
            shape = (1, self.nr_f, self.nz_f)
            vol = np.broadcast_to(self.grain_volume, len(x))[inside]

            def binned(w=None):
                return np.bincount(flat, w, minlength=size).reshape(shape).astype(np.float32)

            h5.append_table(
                "fields",
                step,
                {
                    "count": binned(),
                    "omega_sum": binned(omega[inside]),
                    "omega2_sum": binned(omega[inside] ** 2),
                    "volume_sum": binned(vol),
                },
                {"count": "1", "omega_sum": "rad/s", "omega2_sum": "rad^2/s^2", "volume_sum": "m^3"},
            )
        if axes is None:
            return
        ll = local_axes(x, axes, self.omega_sign)
        if self.order:
            layer = np.where(depth < self.surface_depth, 0, np.where(depth < self.surface_depth + self.bulk_depth, 1, -1))
            ir = np.minimum((r / self.d).astype(int), self.nr_o - 1)
            sel = layer >= 0
            flat = ir[sel] * 2 + layer[sel]
            size = self.nr_o * 2
            comps = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
            cols = np.ascontiguousarray(ll[sel].T)  # the selected grains' components, each contiguous (one gather)
            q = np.stack([np.bincount(flat, cols[a] * cols[b], minlength=size) for a, b in comps], -1)
            h5.append_table(
                "order",
                step,
                {"count": np.bincount(flat, minlength=size).reshape(1, self.nr_o, 2).astype(np.float32),
                 "ll_sum": q.reshape(1, self.nr_o, 2, 6)},
                {"count": "1", "ll_sum": "1 (components ff, fi, fz, ii, iz, zz)"},
            )
        if self.tracer_ids is not None:
            t = self.tracer_ids
            t = t[depth[t] < self.surface_depth]
            inpl = np.hypot(ll[t, 0], ll[t, 1])  # projected length over L (the camera's in-plane length)
            h5.append_table(
                "tracers",
                step,
                {
                    "grain": t.astype(np.int32),
                    "r": r[t].astype(np.float32),
                    "depth": depth[t].astype(np.float32),
                    "theta_deg": inplane_angle(ll[t]).astype(np.float32),
                    "inplane_length": inpl.astype(np.float32),
                    "l_local": ll[t].astype(np.float32),
                },
                {"r": "m", "depth": "m", "theta_deg": "deg", "inplane_length": "1 (projected length / L)", "l_local": "1"},
            )
