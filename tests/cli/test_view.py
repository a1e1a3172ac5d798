"""``mocapcli view``: options, outputs, errors (and one screenshot through Chromium)."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest
from click.testing import CliRunner
from vizkit import chromium_available, walk

from mocapcli.cli import main
from mocapcli.cli.view import MAX_SHEET_WIDTH, parse_sheet_frames
from mocapcli.errors import MocapError
from mocapcli.io.bvh import write_bvh


@pytest.fixture(scope="module")
def chromium():
    """Skip without headless Chromium, or fail where the browser tests must run
    (``CI`` or ``MOCAPCLI_REQUIRE_BROWSER``). Unlike vizkit's ``browser`` fixture it
    starts no browser: each command here starts its own, and each start costs seconds."""
    if not chromium_available():
        if any(os.environ.get(k, "").lower() in ("1", "true", "yes")
               for k in ("CI", "MOCAPCLI_REQUIRE_BROWSER")):
            pytest.fail("CI needs headless Chromium for the browser tests")
        pytest.skip("headless Chromium not found")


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


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


@pytest.mark.browser
def test_screenshot_and_camera(tmp_path, clips, chromium):
    out, png = tmp_path / "v.html", tmp_path / "v.png"
    r = run("view", *clips, "-o", out, "--screenshot", png, "--frame", "10", "--size", "640x400")
    assert r.exit_code == 0, r.output
    data = png.read_bytes()
    assert png_size(data) == (640, 400)
    assert len(data) > 20_000  # a drawn scene, not an empty page
    side = tmp_path / "side.png"
    r = run("view", *clips, "-o", tmp_path / "side.html", "--screenshot", side, "--frame", "10",
            "--size", "640x400", "--camera", "side")
    assert r.exit_code == 0, r.output
    assert png_size(side.read_bytes()) == (640, 400)
    assert side.read_bytes() != data


@pytest.mark.browser
def test_sheet_is_the_frames_side_by_side(tmp_path, clips, chromium):
    sheet = tmp_path / "sheet.png"
    r = run("view", clips[0], "--camera", "feet", "--sheet", "1:21:10,40", "--size", "320x240",
            "-o", sheet)
    assert r.exit_code == 0, r.output
    assert png_size(sheet.read_bytes()) == (4 * 320, 240)  # frames 1, 11, 21 and 40
    assert sorted(tmp_path.iterdir()) == sorted([*clips, sheet])  # no page, no debris


def test_camera_opens_the_page_at_a_preset(tmp_path, clips):
    out = tmp_path / "v.html"
    assert run("view", clips[0], "-o", out, "--camera", "top").exit_code == 0
    assert data_of(out)["camera"] == "top"
    assert run("view", clips[0], "-o", out).exit_code == 0
    assert data_of(out)["camera"] is None
    r = run("view", clips[0], "-o", out, "--camera", "back")
    assert r.exit_code == 2 and "Invalid value for '--camera'" in r.output


def test_help_names_every_camera_and_its_key():
    from mocapcli.viz.cameras import CAMERAS

    text = " ".join(run("view", "--help").output.split())
    for c in CAMERAS:
        assert f"{c.key} {c.name} (" in text


def test_docs_name_every_camera_and_its_key():
    from mocapcli.viz.cameras import CAMERAS

    docs = (Path(__file__).resolve().parents[2] / "docs" / "view.md").read_text()
    for c in CAMERAS:
        assert f"| `{c.key}` | `{c.name}` |" in docs, c.name


@pytest.mark.parametrize("sheet, message", [
    ("0,10", "frames count from 1"),
    ("abc", "'abc' is not a frame N or a range"),
    ("1,,3", "'' is not a frame N or a range"),
    ("1:2:3:4", "is not a frame N or a range"),
    ("-1", "is not a frame N or a range"),
    ("10:5", "LAST must not be before FIRST"),
    ("1:10:0", "STEP must be at least 1"),
    ("1:41", "frame 41 is past the last frame"),
    ("1:40", "40 frames are more than the 16 that fit"),
])
def test_bad_sheet_values_exit_2_naming_the_option(tmp_path, clips, sheet, message):
    out = tmp_path / "s.png"
    r = run("view", clips[0], "--sheet", sheet, "--size", "1000x600", "-o", out)
    assert r.exit_code == 2
    assert f"--sheet {sheet!r}" in r.output and message in r.output
    assert not out.exists()


@pytest.mark.parametrize("extra, message", [
    (["-o", "s.html"], "--sheet writes a PNG: -o 's.html' must end in .png"),
    (["-o", "s.png", "--screenshot", "x.png"], "--sheet writes its PNG to -o"),
    (["-o", "s.png", "--frame", "3"], "--sheet lists its own frames"),
])
def test_sheet_conflicts(tmp_path, clips, extra, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = run("view", clips[0], "--sheet", "1,2", *extra)
    assert r.exit_code == 2 and message in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fast.bvh", "walk.bvh"]


def test_sheet_frames_parse():
    assert parse_sheet_frames("1, 31:91:30 ,5", 120, "x", 50) == [1, 31, 61, 91, 5]
    assert parse_sheet_frames("1:120:30", 120, "x", 50) == [1, 31, 61, 91]
    assert parse_sheet_frames("7", 7, "x", 1) == [7]
    # counted, not listed: a billion frames are refused at once
    with pytest.raises(MocapError, match="1000000000 frames are more than the 34"):
        parse_sheet_frames("1:1000000000", 10**9, "x", MAX_SHEET_WIDTH // 480)
