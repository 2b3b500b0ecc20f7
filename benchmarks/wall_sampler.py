"""Where the main thread's wall time goes (issue 19): a sampling profiler of one thread.

    from wall_sampler import WallSampler
    with WallSampler(interval=0.005) as ws:
        Runner(...).run()
    ws.report(top=25)  # dict: samples, charged seconds, self and inclusive seconds and shares per function

A daemon thread reads sys._current_frames() of the thread that started it every `interval`
seconds and charges the wall time since its previous look to the innermost Python frame (self)
and to every distinct function on the stack (inclusive). Unlike cProfile it does not slow the
profiled thread's Python down, and a wait inside a C call that releases the GIL (a device->host
copy, wp.synchronize, Warp's ctypes calls, large numpy loops) is charged to the Python function
that made the call: the shares are of wall time, GPU waits included. A C call that HOLDS the GIL
keeps the sampler from waking; the time it held is charged, at the sampler's next look, to
whatever runs then (weighting by elapsed time keeps the total right, not always the name). The
sampler thread itself takes the GIL briefly every interval (at 5 ms, well under 1% of a loop).
"""

from __future__ import annotations

import collections
import sys
import threading
import time


def _name(code) -> str:
    f = code.co_filename
    for marker in ("/splitcell/", "/warp/", "/numpy/", "/h5py/", "/benchmarks/"):
        if marker in f:
            f = marker.strip("/") + "/" + f.split(marker, 1)[1]
            break
    else:
        f = f.rsplit("/", 1)[-1]
    return f"{f}:{code.co_name}"


class WallSampler:
    def __init__(self, interval: float = 0.005):
        if not interval > 0:
            raise ValueError(f"interval must be > 0 s, got {interval!r}")
        self.interval = interval
        self.self_counts: collections.Counter = collections.Counter()
        self.incl_counts: collections.Counter = collections.Counter()
        self.samples = 0
        self.total = 0.0  # seconds charged (the sum over samples of the time since the previous look)
        self._stop = threading.Event()
        self._target = None
        self._thread = None
        self._t0 = self._t1 = 0.0

    def _run(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(self.interval):
            frame = sys._current_frames().get(self._target)
            now = time.perf_counter()
            dt, last = now - last, now
            if frame is None:
                continue
            self.samples += 1
            self.total += dt
            self.self_counts[_name(frame.f_code)] += dt
            seen = set()
            while frame is not None:
                n = _name(frame.f_code)
                if n not in seen:
                    seen.add(n)
                    self.incl_counts[n] += dt
                frame = frame.f_back

    def __enter__(self) -> "WallSampler":
        self._target = threading.get_ident()
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._run, name="wall-sampler", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._t1 = time.perf_counter()

    def report(self, top: int = 30) -> dict:
        wall = self._t1 - self._t0
        tot = self.total if self.total > 0 else 1.0

        def rows(c):
            return [{"function": k, "share": v / tot, "seconds": v} for k, v in c.most_common(top)]

        return {"interval_s": self.interval, "samples": self.samples, "wall_s": wall, "charged_s": self.total,
                "self": rows(self.self_counts),
                "inclusive": rows(self.incl_counts)}
