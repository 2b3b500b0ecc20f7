"""Angle to the streamline, and the off-screen picture of the cell."""

import math

import numpy as np
import pytest

from splitcell.render import streamline_angle


def _rot_toward_axis(r, deg):
    """Axis of a grain at (r, 0, 0): +y (the streamline for omega > 0) rotated by deg toward -x."""
    t = math.radians(deg)
    return np.array([[-math.sin(t), math.cos(t), 0.0]])


def test_streamline_angle_on_the_x_axis():
    c = np.array([[0.05, 0.0, 0.01]])
    assert streamline_angle(c, np.array([[0.0, 1.0, 0.0]]))[0] == pytest.approx(0.0, abs=1e-12)
    assert streamline_angle(c, _rot_toward_axis(0.05, 10.0))[0] == pytest.approx(10.0)
    assert streamline_angle(c, _rot_toward_axis(0.05, -10.0))[0] == pytest.approx(-10.0)
    # headless: the flipped axis is the same grain
    assert streamline_angle(c, -_rot_toward_axis(0.05, 10.0))[0] == pytest.approx(10.0)
    assert streamline_angle(c, -_rot_toward_axis(0.05, -10.0))[0] == pytest.approx(-10.0)
    assert streamline_angle(c, np.array([[0.0, -1.0, 0.0]]))[0] == pytest.approx(0.0, abs=1e-12)
    # the other rotation sense reverses the flow direction, hence the sign
    assert streamline_angle(c, _rot_toward_axis(0.05, 10.0), omega_sign=-1.0)[0] == pytest.approx(-10.0)
    assert streamline_angle(c, _rot_toward_axis(0.05, -10.0), omega_sign=-2.5)[0] == pytest.approx(10.0)


def test_streamline_angle_frame_rotates_with_position():
    # at (0, r) the streamline (omega > 0) is -x and the axis of rotation lies toward -y
    c = np.array([[0.0, 0.07, 0.0]])
    t = math.radians(10.0)
    toward = np.array([[-math.cos(t), -math.sin(t), 0.0]])
    away = np.array([[-math.cos(t), math.sin(t), 0.0]])
    assert streamline_angle(c, np.array([[1.0, 0.0, 0.0]]))[0] == pytest.approx(0.0, abs=1e-12)
    assert streamline_angle(c, toward)[0] == pytest.approx(10.0)
    assert streamline_angle(c, -toward)[0] == pytest.approx(10.0)
    assert streamline_angle(c, away)[0] == pytest.approx(-10.0)
    # an arbitrary position: rotate the (r, 0) case by phi
    phi = math.radians(137.0)
    rot = np.array([[math.cos(phi), -math.sin(phi), 0], [math.sin(phi), math.cos(phi), 0], [0, 0, 1]])
    c2 = (rot @ np.array([0.03, 0.0, 0.0]))[None]
    a2 = (rot @ _rot_toward_axis(0.03, 25.0)[0])[None]
    assert streamline_angle(c2, a2)[0] == pytest.approx(25.0)


def test_streamline_angle_ignores_vertical_and_folds():
    c = np.array([[0.05, 0.0, 0.0]] * 4)
    a = np.array([
        [-math.sin(math.radians(10)), math.cos(math.radians(10)), 5.0],   # steep, not normalised
        [-1.0, 0.0, 0.3],                                                  # radial: +90
        [1.0, 0.0, -0.3],                                                  # radial, flipped: +90
        [0.0, 0.0, 1.0],                                                   # vertical: undefined
    ])
    th = streamline_angle(c, a)
    assert th[0] == pytest.approx(10.0)
    assert th[1] == pytest.approx(90.0) and th[2] == pytest.approx(90.0)
    assert np.isnan(th[3])
    rng = np.random.default_rng(3)
    cc = rng.normal(size=(500, 3))
    aa = rng.normal(size=(500, 3))
    th = streamline_angle(cc, aa)
    assert np.all((th > -90.0) & (th <= 90.0))
    np.testing.assert_allclose(streamline_angle(cc, -aa), th, atol=1e-9)
    np.testing.assert_allclose(streamline_angle(cc, aa * [1, 1, 0]), th, atol=1e-9)
    np.testing.assert_allclose(streamline_angle(cc, aa, omega_sign=-1), -th, atol=1e-9)


def _grains(n, rng, rc=0.14, d=0.002, length=0.010):
    rr = rc * np.sqrt(rng.uniform(0.0, 0.95**2, n))
    ph = rng.uniform(0.0, 2 * np.pi, n)
    c = np.column_stack([rr * np.cos(ph), rr * np.sin(ph), rng.uniform(0.001, 0.02, n)])
    th = np.radians(rng.uniform(-40.0, 40.0, n))
    e_flow = np.column_stack([-np.sin(ph), np.cos(ph)])
    e_in = -np.column_stack([np.cos(ph), np.sin(ph)])
    a = np.column_stack([np.cos(th)[:, None] * e_flow + np.sin(th)[:, None] * e_in, np.zeros(n)])
    return c, a, np.full(n, d / 2), np.full(n, length)


def _read_rgb(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(str(path))
    return img[..., :3].astype(float)


@pytest.mark.parametrize("view,size", [("top", (640, 480)), ("iso", (500, 500))])
def test_render_cell_png(tmp_path, view, size):
    pytest.importorskip("pyvista")
    from splitcell.render import render_cell_png

    rng = np.random.default_rng(0)
    c, a, r, L = _grains(200, rng)
    ang = streamline_angle(c, a)
    assert ang.min() < -30 and ang.max() > 30
    try:
        out = render_cell_png(tmp_path / "cell.png", centres=c, axes=a, radii=r, lengths=L,
                              angles_deg=ang, container_radius=0.14, disc_radius=0.08,
                              band_edges=[0.06, 0.10], title="test", view=view, size=size)
    except RuntimeError as exc:  # no OpenGL context on this machine
        pytest.skip(f"rendering unavailable: {exc}")
    assert out.exists()
    img = _read_rgb(out)
    assert img.shape[:2] == (size[1], size[0])
    assert img.std() > 0.02
    red, green, blue = img[..., 0], img[..., 1], img[..., 2]
    reddish = (red > 0.55) & (red - blue > 0.25) & (red - green > 0.2)
    bluish = (blue > 0.55) & (blue - red > 0.25)
    assert reddish.sum() > 50 and bluish.sum() > 50


def test_render_spheres_and_members(tmp_path):
    pytest.importorskip("pyvista")
    from splitcell.render import render_cell_png

    rng = np.random.default_rng(1)
    c, a, r, L = _grains(100, rng)
    ang = streamline_angle(c, a)
    k = 5
    s = np.linspace(-(L[0] / 2 - r[0]), L[0] / 2 - r[0], k)
    members = (c[:, None, :] + s[None, :, None] * a[:, None, :]).reshape(-1, 3)
    try:
        out = render_cell_png(tmp_path / "members.png", centres=c, axes=a, radii=r, lengths=L,
                              angles_deg=ang, container_radius=0.14, disc_radius=0.08,
                              size=(300, 300), member_points=members,
                              member_radii=np.full(len(members), r[0]),
                              member_grain=np.repeat(np.arange(len(c)), k))
        out2 = render_cell_png(tmp_path / "spheres.png", centres=c, axes=a, radii=r,
                               lengths=2 * r, angles_deg=ang, container_radius=0.14,
                               disc_radius=0.08, size=(300, 300))
    except RuntimeError as exc:
        pytest.skip(f"rendering unavailable: {exc}")
    for p in (out, out2):
        img = _read_rgb(p)
        assert img.shape[:2] == (300, 300) and img.std() > 0.02


def test_render_bad_arguments(tmp_path):
    pytest.importorskip("pyvista")
    from splitcell.render import render_cell_png

    c = np.zeros((3, 3))
    with pytest.raises(ValueError):
        render_cell_png(tmp_path / "x.png", centres=c, axes=np.ones((2, 3)), radii=0.001,
                        lengths=0.004, angles_deg=np.zeros(3), container_radius=0.1,
                        disc_radius=0.05)
    with pytest.raises(ValueError):
        render_cell_png(tmp_path / "x.png", centres=c, axes=np.ones((3, 3)), radii=0.001,
                        lengths=0.004, angles_deg=np.zeros(3), container_radius=0.1,
                        disc_radius=0.05, view="side")


def test_render_without_pyvista_raises_runtime_error(tmp_path, monkeypatch):
    import sys

    from splitcell.render import render_cell_png

    monkeypatch.setitem(sys.modules, "pyvista", None)   # makes `import pyvista` fail
    with pytest.raises(RuntimeError, match="pyvista"):
        render_cell_png(tmp_path / "x.png", centres=np.zeros((1, 3)), axes=[[1.0, 0, 0]],
                        radii=0.001, lengths=0.004, angles_deg=[0.0], container_radius=0.1,
                        disc_radius=0.05)
    assert not (tmp_path / "x.png").exists()
