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
    """An attainable fraction (0.3, well below random sequential addition's jamming limit
    0.547 of the area the centres can reach) is met exactly: RSA stops at int(0.3 A / a_grain)
    grains, within one grain's area of 0.3. An asked 0.5 on this disc is 0.54 of the area the
    centres reach (radius 0.05 - d/2): at the jamming limit, so the layer is capped below
    0.547 (0.05 - d/2)^2 / 0.05^2 = 0.504 of the disc."""
    d, r_out = 0.004, 0.05
    a_grain = math.pi * d * d / 4
    area = math.pi * r_out**2
    for asked in (0.3, 0.5):
        p, dia = glued_layer(lambda n: np.full(n, d), r_in=0.0, r_out=r_out, area_fraction=asked, rng=np.random.default_rng(1))
        nn = cKDTree(p).query(p, k=2)[0][:, 1]
        assert nn.min() >= d * (1 - 1e-9)
        frac = len(p) * a_grain / area
        if asked == 0.3:
            assert len(p) == int(asked * area / a_grain)
            assert asked - a_grain / area < frac <= asked
        else:
            assert 0.3 < frac < 0.547 * (r_out - 0.5 * d) ** 2 / r_out**2


def test_hexagonal_fill_is_dense_clear_and_spatially_ordered():
    """Face-centred cubic stacking at pitch 1.02 d_max: no overlaps, packing 0.74 <d^3> /
    (1.02 d_max)^3 in the interior; spatial_order puts neighbours close in memory."""
    from splitcell.fill import fill_cylinder, spatial_order
    from splitcell.scene import FillMethod

    rng = np.random.default_rng(3)
    d = rng.uniform(0.0019, 0.0021, 8000)
    p, dd, top = fill_cylinder(d, radius=0.04, z_bottom=0.0, method=FillMethod.hexagonal, packing_fraction=0.6, rng=rng)
    assert len(p) == len(d) and np.all(np.hypot(p[:, 0], p[:, 1]) + 0.5 * dd <= 0.04)
    pairs = cKDTree(p).query_pairs(0.0022, output_type="ndarray")
    gap = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1) - 0.5 * (dd[pairs[:, 0]] + dd[pairs[:, 1]])
    assert gap.min() > 0
    # whole layers (not the bottom one, not the partial top one) inside r < 3 cm
    pitch = 1.02 * dd.max()
    dz = pitch * math.sqrt(2.0 / 3.0)
    layer = np.rint((p[:, 2] - p[:, 2].min()) / dz).astype(int)
    assert np.allclose(p[:, 2], p[:, 2].min() + layer * dz, atol=0.02 * pitch)  # jitter 0.01 r_max
    full = (layer >= 1) & (layer <= layer.max() - 1)
    inner = full & (np.hypot(p[:, 0], p[:, 1]) < 0.03)
    phi = np.sum(np.pi / 6 * dd[inner] ** 3) / (math.pi * 0.03**2 * dz * (layer.max() - 1))
    want = math.pi / (3 * math.sqrt(2)) * np.mean(dd**3) / pitch**3
    assert abs(phi / want - 1) < 0.03  # grains counted by centre inside the cylinder: edge noise ~1%
    o = spatial_order(p, 2 * 0.002)
    step = np.linalg.norm(np.diff(p[o], axis=0), axis=1)
    assert np.median(step) < 0.25 * np.median(np.linalg.norm(np.diff(p, axis=0), axis=1))
