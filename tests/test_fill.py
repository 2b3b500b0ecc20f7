"""Initial layouts: glued layers and random fills never overlap and stay inside their region."""

import math

import numpy as np
import pytest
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


def _prepared(tmp_path, orientation: str, n: int) -> dict:
    """summary.json of a tiny rice cell of n clumps prepared with the given orientation and driven
    for a moment (the order at the drive's start is what is compared)."""
    import json
    from pathlib import Path

    from splitcell.runner import Runner
    from splitcell.scene import parse_scene

    rice = Path(__file__).resolve().parent / "data" / "tiny_rice.yaml"
    text = rice.read_text().replace("particle_count: 40", f"particle_count: {n}")
    text = text.replace("  insert_packing_fraction: 0.15\n  settle_max_time: 0.05\n", "")
    text = text.replace("drive:\n", f"preparation:\n  orientation: {orientation}\n  settle_max_time: 0.2\n  rest: 0.0\n"
                        "  ramp_angle: 0.0\ndrive:\n")
    text = text.replace("    time: 0.02", "    time: 0.002").replace("    every: 0.01\n", "    every: null\n")
    text = text.replace("  checkpoint_every: 0.02\n", "  checkpoint_every: 0.02\n  png: false\n")
    out = tmp_path / orientation
    Runner(parse_scene(text, rice), out, device="cpu", progress=False).run()
    return json.loads((out / "summary.json").read_text())


def test_isotropic_preparation_keeps_axes_isotropic_and_poured_lies_flat(tmp_path):
    """fill.orientation, measured at the start of the drive (summary.json drive_start.order) in a
    tiny rice cell of N = 150 clumps. For axes uniform on the sphere <l_z^2> = 1/3 with variance
    <l_z^4> - <l_z^2>^2 = 1/5 - 1/9 = 4/45 per clump, so a sample of N has a standard error
    se = sqrt(4 / (45 N)) = 0.024: isotropic must lie within 3 se of 1/3 (the inserted cloud
    and the bed at the drive's start), poured below 1/3 - 3 se. While compacting, the frozen
    clumps do not turn: their <l_z^2> stays the inserted one to float32 rounding of the
    quaternions (1e-6), and the bed gets denser (its mean height falls)."""
    n = 150
    se = math.sqrt(4.0 / 45.0 / n)
    iso = _prepared(tmp_path, "isotropic", n)
    pour = _prepared(tmp_path, "poured", n)
    comp = iso["preparation"]["compaction"]
    assert comp["compacted"]["lz2"] == pytest.approx(comp["inserted"]["lz2"], abs=1e-6)
    assert comp["mean_height_m"]["compacted"] < comp["mean_height_m"]["inserted"]
    assert abs(comp["inserted"]["lz2"] - 1.0 / 3.0) <= 3 * se
    start_iso, start_pour = iso["drive_start"]["order"], pour["drive_start"]["order"]
    assert start_iso["clumps"] == start_pour["clumps"] == n
    assert abs(start_iso["lz2"] - 1.0 / 3.0) <= 3 * se, start_iso
    assert start_pour["lz2"] < 1.0 / 3.0 - 3 * se, start_pour
    assert "compaction" not in pour["preparation"] and pour["preparation"]["orientation"] == "poured"
    # the record is the order of the axes: T traceless, S its largest eigenvalue, <l_z^2> = (2 T_zz + 1) / 3
    for rec in (start_iso, start_pour):
        t = np.asarray(rec["T"])
        assert abs(np.trace(t)) < 1e-12 and rec["S"] == pytest.approx(np.linalg.eigvalsh(t)[-1], abs=1e-12)
        assert rec["lz2"] == pytest.approx((2 * t[2, 2] + 1) / 3, abs=1e-12)


# ---- issue 19: the faster insertion gives what the plain algorithms give (bit for bit)


def _glued_layer_reference(diameters_fn, *, r_in, r_out, area_fraction, rng):
    """The plain sequential RSA of glued_layer: one candidate at a time, two scalar draws each,
    tested against every kept grain."""
    area = math.pi * (r_out**2 - r_in**2)
    d_mean = float(np.mean(diameters_fn(1000)))
    target = max(1, int(area_fraction * area / (math.pi * d_mean**2 / 4)))
    pos, dia = [], []
    for dk in diameters_fn(20 * target + 1000):
        rk = 0.5 * dk
        lo, hi = r_in + rk, r_out - rk
        if hi <= lo:
            continue
        rad = math.sqrt(rng.uniform(lo * lo, hi * hi))
        phi = rng.uniform(0, 2 * math.pi)
        p = np.array([rad * math.cos(phi), rad * math.sin(phi), rk])
        if any((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2 < (rk + 0.5 * dq) ** 2 for q, dq in zip(pos, dia)):
            continue
        pos.append(p)
        dia.append(dk)
        if len(pos) >= target:
            break
    return np.asarray(pos).reshape(-1, 3), np.asarray(dia)


@pytest.mark.parametrize("asked, spread", [(0.3, 0.0), (0.5, 0.0), (0.4, 0.2)])
def test_glued_layer_equals_the_plain_sequential_insertion(asked, spread):
    """Same grains in the same order, and the generator left in the same state (the next
    draw equal), for mono and polydisperse layers, below and at the jamming limit."""
    d, r_in, r_out = 0.004, 0.01, 0.04
    out = []
    for fn in (glued_layer, _glued_layer_reference):
        rng = np.random.default_rng(7)
        size = np.random.default_rng(8)
        draw = (lambda n: np.full(n, d)) if spread == 0 else (lambda n: size.uniform(d * (1 - spread), d * (1 + spread), n))
        p, dia = fn(draw, r_in=r_in, r_out=r_out, area_fraction=asked, rng=rng)
        out.append((p, dia, rng.random()))
    assert len(out[0][0]) > 20
    assert out[0][0].tobytes() == out[1][0].tobytes() and out[0][1].tobytes() == out[1][1].tobytes()
    assert out[0][2] == out[1][2]


@pytest.mark.parametrize("periodic", [False, True])
def test_placed_spheres_block_as_one_k_nearest_query_does(periodic):
    """_Placed (trees kept between rounds, several trees) against one tree over all placed
    spheres queried for the 16 nearest: the same spheres blocked, and the same groups (clumps)
    blocked when the passes stop early for groups already blocked."""
    from splitcell.fill import _Placed

    rng = np.random.default_rng(5)
    box = np.array([0.05, 0.05, 1.0]) if periodic else None
    placed = _Placed(box)
    xs, rs = [], []
    for n in (4000, 900, 500, 120, 40, 7):  # several merges and leftover trees
        x = rng.uniform(0, 0.05, (n, 3)) * [1, 1, 0.4]
        r = rng.uniform(0.0005, 0.001, n)
        placed.add(x, r)
        xs.append(x), rs.append(r)
    assert len(placed.parts) > 1
    allx, allr = np.vstack(xs), np.concatenate(rs)
    p = rng.uniform(0, 0.05, (3000, 3)) * [1, 1, 0.5]  # some above the placed ones (z > 0.02)
    rr = rng.uniform(0.0005, 0.001, 3000)
    bound = 0.003  # about 18 placed spheres within it on average, inside the placed layer
    tree = cKDTree(allx, boxsize=box) if periodic else cKDTree(allx)
    dist, idx = tree.query(p, k=16, distance_upper_bound=bound)
    hit = idx < len(allx)
    other = np.where(hit, allr[np.minimum(idx, len(allx) - 1)], 0.0)
    want = np.any(hit & (dist < rr[:, None] + other), axis=1) | hit[:, -1]
    crowded = hit[:, -1]
    overlap = np.any(hit & (dist < rr[:, None] + other), axis=1)
    # every case occurs: clear, blocked by an overlap only, by the count of neighbours only
    assert (~want).sum() > 100 and (overlap & ~crowded).sum() > 50 and (crowded & ~overlap).sum() > 20
    got = placed.blocked(p, rr, bound)
    assert np.array_equal(got, want)
    group = np.sort(rng.integers(0, 400, len(p)))
    want_g = np.bincount(group[want], minlength=400) > 0
    got_g = np.bincount(group[placed.blocked(p, rr, bound, group=group)], minlength=400) > 0
    assert np.array_equal(got_g, want_g)


def test_drop_clashes_equals_the_ordered_loop():
    """Pairs whose ends appear in no other pair are done at once: the result is the loop's over
    all pairs in their order (which matters: (1, 2) then (2, 3) keeps 3, the reverse drops it)."""
    from splitcell.fill import _drop_clashes

    rng = np.random.default_rng(2)
    for trial in range(50):
        n = 200
        m = int(rng.integers(0, 150))
        a, b = rng.integers(0, n, m), rng.integers(0, n, m)
        ok = a != b
        a, b = a[ok], b[ok]
        want = np.ones(n, bool)
        for x, y in zip(a, b):
            if want[x] and want[y]:
                want[max(x, y)] = False
        got = np.ones(n, bool)
        _drop_clashes(got, a, b)
        assert np.array_equal(got, want)
    for order, kept3 in (([1, 2], [2, 3]), True), (([2, 1], [3, 2]), False):
        keep = np.ones(4, bool)
        _drop_clashes(keep, np.array(order[0]), np.array(order[1]))
        assert keep[3] == kept3


def test_isotropic_preparation_holds_one_simulation_on_the_device_at_a_time(monkeypatch):
    """Simulation.prepare (fill.orientation: isotropic) used to build the compaction's Simulation
    while the inserted cloud's was alive, and the rebuilt one while the compaction's was, so the
    peak memory was ~2x resources.estimate. Every device array of Model, State, Contacts and
    Stepper is tracked by a weak reference: when a Model is built, none of an earlier build's
    arrays may be alive (three builds: the inserted cloud, the compaction, the rebuilt bed)."""
    import weakref
    from pathlib import Path

    import warp as wp

    from splitcell import model as model_mod, simulation as sim_mod
    from splitcell.scene import parse_scene

    builds: list[list] = []  # weak references to the device arrays of each build
    alive_at_build: list[int] = []

    def track(obj):
        refs = [weakref.ref(a) for a in vars(obj).values() if isinstance(a, wp.array)]
        assert refs, type(obj).__name__
        builds[-1].extend(refs)
        return obj

    finalize = model_mod.ModelBuilder.finalize

    def finalize_tracked(self, device):
        alive_at_build.append(sum(r() is not None for b in builds for r in b))
        builds.append([])
        return track(finalize(self, device))

    def wrap(cls):
        return lambda *a, **k: track(cls(*a, **k))

    monkeypatch.setattr(model_mod.ModelBuilder, "finalize", finalize_tracked)
    for name in ("State", "Contacts", "Stepper"):
        monkeypatch.setattr(sim_mod, name, wrap(getattr(sim_mod, name)))
    rice = Path(__file__).resolve().parent / "data" / "tiny_rice.yaml"
    text = rice.read_text().replace("  seed: 5\n", "  seed: 5\n  orientation: isotropic\n  compaction_time: 0.002\n")
    sim = sim_mod.Simulation(parse_scene(text, rice), "cpu", graphs=False)
    sim.prepare()
    assert sim.compaction["time_s"] == pytest.approx(0.002, rel=0.05)
    assert alive_at_build == [0, 0, 0]
    assert sum(r() is not None for r in builds[2]) == len(builds[2])  # the rebuilt bed's arrays are the live ones
