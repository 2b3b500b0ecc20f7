"""Tests of the ParaView (VTKWriter) and HDF5 (HDF5Writer) output writers."""

from __future__ import annotations

import math
import os
import pathlib
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
import pyvista

import splitcell
from splitcell.io.hdf5 import HDF5Writer, read_series
from splitcell.io.vtk import VTKWriter

DISC_CENTRE = (0.02, -0.01)  # rotation axis position (x, y) [m]
N_PARTICLES = 17


# ---------------------------------------------------------------------------- fixtures


def disc_mesh(n_ring: int = 12, radius: float = 0.05, z: float = 0.003) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated disc [m] of radius ``radius`` centred on DISC_CENTRE at height ``z``: a centre
    vertex plus a ring of ``n_ring`` vertices, fan-triangulated."""
    phi = np.linspace(0.0, 2.0 * np.pi, n_ring, endpoint=False)
    ring = np.column_stack(
        [DISC_CENTRE[0] + radius * np.cos(phi), DISC_CENTRE[1] + radius * np.sin(phi), np.full(n_ring, z)]
    )
    verts = np.vstack([[DISC_CENTRE[0], DISC_CENTRE[1], z], ring])
    faces = np.array([[0, 1 + i, 1 + (i + 1) % n_ring] for i in range(n_ring)], dtype=np.int64)
    return verts, faces


def container_mesh() -> tuple[np.ndarray, np.ndarray]:
    """Square floor (two triangles) and one side wall (two triangles) of a 0.2 m box [m]."""
    verts = np.array(
        [
            [-0.1, -0.1, 0.0],
            [0.1, -0.1, 0.0],
            [0.1, 0.1, 0.0],
            [-0.1, 0.1, 0.0],
            [-0.1, -0.1, 0.1],
            [0.1, -0.1, 0.1],
        ]
    )
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 1, 5], [0, 5, 4]], dtype=np.int32)
    return verts, faces


def make_walls() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return {"container": container_mesh(), "disc": disc_mesh()}


def particle_frame(seed: int) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Random positions [m], radii [m] and point data for N_PARTICLES particles."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-0.09, 0.09, size=(N_PARTICLES, 3))
    radii = rng.uniform(1e-3, 2e-3, size=N_PARTICLES)
    point_data = {
        "velocity": rng.normal(size=(N_PARTICLES, 3)),
        "angular_velocity": rng.normal(size=(N_PARTICLES, 3)),
        "id": np.arange(N_PARTICLES, dtype=np.int32) + 100 * seed,
        "kinematic": (rng.uniform(size=N_PARTICLES) < 0.3).astype(np.uint8),
    }
    return positions, radii, point_data


def rotate_z(points: np.ndarray, centre: tuple[float, float], angle: float) -> np.ndarray:
    """Analytic counterclockwise rotation about the vertical axis through ``centre``."""
    c, s = math.cos(angle), math.sin(angle)
    x = points[:, 0] - centre[0]
    y = points[:, 1] - centre[1]
    return np.column_stack([centre[0] + c * x - s * y, centre[1] + s * x + c * y, points[:, 2]])


def parse_pvd(out_dir: pathlib.Path) -> list[tuple[float, dict[str, tuple[str, str]]]]:
    """cell.pvd as [(time, {part: (name, file)})] in file order, grouped by timestep."""
    root = ET.parse(out_dir / "cell.pvd").getroot()
    assert root.tag == "VTKFile"
    assert root.get("type") == "Collection"
    frames: dict[str, dict[str, tuple[str, str]]] = {}
    for ds in root.find("Collection").findall("DataSet"):
        frames.setdefault(ds.get("timestep"), {})[ds.get("part")] = (ds.get("name"), ds.get("file"))
    return [(float(t), parts) for t, parts in frames.items()]


def write_three_frames(out_dir: pathlib.Path, times=(0.0, 0.1, 0.2), angles=(0.0, 0.3, 1.1)):
    writer = VTKWriter(out_dir, make_walls(), rotating={"disc": DISC_CENTRE})
    frames = []
    for i, (t, a) in enumerate(zip(times, angles)):
        positions, radii, point_data = particle_frame(seed=i)
        writer.write_frame(t, positions, radii, point_data=point_data, wall_angles={"disc": a})
        frames.append((positions, radii, point_data))
    writer.close()
    return frames


# ---------------------------------------------------------------------------- VTK


def test_vtk_pvd_lists_three_timesteps_with_named_parts(tmp_path):
    times = (0.0, 0.1, 0.2)
    write_three_frames(tmp_path, times=times)
    frames = parse_pvd(tmp_path)

    assert [t for t, _ in frames] == list(times)
    for i, (_, parts) in enumerate(frames):
        assert parts == {
            "0": ("particles", f"vtk/particles_{i:06d}.vtp"),
            "1": ("container", "vtk/wall_container.vtp"),
            "2": ("disc", f"vtk/wall_disc_{i:06d}.vtp"),
        }
        for _, file in parts.values():
            assert not os.path.isabs(file)
            assert (tmp_path / file).is_file()
    # no temporary files from the atomic rewrite are left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cell.pvd", "vtk"]
    assert len(list((tmp_path / "vtk").iterdir())) == 3 + 1 + 3


def test_vtk_particle_arrays_round_trip_exactly(tmp_path):
    written = write_three_frames(tmp_path)
    for i, (positions, radii, point_data) in enumerate(written):
        cloud = pyvista.read(tmp_path / "vtk" / f"particles_{i:06d}.vtp")
        assert cloud.n_points == N_PARTICLES
        assert cloud.n_verts == N_PARTICLES  # vertex cells: renders without a glyph filter
        assert cloud.n_cells == N_PARTICLES
        np.testing.assert_array_equal(cloud.points, positions)
        assert cloud.points.dtype == np.float64
        np.testing.assert_array_equal(cloud.point_data["radius"], radii)
        np.testing.assert_array_equal(cloud.point_data["diameter"], 2.0 * radii)
        for name, expected in point_data.items():
            got = cloud.point_data[name]
            assert got.dtype == expected.dtype, name
            np.testing.assert_array_equal(got, expected, err_msg=name)
        assert float(cloud.field_data["time"][0]) == (0.0, 0.1, 0.2)[i]


def test_vtk_rotating_disc_matches_analytic_rotation(tmp_path):
    angles = (0.0, 0.3, 1.1)
    write_three_frames(tmp_path, angles=angles)
    verts, faces = disc_mesh()
    for i, angle in enumerate(angles):
        disc = pyvista.read(tmp_path / "vtk" / f"wall_disc_{i:06d}.vtp")
        stored_angle = float(disc.field_data["angle"][0])
        assert stored_angle == angle
        np.testing.assert_allclose(disc.points, rotate_z(verts, DISC_CENTRE, stored_angle), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(disc.regular_faces, faces)
    # the rim vertex that started on +x has turned by 1.1 rad about the centre
    last = pyvista.read(tmp_path / "vtk" / "wall_disc_000002.vtp")
    np.testing.assert_allclose(
        last.points[1, :2],
        [DISC_CENTRE[0] + 0.05 * math.cos(1.1), DISC_CENTRE[1] + 0.05 * math.sin(1.1)],
        atol=1e-15,
    )
    container_verts, container_faces = container_mesh()
    container = pyvista.read(tmp_path / "vtk" / "wall_container.vtp")
    np.testing.assert_array_equal(container.points, container_verts)
    np.testing.assert_array_equal(container.regular_faces, container_faces)
    assert "angle" not in container.field_data


def test_vtk_resume_drops_later_frames_and_continues_numbering(tmp_path):
    write_three_frames(tmp_path, times=(0.0, 0.1, 0.2))
    vtk = tmp_path / "vtk"
    # a frame of a killed run whose files were written but never listed in cell.pvd
    shutil.copyfile(vtk / "particles_000002.vtp", vtk / "particles_000003.vtp")
    shutil.copyfile(vtk / "wall_disc_000002.vtp", vtk / "wall_disc_000003.vtp")

    writer = VTKWriter(tmp_path, make_walls(), rotating={"disc": DISC_CENTRE}, resume_time=0.1)
    assert writer.n_frames == 2
    assert writer.next_frame == 2
    assert [t for t, _ in parse_pvd(tmp_path)] == [0.0, 0.1]
    for stale in ("particles_000002.vtp", "wall_disc_000002.vtp", "particles_000003.vtp", "wall_disc_000003.vtp"):
        assert not (vtk / stale).exists(), stale
    for kept in ("particles_000000.vtp", "particles_000001.vtp", "wall_disc_000001.vtp", "wall_container.vtp"):
        assert (vtk / kept).is_file(), kept

    positions, radii, point_data = particle_frame(seed=42)
    writer.write_frame(0.15, positions, radii, point_data=point_data, wall_angles={"disc": 0.7})
    writer.close()

    frames = parse_pvd(tmp_path)
    assert [t for t, _ in frames] == [0.0, 0.1, 0.15]
    assert frames[2][1]["0"] == ("particles", "vtk/particles_000002.vtp")
    assert frames[2][1]["2"] == ("disc", "vtk/wall_disc_000002.vtp")
    cloud = pyvista.read(vtk / "particles_000002.vtp")
    np.testing.assert_array_equal(cloud.points, positions)
    np.testing.assert_array_equal(cloud.point_data["id"], point_data["id"])
    disc = pyvista.read(vtk / "wall_disc_000002.vtp")
    assert float(disc.field_data["angle"][0]) == 0.7
    # the kept frame 1 still holds its original data (seed 1)
    kept_positions, _, _ = particle_frame(seed=1)
    np.testing.assert_array_equal(pyvista.read(vtk / "particles_000001.vtp").points, kept_positions)


def test_vtk_resume_before_first_frame_restarts_at_zero(tmp_path):
    write_three_frames(tmp_path, times=(0.5, 0.6, 0.7))
    writer = VTKWriter(tmp_path, make_walls(), rotating={"disc": DISC_CENTRE}, resume_time=0.1)
    assert writer.n_frames == 0
    assert writer.next_frame == 0
    assert parse_pvd(tmp_path) == []
    assert sorted(p.name for p in (tmp_path / "vtk").iterdir()) == ["wall_container.vtp"]
    writer.close()


def test_vtk_resume_without_pvd_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match="cell.pvd"):
        VTKWriter(tmp_path, make_walls(), rotating={"disc": DISC_CENTRE}, resume_time=1.0)


def test_vtk_fresh_start_removes_stale_frame_files(tmp_path):
    write_three_frames(tmp_path)
    writer = VTKWriter(tmp_path, make_walls(), rotating={"disc": DISC_CENTRE})
    assert parse_pvd(tmp_path) == []
    assert sorted(p.name for p in (tmp_path / "vtk").iterdir()) == ["wall_container.vtp"]
    writer.close()


def test_vtk_rejects_inconsistent_frames(tmp_path):
    writer = VTKWriter(tmp_path, make_walls(), rotating={"disc": DISC_CENTRE})
    positions, radii, point_data = particle_frame(seed=0)
    with pytest.raises(KeyError, match="disc"):
        writer.write_frame(0.0, positions, radii, point_data=point_data)
    with pytest.raises(KeyError, match="container"):
        writer.write_frame(0.0, positions, radii, point_data=point_data, wall_angles={"disc": 0.0, "container": 0.0})
    with pytest.raises(ValueError, match="radii"):
        writer.write_frame(0.0, positions, radii[:-1], point_data=point_data, wall_angles={"disc": 0.0})
    writer.write_frame(0.0, positions, radii, point_data=point_data, wall_angles={"disc": 0.0})
    with pytest.raises(ValueError, match="previous frame"):
        writer.write_frame(0.0, positions, radii, point_data=point_data, wall_angles={"disc": 0.0})
    writer.close()
    assert [t for t, _ in parse_pvd(tmp_path)] == [0.0]
    with pytest.raises(RuntimeError):
        writer.write_frame(1.0, positions, radii, point_data=point_data, wall_angles={"disc": 0.0})


def test_importing_io_modules_is_lazy():
    src = pathlib.Path(splitcell.__file__).resolve().parent.parent
    code = (
        "import sys, splitcell.io, splitcell.io.vtk\n"
        "assert 'pyvista' not in sys.modules, 'pyvista imported'\n"
        "assert 'h5py' not in sys.modules, 'h5py imported'\n"
        "print('lazy-ok')\n"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(src), os.environ.get("PYTHONPATH", "")]))
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "lazy-ok"


# ---------------------------------------------------------------------------- HDF5

SERIES_UNITS = {"time": "s", "kinetic_energy": "J", "torque_z": "N m"}


def make_static() -> dict[str, tuple[np.ndarray, str]]:
    verts, faces = disc_mesh()
    return {
        "disc_vertices": (verts, "m"),
        "disc_faces": (faces, "1"),
        "radii": (np.linspace(1e-3, 2e-3, 7), "m"),
    }


PROVENANCE = {
    "scene_yaml": "cell:\n  radius: 0.05  # m\n  friction: 0.5\n",
    "splitcell_version": "0.1.0",
    "warp_version": "1.19.0",
    "device": "cuda:0",
    "git_hash": "0123abcd",
    "created": "2025-01-01T00:00:00+00:00",
}


def row(step: int) -> dict[str, float]:
    return {"time": 1e-5 * step, "kinetic_energy": 0.5 + 0.01 * step, "torque_z": -2.0 * step}


def write_rows(path: pathlib.Path, steps) -> None:
    with HDF5Writer(path, static=make_static(), provenance=PROVENANCE, series=SERIES_UNITS) as writer:
        for step in steps:
            writer.append(step, row(step))


def test_hdf5_static_provenance_and_series_round_trip(tmp_path):
    path = tmp_path / "run.h5"
    steps = [0, 100, 200, 300, 400]
    write_rows(path, steps)

    with h5py.File(path, "r") as f:
        for name, (array, unit) in make_static().items():
            np.testing.assert_array_equal(f["static"][name][...], array)
            assert f["static"][name].attrs["unit"] == unit
        assert dict(f["provenance"].attrs) == PROVENANCE
        g = f["series"]
        assert sorted(g.keys()) == sorted([*SERIES_UNITS, "step"])
        assert g["step"].dtype == np.int64
        assert g["step"].attrs["unit"] == "1"
        np.testing.assert_array_equal(g["step"][...], steps)
        for name, unit in SERIES_UNITS.items():
            ds = g[name]
            assert ds.dtype == np.float64
            assert ds.maxshape == (None,)
            assert ds.chunks is not None
            assert ds.attrs["unit"] == unit
            np.testing.assert_array_equal(ds[...], [row(s)[name] for s in steps])

    series = read_series(path)
    assert sorted(series) == sorted([*SERIES_UNITS, "step"])
    np.testing.assert_array_equal(series["step"], steps)
    np.testing.assert_array_equal(series["torque_z"], [-2.0 * s for s in steps])


def test_hdf5_append_is_flushed_while_open(tmp_path):
    path = tmp_path / "run.h5"
    writer = HDF5Writer(path, static=make_static(), provenance=PROVENANCE, series=SERIES_UNITS)
    writer.append(10, row(10))
    writer.append(20, row(20))
    # a byte copy taken while the writer is still open must already hold both rows
    snapshot = tmp_path / "copy.h5"
    shutil.copyfile(path, snapshot)
    series = read_series(snapshot)
    np.testing.assert_array_equal(series["step"], [10, 20])
    np.testing.assert_array_equal(series["kinetic_energy"], [row(10)["kinetic_energy"], row(20)["kinetic_energy"]])
    writer.close()
    writer.close()  # idempotent
    np.testing.assert_array_equal(read_series(path)["time"], [row(10)["time"], row(20)["time"]])
    with pytest.raises(RuntimeError, match="closed"):
        writer.append(30, row(30))


def test_hdf5_resume_truncates_series_and_keeps_static(tmp_path):
    path = tmp_path / "run.h5"
    write_rows(path, [0, 10, 20, 30, 40])

    with HDF5Writer(path, static={}, provenance={}, series=SERIES_UNITS, resume_step=20) as writer:
        assert writer.n_rows == 3
        with pytest.raises(ValueError, match="previous step"):
            writer.append(20, row(20))
        writer.append(25, {"time": 7.0, "kinetic_energy": 8.0, "torque_z": 9.0})

    series = read_series(path)
    np.testing.assert_array_equal(series["step"], [0, 10, 20, 25])
    np.testing.assert_array_equal(series["time"], [row(0)["time"], row(10)["time"], row(20)["time"], 7.0])
    np.testing.assert_array_equal(series["torque_z"], [0.0, -20.0, -40.0, 9.0])
    with h5py.File(path, "r") as f:
        assert dict(f["provenance"].attrs) == PROVENANCE
        np.testing.assert_array_equal(f["static"]["disc_vertices"][...], disc_mesh()[0])
        assert f["static"]["radii"].attrs["unit"] == "m"
        np.testing.assert_array_equal(f.attrs["resumed_at_step"], [20])

    with HDF5Writer(path, static={}, provenance={}, series=SERIES_UNITS, resume_step=10) as writer:
        assert writer.n_rows == 2
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(f.attrs["resumed_at_step"], [20, 10])
        assert f["series"]["step"].shape == (2,)


def test_hdf5_resume_drops_half_written_row(tmp_path):
    path = tmp_path / "run.h5"
    write_rows(path, [0, 1, 2])
    with h5py.File(path, "a") as f:  # killed inside append(): one series got its 4th row, step did not
        f["series"]["time"].resize((4,))
        f["series"]["time"][3] = 99.0
    with HDF5Writer(path, static={}, provenance={}, series=SERIES_UNITS, resume_step=1000) as writer:
        assert writer.n_rows == 3
        writer.append(3, row(3))
    series = read_series(path)
    np.testing.assert_array_equal(series["step"], [0, 1, 2, 3])
    np.testing.assert_array_equal(series["time"], [row(s)["time"] for s in range(4)])


def test_hdf5_resume_missing_file_raises(tmp_path):
    path = tmp_path / "absent.h5"
    with pytest.raises(FileNotFoundError, match="absent.h5"):
        HDF5Writer(path, static={}, provenance={}, series=SERIES_UNITS, resume_step=5)
    assert not path.exists()


def test_hdf5_resume_with_other_series_raises(tmp_path):
    path = tmp_path / "run.h5"
    write_rows(path, [0, 1])
    with pytest.raises(ValueError, match="differ"):
        HDF5Writer(path, static={}, provenance={}, series={"time": "s"}, resume_step=1)
    np.testing.assert_array_equal(read_series(path)["step"], [0, 1])


def test_hdf5_unknown_or_missing_series_raise_key_error(tmp_path):
    path = tmp_path / "run.h5"
    with HDF5Writer(path, static={}, provenance={}, series=SERIES_UNITS) as writer:
        with pytest.raises(KeyError, match="pressure"):
            writer.append(0, {**row(0), "pressure": 1.0})
        with pytest.raises(KeyError, match="torque_z"):
            writer.append(0, {"time": 0.0, "kinetic_energy": 1.0})
        assert writer.n_rows == 0
        writer.append(0, row(0))
        assert writer.n_rows == 1
    series = read_series(path)
    np.testing.assert_array_equal(series["step"], [0])
    np.testing.assert_array_equal(series["kinetic_energy"], [0.5])


def test_hdf5_snapshot_written_compressed_and_overwritten(tmp_path):
    path = tmp_path / "run.h5"
    rng = np.random.default_rng(3)
    first = rng.normal(size=(50, 3))
    second = rng.normal(size=(20, 3))
    ids = np.arange(20, dtype=np.int32)
    with HDF5Writer(path, static={}, provenance={}, series=SERIES_UNITS) as writer:
        writer.write_snapshot("final", {"positions": first}, {"time": 1.0, "step": 10})
        writer.write_snapshot(
            "final", {"positions": second, "id": ids, "total_mass": np.float64(0.25)},
            {"time": 2.5, "step": 250, "note": "after shear"},
        )
    with h5py.File(path, "r") as f:
        g = f["snapshots"]["final"]
        assert sorted(g.keys()) == ["id", "positions", "total_mass"]
        np.testing.assert_array_equal(g["positions"][...], second)
        np.testing.assert_array_equal(g["id"][...], ids)
        assert g["id"].dtype == np.int32
        assert g["positions"].compression == "gzip"
        assert float(g["total_mass"][()]) == 0.25
        assert g.attrs["time"] == 2.5
        assert g.attrs["step"] == 250
        assert g.attrs["note"] == "after shear"
