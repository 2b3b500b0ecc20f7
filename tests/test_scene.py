"""Scene schema: valid files load, and every mistake is reported with key path, value and line."""

from pathlib import Path

import pytest

from splitcell.cli import main
from splitcell.scene import SceneError, driven_time, load_scene, parse_scene, scene_to_yaml

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.yaml"


def tiny_text() -> str:
    return TINY.read_text()


def test_shipped_scenes_validate():
    for path in sorted((ROOT / "scenes").rglob("*.yaml")):
        scene = load_scene(path)
        assert scene.name
        assert scene.assumptions, f"{path} states no assumptions"


def test_resolved_scene_round_trips():
    scene = load_scene(TINY)
    again = parse_scene(scene_to_yaml(scene))
    assert again == scene


def _problems(text: str) -> list[str]:
    with pytest.raises(SceneError) as info:
        parse_scene(text, "x.yaml")
    return info.value.problems


def test_unknown_key_names_path_line_and_allowed_keys():
    text = tiny_text().replace("  wall_segments: 32", "  wall_segmens: 32")
    (msg,) = _problems(text)
    line = text.splitlines().index("  wall_segmens: 32") + 1
    assert msg.startswith(f"line {line}: geometry.wall_segmens: unknown key 'wall_segmens'")
    assert "wall_segments" in msg and "disc_diameter" in msg


def test_every_problem_reported_at_once_with_value_and_units():
    text = (
        tiny_text()
        .replace("density: 1100.0", "density: -5")
        .replace("poisson_ratio: 0.3", "poisson_ratio: 0.7")
        .replace("  friction: 0.5\n", "")
    )
    probs = _problems(text)
    assert len(probs) == 3
    dens = next(p for p in probs if "material.density" in p)
    assert "got -5" in dens and "greater than 0" in dens and "kg/m^3" in dens
    assert any("material.poisson_ratio" in p and "got 0.7" in p for p in probs)
    assert any("material.friction: required key is missing" in p for p in probs)


def test_enum_error_lists_allowed_values():
    text = tiny_text().replace("distribution: uniform", "distribution: gaussian")
    (msg,) = _problems(text)
    assert "particles.distribution" in msg and "'gaussian'" in msg
    for allowed in ("mono", "uniform", "normal", "lognormal"):
        assert allowed in msg


def test_cross_field_rules():
    both = tiny_text().replace("  particle_count: 150", "  particle_count: 150\n  fill_height: 0.01")
    assert any("exactly one of geometry.fill_height" in p for p in _problems(both))
    disc = tiny_text().replace("disc_diameter: 0.028", "disc_diameter: 0.06")
    assert any("must be smaller than container_diameter" in p for p in _problems(disc))
    dur = tiny_text().replace("    time: 0.02", "    time: 0.02\n    turns: 1")
    assert any("exactly one of run.duration" in p for p in _problems(dur))


def test_yaml_syntax_error_has_line():
    (msg,) = _problems("name: x\ngeometry: [1, 2\nmaterial: {}\n")
    assert msg.startswith("line ") and "YAML syntax error" in msg


def test_missing_file_and_stl(tmp_path):
    with pytest.raises(SceneError, match="scene file not found"):
        load_scene(tmp_path / "nope.yaml")
    text = tiny_text().replace("  wall_segments: 32", "  wall_segments: 32\n  extra_walls:\n    - stl: missing.stl")
    (msg,) = _problems(text)
    assert "geometry.extra_walls.0.stl: file not found" in msg


def test_duration_in_turns_and_strain():
    s = parse_scene(tiny_text().replace("    time: 0.02", "    turns: 2"))
    assert driven_time(s, 0.01) == pytest.approx(2 * 2 * 3.141592653589793 / 5.0 + 0.005 / 2)
    s = parse_scene(tiny_text().replace("particle_count: 150", "fill_height: 0.01").replace("    time: 0.02", "    strain: 3"))
    # strain = Omega R_p t / H, plus half the ramp
    assert driven_time(s, 0.01) == pytest.approx(3 * 0.01 / (5.0 * 0.014) + 0.0025)


def test_validate_cli_exit_codes(tmp_path, capsys):
    assert main(["validate", str(TINY)]) == 0
    assert "valid scene 'tiny'" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text(tiny_text().replace("omega: 5.0", "omega: fast"))
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "drive.omega" in err and "'fast'" in err and "rad/s" in err


def test_hand_dt_above_bound_is_refused(tmp_path, capsys):
    bad = tmp_path / "dt.yaml"
    bad.write_text(tiny_text().replace("  dt_fraction: 0.1", "  dt: 1.0e-3"))
    assert main(["validate", str(bad), "--build"]) == 2
    err = capsys.readouterr().err
    assert "run.dt = 1.000e-03 s exceeds the stable bound" in err and "remove run.dt" in err
