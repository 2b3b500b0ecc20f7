"""sweep.py is cell-neutral: the rows come from the cell whose analysis wrote results.json."""

import pytest

from splitcell.cells import cell_named
from splitcell.sweep import SweepError, scene_folder, sweep_cell


def test_sweep_takes_the_cell_of_the_results_and_refuses_others():
    plates = {"run": {"cell": "couette", "aspect_ratio": 1.0}, "couette": {}}
    split = {"run": {"scene": "tiny"}}  # the split-bottom analysis names no cell
    assert sweep_cell([plates, plates]) is cell_named("couette")
    with pytest.raises(SweepError, match="has no sweep table .*couette.*splitcell campaign"):
        sweep_cell([split])
    with pytest.raises(SweepError, match="several cells"):
        sweep_cell([plates, split])


def test_scene_folder_names_the_default_folders():
    from pathlib import Path

    assert scene_folder([Path("scenes/plates/a.yaml"), Path("scenes/plates/b.yaml")]) == Path("scenes/plates")
