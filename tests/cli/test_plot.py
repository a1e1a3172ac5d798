"""``mocapcli plot``: curves, contacts, trajectory from the command line."""

from __future__ import annotations

import sys

import pytest
from click.testing import CliRunner
from vizkit import walk

from mocapcli.cli import main
from mocapcli.io.bvh import write_bvh

#: An empty 7x6 inch figure with axes is ~9.4 kB as PNG.
MIN_PNG_BYTES = 12_000


@pytest.fixture()
def clips(tmp_path):
    a, b = tmp_path / "before.bvh", tmp_path / "after.bvh"
    write_bvh(walk(60), str(a))
    write_bvh(walk(60, swing_deg=40.0), str(b))
    return a, b


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.mark.parametrize("mode, extra", [
    ("curves", ["--joint", "LeftUpLeg", "--rotation", "angle"]),
    ("contacts", []),
    ("trajectory", ["--up", "y"]),
])
def test_modes_write_images(tmp_path, clips, mode, extra):
    out = tmp_path / f"{mode}.png"
    r = run("plot", mode, *clips, "-o", out, *extra)
    assert r.exit_code == 0, r.output
    assert len(out.read_bytes()) > MIN_PNG_BYTES


def test_svg_by_suffix_and_deterministic(tmp_path, clips):
    for name in ("a.svg", "b.svg"):
        assert run("plot", "curves", *clips, "--joint", "LeftArm", "-o", tmp_path / name
                   ).exit_code == 0
    a = (tmp_path / "a.svg").read_bytes()
    assert a.startswith(b"<?xml") and a == (tmp_path / "b.svg").read_bytes()


def test_before_and_after_differ(tmp_path, clips):
    run("plot", "curves", clips[0], "--joint", "LeftUpLeg", "-o", tmp_path / "a.png")
    run("plot", "curves", clips[1], "--joint", "LeftUpLeg", "-o", tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() != (tmp_path / "b.png").read_bytes()


def test_unknown_joint(tmp_path, clips):
    out = tmp_path / "c.png"
    r = run("plot", "curves", *clips, "--joint", "Tail", "-o", out)
    assert r.exit_code == 2 and "before: unknown joint 'Tail'" in r.output
    assert not out.exists()


def test_unknown_suffix(tmp_path, clips):
    out = tmp_path / "c.jpg"
    r = run("plot", "trajectory", *clips, "-o", out)
    assert r.exit_code == 2 and ".png, .svg or .pdf" in r.output
    assert not out.exists()


def test_missing_matplotlib_names_the_extra(tmp_path, clips, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    out = tmp_path / "c.png"
    r = run("plot", "contacts", *clips, "-o", out)
    assert r.exit_code == 2
    assert "pip install 'mocapcli[plot]'" in r.output
    assert not out.exists()


def test_help_lists_modes_and_examples():
    r = run("plot", "--help")
    assert r.exit_code == 0
    for mode in ("curves", "contacts", "trajectory"):
        assert mode in r.output
    for mode in ("curves", "contacts", "trajectory"):
        assert "Example:" in run("plot", mode, "--help").output
