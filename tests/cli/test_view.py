"""``mocapcli view``: options, outputs, errors (and one screenshot through Chromium)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import vizkit
from click.testing import CliRunner
from vizkit import walk

from mocapcli.cli import main
from mocapcli.io.bvh import write_bvh

browser = vizkit.browser  # the fixture


@pytest.fixture()
def clips(tmp_path):
    a, b = tmp_path / "walk.bvh", tmp_path / "fast.bvh"
    write_bvh(walk(40), str(a))
    write_bvh(walk(30, stride_hz=1.5, up="z"), str(b))
    return a, b


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def data_of(path: Path) -> dict:
    text = path.read_text(encoding="utf-8")
    block = re.search(r'id="mocap-data">(.*?)</script>', text, re.S).group(1)
    return json.loads(block)


def test_writes_one_self_contained_page(tmp_path, clips):
    out = tmp_path / "view.html"
    r = run("view", *clips, "-o", out, "--layout", "side", "--contacts")
    assert r.exit_code == 0, r.output
    data = data_of(out)
    assert [m["label"] for m in data["motions"]] == ["walk", "fast"]
    assert data["layout"] == "side" and data["showContacts"] is True
    assert [m["units"] for m in data["motions"]] == ["cm, Y up", "cm, Z up"]
    assert all(m["contacts"] for m in data["motions"])
    assert list(tmp_path.glob("*.html")) == [out]  # nothing else written


def test_same_command_same_bytes(tmp_path, clips):
    run("view", *clips, "-o", tmp_path / "a.html")
    run("view", *clips, "-o", tmp_path / "b.html")
    assert (tmp_path / "a.html").read_bytes() == (tmp_path / "b.html").read_bytes()


def test_labels_title_units(tmp_path, clips):
    out = tmp_path / "v.html"
    r = run("view", *clips, "-o", out, "--label", "before", "--label", "after",
            "--title", "my edit", "--units", "mm", "--up", "y")
    assert r.exit_code == 0, r.output
    assert "<title>my edit</title>" in out.read_text()
    assert [m["label"] for m in data_of(out)["motions"]] == ["before", "after"]
    assert data_of(out)["motions"][0]["units"] == "mm, Y up"


def test_stdout(clips):
    r = run("view", clips[0], "-o", "-")
    assert r.exit_code == 0 and r.output.startswith("<!DOCTYPE html>")


@pytest.mark.parametrize("extra, message", [
    (["--label", "only-one"], "--label given 1 times for 2 inputs"),
    (["--frame", "3"], "--frame sets the frame of the --screenshot"),
    (["--layout", "grid"], "Invalid value for '--layout'"),
    (["--units", "furlong"], "unknown unit 'furlong'"),
])
def test_bad_options_exit_2_and_write_nothing(tmp_path, clips, extra, message):
    out = tmp_path / "v.html"
    r = run("view", *clips, "-o", out, *extra)
    assert r.exit_code == 2
    assert message in r.output
    assert not out.exists()


def test_missing_input(tmp_path, clips):
    out = tmp_path / "v.html"
    r = run("view", clips[0], tmp_path / "nope.bvh", "-o", out)
    assert r.exit_code == 2 and "nope.bvh: no such file" in r.output
    assert not out.exists()


def test_bad_size(tmp_path, clips):
    r = run("view", clips[0], "-o", tmp_path / "v.html", "--screenshot", tmp_path / "v.png",
            "--size", "big")
    assert r.exit_code == 2 and "WIDTHxHEIGHT" in r.output
    assert not (tmp_path / "v.html").exists() and not (tmp_path / "v.png").exists()


def test_a_bad_screenshot_path_leaves_no_page(tmp_path, clips):
    # Checked before anything is rendered: no browser is needed to see it.
    out = tmp_path / "v.html"
    r = run("view", clips[0], "-o", out, "--screenshot", tmp_path / "missing" / "v.png")
    assert r.exit_code == 2 and "output folder does not exist" in r.output
    assert not out.exists()


def test_frame_past_the_clip(tmp_path, clips):
    out = tmp_path / "v.html"
    r = run("view", clips[0], "-o", out, "--screenshot", tmp_path / "v.png", "--frame", 41)
    assert r.exit_code == 2 and "--frame 41 is past the last frame" in r.output
    assert not out.exists() and not (tmp_path / "v.png").exists()


def test_help_ends_with_example():
    r = run("view", "--help")
    assert r.exit_code == 0 and "Example:" in r.output and "mocapcli view" in r.output


@pytest.mark.browser
def test_screenshot(tmp_path, clips, browser):  # browser: fails in CI if Chromium is missing
    out, png = tmp_path / "v.html", tmp_path / "v.png"
    r = run("view", *clips, "-o", out, "--screenshot", png, "--frame", "10", "--size", "640x400")
    assert r.exit_code == 0, r.output
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (640, 400)
    assert len(data) > 20_000  # a drawn scene, not an empty page
