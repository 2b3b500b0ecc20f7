"""HDF5 snapshots rebuild the same ParaView frames the run wrote; clump runs resume exactly."""

import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from splitcell.export import export_vtk, read_frames
from splitcell.runner import Runner
from splitcell.scene import load_scene

DATA = Path(__file__).resolve().parent / "data"


def _frames(pvd: Path) -> dict[float, Path]:
    sets = ET.parse(pvd).getroot().findall("./Collection/DataSet")
    return {round(float(d.get("timestep")), 9): pvd.parent / d.get("file") for d in sets if d.get("name") == "particles"}


@pytest.mark.parametrize("name", ["tiny", "tiny_rice"])
def test_export_matches_direct_vtk(tmp_path, name):
    pv = pytest.importorskip("pyvista")
    text = (DATA / f"{name}.yaml").read_text()
    if "snapshot_every" not in text:
        text = text.replace("    series_every: 0.002", "    series_every: 0.002\n    snapshot_every: 0.01")
    p = tmp_path / "s.yaml"
    p.write_text(text)
    out = tmp_path / "run"
    Runner(load_scene(p), out, device="cpu", progress=False).run()
    direct = _frames(out / "cell.pvd")
    exported = _frames(export_vtk(out))
    common = sorted(set(direct) & set(exported))
    assert len(common) >= 2
    for t in common:
        a, b = pv.read(direct[t]), pv.read(exported[t])
        # the kernels place members in float32 (x = X + R o): a few ulp of the cell's coordinates
        ulp = float(np.spacing(np.float32(np.abs(a.points).max())))
        np.testing.assert_allclose(b.points, a.points, rtol=0, atol=4 * ulp)
        key = "grain_id" if "grain_id" in a.point_data else "id"
        np.testing.assert_array_equal(b[key], a[key])
    frames = read_frames(out / "run.h5")
    if name == "tiny_rice":
        ax = frames[-1].grain_axis
        np.testing.assert_allclose(np.linalg.norm(ax, axis=1), 1.0, rtol=1e-6)
        assert np.all(frames[-1].grain_length > 3.3 * 0.004)


def test_clump_resume_equals_uninterrupted(tmp_path):
    scene = load_scene(DATA / "tiny_rice.yaml")
    full = Runner(scene, tmp_path / "a", device="cpu", progress=False).run()
    Runner(scene, tmp_path / "b", device="cpu", progress=False).run(max_steps=full["steps"] // 2 + 3)
    Runner(scene, tmp_path / "b", device="cpu", resume=True, progress=False).run()
    with h5py.File(tmp_path / "a" / "run.h5") as a, h5py.File(tmp_path / "b" / "run.h5") as b:
        for k in ("clump_x", "clump_q", "clump_v", "clump_w"):
            np.testing.assert_array_equal(a[f"snapshots/final/{k}"][...], b[f"snapshots/final/{k}"][...])
        np.testing.assert_array_equal(a["series/order_S"][...], b["series/order_S"][...])
