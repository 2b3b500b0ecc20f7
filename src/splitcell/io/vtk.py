"""ParaView output: a ``.pvd`` time series of particle clouds and wall meshes.

Layout written by :class:`VTKWriter` in ``out_dir``::

    cell.pvd                         time series, one <DataSet> per part and timestep
    vtk/particles_000000.vtp         particles of frame 0 (points + vertex cells)
    vtk/wall_<name>.vtp              static wall, written once, referenced by every frame
    vtk/wall_<name>_000000.vtp       rotating wall, written per frame at that frame's angle

All lengths are in metres, times in seconds, angles in radians. Paths inside ``cell.pvd``
are relative to ``out_dir`` so that the whole directory can be moved.

pyvista is imported lazily by :class:`VTKWriter`, so importing this module never needs it.
"""

from __future__ import annotations

import math
import os
import pathlib
import re
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .background import Background, Ticket

PVD_NAME = "cell.pvd"
"""File name of the time-series collection inside ``out_dir``."""

VTK_SUBDIR = "vtk"
"""Sub-directory of ``out_dir`` holding the ``.vtp`` part files."""

PARTICLES_NAME = "particles"
"""Block name of the particle part in the ``.pvd`` (always ``part="0"``)."""

_RESERVED_POINT_ARRAYS = ("radius", "diameter")
_WALL_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")
_PARTICLES_FILE_RE = re.compile(r"^particles_(\d{6,})\.vtp$")
_FRAME_FILE_RE = re.compile(r"^(?:particles|wall_.+)_(\d{6,})\.vtp$")


@dataclass(frozen=True)
class _Part:
    """One ``<DataSet>`` entry of a frame: block index, block name, file relative to ``out_dir``."""

    part: int
    name: str
    file: str


@dataclass
class _Frame:
    """One timestep of the collection: frame index (file numbering), time [s] and its parts."""

    index: int
    time: float
    parts: list[_Part] = field(default_factory=list)


def _rotate_about_z(points: np.ndarray, centre: tuple[float, float], angle: float) -> np.ndarray:
    """Rotate ``points`` (V,3) [m] counterclockwise by ``angle`` [rad] about the vertical axis
    through ``centre`` = (x, y) [m]; z is unchanged. Returns a new float64 array."""
    c, s = math.cos(angle), math.sin(angle)
    cx, cy = centre
    out = np.array(points, dtype=np.float64, copy=True)
    dx = points[:, 0] - cx
    dy = points[:, 1] - cy
    out[:, 0] = cx + c * dx - s * dy
    out[:, 1] = cy + s * dx + c * dy
    return out


def _frame_tag(index: int) -> str:
    return f"{index:06d}"


class VTKWriter:
    """Writes ParaView files: one .pvd time series 'cell.pvd' in out_dir whose each timestep holds
    several parts (particles, and every wall mesh), each part a .vtp file under out_dir/vtk/.

    Parameters
    ----------
    out_dir:
        Output directory; created if missing.
    walls:
        ``name -> (vertices (V,3) float [m], faces (F,3) int)`` triangle meshes. Names must match
        ``[A-Za-z0-9_.-]+`` and may not be ``"particles"``. Blocks are numbered ``part="1"``,
        ``"2"``, ... in the dict's order (the particles are ``part="0"``).
    rotating:
        ``name -> (centre_x, centre_y)`` [m] for the walls that rotate about the vertical z axis
        through that point. Those walls are written every frame, rotated by the frame's angle
        (``vtk/wall_<name>_<frame:06d>.vtp``); all other walls are static and written once
        (``vtk/wall_<name>.vtp``) and referenced from every timestep.
    resume_time:
        Continue a killed run: read the existing ``cell.pvd``, keep the frames with
        ``time <= resume_time`` [s] and their files, delete the files of later frames and continue
        numbering after the last kept frame. Without it a fresh series is started and any
        per-frame files (``particles_NNNNNN.vtp``, ``wall_*_NNNNNN.vtp``) left in ``out_dir/vtk``
        by an earlier run are deleted.

    asynchronous:
        Queue each frame's file writes to a background thread (io/background.py): the frame's
        time and angles are checked in the caller's thread, the .vtp files and cell.pvd are
        written by the worker, in order; drain() and close() wait for them, and a failed write
        raises in the caller at its next call. Default False.

    ``cell.pvd`` is rewritten atomically after construction and after every frame, so it always
    lists exactly the finished frames (asynchronous: the frames whose files are written).
    """

    def __init__(
        self,
        out_dir: pathlib.Path,
        walls: dict[str, tuple[np.ndarray, np.ndarray]],
        rotating: dict[str, tuple[float, float]] | None = None,
        *,
        resume_time: float | None = None,
        asynchronous: bool = False,
    ) -> None:
        import pyvista

        self._pv = pyvista
        self.out_dir = pathlib.Path(out_dir)
        self.vtk_dir = self.out_dir / VTK_SUBDIR
        self.pvd_path = self.out_dir / PVD_NAME
        self._walls = self._validate_walls(walls)
        self._rotating = self._validate_rotating(rotating or {}, self._walls)
        self._part_of = {PARTICLES_NAME: 0}
        for i, name in enumerate(self._walls):
            self._part_of[name] = i + 1
        self._closed = False

        if resume_time is None:
            self._frames: list[_Frame] = []
            dropped: list[_Frame] = []
        else:
            resume_time = float(resume_time)
            if not self.pvd_path.is_file():
                raise FileNotFoundError(
                    f"cannot resume VTK output at t={resume_time!r} s: {self.pvd_path} does not exist"
                )
            frames = self._read_pvd(self.pvd_path)
            self._frames = [f for f in frames if f.time <= resume_time]
            dropped = [f for f in frames if f.time > resume_time]

        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.vtk_dir.mkdir(parents=True, exist_ok=True)
        for stale in [*self.out_dir.glob(f".{PVD_NAME}.*.tmp"), *self.vtk_dir.glob(".*.tmp.vtp")]:
            stale.unlink(missing_ok=True)  # temporary files of a killed run: never listed in cell.pvd
        self._prune_files(dropped)
        self._next_frame = max((f.index for f in self._frames), default=-1) + 1
        for name in self._walls:
            if name not in self._rotating:
                verts, faces = self._walls[name]
                self._save(self._wall_mesh(verts, faces), self._static_wall_file(name))
        self._listed = list(self._frames)  # the frames cell.pvd lists (written by the worker when asynchronous)
        self._write_pvd()
        self._bg = Background(f"vtk {self.out_dir.name}") if asynchronous else None

    def drain(self) -> None:
        """Wait for the queued frames (asynchronous); re-raise a failed write's error."""
        if self._bg is not None:
            self._bg.drain()

    def ticket(self) -> Ticket:
        """A mark behind the frames queued so far: its Ticket reports when they are all on disk
        (asynchronous; else done now). The checkpoint writer renames its file only after it."""
        if self._bg is None or self._bg._closed:
            return Ticket(done=True)
        return self._bg.ticket()

    # ------------------------------------------------------------------ public API

    @property
    def n_frames(self) -> int:
        """Number of frames currently listed in ``cell.pvd``."""
        return len(self._frames)

    @property
    def next_frame(self) -> int:
        """Index the next :meth:`write_frame` call will use in its file names."""
        return self._next_frame

    @property
    def times(self) -> list[float]:
        """Times [s] of the frames currently listed in ``cell.pvd``."""
        return [f.time for f in self._frames]

    def write_frame(
        self,
        time: float,
        positions: np.ndarray,
        radii: np.ndarray,
        *,
        point_data: dict[str, np.ndarray],
        wall_angles: dict[str, float] | None = None,
    ) -> None:
        """Write one timestep and rewrite ``cell.pvd``.

        Parameters
        ----------
        time:
            Simulation time [s]; must be finite and larger than the previous frame's time.
        positions:
            Particle centres (N,3) [m].
        radii:
            Particle radii (N,) [m]; stored as point array ``"radius"``, and ``2*radius`` as
            ``"diameter"``.
        point_data:
            Further per-particle arrays, shape (N,) or (N,k), stored under their names with their
            dtypes (e.g. ``"velocity"`` (N,3) [m/s], ``"angular_velocity"`` (N,3) [rad/s],
            ``"id"`` (N,) int, ``"kinematic"`` (N,) uint8).
        wall_angles:
            ``name -> angle`` [rad], counterclockwise about +z, for every rotating wall; the angle
            is also stored as field data ``"angle"`` of that wall's file.

        Every per-frame file carries field data ``"time"`` [s]. The particle file has one vertex
        cell per point so that ParaView renders the points without a filter.
        """
        if self._closed:
            raise RuntimeError("VTKWriter.write_frame called after close()")
        time = float(time)
        if not math.isfinite(time):
            raise ValueError(f"frame time must be finite, got {time!r}")
        if self._frames and time <= self._frames[-1].time:
            raise ValueError(
                f"frame time {time!r} s is not after the previous frame's time {self._frames[-1].time!r} s"
            )
        angles = self._validate_angles(wall_angles or {})
        if self._bg is not None:  # the cloud keeps references to its arrays: copies (a CPU device's .numpy() is live)
            positions, radii = np.array(positions, copy=True), np.array(radii, copy=True)
            point_data = {k: np.array(v, copy=True) for k, v in point_data.items()}
        cloud = self._particle_cloud(positions, radii, point_data)  # checked in the caller's thread
        cloud.field_data["time"] = np.array([time], dtype=np.float64)
        index = self._next_frame
        frame = _Frame(index=index, time=time)
        if self._bg is None:
            self._write_files(frame, cloud, angles)
        else:
            self._bg.submit(self._write_files, frame, cloud, angles)
        self._frames.append(frame)
        self._next_frame = index + 1

    def _write_files(self, frame: _Frame, cloud, angles: dict[str, float]) -> None:
        """The frame's .vtp files, then cell.pvd listing it."""
        time = frame.time
        tag = _frame_tag(frame.index)
        particles_file = f"{VTK_SUBDIR}/particles_{tag}.vtp"
        self._save(cloud, particles_file)
        frame.parts.append(_Part(0, PARTICLES_NAME, particles_file))

        for name, (verts, faces) in self._walls.items():
            if name in self._rotating:
                angle = angles[name]
                mesh = self._wall_mesh(_rotate_about_z(verts, self._rotating[name], angle), faces)
                mesh.field_data["angle"] = np.array([angle], dtype=np.float64)
                mesh.field_data["time"] = np.array([time], dtype=np.float64)
                wall_file = f"{VTK_SUBDIR}/wall_{name}_{tag}.vtp"
                self._save(mesh, wall_file)
            else:
                wall_file = self._static_wall_file(name)
            frame.parts.append(_Part(self._part_of[name], name, wall_file))

        self._listed.append(frame)
        from .. import chaos

        chaos.point("vtk.frame")  # the frame's files written, cell.pvd not yet
        self._write_pvd()

    def close(self) -> None:
        """Drain the queued frames, rewrite ``cell.pvd`` a last time and refuse further frames
        (a failed queued write raises here, after cell.pvd lists the frames written). Idempotent."""
        if not self._closed:
            self._closed = True
            try:
                if self._bg is not None:
                    self._bg.close()
            finally:
                self._write_pvd()

    def __enter__(self) -> VTKWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ validation

    @staticmethod
    def _validate_walls(
        walls: dict[str, tuple[np.ndarray, np.ndarray]],
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for name, (verts, faces) in walls.items():
            if not isinstance(name, str) or not _WALL_NAME_RE.match(name):
                raise ValueError(f"wall name {name!r} must match [A-Za-z0-9_.-]+")
            if name == PARTICLES_NAME:
                raise ValueError(f"wall name {PARTICLES_NAME!r} is reserved for the particle block")
            v = np.asarray(verts, dtype=np.float64)
            f = np.asarray(faces)
            if v.ndim != 2 or v.shape[1] != 3:
                raise ValueError(f"wall {name!r}: vertices must have shape (V,3), got {v.shape}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"wall {name!r}: vertices must be finite")
            if f.ndim != 2 or f.shape[1] != 3 or (f.size and not np.issubdtype(f.dtype, np.integer)):
                raise ValueError(f"wall {name!r}: faces must be an integer array of shape (F,3), got {f.dtype} {f.shape}")
            f = f.astype(np.int64)
            if f.size and (f.min() < 0 or f.max() >= len(v)):
                raise ValueError(f"wall {name!r}: face indices must lie in [0, {len(v)})")
            out[name] = (v, f)
        return out

    @staticmethod
    def _validate_rotating(
        rotating: dict[str, tuple[float, float]], walls: dict[str, Any]
    ) -> dict[str, tuple[float, float]]:
        out: dict[str, tuple[float, float]] = {}
        for name, centre in rotating.items():
            if name not in walls:
                raise KeyError(f"rotating wall {name!r} is not among the walls {sorted(walls)}")
            cx, cy = (float(c) for c in centre)
            if not (math.isfinite(cx) and math.isfinite(cy)):
                raise ValueError(f"rotating wall {name!r}: centre must be finite, got {centre!r}")
            out[name] = (cx, cy)
        return out

    def _validate_angles(self, wall_angles: dict[str, float]) -> dict[str, float]:
        unknown = sorted(set(wall_angles) - set(self._rotating))
        if unknown:
            raise KeyError(f"wall_angles names {unknown} are not rotating walls {sorted(self._rotating)}")
        missing = sorted(set(self._rotating) - set(wall_angles))
        if missing:
            raise KeyError(f"wall_angles is missing the angle of rotating walls {missing}")
        angles = {name: float(a) for name, a in wall_angles.items()}
        for name, a in angles.items():
            if not math.isfinite(a):
                raise ValueError(f"angle of wall {name!r} must be finite, got {a!r}")
        return angles

    # ------------------------------------------------------------------ meshes

    def _particle_cloud(self, positions: np.ndarray, radii: np.ndarray, point_data: dict[str, np.ndarray]):
        pos = np.asarray(positions)
        if not np.issubdtype(pos.dtype, np.floating):
            pos = pos.astype(np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise ValueError(f"positions must have shape (N,3), got {pos.shape}")
        n = pos.shape[0]
        rad = np.asarray(radii)
        if not np.issubdtype(rad.dtype, np.floating):
            rad = rad.astype(np.float64)
        if rad.shape != (n,):
            raise ValueError(f"radii must have shape ({n},), got {rad.shape}")
        for name in _RESERVED_POINT_ARRAYS:
            if name in point_data:
                raise ValueError(f"point_data may not contain {name!r}; it is written from radii")

        verts = np.column_stack([np.ones(n, dtype=np.int64), np.arange(n, dtype=np.int64)]).ravel()
        cloud = self._pv.PolyData(np.ascontiguousarray(pos), verts=verts)
        cloud.point_data["radius"] = np.ascontiguousarray(rad)
        cloud.point_data["diameter"] = np.ascontiguousarray(2 * rad)
        for name, arr in point_data.items():
            a = np.asarray(arr)
            if a.ndim not in (1, 2) or a.shape[0] != n:
                raise ValueError(f"point_data[{name!r}] must have shape ({n},) or ({n},k), got {a.shape}")
            cloud.point_data[name] = np.ascontiguousarray(a)
        return cloud

    def _wall_mesh(self, verts: np.ndarray, faces: np.ndarray):
        if len(faces) == 0:
            return self._pv.PolyData(np.ascontiguousarray(verts))
        cells = np.column_stack([np.full(len(faces), 3, dtype=np.int64), faces]).ravel()
        return self._pv.PolyData(np.ascontiguousarray(verts), faces=cells)

    @staticmethod
    def _static_wall_file(name: str) -> str:
        return f"{VTK_SUBDIR}/wall_{name}.vtp"

    def _save(self, mesh, rel_file: str) -> None:
        """Write a .vtp under a temporary name, then rename it: a killed run leaves no half file."""
        from .. import chaos

        path = self.out_dir / rel_file
        tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
        try:
            mesh.save(tmp, binary=True)
            chaos.point("vtk.part")
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    # ------------------------------------------------------------------ .pvd bookkeeping

    @staticmethod
    def _read_pvd(path: pathlib.Path) -> list[_Frame]:
        """Parse a ``cell.pvd`` written by this class into frames (a frame starts at its particle part)."""
        root = ET.parse(path).getroot()
        collection = root.find("Collection")
        if root.tag != "VTKFile" or root.get("type") != "Collection" or collection is None:
            raise ValueError(f"{path} is not a VTK Collection (.pvd) file")
        frames: list[_Frame] = []
        for ds in collection.iter("DataSet"):
            file = ds.get("file")
            timestep = ds.get("timestep")
            if file is None or timestep is None:
                raise ValueError(f"{path}: <DataSet> without 'file' or 'timestep' attribute")
            name = ds.get("name", "")
            part = int(ds.get("part", "0"))
            match = _PARTICLES_FILE_RE.match(pathlib.PurePosixPath(file).name)
            if name == PARTICLES_NAME:
                if match is None:
                    raise ValueError(f"{path}: particle file {file!r} does not carry a frame number")
                frames.append(_Frame(index=int(match.group(1)), time=float(timestep)))
            elif not frames:
                raise ValueError(f"{path}: part {name!r} listed before any particle part")
            frames[-1].parts.append(_Part(part, name, file))
        return frames

    def _prune_files(self, dropped: list[_Frame]) -> None:
        """Delete files of ``dropped`` frames and per-frame files numbered after the last kept frame,
        never touching a file referenced by a kept frame or lying outside ``out_dir``."""
        kept = {p.file for f in self._frames for p in f.parts}
        last_kept = max((f.index for f in self._frames), default=-1)
        root = self.out_dir.resolve()
        doomed: set[pathlib.Path] = set()
        for frame in dropped:
            for p in frame.parts:
                if p.file not in kept:
                    doomed.add(self.out_dir / p.file)
        for path in self.vtk_dir.iterdir():
            match = _FRAME_FILE_RE.match(path.name)
            rel = f"{VTK_SUBDIR}/{path.name}"
            if match and int(match.group(1)) > last_kept and rel not in kept:
                doomed.add(path)
        for path in doomed:
            if path.resolve().is_relative_to(root):
                path.unlink(missing_ok=True)

    def _write_pvd(self) -> None:
        """Write ``cell.pvd`` listing every finished frame: temp file in ``out_dir``, then os.replace."""
        root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
        collection = ET.SubElement(root, "Collection")
        for frame in self._listed:
            for p in frame.parts:
                ET.SubElement(
                    collection,
                    "DataSet",
                    timestep=repr(frame.time),
                    group="",
                    part=str(p.part),
                    name=p.name,
                    file=p.file,
                )
        ET.indent(root)
        payload = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
        fd, tmp = tempfile.mkstemp(dir=self.out_dir, prefix=f".{PVD_NAME}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                os.fchmod(fh.fileno(), 0o644)
                fh.write(payload)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.pvd_path)
        except BaseException:
            pathlib.Path(tmp).unlink(missing_ok=True)
            raise
