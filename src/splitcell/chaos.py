"""Fault injection for benchmarks/chaos.py: kill -9 the process at a named moment of a write.

Inert unless the environment sets SPLITCELL_CHAOS=<point>:<n>: the n-th time the run passes
`point(<point>)` it sends itself SIGKILL (no cleanup, no flush, like a crash or an OOM kill).
A point name ending in "~" kills from a timer thread after a random delay of 0 to 2 ms, so
the kill lands inside the C library call that follows (an HDF5 flush, a file copy).
"""

from __future__ import annotations

import os
import random
import signal
import threading

_SPEC = os.environ.get("SPLITCELL_CHAOS", "")
_counts: dict[str, int] = {}


def point(name: str) -> None:
    if not _SPEC:
        return
    want, _, n = _SPEC.rpartition(":")
    timed = want.endswith("~")
    if want.rstrip("~") != name:
        return
    _counts[name] = _counts.get(name, 0) + 1
    if _counts[name] != int(n):
        return
    if timed:
        delay = random.Random(os.getpid()).uniform(0.0, 0.002)
        threading.Timer(delay, os.kill, (os.getpid(), signal.SIGKILL)).start()
    else:
        os.kill(os.getpid(), signal.SIGKILL)
