"""Content checks of the PNG plots (instead of "the file exists"): the decoded image has the
figure's pixel size, and the data were drawn: marks of the given colours, or (black markers)
solid black blobs. A filled marker of ms points at `dpi` is a disc of ms dpi / 72 pixels
across whose inside is solid black; frames, ticks and text are strokes of 1-2 pixels, which
hold almost no pixel whose 3 x 3 neighbourhood is all black."""

from __future__ import annotations

import numpy as np
from matplotlib import colors as mcolors
from matplotlib import image as mimage


def read(path) -> np.ndarray:
    return mimage.imread(str(path))[..., :3].astype(float)


def assert_size(img: np.ndarray, figsize: tuple[float, float], dpi: int) -> None:
    assert img.shape[:2] == (round(figsize[1] * dpi), round(figsize[0] * dpi)), img.shape


def count_colour(img: np.ndarray, colour: str, tol: float = 0.12) -> int:
    """Pixels within tol (per channel, 0..1) of a named matplotlib colour."""
    rgb = np.array(mcolors.to_rgb(colour))
    return int(np.sum(np.all(np.abs(img - rgb) < tol, axis=-1)))


def solid_black(img: np.ndarray) -> int:
    """Pixels that are black together with their 8 neighbours (the inside of filled marks)."""
    k = img.sum(-1) < 0.6
    solid = k[1:-1, 1:-1].copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            solid &= k[1 + dy : k.shape[0] - 1 + dy, 1 + dx : k.shape[1] - 1 + dx]
    return int(solid.sum())


def assert_drawn(path, figsize, dpi, *, colours=(), black_marks=0, ms=4.0, min_pixels=20) -> np.ndarray:
    """The figure's size; at least min_pixels of each colour; at least black_marks filled black
    markers of size ms (each counted as half its inner area, (ms dpi / 72 / 2 - 1)^2 pi / 2)."""
    img = read(path)
    assert_size(img, figsize, dpi)
    if black_marks:
        per_mark = 0.5 * np.pi * max(ms * dpi / 72 / 2 - 1, 1) ** 2
        assert solid_black(img) >= black_marks * per_mark, (path, solid_black(img), black_marks * per_mark)
    for c in colours:
        assert count_colour(img, c) >= min_pixels, (path, c)
    return img
