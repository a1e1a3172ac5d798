"""viz.plot: files are written, non-trivial, deterministic, and show their inputs."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET

import matplotlib.image as mpimg  # the plot extra is a test dependency: fail, never skip
import numpy as np
import pytest
from vizkit import walk

from mocapcli.cli.view import foot_contacts
from mocapcli.core import quat
from mocapcli.core.units import resolve_units
from mocapcli.errors import MocapError, MotionError
from mocapcli.viz import plot

#: Smallest plausible PNG of a real plot at 100 dpi (empty 7x6 inch axes with ticks
#: are ~9.4 kB).
MIN_PNG_BYTES = 12_000
#: A plot with lines, text and antialiasing has hundreds of distinct colours; an
#: empty or single-colour image has a handful.
MIN_DISTINCT_COLOURS = 50
#: Pixels a plotted curve of one colour covers at least in these figures.
MIN_CURVE_PIXELS = 300


def pixels(path) -> np.ndarray:
    img = mpimg.imread(str(path))
    return np.round(img[..., :3] * 255).astype(np.uint8)


def distinct_colours(img: np.ndarray) -> int:
    return len(np.unique(img.reshape(-1, 3), axis=0))


def colour_pixels(img: np.ndarray, hex_colour: str, tol: int = 8) -> int:
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)])
    return int(np.sum(np.all(np.abs(img.astype(int) - rgb) <= tol, axis=-1)))


@pytest.fixture()
def before_after():
    return walk(90), walk(90, swing_deg=40.0, stride_hz=1.4)


def test_curves_png_is_written_and_shows_both_inputs(tmp_path, before_after):
    out = tmp_path / "curves.png"
    data = plot.plot_curves(before_after, ["before", "after"], joints=["LeftUpLeg", "Hips"],
                            out=out)
    assert out.read_bytes() == data
    assert len(data) > MIN_PNG_BYTES and data[:8] == b"\x89PNG\r\n\x1a\n"
    img = pixels(out)
    assert distinct_colours(img) > MIN_DISTINCT_COLOURS
    assert colour_pixels(img, plot.PALETTE[0]) > MIN_CURVE_PIXELS
    assert colour_pixels(img, plot.PALETTE[1]) > MIN_CURVE_PIXELS


def test_single_input_has_only_its_own_colour(tmp_path, before_after):
    out = tmp_path / "one.png"
    plot.plot_curves(before_after[:1], joints=["LeftUpLeg"], out=out)
    img = pixels(out)
    assert colour_pixels(img, plot.PALETTE[0]) > MIN_CURVE_PIXELS
    assert colour_pixels(img, plot.PALETTE[1]) == 0


def test_different_inputs_give_different_images(tmp_path, before_after):
    a = plot.plot_curves([before_after[0]], joints=["LeftUpLeg"], out=tmp_path / "a.png")
    b = plot.plot_curves([before_after[1]], joints=["LeftUpLeg"], out=tmp_path / "b.png")
    assert a != b
    ia, ib = pixels(tmp_path / "a.png"), pixels(tmp_path / "b.png")
    assert ia.shape == ib.shape and np.mean(np.any(ia != ib, axis=-1)) > 0.005


@pytest.mark.parametrize("suffix", ["png", "svg", "pdf"])
def test_output_is_deterministic(tmp_path, before_after, suffix):
    a = plot.plot_curves(before_after, joints=["LeftUpLeg"], out=tmp_path / f"a.{suffix}")
    b = plot.plot_curves(before_after, joints=["LeftUpLeg"], out=tmp_path / f"b.{suffix}")
    assert a == b


def test_svg_is_valid_xml_without_dates(tmp_path, before_after):
    out = tmp_path / "c.svg"
    data = plot.plot_curves(before_after, joints=["Hips"], out=out)
    root = ET.fromstring(data)
    assert root.tag.endswith("svg")
    assert b"<dc:date>" not in data and b"Matplotlib v" not in data
    assert len(root.findall(".//{http://www.w3.org/2000/svg}path")) > 20


def test_rotation_curves_exp_map_is_continuous_through_180_degrees():
    # A steady turn about X from 0 to 270 degrees.
    angles = np.radians(np.linspace(0, 270, 91))
    q = quat.from_axis_angle(np.array([1.0, 0, 0]), angles)
    q[1::2] *= -1  # sign flips as a file may store them
    curves, names = plot.rotation_curves(q, "expmap")
    assert names == ("x", "y", "z")
    np.testing.assert_allclose(curves[:, 0], np.linspace(0, 270, 91), atol=1e-9)
    np.testing.assert_allclose(curves[:, 1:], 0, atol=1e-9)
    angle, names = plot.rotation_curves(q, "angle")
    assert names == ("angle",)
    np.testing.assert_allclose(angle[:, 0], np.minimum(np.linspace(0, 270, 91),
                                                       360 - np.linspace(0, 270, 91)),
                               atol=1e-6)


def test_euler_only_when_asked_and_all_modes_draw(tmp_path, before_after):
    sizes = {}
    for mode in plot.ROTATION_MODES:
        sizes[mode] = len(plot.plot_curves(before_after, joints=["LeftArm"], rotation=mode,
                                           out=tmp_path / f"{mode}.png"))
    assert all(s > MIN_PNG_BYTES for s in sizes.values())
    with pytest.raises(MotionError, match="unknown rotation mode"):
        plot.plot_curves(before_after, rotation="quaternion", out=tmp_path / "x.png")


def test_unknown_joint_names_the_input(tmp_path, before_after):
    with pytest.raises(MotionError, match="before: unknown joint 'Tail'"):
        plot.plot_curves(before_after, ["before", "after"], joints=["Tail"],
                         out=tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_contact_timeline(tmp_path, before_after):
    mask = np.zeros(90, dtype=bool)
    mask[10:40] = True
    out = tmp_path / "contacts.png"
    plot.plot_contacts(before_after[:1], contacts=[{"LeftFoot": mask, "RightFoot": ~mask}],
                       out=out)
    img = pixels(out)
    assert colour_pixels(img, plot.PALETTE[0]) > 5000  # two solid bar rows
    # detected contacts on the walker draw too
    # contacts detected on the walker (as `plot contacts` passes them in) draw too
    found = [foot_contacts(m, resolve_units(m)) for m in before_after]
    detected = plot.plot_contacts(before_after, ["a", "b"], contacts=found,
                                  out=tmp_path / "d.png")
    assert len(detected) > MIN_PNG_BYTES


def test_contact_timeline_needs_foot_joints(tmp_path, before_after):
    with pytest.raises(MotionError, match="no foot joints found"):
        plot.plot_contacts(before_after, contacts=[{}, {}], out=tmp_path / "x.png")
    with pytest.raises(MotionError, match="1 contact sets for 2 motions"):
        plot.plot_contacts(before_after, contacts=[{}], out=tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_trajectory_differs_with_heading(tmp_path):
    a = plot.plot_trajectory([walk(90)], out=tmp_path / "a.png")
    b = plot.plot_trajectory([walk(90, heading_deg=60.0)], out=tmp_path / "b.png")
    assert len(a) > MIN_PNG_BYTES and a != b
    img = pixels(tmp_path / "a.png")
    assert colour_pixels(img, plot.PALETTE[0]) > MIN_CURVE_PIXELS


def test_dtw_matrix_and_path(tmp_path):
    rng = np.random.default_rng(3)
    cost = rng.random((80, 100))
    path = np.stack([np.linspace(0, 79, 120).round(), np.linspace(0, 99, 120).round()],
                    axis=1).astype(int)
    out = tmp_path / "dtw.png"
    data = plot.plot_dtw(cost, path, out, labels=("walk", "tired"))
    assert len(data) > MIN_PNG_BYTES and distinct_colours(pixels(out)) > MIN_DISTINCT_COLOURS
    slower = np.stack([path[:, 0], path[:, 1] // 2], axis=1)
    other = plot.plot_dtw(cost, slower, tmp_path / "d2.png")
    assert other != data
    banded = cost.copy()
    banded[np.abs(np.arange(80)[:, None] - np.arange(100)[None] * 0.8) > 10] = np.inf
    assert len(plot.plot_dtw(banded, path, tmp_path / "band.svg")) > 0


def test_dtw_rejects_bad_shapes(tmp_path):
    with pytest.raises(MotionError, match="2-D"):
        plot.plot_dtw(np.zeros(5), np.zeros((2, 2), int), tmp_path / "x.png")
    with pytest.raises(MotionError, match=r"\(K, 2\)"):
        plot.plot_dtw(np.zeros((5, 5)), np.zeros((3,), int), tmp_path / "x.png")
    with pytest.raises(MotionError, match="leaves the 5x5"):
        plot.plot_dtw(np.zeros((5, 5)), np.array([[0, 0], [5, 4]]), tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_bytes_without_a_file(tmp_path, before_after):
    data = plot.plot_curves(before_after, joints=["Hips"], fmt="svg")
    assert data.startswith(b"<?xml")
    with pytest.raises(MocapError, match="output path or a format"):
        plot.plot_curves(before_after, joints=["Hips"])


def test_unknown_suffix(tmp_path, before_after):
    with pytest.raises(MocapError, match=r"\.png, \.svg or \.pdf"):
        plot.plot_curves(before_after, out=tmp_path / "curves.gif")


def test_missing_matplotlib_names_the_extra(monkeypatch, tmp_path, before_after):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(MocapError, match=r"mocapcli\[plot\]"):
        plot.plot_curves(before_after, out=tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
