"""A background writer thread: file writes off the stepping loop's critical path (issue 19).

The caller copies its data from the device and checks its arguments in its own thread (so a
bad call still raises at once); the write itself (HDF5 datasets with gzip, VTK files) is queued
and runs in one worker thread per writer, in the order submitted. Guarantees:

- order: writes run one at a time, in submission order;
- drain: `drain()` returns once every queued write has finished (the writers drain before a
  checkpoint's backup and at close, so a checkpoint never refers to a row not yet on disk);
- errors: the first exception a write raises is re-raised in the caller's thread at the next
  submit, drain or close, and the writes queued after it are skipped (nothing is written out
  of order after a failure);
- exit: a writer not closed is drained at interpreter exit (atexit);
- memory: at most `depth` writes wait in the queue; a further submit blocks until one is done;
- tickets: `ticket(fn)` queues fn like submit and returns a Ticket whose wait() returns True
  once fn (and so every write queued before it) has run without error, False when it failed or
  was skipped after an earlier failure; another thread (the checkpoint writer) can wait on it.

A kill -9 loses at most the queued writes, all of them after the last checkpoint (a resume
truncates those rows and writes them again).
"""

from __future__ import annotations

import atexit
import queue
import threading
import weakref

_LIVE: "weakref.WeakSet[Background]" = weakref.WeakSet()


class Ticket:
    """Done-flag of one queued write: wait() blocks until it ran (True) or failed or was skipped (False)."""

    def __init__(self, done: bool = False) -> None:
        self._event = threading.Event()
        self.ok = done
        if done:
            self._event.set()

    def _finish(self, ok: bool) -> None:
        self.ok = ok
        self._event.set()

    def wait(self, timeout: float | None = None) -> bool:
        self._event.wait(timeout)
        return self.ok


class Background:
    def __init__(self, name: str, depth: int = 16) -> None:
        self._q: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None  # raised in the caller's thread (sticky)
        self._failed = False  # a write failed: the later ones are skipped
        self._reported = False  # its error was raised in the caller's thread
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()
        _LIVE.add(self)

    def _run(self) -> None:
        while True:
            item = self._q.get()
            try:
                if item is None:
                    return
                fn, args, kwargs, ticket = item
                ok = False
                try:
                    if not self._failed:
                        try:
                            fn(*args, **kwargs)
                            ok = True
                        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
                            self._error = exc
                            self._failed = True
                finally:
                    if ticket is not None:
                        ticket._finish(ok)
            finally:
                self._q.task_done()

    def check(self, *, again: bool = True) -> None:
        """Raise the error of a failed write. It stays for submit and ticket (again=True): a write
        queued after a failure would be dropped, so it is refused loudly instead; drain and close
        (again=False) raise it only if no call has raised it yet."""
        if self._error is not None and (again or not self._reported):
            self._reported = True
            raise self._error

    def submit(self, fn, *args, **kwargs) -> None:
        if self._closed:
            raise RuntimeError("background writer is closed")
        self.check()
        self._q.put((fn, args, kwargs, None))

    def ticket(self, fn=None, *args) -> Ticket:
        """Queue fn(*args) (None: nothing, a mark in the queue) and return its Ticket."""
        if self._closed:
            raise RuntimeError("background writer is closed")
        self.check()
        t = Ticket()
        self._q.put((fn if fn is not None else _nothing, args, {}, t))
        return t

    def drain(self) -> None:
        """Wait for every queued write; re-raise a write's error."""
        if not self._closed:
            self._q.join()
        self.check(again=False)

    def close(self) -> None:
        """Drain, stop the thread, re-raise a write's error unless it was raised already.
        Idempotent."""
        if self._closed:
            return
        self._q.join()
        self._q.put(None)
        self._thread.join()
        self._closed = True
        self.check(again=False)


def _nothing() -> None:
    pass


@atexit.register
def _drain_all() -> None:
    for bg in list(_LIVE):
        if not bg._closed:
            bg._q.join()
