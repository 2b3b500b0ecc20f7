"""The cells: one implementation per file, chosen by geometry.cell.

A Cell owns what differs between cells (ARCHITECTURE.md, "Cells"); runner.py, simulation.py,
cli.py and analysis.py ask it and hold no cell branches. A new cell (an annular shear cell, an
inclined chute) is one new file with a class of these members, registered in CELLS below.
"""

from __future__ import annotations

from typing import Protocol

from . import couette, split_bottom


class Cell(Protocol):
    name: str
    series: dict[str, str]  # extra series columns and their units
    series_sums: tuple  # columns taken from the row's device reduction (solver.SERIES_SUMS: split bottom L_z)
    surface_profile: bool  # whether the runner's top-layer omega(r) profile applies
    report_rows: list  # (section, key, label) of its results in the printed table (report.py)

    def particle_count(self, scene) -> int: ...
    def nominal_fill_height(self, scene, count: int) -> float: ...
    def layout(self, scene): ...  # grains.Layout
    def walls(self, scene, container_height: float) -> list: ...  # geometry.Wall
    def characteristic_speed(self, scene, cloud_top: float) -> float: ...  # m/s, for dt
    def glued_estimate(self, scene) -> float: ...  # glued spheres at most, without building them (resources.py)
    def configure(self, sim, builder) -> float: ...  # box, plates; returns the wall speed (m/s, 0: none)
    def drive(self, sim, t_start: float): ...  # drive.DriveSchedule with its units
    def settle_rule(self, sim) -> tuple[float, float]: ...  # (kinetic-energy limit J, shortest settle s)
    def settle_energy(self, sim, row: dict) -> float: ...  # J, compared with the limit
    def preflight(self, sim): ...  # stability.Report or None; raises SetupError to refuse
    def validate(self, scene, lay, timestep) -> tuple[list[str], str | None]: ...  # lines, refusal
    def series_row(self, sim) -> dict[str, float]: ...  # its other columns (host work, its own device reads)
    def drive_start(self, sim) -> dict: ...  # its keys of summary.json drive_start (split-bottom: packing_fraction_bulk)
    def sampler(self, scene, sim): ...  # writes /measure
    def profile_radius(self, scene) -> float: ...
    def finish_summary(self, sim, out: dict, rows: list[dict], t_drive: float) -> None: ...
    def summary_lines(self, s: dict) -> list[str]: ...  # its lines of the printed summary
    def draws_picture(self, sim) -> bool: ...  # whether outputs.png draws a picture of this run
    def picture(self, run_dir): ...  # path of the PNG; RuntimeError when it cannot be drawn
    title: str  # its name in tables and plots ("split-bottom cell")
    report_columns: list  # (value, error) columns it adds to the campaign table (campaign.py)
    report_layers: dict  # layer -> marker of the campaign's theta_av / S plots ({layer}_theta_av_deg, {layer}_S)
    def report_row(self, res: dict) -> dict: ...  # its columns of the campaign table from results.json
    sweep_row: object  # None, or (results.json) -> one row of sweep.COLUMNS (`splitcell sweep`)
    def analyze(self, run_dir, *, reference=None, bands=None, plots: bool = True, steady_fraction=None,
                write: bool = True) -> dict: ...  # results.json (and plots) of a run folder of this cell


CELLS: dict[str, Cell] = {split_bottom.NAME: split_bottom.CELL, couette.NAME: couette.CELL}


def cell_named(name: str) -> Cell:
    try:
        return CELLS[name]
    except KeyError:
        raise ValueError(f"geometry.cell = {name!r}: known cells are {', '.join(CELLS)}") from None


def cell_of(scene) -> Cell:
    """The Cell of a scene (geometry.cell)."""
    return cell_named(scene.geometry.cell)


def cell_of_results(res: dict) -> Cell:
    """The Cell whose analysis wrote a results.json (its run.cell; the split-bottom analysis,
    the first cell, names none)."""
    return cell_named((res.get("run") or {}).get("cell") or split_bottom.NAME)
