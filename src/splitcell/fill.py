"""Seeded, reproducible initial configurations: grain sizes, non-overlapping insertion, glued layers."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from .scene import FillMethod, Particles, SizeDistribution


class FillError(ValueError):
    pass


def sample_diameters(p: Particles, count: int, rng: np.random.Generator) -> np.ndarray:
    """Diameters, m, drawn from the scene's size distribution (clipped at +-2.5 sigma)."""
    d, w = p.diameter, p.width
    if p.distribution == SizeDistribution.mono:
        return np.full(count, d)
    if p.distribution == SizeDistribution.uniform:
        return rng.uniform(d * (1 - w), d * (1 + w), count)
    z = np.clip(rng.standard_normal(count), -2.5, 2.5)
    if p.distribution == SizeDistribution.normal:
        return d * (1 + w * z)
    return d * np.exp(w * z)


def diameter_range(p: Particles) -> tuple[float, float]:
    """Smallest and largest diameter the distribution can produce, m."""
    d, w = p.diameter, p.width
    if p.distribution == SizeDistribution.mono:
        return d, d
    if p.distribution == SizeDistribution.uniform:
        return d * (1 - w), d * (1 + w)
    if p.distribution == SizeDistribution.normal:
        return d * (1 - 2.5 * w), d * (1 + 2.5 * w)
    return d * math.exp(-2.5 * w), d * math.exp(2.5 * w)


def mean_volume(p: Particles, rng_seed: int = 12345) -> float:
    """Mean grain volume, m^3 (Monte Carlo for polydisperse distributions)."""
    if p.distribution == SizeDistribution.mono:
        return math.pi / 6 * p.diameter**3
    d = sample_diameters(p, 200_000, np.random.default_rng(rng_seed))
    return float(np.mean(math.pi / 6 * d**3))


class _Placed:
    merge = 8
    """Spheres placed so far (centres, radii), for the insertion's overlap test against them.

    The k-d trees are kept between rounds: each round's new spheres get a tree of their own,
    and the last two trees are merged (rebuilt as one) while the newer holds at least 1/merge
    of the older one, so there are O(log N) trees and each sphere is rebuilt O(log N) times
    (one tree over all placed spheres each round cost O(N log N) per round; merge = 8 was the
    fastest of 2, 4, 8, 16, 32 for rice34's 720,000 member spheres, 36 rounds). blocked() gives
    the same answer as one query of one tree over all spheres: per pair the same distance, and
    the k nearest within the bound are counted over all trees."""

    def __init__(self, boxsize=None):
        self.boxsize = boxsize
        self.parts: list[tuple[np.ndarray, np.ndarray, cKDTree]] = []

    def __len__(self) -> int:
        return sum(len(r) for _, r, _ in self.parts)

    def _tree(self, x: np.ndarray) -> cKDTree:
        return cKDTree(x, boxsize=self.boxsize) if self.boxsize is not None else cKDTree(x)

    def add(self, x: np.ndarray, r: np.ndarray) -> None:
        if len(r) == 0:
            return
        self.parts.append((x, r, self._tree(x)))
        while len(self.parts) > 1 and self.merge * len(self.parts[-1][1]) >= len(self.parts[-2][1]):
            (xa, ra, _), (xb, rb, _) = self.parts[-2], self.parts[-1]
            x2, r2 = np.vstack([xa, xb]), np.concatenate([ra, rb])
            self.parts[-2:] = [(x2, r2, self._tree(x2))]

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.parts:
            return np.empty((0, 3)), np.empty(0)
        return np.vstack([x for x, _, _ in self.parts]), np.concatenate([r for _, r, _ in self.parts])

    def _nearest(self, p: np.ndarray, rr: np.ndarray, bound: float, k: int):
        """(any of the k nearest placed spheres within bound of each of p overlaps it, how many of
        them are within bound), summed over the trees."""
        bad = np.zeros(len(p), bool)
        count = np.zeros(len(p), np.int64)
        for _, r_t, tree in self.parts:
            n = len(r_t)
            dist, idx = tree.query(p, k=min(k, n), distance_upper_bound=bound, workers=-1)  # all cores: the same answer
            dist = dist.reshape(len(p), -1)
            idx = idx.reshape(len(p), -1)
            hit = idx < n
            other = np.where(hit, r_t[np.minimum(idx, n - 1)], 0.0)
            bad |= np.any(hit & (dist < rr[:, None] + other), axis=1)
            count += hit.sum(axis=1)
        return bad, count

    def blocked(self, p: np.ndarray, rr: np.ndarray, bound: float, group=None, k: int = 16) -> np.ndarray:
        """Spheres (p, rr; radii <= bound / 2) that overlap a placed sphere, or have k or more placed
        spheres closer than `bound` (more neighbours than a k-nearest query examines: rejected to
        stay safe). That is what one k-nearest query of one tree over all placed spheres decides:
        an overlapping sphere lies within bound, so it is among the k nearest unless k others
        are closer.

        group (non-decreasing ints, one per sphere, e.g. its clump): a group with a blocked sphere
        is rejected whole, so its spheres are only reported as far as the cheaper passes find:
        first every fourth sphere of each group against the nearest placed sphere of each tree,
        then the other spheres of the groups still clear, then the k nearest for the spheres of
        the groups still clear. Exact for each group (blocked or not)."""
        n = len(p)
        bad = np.zeros(n, bool)
        if group is None:
            passes = [np.arange(n)]
        else:
            first = np.searchsorted(group, group, side="left")
            size = np.searchsorted(group, group, side="right") - first
            local = np.arange(n) - first
            mid = local == size // 2
            sub = (local % 4 == 0) & ~mid
            passes = [np.flatnonzero(mid), np.flatnonzero(sub), np.flatnonzero(~(mid | sub))]
        dead = None
        for idx in passes:
            if dead is not None:
                idx = idx[~dead[group[idx]]]
            if len(idx):
                bad[idx], _ = self._nearest(p[idx], rr[idx], bound, 1)
            if group is not None:
                dead = np.bincount(group[bad], minlength=int(group[-1]) + 1) > 0
        live = np.flatnonzero(~bad) if group is None else np.flatnonzero(~dead[group])
        if len(live):
            b2, count = self._nearest(p[live], rr[live], bound, k)
            bad[live] = b2 | (count >= k)
        return bad


def _drop_clashes(keep: np.ndarray, ca: np.ndarray, cb: np.ndarray) -> None:
    """For the clashing pairs (ca[i], cb[i]) in their order: where both are still kept, drop the
    larger index (in place). Pairs whose two ends are in no other pair are independent (both
    ends are kept when they come, so the larger is dropped) and are done at once; the order of
    the rest is kept in a loop."""
    if len(ca) == 0:
        return
    ends = np.concatenate([ca, cb])
    uniq, inv, cnt = np.unique(ends, return_inverse=True, return_counts=True)
    deg = cnt[inv]
    lone = (deg[: len(ca)] == 1) & (deg[len(ca):] == 1)
    keep[np.maximum(ca[lone], cb[lone])] = False
    for a, b in zip(ca[~lone].tolist(), cb[~lone].tolist()):
        if keep[a] and keep[b]:
            keep[max(a, b)] = False


def _rsa(radii: np.ndarray, sample, max_rounds: int = 2000, reject=None) -> tuple[np.ndarray, np.ndarray]:
    """Random sequential addition: uniform candidates, each accepted if it overlaps nothing placed.

    `sample(n)` draws n candidate centres. Each round draws at least 4096 candidates, at least
    one per grain still to place (grain c % remaining); a candidate survives if it overlaps no
    placed grain (k-d tree), each grain keeps its first survivor, and survivors that overlap an
    earlier survivor of the same round are dropped. Grains not placed try again next round.
    `reject(centres, radii)`, if given, returns a mask of candidates that a wall blocks.
    Returns (centres, radii) in the order of placement.
    """
    placed = _Placed()
    todo = np.asarray(radii, float)
    r_max = float(todo.max())
    for _ in range(max_rounds):
        if len(todo) == 0:
            return placed.arrays()
        m = min(max(len(todo), 4096), 400_000)
        owner = np.arange(m) % len(todo)
        br = todo[owner]
        batch = sample(m)
        ok = ~placed.blocked(batch, br, 2 * r_max) if len(placed) else np.ones(m, bool)
        if reject is not None:
            ok &= ~reject(batch, br)
        cand = np.flatnonzero(ok)
        _, first = np.unique(owner[cand], return_index=True)
        cand = cand[np.sort(first)]
        if len(cand) > 1:
            pairs = cKDTree(batch[cand]).query_pairs(2 * r_max, output_type="ndarray")
            keep = np.ones(len(cand), bool)
            if len(pairs):
                a, b = cand[pairs[:, 0]], cand[pairs[:, 1]]
                bad = np.linalg.norm(batch[a] - batch[b], axis=1) < br[a] + br[b]
                _drop_clashes(keep, pairs[bad, 0], pairs[bad, 1])
            cand = cand[keep]
        placed.add(batch[cand], br[cand])
        taken = np.zeros(len(todo), bool)
        taken[owner[cand]] = True
        todo = todo[~taken]
    raise FillError(
        f"random insertion placed only {len(placed)} of {len(radii)} grains: lower "
        "fill.insert_packing_fraction (a looser, taller cloud) or raise geometry.container_height"
    )


def _layer_sites(method: FillMethod, r_in: float, r_max: float, pitch: float, k: int) -> np.ndarray:
    """(x, y) sites of lattice layer k inside radius r_in - r_max: a square grid (lattice) or a
    triangular one shifted A, B, C from layer to layer (hexagonal: face-centred cubic stacking)."""
    lim = r_in - r_max
    if method == FillMethod.lattice:
        g = np.arange(-lim, lim + 1e-12, pitch)
        gx, gy = np.meshgrid(g, g)
    else:
        h = pitch * math.sqrt(3.0) / 2.0
        rows = np.arange(-lim - pitch, lim + pitch + 1e-12, h)
        cols = np.arange(-lim - pitch, lim + pitch + 1e-12, pitch)
        gx, gy = np.meshgrid(cols, rows)
        gx = gx + 0.5 * pitch * (np.arange(len(rows)) % 2)[:, None]
        shift = k % 3  # A B C stacking
        gx, gy = gx + 0.5 * pitch * shift, gy + pitch / (2.0 * math.sqrt(3.0)) * shift
    inside = gx**2 + gy**2 <= (r_in - 0.05 * pitch) ** 2
    return np.column_stack([gx[inside], gy[inside]])


def _lattice(method: FillMethod, r_in: float, r_max: float, pitch: float, z0: float, layers: int) -> np.ndarray:
    dz = pitch if method == FillMethod.lattice else pitch * math.sqrt(2.0 / 3.0)
    out = []
    for k in range(layers):
        xy = _layer_sites(method, r_in, r_max, pitch, k)
        out.append(np.column_stack([xy, np.full(len(xy), z0 + dz * k)]))
    return np.vstack(out) if out else np.zeros((0, 3))


def fill_cylinder(
    diameters: np.ndarray,
    *,
    radius: float,
    z_bottom: float,
    method: FillMethod,
    packing_fraction: float,
    rng: np.random.Generator,
    reject=None,
    overlap: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Centres of non-overlapping grains in a cylinder of `radius` above `z_bottom`.

    Returns (positions (N,3), diameters (N,) in the same order, top of the cloud, m). `packing_fraction` sets the height of the
    loose cloud (random method); the lattice uses a cubic lattice of pitch 1.05 d_max with a
    random jitter of 0.02 r_max and a random assignment of sizes to sites (packing 0.52 (d/1.05
    d_max)^3); hexagonal stacks triangular layers of pitch 1.02 d_max face-centred cubic, jitter
    0.01 r_max (packing 0.74 (d/1.02 d_max)^3: about 0.60 for a +-5% spread, so settling is short). `reject` marks
    positions blocked by extra walls (see _rsa). `overlap` > 0 (lattice only, a stress test)
    shrinks the pitch to 2 r_max (1 - overlap): neighbouring grains of d_max then overlap by
    overlap x d_max (the jitter is then min(0.02, 0.05 overlap) r_max, so pair overlaps stay within about
    5% of the asked one); the bottom layer and the side wall are not overlapped.
    """
    n = len(diameters)
    r = 0.5 * diameters
    r_max = float(r.max())
    r_in = radius - r_max * 1.02
    if r_in <= 0:
        raise FillError("the container is narrower than one grain")
    if method in (FillMethod.lattice, FillMethod.hexagonal):
        # hexagonal: nearly touching (pitch 1.02 d_max, jitter 0.01 r_max: the closest pair stays
        # 2.04 - 2 sqrt(3) 0.01 = 2.005 r_max apart), so the bed is dense before it settles
        loose = 2.1 if method == FillMethod.lattice else 2.04
        pitch = loose * r_max if overlap <= 0 else 2.0 * r_max * (1.0 - overlap)
        z0 = z_bottom + r_max * 1.02
        layers = int(math.ceil(n / max(1, len(_layer_sites(method, r_in, r_max, pitch, 0)))))
        pos = np.empty((0, 3))
        while len(pos) < n:
            pos = _lattice(method, r_in, r_max, pitch, z0, layers)
            if len(pos) == 0:
                raise FillError("the container is too narrow for a lattice fill")
            if reject is not None:
                pos = pos[~reject(pos, np.full(len(pos), r_max))]
            layers = int(math.ceil(layers * 1.5)) + 1
        pos = pos[np.argsort(pos[:, 2], kind="stable")][:n]  # fill from the bottom up
        # the jitter breaks the lattice's symmetry; with an asked overlap it is kept to 5% of it
        jitter = (0.02 if method == FillMethod.lattice else 0.01) * r_max
        if overlap > 0:
            jitter = min(0.02, 0.05 * overlap) * r_max
        pos += rng.uniform(-jitter, jitter, pos.shape)
        rng.shuffle(pos)
        return pos, np.asarray(diameters, float), float(pos[:, 2].max() + r_max)
    vol = float(np.sum(4.0 / 3.0 * math.pi * r**3))
    height = vol / (packing_fraction * math.pi * r_in**2)
    z0 = z_bottom + r_max * 1.02

    def sample(m: int) -> np.ndarray:
        rad = r_in * np.sqrt(rng.uniform(0, 1, m))
        phi = rng.uniform(0, 2 * np.pi, m)
        return np.column_stack([rad * np.cos(phi), rad * np.sin(phi), rng.uniform(z0, z0 + height, m)])

    pos, r_placed = _rsa(r, sample, reject=reject)
    return pos, 2 * r_placed, float(z0 + height + r_max)


def glued_layer(
    diameters_fn,
    *,
    r_in: float,
    r_out: float,
    area_fraction: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Grains resting on the plane z = 0 with centres in r_in + r .. r_out - r, randomly placed
    without overlap up to `area_fraction` of the annulus (capped by what RSA reaches, ~0.54).

    Returns (positions, diameters).
    """
    area = math.pi * (r_out**2 - r_in**2)
    d_mean = float(np.mean(diameters_fn(1000)))
    target = max(1, int(area_fraction * area / (math.pi * d_mean**2 / 4)))
    cand_d = np.asarray(diameters_fn(20 * target + 1000), float)
    # Sequential RSA over the candidates in order: candidate k (if its band lo..hi is not empty)
    # draws its radius^2 and its angle (two doubles, in this order) and is kept when it overlaps
    # no kept grain; stop at `target` grains. The draws of all candidates are made at once and
    # the generator is then left where the candidates actually used would have left it.
    rk = 0.5 * cand_d
    lo, hi = r_in + rk, r_out - rk
    valid = np.flatnonzero(hi > lo)
    state = rng.bit_generator.state
    u = rng.random(2 * len(valid))
    lo2, hi2 = lo[valid] * lo[valid], hi[valid] * hi[valid]
    rad = np.sqrt(lo2 + (hi2 - lo2) * u[0::2])  # Generator.uniform(a, b) = a + (b - a) u
    phi = (2 * math.pi) * u[1::2]
    # math.cos / math.sin (libm), as one call per grain did: numpy's vector cos may round differently
    x = rad * np.array([math.cos(f) for f in phi.tolist()])
    y = rad * np.array([math.sin(f) for f in phi.tolist()])
    z, rv, dv = rk[valid], rk[valid], cand_d[valid]
    pts = np.column_stack([x, y, z])
    h = float(cand_d.max())
    kept: list[int] = []
    used = len(valid)
    chunk = 4096
    for s in range(0, len(valid), chunk):
        e = min(s + chunk, len(valid))
        c = pts[s:e]
        blocked = np.zeros(e - s, bool)
        if kept:
            ki = np.asarray(kept)
            sd = cKDTree(c).sparse_distance_matrix(cKDTree(pts[ki]), 1.01 * h, output_type="ndarray")
            i, j = sd["i"], ki[sd["j"]]
            d = pts[s + i] - pts[j]
            clash = d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2 < (rv[s + i] + rv[j]) ** 2
            blocked[i[clash]] = True
        pr = cKDTree(c).query_pairs(1.01 * h, output_type="ndarray")
        later: dict[int, list[int]] = {}
        if len(pr):
            a, b = pr.min(axis=1), pr.max(axis=1)
            d = c[a] - c[b]
            clash = d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2 < (rv[s + a] + rv[s + b]) ** 2
            for p_, q_ in zip(a[clash].tolist(), b[clash].tolist()):
                later.setdefault(q_, []).append(p_)
        taken = np.zeros(e - s, bool)
        done = False
        for k in np.flatnonzero(~blocked).tolist():
            if any(taken[i_] for i_ in later.get(k, ())):
                continue
            taken[k] = True
            kept.append(s + k)
            if len(kept) >= target:
                used, done = s + k + 1, True
                break
        if done:
            break
    rng.bit_generator.state = state
    rng.random(2 * used)
    ki = np.asarray(kept, np.int64)
    return pts[ki].reshape(-1, 3), dv[ki]


def accept_clumps(p, rr, bad, cand, owner, m, placed: _Placed, r_mem):
    """One round of random clump insertion. Of m candidate clumps (member centres p, radii rr,
    candidate index cand per member, grain owner per candidate; bad: members already out of
    bounds), keep at most one candidate per grain whose members touch no placed member (placed,
    a _Placed whose boxsize is the periodic box: x and y by minimum image, or None) and no
    member of a kept candidate of another clump. Returns (keep per candidate, sel per member)."""
    boxsize = placed.boxsize
    periodic = boxsize is not None
    ok = np.bincount(cand[bad], minlength=m) == 0
    if len(placed):
        live = np.flatnonzero(ok[cand])  # members of candidates that no wall rejects
        if len(live):
            blk = placed.blocked(p[live], rr[live], 2 * r_mem, group=cand[live])
            ok &= np.bincount(cand[live[blk]], minlength=m) == 0
    alive = np.flatnonzero(ok)
    _, first = np.unique(owner[alive], return_index=True)
    alive = alive[np.sort(first)]
    keep = np.zeros(m, bool)
    keep[alive] = True
    sel = keep[cand]
    if len(alive) > 1:
        ps, rs, cs = p[sel], rr[sel], cand[sel]
        pairs = (cKDTree(ps, boxsize=boxsize) if periodic else cKDTree(ps)).query_pairs(2 * r_mem, output_type="ndarray")
        if len(pairs):
            a, b = pairs[:, 0], pairs[:, 1]
            other = cs[a] != cs[b]  # members of one clump overlap by design: most pairs
            a, b = a[other], b[other]
            dv = ps[a] - ps[b]
            if periodic:
                per = np.asarray(boxsize, float)
                dv[:, :2] -= per[:2] * np.round(dv[:, :2] / per[:2])
            clash = np.linalg.norm(dv, axis=1) < rs[a] + rs[b]
            _drop_clashes(keep, cs[a[clash]], cs[b[clash]])
        sel = keep[cand]
    return keep, sel


def insert_clumps(
    templates: list,
    template_id: np.ndarray,
    *,
    sample,
    out_of_bounds,
    wrap=None,
    boxsize=None,
    z_empty: float = 0.0,
    max_rounds: int = 3000,
    where: str = "",
    hint: str = "",
) -> tuple[np.ndarray, np.ndarray, float]:
    """Random sequential addition of rigid clumps in rounds of up to 100,000 candidates: each
    grain still to place gets a candidate pose from sample(m) -> (centres (m,3), quaternions
    (m,4)); out_of_bounds(p, rr) flags member spheres that leave the region; wrap (periodic
    boxes) maps positions into the box, boxsize is the matching cKDTree period (accept_clumps).
    Returns (centres (B,3), quaternions (B,4) x y z w, top of the cloud (z_empty for no grains))."""
    from .shapes import rotate

    template_id = np.asarray(template_id)
    nb = len(template_id)
    r_mem = max(float(t.radii.max()) for t in templates)
    # the templates' members as flat arrays: template t's are start[t] .. start[t] + size[t]
    size = np.array([len(t.radii) for t in templates], np.int64)
    start = np.concatenate([[0], np.cumsum(size)[:-1]])
    all_offs = np.vstack([np.asarray(t.offsets, float).reshape(-1, 3) for t in templates])
    all_r = np.concatenate([np.asarray(t.radii, float) for t in templates])
    placed_x = np.zeros((nb, 3))
    placed_q = np.tile([0.0, 0.0, 0.0, 1.0], (nb, 1))
    placed = _Placed(boxsize)
    todo = np.arange(nb)
    for _ in range(max_rounds):
        if len(todo) == 0:
            members, members_r = placed.arrays()
            top = float(np.max(members[:, 2] + members_r)) if len(members) else z_empty
            return placed_x, placed_q, top
        m = min(max(len(todo), 2048), 100_000)
        owner = todo[np.arange(m) % len(todo)]
        cx, cq = sample(m)
        tpl = template_id[owner]
        counts = size[tpl]
        cand = np.repeat(np.arange(m), counts)
        # member j of candidate c: template member start[tpl[c]] + j
        first = np.cumsum(counts) - counts
        flat = start[tpl][cand] + (np.arange(len(cand)) - first[cand])
        offs = all_offs[flat]
        rr = all_r[flat]
        p = cx[cand] + rotate(cq[cand], offs)
        bad = out_of_bounds(p, rr)
        if wrap is not None:
            p, cx = wrap(p), wrap(cx)
        keep, sel = accept_clumps(p, rr, bad, cand, owner, m, placed, r_mem)
        done = np.flatnonzero(keep)
        placed_x[owner[done]] = cx[done]
        placed_q[owner[done]] = cq[done]
        placed.add(p[sel], rr[sel])
        done_mask = np.zeros(nb, bool)
        done_mask[owner[done]] = True
        todo = todo[~done_mask[todo]]
    raise FillError(
        f"random insertion placed only {nb - len(todo)} of {nb} grains{where}: lower "
        f"fill.insert_packing_fraction (a looser, taller cloud){hint}"
    )


def fill_cylinder_clumps(
    templates: list,
    template_id: np.ndarray,
    *,
    radius: float,
    z_bottom: float,
    packing_fraction: float,
    rng: np.random.Generator,
    reject=None,
    max_rounds: int = 3000,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Random sequential addition of rigid clumps: uniform random centres in the cylinder and
    isotropic random orientations (uniform quaternions), accepted when no member sphere overlaps
    a placed member, the side wall, the bottom (z_bottom) or an extra wall (`reject`).

    The cloud's height is set by `packing_fraction` of the grains' volume. Returns (centres (B,3),
    quaternions (B,4) x y z w, top of the cloud, m).
    """
    from .shapes import random_quaternions

    template_id = np.asarray(template_id)
    vol = float(sum(templates[t].volume for t in template_id))
    height = vol / (packing_fraction * math.pi * radius**2)
    r_mem = max(float(t.radii.max()) for t in templates)
    r_bound = max(t.bounding_radius for t in templates)

    def sample(m):
        rad = (radius - r_mem) * np.sqrt(rng.uniform(0, 1, m))
        phi = rng.uniform(0, 2 * np.pi, m)
        z = rng.uniform(z_bottom + r_mem, z_bottom + height + r_bound, m)
        return np.column_stack([rad * np.cos(phi), rad * np.sin(phi), z]), random_quaternions(m, rng)

    def out_of_bounds(p, rr):
        bad = (np.hypot(p[:, 0], p[:, 1]) + rr > radius) | (p[:, 2] - rr < z_bottom)
        if reject is not None:
            bad |= reject(p, rr)
        return bad

    return insert_clumps(
        templates, template_id, sample=sample, out_of_bounds=out_of_bounds, max_rounds=max_rounds,
        hint=" or raise geometry.container_height",
    )


def glued_hex_layer(
    d: float, *, r_in: float, r_out: float, rng: np.random.Generator, pitch: float = 1.01
) -> tuple[np.ndarray, np.ndarray]:
    """A dense layer of equal grains of diameter d resting on the plane z = 0: a hexagonal lattice
    of spacing pitch x d (area fraction 0.89 for pitch 1.01), randomly rotated and shifted, with
    centres in r_in + d/2 .. r_out - d/2. Returns (positions, diameters)."""
    a = pitch * d
    n = int(math.ceil(r_out / a)) + 2
    i, j = np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1), indexing="ij")
    px = a * (i + 0.5 * j) + rng.uniform(0, a)
    py = a * (math.sqrt(3) / 2) * j + rng.uniform(0, a)
    phi = rng.uniform(0, 2 * math.pi)
    x = math.cos(phi) * px - math.sin(phi) * py
    y = math.sin(phi) * px + math.cos(phi) * py
    rr = np.hypot(x, y)
    keep = (rr >= r_in + 0.5 * d) & (rr <= r_out - 0.5 * d)
    pos = np.column_stack([x[keep], y[keep], np.full(int(keep.sum()), 0.5 * d)])
    return pos, np.full(len(pos), d)


def spatial_order(points: np.ndarray, cell: float) -> np.ndarray:
    """Permutation that puts points in Morton (Z-curve) order of cells of size `cell`.

    Neighbours in space become neighbours in memory, so the contact kernels' reads of a
    sphere's neighbours hit the same cache lines; grains in the split-bottom cell keep most of
    their neighbours for a long time (the core turns rigidly, the outside rests)."""
    p = np.asarray(points, float).reshape(-1, 3)
    if len(p) == 0:
        return np.zeros(0, np.int64)
    c = np.floor((p - p.min(0)) / cell).astype(np.int64)
    c = np.minimum(c, (1 << 21) - 1)
    key = np.zeros(len(p), np.int64)
    for bit in range(21):
        for axis in range(3):
            key |= ((c[:, axis] >> bit) & 1) << (3 * bit + axis)
    return np.argsort(key, kind="stable")
