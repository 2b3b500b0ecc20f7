"""The contact-level convergence ladder: errors fall with dt, tables and plot are written."""

import json
from pathlib import Path

from plotcheck import assert_drawn
from splitcell.converge import contact_ladder, write_tables
from splitcell.scene import load_scene

TINY = Path(__file__).resolve().parent / "data" / "tiny.yaml"


def test_contact_ladder_converges(tmp_path):
    rows = contact_ladder(load_scene(TINY), fractions=(0.01, 0.05, 0.2))
    err_e = [abs(r["restitution_error"]) for r in rows]
    err_t = [abs(r["contact_time_rel_error"]) for r in rows]
    # first-order integrator: errors shrink with dt, and at dt = t_c/100 both are below 1%
    assert err_e[0] < err_e[1] < err_e[2] and err_t[0] < err_t[1] < err_t[2]
    assert err_e[0] < 0.01 * 0.5 and err_t[0] < 0.01
    write_tables(tmp_path, rows, None, "cpu")
    data = json.loads((tmp_path / "convergence.json").read_text())
    assert len(data["contact"]) == 3
    # both error curves drawn (C0 blue restitution, C1 orange contact time)
    assert_drawn(tmp_path / "convergence.png", (6, 4.2), 110, colours=("tab:blue", "tab:orange"))
    assert "| 0.01 |" in (tmp_path / "convergence.md").read_text()
