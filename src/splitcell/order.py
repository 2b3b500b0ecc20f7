"""Order tensors of grain axes (headless unit vectors l): T = 3/2 (<l l> - I/3), its largest
eigenvalue S, the biaxiality D and the director's angle theta_av.

Two spellings of T are kept apart because they round differently and results are golden:
`order_tensor(moment)` (the analyses) and `order_tensor_from_moment` (the series row's order_S).
Merging them is a result-changing step (issue 14, step 6)."""

from __future__ import annotations

import math

import numpy as np


def wrap_deg(x):
    """Angles (deg) folded to (-90, 90] (headless axes)."""
    w = (np.asarray(x, float) + 90.0) % 180.0 - 90.0
    return np.where(w == -90.0, 90.0, w)


def order_tensor(m: np.ndarray) -> np.ndarray:
    """T = 3/2 (<l l> - I/3) from the second moment <l l> (3x3)."""
    return 1.5 * (np.asarray(m, float) - np.eye(3) / 3.0)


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
    """T = 3/2 <l l> - I/2 from the second moment <l l> (3x3, unit axes); returns (T, S, D,
    director) with S the largest eigenvalue, D the difference of the other two (larger minus
    smaller), director its eigenvector."""
    t = 1.5 * np.asarray(ll, float) - 0.5 * np.eye(3)
    w, v = np.linalg.eigh(t)
    return t, float(w[2]), float(w[1] - w[0]), v[:, 2]


def order_tensor_of_axes(axes: np.ndarray) -> tuple[np.ndarray, float, float, np.ndarray]:
    """T_ij = 3/(2N) sum(l_i l_j - delta_ij/3) of the axes (N,3, normalised here): see
    order_tensor_from_moment."""
    l = np.asarray(axes, float)
    l = l / np.linalg.norm(l, axis=1, keepdims=True)
    return order_tensor_from_moment(l.T @ l / len(l))
