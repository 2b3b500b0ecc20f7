"""One run per output folder: an advisory lock on <out>/.splitcell.lock.

The lock is fcntl.flock on an open file: the kernel drops it when the holding process ends, by
any means (kill -9 included), so a lock left by a dead run is never in the way; the file's text
(pid, host, start time, command) only serves the message of the run that is refused. A second
run into the same --out is refused before it opens, truncates or writes any file.
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import json
import os
import socket
import sys
from pathlib import Path

LOCK_NAME = ".splitcell.lock"


class LockError(RuntimeError):
    """The output folder is in use by another run, or cannot be written."""


@contextlib.contextmanager
def run_lock(out: Path):
    """Hold the lock of `out` (created if missing) for the duration of the block."""
    out = Path(out)
    created = not out.exists()
    if out.exists() and not out.is_dir():
        raise LockError(f"--out {out} is a file, not a folder; choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise LockError(
            f"cannot write into the output folder {out}: {exc.strerror}; make it writable or choose another --out "
            "(nothing in it was changed)"
        ) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
            except (ValueError, OSError):
                info = {}
            who = f"pid {info.get('pid', '?')} on {info.get('host', '?')}, started {info.get('started', '?')}"
            raise LockError(
                f"another splitcell run ({who}) is writing into {out}; wait for it to end, or give this run another "
                "--out (nothing in the folder was changed)"
            ) from None
        info = {
            "pid": os.getpid(), "host": socket.gethostname(),
            "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "command": " ".join(sys.argv),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        try:
            yield
        finally:
            if created and {p.name for p in out.iterdir()} == {LOCK_NAME}:  # the run wrote nothing: leave no folder
                (out / LOCK_NAME).unlink(missing_ok=True)
                with contextlib.suppress(OSError):
                    out.rmdir()
    finally:
        os.close(fd)
