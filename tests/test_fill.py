"""Initial layouts: glued layers and random fills never overlap and stay inside their region."""

import math

import numpy as np
from scipy.spatial import cKDTree

from splitcell.fill import glued_hex_layer, glued_layer


def test_hex_glued_layer_is_dense_and_clear():
    d, r_in, r_out = 0.004, 0.02, 0.06
    p, dia = glued_hex_layer(d, r_in=r_in, r_out=r_out, rng=np.random.default_rng(0))
    r = np.hypot(p[:, 0], p[:, 1])
    assert np.all(r >= r_in + 0.5 * d - 1e-12) and np.all(r <= r_out - 0.5 * d + 1e-12)
    assert np.allclose(p[:, 2], 0.5 * d) and np.all(dia == d)
    nn = cKDTree(p).query(p, k=2)[0][:, 1]
    assert nn.min() >= 1.01 * d * (1 - 1e-9)  # spacing 1.01 d: no overlaps
    # a hexagonal layer of spacing a covers pi d^2 / (2 sqrt(3) a^2) = 0.889 of the plane; the
    # annulus loses a rim of about half a spacing at each edge
    area = math.pi * ((r_out - 0.5 * d) ** 2 - (r_in + 0.5 * d) ** 2)
    frac = len(p) * math.pi * d * d / 4 / area
    assert 0.80 < frac < 0.90


def test_random_glued_layer_reaches_its_fraction_without_overlap():
    d = 0.004
    rng = np.random.default_rng(1)
    p, dia = glued_layer(lambda n: np.full(n, d), r_in=0.0, r_out=0.05, area_fraction=0.5, rng=rng)
    nn = cKDTree(p).query(p, k=2)[0][:, 1]
    assert nn.min() >= d * (1 - 1e-9)
    frac = len(p) * math.pi * d * d / 4 / (math.pi * 0.05**2)
    assert 0.45 < frac <= 0.51
