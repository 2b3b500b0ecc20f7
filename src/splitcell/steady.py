"""The steady window of a run's samples, in consecutive blocks (the analyses' error blocks)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .quantities import finite as _f

N_BLOCKS = 10
MIN_BLOCKS = 8


@dataclass
class Window:
    """Steady window over samples 0..n-1: samples i0..n-1 in consecutive blocks."""

    n: int
    i0: int
    blocks: list
    note: str | None = None

    @property
    def nb(self) -> int:
        return len(self.blocks)

    def block_of(self, sample_index: np.ndarray) -> np.ndarray:
        """Block id of each sample index (-1 outside the steady window)."""
        out = np.full(len(sample_index), -1, dtype=int)
        for b, blk in enumerate(self.blocks):
            out[(sample_index >= blk[0]) & (sample_index <= blk[-1])] = b
        return out

    def describe(self, times: np.ndarray | None = None) -> dict:
        d = {"samples": self.n - self.i0, "blocks": self.nb, "first_sample": self.i0, "of_samples": self.n}
        if times is not None and self.n > 0:
            d["t_start_s"] = _f(times[self.i0])
            d["t_end_s"] = _f(times[-1])
        if self.note:
            d["note"] = self.note
        return d


def steady_window(n: int, fraction: float) -> Window:
    """The last `fraction` of n samples, split into min(10, samples) consecutive blocks."""
    if n <= 0:
        return Window(0, 0, [], "no samples")
    n_st = min(n, max(1, int(round(fraction * n))))
    i0 = n - n_st
    nb = min(N_BLOCKS, n_st)
    blocks = [b for b in np.array_split(np.arange(i0, n), nb) if len(b)]
    note = None
    if nb < MIN_BLOCKS:
        note = f"only {nb} block(s) in the steady window (fewer than {MIN_BLOCKS}): block errors are rough or missing"
    return Window(n, i0, blocks, note)
