"""Quantities and JSON helpers shared by the analyses: a finite float or None, a quantity
{value, error, unit, ...}, rounded nested lists, NaN-free JSON (results.json has no NaN)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def finite(x) -> float | None:
    """Float, or None for None / non-finite values (JSON has no NaN)."""
    if x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def quantity(value, error=None, unit: str = "1", **extra) -> dict:
    """A quantity {"value", "error", "unit", ...extra}."""
    out = {"value": finite(value), "error": finite(error), "unit": unit}
    out.update(extra)
    return out


def not_fitted(unit: str, reason: str, **extra) -> dict:
    """A quantity that could not be determined, with the reason."""
    return quantity(None, None, unit, note=f"not fitted: {reason}", **extra)


def rounded_list(a, digits: int = 7) -> list:
    """Nested list of floats (None for non-finite), rounded to `digits` significant digits."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        v = finite(a)
        return v if v is None else float(f"{v:.{digits}g}")
    return [rounded_list(x, digits) for x in a]


def json_default(o):
    if isinstance(o, np.ndarray):
        return rounded_list(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return finite(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")


def clean(o):
    """Replace non-finite floats by None, recursively."""
    if isinstance(o, dict):
        return {k: clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [clean(v) for v in o]
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    return o


def up(x: float, digits: int = 3) -> str:
    """x rounded up to `digits` significant digits, as text: a named "at least" fix that is enough."""
    return _rounded(x, digits, math.ceil)


def down(x: float, digits: int = 3) -> str:
    """x rounded down to `digits` significant digits, as text: a named "at most" fix that is enough."""
    return _rounded(x, digits, math.floor)


def _rounded(x: float, digits: int, fn) -> str:
    if x == 0 or not math.isfinite(x):
        return f"{x:.{digits}g}"
    e = math.floor(math.log10(abs(x))) - digits + 1
    return f"{fn(x / 10.0**e) * 10.0**e:.{digits}g}"
