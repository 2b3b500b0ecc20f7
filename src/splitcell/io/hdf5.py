"""HDF5 output: one file per run with static data, provenance and scalar time series.

File layout written by :class:`HDF5Writer`::

    /                   attribute "resumed_at_step" (int64 array), present once a run was resumed
    /static/<name>      datasets written once, each with attribute "unit"
    /provenance         group whose attributes are strings (scene text, versions, device, ...)
    /series/step        resizable 1-D int64 dataset, attribute "unit" = "1"
    /series/<name>      resizable 1-D float64 datasets, one row per step, attribute "unit"
    /snapshots/<name>   groups of gzip-compressed arrays plus attributes
    /measure/<table>    tables of the measurements: resizable datasets sharing axis 0 (rows),
                        with a "step" dataset giving each row's step (append_table)

Units are given as strings (SI, e.g. "m", "s", "m/s", "J", "N m"); "1" means dimensionless.
"""

from __future__ import annotations

import os
import pathlib
import shutil

import h5py
import numpy as np

from .. import chaos
from .background import Background, Ticket

STEP_SERIES = "step"
"""Name of the always-present int64 step series."""

STEP_UNIT = "1"
"""Unit attribute of the step series (dimensionless count)."""

SERIES_CHUNK = 1024
"""Chunk length (rows) of the resizable series datasets."""


def table_chunk_rows(a: np.ndarray) -> int:
    """Rows per chunk of a /measure table dataset: about 1 MiB of rows, 1 to 4096 (a row is a[0]).
    (Before session 7 an operator-precedence slip, 1 << 20 // nbytes, gave 2 to 32 rows: every
    append wrote, and every read inflated, thousands of tiny gzip chunks; reading a rice34 run's
    tracer table took 0.86 s against 0.04 s.)"""
    return max(1, min(4096, (1 << 20) // max(1, a[:1].nbytes)))


class HDF5Writer:
    """One HDF5 file per run. Static data once, provenance as attributes, time series in resizable chunked datasets.

    Parameters
    ----------
    path:
        The HDF5 file. Without ``resume_step`` it is created (an existing file is overwritten).
    static:
        ``name -> (array, unit)`` written once as datasets of group ``/static`` with attribute
        ``"unit"``. Ignored when resuming (the stored ``/static`` is kept untouched).
    provenance:
        ``name -> str`` written as attributes of group ``/provenance`` (e.g. ``"scene_yaml"``,
        ``"splitcell_version"``, ``"warp_version"``, ``"device"``, ``"git_hash"``, ``"created"``).
        Ignored when resuming (the stored ``/provenance`` is kept untouched).
    series:
        ``name -> unit`` of the scalar time series; each becomes a resizable 1-D float64 dataset
        ``/series/<name>`` with attribute ``"unit"``. ``"step"`` (int64) is always added and may
        not be given here.
    resume_step:
        Continue a killed run: open the existing file in ``"a"`` mode, truncate every series to
        its leading rows with ``step <= resume_step`` (also dropping a half-written last row),
        and append ``resume_step`` to the root attribute ``"resumed_at_step"``. The stored series
        names and units must equal ``series``. Raises :class:`FileNotFoundError` when the file
        does not exist.

    asynchronous:
        Queue the writes (series rows, tables, attributes, snapshots) to a background thread
        (io/background.py): arguments are checked and copied in the caller's thread, the HDF5
        work runs in the worker; backup() and close() drain the queue first, and a failed write
        raises in the caller at its next call. Default False: every call writes before it returns.

    Steps appended must be strictly increasing. The file is flushed after every write, so a
    killed run loses at most the row being written (asynchronous: the rows still queued, all
    after the last backup()).
    """

    def __init__(
        self,
        path: pathlib.Path,
        *,
        static: dict[str, tuple[np.ndarray, str]],
        provenance: dict[str, str],
        series: dict[str, str],
        resume_step: int | None = None,
        asynchronous: bool = False,
    ) -> None:
        self.path = pathlib.Path(path)
        self._bg: Background | None = None
        if STEP_SERIES in series:
            raise ValueError(f"series name {STEP_SERIES!r} is reserved; the step series is always written")
        for name, unit in series.items():
            if not isinstance(unit, str):
                raise TypeError(f"unit of series {name!r} must be a str, got {type(unit).__name__}")
        self._names = list(series)
        self._units = dict(series)
        self._file: h5py.File | None = None
        self._rows = 0
        self._last_step: int | None = None

        if resume_step is None:
            for name, value in provenance.items():
                if not isinstance(value, str):
                    raise TypeError(f"provenance {name!r} must be a str, got {type(value).__name__}")
            for name, (_, unit) in static.items():
                if not isinstance(unit, str):
                    raise TypeError(f"unit of static {name!r} must be a str, got {type(unit).__name__}")
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = h5py.File(self.path, "w")
            try:
                self._create(static, provenance)
            except BaseException:
                self._file.close()
                self._file = None
                raise
        else:
            bak = self.backup_path
            if not self.path.is_file() and not bak.is_file():
                raise FileNotFoundError(
                    f"cannot resume HDF5 output at step {resume_step}: {self.path} does not exist"
                )
            try:
                self._open_resume(int(resume_step))
            except (OSError, KeyError, ValueError) as exc:
                # a run killed while HDF5 wrote its metadata can leave the file unreadable: go back to
                # the copy taken with the checkpoint (backup()), which holds every row up to it
                if not bak.is_file():
                    raise ValueError(f"{self.path} cannot be read ({exc}) and there is no backup {bak.name}; "
                                     "rerun without --resume") from None
                shutil.copyfile(bak, self.path)
                self._open_resume(int(resume_step))
        self._file.flush()
        if asynchronous:
            self._bg = Background(f"hdf5 {self.path.name}")

    def _do(self, fn, *args) -> None:
        """Run a write now, or queue it (asynchronous)."""
        if self._bg is None:
            fn(*args)
        else:
            self._bg.submit(fn, *args)

    def _keep(self, a) -> np.ndarray:
        """An array argument as the write will see it: a copy when queued (the caller may reuse it)."""
        return np.asarray(a) if self._bg is None else np.array(a, copy=True)

    def drain(self) -> None:
        """Wait for the queued writes (asynchronous); re-raise a failed one's error."""
        if self._bg is not None:
            self._bg.drain()

    @property
    def backup_path(self) -> pathlib.Path:
        return self.path.with_name(self.path.name + ".bak")

    def backup(self) -> None:
        """Flush and copy the file to ``<name>.bak`` (a temporary copy renamed over the old one),
        taken with every checkpoint: resuming falls back to it if the file was left unreadable.
        Drains the queued writes first, so the copy holds every row appended before the call."""
        self.drain()
        self._backup_now()

    def backup_ticket(self) -> Ticket:
        """backup() queued behind the writes submitted so far (asynchronous; else done now): the
        Ticket reports when the copy, which holds every row appended before the call, is in place.
        The checkpoint writer renames its file only after it (checkpoint.CheckpointWriter)."""
        if self._bg is None or self._bg._closed:
            self.backup()
            return Ticket(done=True)
        return self._bg.ticket(self._backup_now)

    def _backup_now(self) -> None:
        if self._file is not None:
            self._file.flush()
        tmp = self.path.with_name(self.path.name + ".bak.tmp")
        try:
            chaos.point("hdf5.backup")
            shutil.copyfile(self.path, tmp)
            os.replace(tmp, self.backup_path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    def _open_resume(self, resume_step: int) -> None:
        self._file = h5py.File(self.path, "a")
        try:
            self._resume(resume_step)
        except BaseException:
            self._file.close()
            self._file = None
            raise

    # ------------------------------------------------------------------ setup

    def _create(self, static: dict[str, tuple[np.ndarray, str]], provenance: dict[str, str]) -> None:
        f = self._file
        g_static = f.create_group("static")
        for name, (array, unit) in static.items():
            a = np.asarray(array)
            big = a.ndim > 0 and a.size > 1024
            ds = g_static.create_dataset(name, data=a, compression="gzip" if big else None)
            ds.attrs["unit"] = unit
        g_prov = f.create_group("provenance")
        for name, value in provenance.items():
            g_prov.attrs[name] = value
        g_series = f.create_group("series")
        step = g_series.create_dataset(
            STEP_SERIES, shape=(0,), maxshape=(None,), chunks=(SERIES_CHUNK,), dtype=np.int64
        )
        step.attrs["unit"] = STEP_UNIT
        for name in self._names:
            ds = g_series.create_dataset(
                name, shape=(0,), maxshape=(None,), chunks=(SERIES_CHUNK,), dtype=np.float64
            )
            ds.attrs["unit"] = self._units[name]

    def _resume(self, resume_step: int) -> None:
        f = self._file
        if "series" not in f or STEP_SERIES not in f["series"]:
            raise ValueError(f"{self.path} has no /series/{STEP_SERIES}; it was not written by HDF5Writer")
        g_series = f["series"]
        stored = sorted(k for k in g_series.keys() if k != STEP_SERIES)
        if stored != sorted(self._names):
            raise ValueError(f"{self.path}: stored series {stored} differ from requested {sorted(self._names)}")
        for name in self._names:
            stored_unit = g_series[name].attrs.get("unit")
            if stored_unit != self._units[name]:
                raise ValueError(
                    f"{self.path}: series {name!r} is stored in unit {stored_unit!r}, requested {self._units[name]!r}"
                )
        # A run killed inside append() may leave the datasets with different lengths; only rows
        # present in every dataset are complete.
        complete = min(g_series[k].shape[0] for k in g_series.keys())
        steps = g_series[STEP_SERIES][:complete]
        beyond = np.nonzero(steps > resume_step)[0]
        n_keep = int(beyond[0]) if beyond.size else complete
        for key in g_series.keys():
            g_series[key].resize((n_keep,))
        for table in f.get("measure", {}).values():
            if STEP_SERIES not in table:
                continue
            n_rows = min(table[k].shape[0] for k in table.keys())
            keep = int(np.searchsorted(table[STEP_SERIES][:n_rows], resume_step, side="right"))
            for key in table.keys():
                table[key].resize(keep, axis=0)
        history = np.asarray(f.attrs.get("resumed_at_step", np.zeros(0, dtype=np.int64)), dtype=np.int64)
        f.attrs["resumed_at_step"] = np.append(history.ravel(), np.int64(resume_step))
        self._rows = n_keep
        self._last_step = int(steps[n_keep - 1]) if n_keep else None

    # ------------------------------------------------------------------ public API

    @property
    def n_rows(self) -> int:
        """Number of rows currently in every series."""
        return self._rows

    @property
    def series_names(self) -> list[str]:
        """Names of the float64 series (without ``"step"``), in creation order."""
        return list(self._names)

    def append(self, step: int, values: dict[str, float]) -> None:
        """Append one row: ``step`` to ``/series/step`` and ``values[name]`` (in the series' unit)
        to every other series, then flush.

        Raises :class:`KeyError` naming any series missing from ``values`` or any name in
        ``values`` that is not a series, and :class:`ValueError` if ``step`` does not exceed the
        previous step.
        """
        f = self._require_open()
        unknown = sorted(set(values) - set(self._names))
        if unknown:
            raise KeyError(f"unknown series {unknown}; known series are {self._names}")
        missing = [name for name in self._names if name not in values]
        if missing:
            raise KeyError(f"missing values for series {missing}")
        step = int(step)
        if self._last_step is not None and step <= self._last_step:
            raise ValueError(f"step {step} does not exceed the previous step {self._last_step}")
        row = {name: float(values[name]) for name in self._names}
        self._rows += 1
        self._last_step = step
        self._do(self._write_row, f, self._rows, step, row)

    def _write_row(self, f: h5py.File, n: int, step: int, row: dict[str, float]) -> None:
        g_series = f["series"]
        for name in self._names:
            ds = g_series[name]
            ds.resize((n,))
            ds[n - 1] = row[name]
        # The step is written last: a row counts as complete once its step is stored.
        chaos.point("hdf5.append")  # a row half written: the step is not stored yet
        ds = g_series[STEP_SERIES]
        ds.resize((n,))
        ds[n - 1] = step
        chaos.point("hdf5.flush")  # "hdf5.flush~": killed from a timer inside the flush
        f.flush()

    def set_attrs(self, group: str, attrs: dict) -> None:
        """Attributes of a group (created if needed), e.g. the bin layout of /measure."""
        f = self._require_open()
        self._do(self._write_attrs, f, group, dict(attrs))

    @staticmethod
    def _write_attrs(f: h5py.File, group: str, attrs: dict) -> None:
        g = f.require_group(group)
        for k, v in attrs.items():
            g.attrs[k] = v
        f.flush()

    def append_table(self, table: str, step: int, arrays: dict[str, np.ndarray], units: dict[str, str]) -> None:
        """Append rows to /measure/<table>: every array's leading axis is the rows (all equal
        in length); datasets are created resizable (gzip) on the first call. The rows' step goes
        to /measure/<table>/step; it is written last, so a half-written append is cut on resume."""
        f = self._require_open()
        lengths = {len(np.asarray(a)) for a in arrays.values()}
        if len(lengths) != 1:
            raise ValueError(f"/measure/{table}: arrays differ in length {sorted(lengths)}")
        n = lengths.pop()
        items = [(name, self._keep(a)) for name, a in arrays.items()]
        self._do(self._write_table, f, table, items + [(STEP_SERIES, np.full(n, step, np.int64))], dict(units), n)

    @staticmethod
    def _write_table(f: h5py.File, table: str, items: list, units: dict[str, str], n: int) -> None:
        g = f.require_group("measure").require_group(table)
        for name, a in items:
            if name not in g:
                ds = g.create_dataset(
                    name, shape=(0,) + a.shape[1:], maxshape=(None,) + a.shape[1:], dtype=a.dtype,
                    chunks=(table_chunk_rows(a),) + a.shape[1:], compression="gzip",
                )
                ds.attrs["unit"] = units.get(name, "1")
            ds = g[name]
            m = ds.shape[0]
            ds.resize(m + n, axis=0)
            ds[m:] = a
        f.flush()

    def write_snapshot(self, name: str, arrays: dict[str, np.ndarray], attrs: dict[str, float | int | str]) -> None:
        """Write group ``/snapshots/<name>`` holding ``arrays`` (gzip-compressed; scalars stored
        uncompressed) and ``attrs`` as its attributes, replacing an existing group of that name;
        then flush. Units belong in ``attrs`` or the array names, e.g. ``{"time_s": 1.5}``."""
        f = self._require_open()
        arrays = {key: self._keep(a) for key, a in arrays.items()}
        self._do(self._write_snapshot, f, name, arrays, dict(attrs))

    @staticmethod
    def _write_snapshot(f: h5py.File, name: str, arrays: dict[str, np.ndarray], attrs: dict) -> None:
        g_snaps = f.require_group("snapshots")
        if name in g_snaps:
            del g_snaps[name]
        group = g_snaps.create_group(name)
        for key, array in arrays.items():
            a = np.asarray(array)
            if a.ndim == 0 or a.size == 0:
                group.create_dataset(key, data=a)
            else:
                group.create_dataset(key, data=a, compression="gzip")
        for key, value in attrs.items():
            group.attrs[key] = value
        f.flush()

    def close(self) -> None:
        """Drain the queued writes, flush and close the file (also when a queued write failed,
        whose error is then raised). Idempotent."""
        try:
            if self._bg is not None:
                self._bg.close()
        finally:
            if self._file is not None:
                self._file.flush()
                self._file.close()
                self._file = None

    def __enter__(self) -> HDF5Writer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _require_open(self) -> h5py.File:
        if self._file is None:
            raise RuntimeError(f"HDF5Writer for {self.path} is closed")
        return self._file


def read_series(path: pathlib.Path) -> dict[str, np.ndarray]:
    """Read every dataset of ``/series`` (including ``"step"``) of an HDF5Writer file into memory.

    Only rows present in every series are returned, so a file of a run killed inside
    :meth:`HDF5Writer.append` yields equal-length arrays. Units are the datasets' ``"unit"``
    attributes (not returned).
    """
    with h5py.File(path, "r") as f:
        g_series = f["series"]
        n = min((g_series[k].shape[0] for k in g_series.keys()), default=0)
        return {k: np.asarray(g_series[k][:n]) for k in g_series.keys()}
