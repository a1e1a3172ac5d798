"""viz.plot.plot_dynamics: the inverse-dynamics figure draws what it is given, checks
shapes, and is deterministic."""

from __future__ import annotations

from dataclasses import replace

import matplotlib.image as mpimg  # the plot extra is a test dependency: fail, never skip
import numpy as np
import pytest

from mocapcli.cli.plot_dynamics import LEG_ROLES, default_joints, dynamics_curves
from mocapcli.errors import MotionError
from mocapcli.ops.dynamics import inverse_dynamics
from mocapcli.samples import jump
from mocapcli.viz import plot

#: A 10-panel figure at 100 dpi with curves is well over this (empty axes ~9 kB each
#: figure); an empty or failed drawing is far below.
MIN_PNG_BYTES = 60_000
#: Pixels of one palette colour a drawn set of curves covers at least.
MIN_CURVE_PIXELS = 300


def colour_pixels(path, hex_colour: str, tol: int = 8) -> int:
    img = np.round(mpimg.imread(str(path))[..., :3] * 255).astype(int)
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)])
    return int(np.sum(np.all(np.abs(img - rgb) <= tol, axis=-1)))


@pytest.fixture(scope="module")
def result():
    return inverse_dynamics(jump())


def test_default_joints_are_both_legs(result):
    names = [result.motion.skeleton.names[j] for j in default_joints(result)]
    assert len(names) == len(LEG_ROLES)
    assert names == ["LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot"]


def test_png_is_written_with_curves(tmp_path, result):
    out = tmp_path / "d.png"
    data = plot.plot_dynamics(dynamics_curves(result, title="jump"), out=out)
    assert out.read_bytes() == data and data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > MIN_PNG_BYTES
    for colour in plot.PALETTE[:3]:  # torque components x, y, z
        assert colour_pixels(out, colour) > MIN_CURVE_PIXELS


@pytest.mark.parametrize("suffix", ["png", "svg", "pdf"])
def test_deterministic(tmp_path, result, suffix):
    curves = dynamics_curves(result, ["LeftLeg"])
    a = plot.plot_dynamics(curves, out=tmp_path / f"a.{suffix}")
    b = plot.plot_dynamics(curves, out=tmp_path / f"b.{suffix}")
    assert a == b


def test_the_data_shows(tmp_path, result):
    curves = dynamics_curves(result, ["LeftLeg"])
    scaled = replace(curves, torques={"LeftLeg": 3.0 * curves.torques["LeftLeg"]})
    a = plot.plot_dynamics(curves, out=tmp_path / "a.png")
    b = plot.plot_dynamics(scaled, out=tmp_path / "b.png")
    assert a != b


def test_shapes_are_checked(tmp_path, result):
    curves = replace(dynamics_curves(result, ["LeftLeg"]),
                     power=result.power.sum(axis=1)[:-1])
    with pytest.raises(MotionError, match="power: expected shape"):
        plot.plot_dynamics(curves, out=tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_unknown_or_torqueless_joint(result):
    with pytest.raises(MotionError, match="unknown joint"):
        dynamics_curves(result, ["Tail"])
    root = result.motion.skeleton.names[0]
    with pytest.raises(MotionError, match=f"--joint {root}: no torque there"):
        dynamics_curves(result, [root])
