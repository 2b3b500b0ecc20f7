"""Order tensors of grain axes (headless unit vectors l): T = 3/2 (<l l> - I/3), its largest
eigenvalue S, the biaxiality D and the director's angle theta_av.

One spelling of T: `order_tensor(moment)`, used by the analyses and the series row's order_S
alike; `order_parameters(T)` its eigen-decomposition. order_tensor_from_moment and
order_tensor_of_axes are the old tuple-returning names (shapes.py re-exports them), built on these."""

from __future__ import annotations

import math

import numpy as np


def wrap_deg(x):
    """Angles (deg) folded to (-90, 90] (headless axes)."""
    w = (np.asarray(x, float) + 90.0) % 180.0 - 90.0
    return np.where(w == -90.0, 90.0, w)


def order_tensor(m: np.ndarray) -> np.ndarray:
    """T = 3/2 (<l l> - I/3) from the second moment <l l> (3x3), written 3/2 <l l> - I/2: two
    roundings per entry (1/3 itself is not a binary fraction)."""
    return 1.5 * np.asarray(m, float) - 0.5 * np.eye(3)


def order_parameters(t: np.ndarray) -> dict:
    """S (largest eigenvalue), D (larger minus smaller of the other two) and theta_av (deg, the
    in-plane angle of the principal eigenvector's (flow, in) projection to e_flow, folded)."""
    w, v = np.linalg.eigh(0.5 * (t + t.T))
    n = v[:, 2]
    theta = float(wrap_deg(math.degrees(math.atan2(n[1], n[0]))))
    return {"S": float(w[2]), "D": float(w[1] - w[0]), "theta": theta, "director": n}


def moment_from_sums(ll: np.ndarray, n: float) -> np.ndarray:
    """<l l> (3x3) from the six sums ff, fi, fz, ii, iz, zz over n grains."""
    ff, fi, fz, ii, iz, zz = ll / n
    return np.array([[ff, fi, fz], [fi, ii, iz], [fz, iz, zz]])


def order_from_axes(l_local: np.ndarray) -> dict:
    """Order parameters (see order_parameters) and T of unit axes l (N x 3)."""
    ell = np.asarray(l_local, float)
    ell = ell / np.linalg.norm(ell, axis=1, keepdims=True)
    t = order_tensor(ell.T @ ell / len(ell))
    out = order_parameters(t)
    out["T"] = t
    return out


def order_tensor_from_moment(ll: np.ndarray) -> tuple[np.ndarray, float, float, np.ndarray]:
    """(T, S, D, director) of the second moment <l l> (3x3, unit axes): order_tensor and
    order_parameters as one tuple (the old name)."""
    t = order_tensor(ll)
    o = order_parameters(t)
    return t, o["S"], o["D"], o["director"]


def order_tensor_of_axes(axes: np.ndarray) -> tuple[np.ndarray, float, float, np.ndarray]:
    """(T, S, D, director) of the axes (N,3, normalised here): see order_tensor_from_moment."""
    l = np.asarray(axes, float)
    l = l / np.linalg.norm(l, axis=1, keepdims=True)
    return order_tensor_from_moment(l.T @ l / len(l))


def binned_S_bootstrap(l: np.ndarray, grain: np.ndarray, bin_index: np.ndarray, n_bins: int, resamples: int,
                       rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """S per bin of the axes l (N x 3, normalised here) and a joint bootstrap of it over the grains.

    grain: each axis' grain id, bin_index: its bin (0 .. n_bins - 1). One resample draws the distinct
    grains with replacement ONCE for all bins, so a grain seen in several bins (a tracer followed
    along the strain axis) enters them all together or not at all: the resampled curves keep the
    correlation between bins that shared grains give, which a bin-by-bin bootstrap loses.
    Returns (S: n_bins, NaN where a bin has no axes; S_boot: resamples x n_bins, NaN where a
    resample leaves a bin empty; grains per bin: n_bins distinct grains; the distinct grains in all)."""
    ell = np.asarray(l, float).reshape(-1, 3)
    ell = ell / np.linalg.norm(ell, axis=1, keepdims=True)
    ug, inv = np.unique(np.asarray(grain), return_inverse=True)
    kb = np.asarray(bin_index, int)
    if len(kb) != len(ell) or len(inv) != len(ell):
        raise ValueError(f"binned_S_bootstrap: {len(ell)} axes, {len(inv)} grain ids and {len(kb)} bin indices (one each)")
    if n_bins < 1 or resamples < 1 or (len(kb) and (kb.min() < 0 or kb.max() >= n_bins)):
        raise ValueError(f"binned_S_bootstrap: bins 0..{n_bins - 1} and at least 1 resample (got bin indices "
                         f"{kb.min() if len(kb) else '-'}..{kb.max() if len(kb) else '-'}, {resamples} resamples)")
    g = len(ug)
    per = np.zeros((n_bins, g, 3, 3))  # per bin and grain: the sum of l l^T over its samples
    np.add.at(per, (kb, inv), ell[:, :, None] * ell[:, None, :])
    cnt = np.zeros((n_bins, g))
    np.add.at(cnt, (kb, inv), 1.0)

    def S_of(m_sum, n):  # (..., 3, 3), (...): the largest eigenvalue of T, NaN where n = 0
        with np.errstate(invalid="ignore", divide="ignore"):
            m = m_sum / n[..., None, None]
        ok = n > 0
        out = np.full(n.shape, np.nan)
        if np.any(ok):
            out[ok] = np.linalg.eigvalsh(order_tensor(m[ok]))[..., 2]  # sums of l l^T: symmetric already
        return out

    S = S_of(per.sum(1), cnt.sum(1))
    w = np.stack([np.bincount(rng.integers(0, g, g), minlength=g) for _ in range(resamples)]).astype(float) if g else \
        np.zeros((resamples, 0))
    S_boot = S_of(np.einsum("bg,kgij->bkij", w, per), w @ cnt.T)
    return S, S_boot, (cnt > 0).sum(1), g
