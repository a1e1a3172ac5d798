"""``mocapcli plot dynamics``: the dynamics options, the image, one-line errors."""

from __future__ import annotations

import sys

import pytest
from click.testing import CliRunner

from mocapcli.cli import main
from mocapcli.io.bvh import write_bvh
from mocapcli.samples import jump

#: See tests/viz/test_plot_dynamics.py.
MIN_PNG_BYTES = 60_000


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    path = tmp_path_factory.mktemp("clip") / "jump.bvh"
    write_bvh(jump(), str(path))
    return path


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_writes_an_image(tmp_path, clip):
    out = tmp_path / "d.png"
    r = run("plot", "dynamics", clip, "-o", out, "--mass", 80)
    assert r.exit_code == 0, r.output
    assert len(out.read_bytes()) > MIN_PNG_BYTES


def test_mass_changes_the_torques(tmp_path, clip):
    # forces are drawn in body weights (unchanged), torques in N m (scaled)
    run("plot", "dynamics", clip, "-o", tmp_path / "a.svg", "--joint", "LeftLeg")
    run("plot", "dynamics", clip, "-o", tmp_path / "b.svg", "--joint", "LeftLeg", "--mass", 90)
    assert (tmp_path / "a.svg").read_bytes() != (tmp_path / "b.svg").read_bytes()


@pytest.mark.parametrize("args, message", [
    (["--joint", "Tail"], "unknown joint 'Tail'"),
    (["--mass", "-1"], "--mass"),
    (["--smoothing", "0"], "--smoothing"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, clip, args, message):
    out = tmp_path / "d.png"
    r = run("plot", "dynamics", clip, "-o", out, *args)
    assert r.exit_code == 2 and message in r.output
    assert r.output.strip().count("\n") == 0
    assert not out.exists()


def test_unknown_suffix_before_computing(tmp_path, clip):
    r = run("plot", "dynamics", clip, "-o", tmp_path / "d.jpg")
    assert r.exit_code == 2 and ".png, .svg or .pdf" in r.output


def test_missing_matplotlib_names_the_extra(tmp_path, clip, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    out = tmp_path / "d.png"
    r = run("plot", "dynamics", clip, "-o", out)
    assert r.exit_code == 2 and "pip install 'mocapcli[plot]'" in r.output
    assert not out.exists()


def test_listed_in_plot_help():
    r = run("plot", "--help")
    assert r.exit_code == 0 and "dynamics" in r.output
