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


# ---------------------------------------------------------------- the preparation block (issue 15)

PREP = "preparation:\n  rest: 0.02\n  ramp_angle: 0.03\n"


def _tiny_prep(block: str = PREP) -> str:
    """tiny.yaml with its preparation keys moved into a preparation block."""
    text = tiny_text().replace("  settle_max_time: 0.06\n", "").replace("  ramp: 0.005\n", "")
    return text.replace("drive:\n", block + "drive:\n")


def test_preparation_sets_fill_and_drive_and_round_trips():
    sc = parse_scene(_tiny_prep(), "x.yaml")
    p = sc.preparation
    assert (sc.fill.insert_packing_fraction, sc.fill.settle_energy, sc.fill.settle_max_time, sc.fill.orientation) == (
        p.insert_packing_fraction, p.settle_energy, p.settle_max_time, p.orientation) == (0.15, 1e-4, 1.0, "poured")
    assert sc.drive.start == 0.02
    assert sc.drive.ramp == pytest.approx(2 * 0.03 / 5.0, rel=1e-15)  # a linear ramp covers Omega T / 2 of angle
    again = parse_scene(scene_to_yaml(sc))  # the resolved scene lists both the block and the keys it set
    assert again == sc
    # the same angle at another rate: the ramp time scales as 1 / Omega
    slow = parse_scene(_tiny_prep().replace("omega: 5.0", "omega: -0.5"), "x.yaml")
    assert slow.drive.ramp == pytest.approx(10 * sc.drive.ramp, rel=1e-14)
    # the default ramp, and a ramp given as a strain Omega R_p t / H: angle = strain H / R_p
    from splitcell.scene import DEFAULT_RAMP_ANGLE

    dflt = parse_scene(_tiny_prep("preparation: {}\n"), "x.yaml")
    assert dflt.drive.ramp == pytest.approx(2 * DEFAULT_RAMP_ANGLE / 5.0, rel=1e-15) and dflt.drive.start == 0.1
    strain = _tiny_prep("preparation:\n  ramp_strain: 0.2\n").replace("  particle_count: 150", "  fill_height: 0.01")
    assert parse_scene(strain, "x.yaml").drive.ramp == pytest.approx(2 * 0.2 * 0.01 / 0.014 / 5.0, rel=1e-14)


def test_preparation_refusals_name_the_key_and_the_fix():
    (msg,) = _problems(_tiny_prep().replace("drive:\n", "drive:\n  ramp: 0.3\n"))
    assert "drive.ramp = 0.3 disagrees with preparation.ramp_angle" in msg and "remove drive.ramp" in msg
    (msg,) = _problems(_tiny_prep().replace("fill:\n", "fill:\n  insert_packing_fraction: 0.2\n"))
    assert "fill.insert_packing_fraction = 0.2 disagrees with preparation.insert_packing_fraction" in msg
    (msg,) = _problems(_tiny_prep(PREP + "  ramp_strain: 0.1\n"))
    assert "at most one of preparation.ramp_angle (rad) or preparation.ramp_strain" in msg
    (msg,) = _problems(_tiny_prep("preparation:\n  ramp_strain: 0.1\n"))
    assert "preparation.ramp_strain needs geometry.fill_height" in msg
    (msg,) = _problems(_tiny_prep("preparation:\n  rest: -0.1\n"))
    assert "preparation.rest" in msg and "greater than or equal to 0" in msg and "s (drive.start)" in msg
    (msg,) = _problems(_tiny_prep("preparation:\n  orientation: random\n"))
    assert "preparation.orientation" in msg and "'poured'" in msg and "'isotropic'" in msg
    (msg,) = _problems(_tiny_prep("preparation:\n  compaction_time: 0.1\n"))
    assert "compaction_time = 0.1 s applies to orientation: isotropic only" in msg
    couette = (ROOT / "tests" / "data" / "tiny_couette.yaml").read_text() + "preparation: {}\n"
    assert any("preparation is for the split-bottom cell" in p for p in _problems(couette))


def test_paper_scenes_share_one_preparation():
    """Every scenes/paper scene, mustard included, has the same preparation block and leaves the
    keys it sets out, so the protocol is stated once per file and is the same everywhere; the
    ramp covers the same disc angle at every rate."""
    import yaml

    blocks, angles = {}, set()
    for path in sorted((ROOT / "scenes" / "paper").glob("*.yaml")):
        raw = yaml.safe_load(path.read_text())
        blocks[path.stem] = raw.get("preparation")
        for sec, key in (("fill", "insert_packing_fraction"), ("fill", "settle_energy"), ("fill", "settle_max_time"),
                         ("drive", "start"), ("drive", "ramp")):
            assert key not in raw.get(sec, {}), f"{path.name}: {sec}.{key} belongs in the preparation block"
        sc = load_scene(path)
        angles.add(round(0.5 * abs(sc.drive.omega) * sc.drive.ramp, 15))
    first = next(iter(blocks.values()))
    assert first is not None and all(b == first for b in blocks.values()), blocks
    assert first["orientation"] == "isotropic" and len(angles) == 1
    assert {"mustard", "mustard_052", "mustard_026", "rice34_052", "rice34_026"} <= set(blocks)


def test_isotropic_needs_gravity():
    """fill.orientation: isotropic compacts under gravity: |run.gravity| below the stated bound is
    refused at validation, naming the orientation, run.gravity and the fix (else the default
    compaction of 2 free-fall times, sqrt(2 h / g), would never end)."""
    from splitcell.scene import ISOTROPIC_GRAVITY_MIN

    iso = tiny_text().replace("  seed: 3\n", "  seed: 3\n  orientation: isotropic\n")
    for g in (0.0, -0.5 * ISOTROPIC_GRAVITY_MIN):
        (msg,) = _problems(iso.replace("  dt_fraction: 0.1\n", f"  dt_fraction: 0.1\n  gravity: {g}\n"))
        assert "fill.orientation: isotropic" in msg and "run.gravity" in msg and f"below {ISOTROPIC_GRAVITY_MIN} m/s^2" in msg
        assert "give run.gravity" in msg and "orientation: poured" in msg
    prep = _tiny_prep("preparation:\n  orientation: isotropic\n").replace("  dt_fraction: 0.1\n", "  dt_fraction: 0.1\n  gravity: 0.0\n")
    (msg,) = _problems(prep)
    assert "preparation.orientation: isotropic" in msg and "run.gravity" in msg
    # at the bound it validates, and a poured fill without gravity is not this check's business
    parse_scene(iso.replace("  dt_fraction: 0.1\n", f"  dt_fraction: 0.1\n  gravity: {ISOTROPIC_GRAVITY_MIN}\n"), "x.yaml")
    parse_scene(tiny_text().replace("  dt_fraction: 0.1\n", "  dt_fraction: 0.1\n  gravity: 0.0\n"), "x.yaml")


def test_isotropic_default_compaction_capped_at_settle_max_time():
    """The default compaction length, 2 free-fall times of the cloud (~0.17 s for the tiny cell),
    is capped at fill.settle_max_time (here 0.004 s)."""
    from splitcell.simulation import compact_isotropic, layout

    sc = parse_scene(tiny_text().replace("  seed: 3\n  settle_max_time: 0.06\n",
                                         "  seed: 3\n  settle_max_time: 0.004\n  orientation: isotropic\n"), "x.yaml")
    lay = layout(sc)
    _, rec = compact_isotropic(sc, lay, "cpu", graphs=False)
    assert 2 * rec["free_fall_time_s"] > 10 * 0.004
    assert rec["time_s"] == pytest.approx(0.004, rel=0.01) and not rec["settled"]


def test_preparation_isotropic_accepts_fill_compaction_time_and_errors_point_at_the_key():
    """preparation.orientation: isotropic with fill.compaction_time: the preparation's orientation
    counts (the Fill alone would read its default, poured); a cross-section error names the line
    of the offending key, not line 1 (top level)."""
    text = _tiny_prep("preparation:\n  orientation: isotropic\n").replace("  seed: 3\n", "  seed: 3\n  compaction_time: 0.05\n")
    sc = parse_scene(text, "x.yaml")
    assert sc.fill.orientation == "isotropic" and sc.fill.compaction_time == 0.05
    assert parse_scene(scene_to_yaml(sc)) == sc
    # given in both places, they must agree
    (msg,) = _problems(text.replace("  orientation: isotropic\n", "  orientation: isotropic\n  compaction_time: 0.1\n"))
    assert "fill.compaction_time = 0.05 disagrees with preparation.compaction_time" in msg
    lines = text.splitlines()
    want = next(i for i, ln in enumerate(lines, 1) if ln.startswith("  compaction_time"))
    assert msg.startswith(f"line {want}: fill.compaction_time")
    # a poured preparation refuses it, at its line too (the preparation block comes after fill)
    (msg,) = _problems(text.replace("  orientation: isotropic\n", ""))
    assert msg.startswith(f"line {want}: fill.compaction_time = 0.05 s applies to fill.orientation: isotropic only")
    text = _tiny_prep().replace("fill:\n", "fill:\n  insert_packing_fraction: 0.2\n")
    (msg,) = _problems(text)
    want = next(i for i, ln in enumerate(text.splitlines(), 1) if "insert_packing_fraction: 0.2" in ln)
    assert msg.startswith(f"line {want}: fill.insert_packing_fraction = 0.2 disagrees")


def test_set_overrides_keys_and_names_its_problems(tmp_path, capsys):
    """`--set KEY=VALUE` (parse_scene/load_scene overrides, the CLI's run and validate): the value
    is read as YAML and replaces the file's; a malformed item, a value that is not YAML, an unknown
    key and a bad value are each refused naming the override (exit 2 from the CLI)."""
    from splitcell.cli import main
    from splitcell.scene import SceneError, load_scene

    quick = ROOT / "scenes" / "quick.yaml"
    base = load_scene(quick)
    sc = load_scene(quick, ["drive.omega=0.52", "fill.seed=7", "run.duration={time: 0.2}"])
    assert sc.drive.omega == 0.52 and sc.fill.seed == 7 and sc.run.duration.time == 0.2
    assert base.drive.omega != 0.52
    for bad, words in [("drive.omega", "KEY=VALUE"), ("=3", "KEY=VALUE"), ("run.duration={time: [1", "not YAML"),
                       ("drive.omegaa=1", "unknown key 'omegaa'"), ("drive.omega=-x", "valid number")]:
        with pytest.raises(SceneError) as exc:
            load_scene(quick, [bad])
        assert words in str(exc.value) and "--set" in str(exc.value), (bad, str(exc.value))
    assert main(["validate", str(quick), "--set", "drive.omega=0.5"]) == 0
    assert main(["validate", str(quick), "--set", "drive.omegaa=1"]) == 2
    assert "from --set drive.omegaa" in capsys.readouterr().err
