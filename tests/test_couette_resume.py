"""A Couette run killed mid-drive and resumed from its checkpoint takes the same steps as the
uninterrupted run: the plate state (servo position, velocity, force sums) is part of the
checkpoint, so every series row, including the plate stresses and the gap, and the final
state agree bit for bit."""

from pathlib import Path

import h5py
import numpy as np

from splitcell.runner import Runner
from splitcell.scene import parse_scene

DATA = Path(__file__).parent / "data"


def test_couette_resume_equals_uninterrupted(tmp_path):
    # a short run: the plates close the gap at 0.2 m/s (instead of 0.15 sqrt(P / rho) = 0.1 m/s)
    # and drive to a nominal strain of 0.2
    text = (DATA / "tiny_couette.yaml").read_text().replace("    strain: 2.0", "    strain: 0.2")
    text = text.replace("    plate_pitch: 1.2\n", "    plate_pitch: 1.2\n    plate_max_speed: 0.2\n")
    scene = parse_scene(text, "tiny_couette_short.yaml")
    full = Runner(scene, tmp_path / "full", device="cpu", progress=False).run()
    settle_steps = int(round(full["settle_time_s"] / full["dt_s"]))
    cut = full["steps"] - max(50, full["steps"] // 10) + 3  # in the drive, off any output step
    out = tmp_path / "resumed"
    assert Runner(scene, out, device="cpu", progress=False).run(max_steps=cut) == {"stopped_at_step": cut}
    Runner(scene, out, device="cpu", resume=True, progress=False).run()
    with h5py.File(tmp_path / "full" / "run.h5", "r") as a, h5py.File(out / "run.h5", "r") as b:
        assert np.any(a["series/phase"][...] >= 1) and a["series/phase"][...][-1] >= 1
        assert cut > settle_steps  # cut during the drive
        for key in ("clump_x", "clump_q", "clump_v", "clump_w"):
            np.testing.assert_array_equal(a[f"snapshots/final/{key}"][...], b[f"snapshots/final/{key}"][...])
        for key in a["series"]:
            np.testing.assert_array_equal(a[f"series/{key}"][...], b[f"series/{key}"][...], err_msg=key)
        assert "normal_stress_top" in a["series"] and "gap" in a["series"]
        for t in a["measure"]:
            for k in a["measure"][t]:
                np.testing.assert_array_equal(a[f"measure/{t}/{k}"][...], b[f"measure/{t}/{k}"][...], err_msg=f"{t}/{k}")
