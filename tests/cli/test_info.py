"""``mocapcli info``: text and JSON summaries; never crashes on valid input."""

from __future__ import annotations

import json

import numpy as np
from click.testing import CliRunner
from conftest import real_file
from hypothesis import HealthCheck, given, settings
from strategies import motions

from mocapcli.cli import main
from mocapcli.io.bvh import format_bvh
from mocapcli.io.export import REPORT_DIGITS


def run(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input)


def test_info_text(real_data):
    path = real_file(real_data, "yuki-koyama-bvh11/131_01.bvh")
    r = run("info", path)
    assert r.exit_code == 0, r.output
    out = r.stdout
    assert f"file:      {path}" in out
    assert "joints:    31 (+7 End Sites), root Hips" in out
    assert "channels:  96; rotation orders: ZXY x12, ZYX x19" in out
    assert "frames:    994 at 0.0083333 s (120 fps)" in out
    assert "units:     cmu" in out and "up Y (guessed)" in out
    assert "position channels on" not in out
    assert r.stderr == ""


def test_info_nonroot_positions_and_units_given(real_data):
    path = real_file(real_data, "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh")
    r = run("info", path, "--units", "m", "--up", "z", "--nonroot-positions", "add")
    assert r.exit_code == 0, r.output
    assert "position channels on 21 non-root joints (read as: add OFFSET)" in r.stdout
    assert "units:     m (1 m/unit, given); up Z (given)" in r.stdout


def test_info_json(real_data):
    path = real_file(real_data, "20tab-bvh-python/test_freebvh.bvh")
    r = run("info", path, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["file"] == str(path)
    assert doc["joints"] == 55 and doc["root"] == "mixamorig:Hips"
    assert doc["frames"] == 69 and doc["frame_time"] == 0.0333333
    def reported(x: float) -> float:  # reports keep REPORT_DIGITS significant digits
        return float(f"{x:.{REPORT_DIGITS}g}")
    assert doc["fps"] == reported(1 / 0.0333333)
    assert doc["duration_s"] == reported(68 * 0.0333333)
    assert doc["units"]["unit"] == "cm" and doc["units"]["up"] == "y"
    assert 1.5 < doc["height_m"] < 2.0
    assert doc["rotation_orders"] == {"ZYX": 55}
    assert len(doc["names"]) == 55 and doc["parents"][0] is None
    assert doc["parents"][doc["names"].index("mixamorig:Spine")] == "mixamorig:Hips"
    assert doc["nonroot_position_joints"] == []


def test_info_joints_listing(real_data):
    path = real_file(real_data, "jaanga-cookbook/bvh-cmu-daz/16_15.bvh")
    r = run("info", path, "--joints")
    assert r.exit_code == 0
    lines = r.stdout.splitlines()
    assert "  hip: Xposition Yposition Zposition Zrotation Yrotation Xrotation" in lines
    assert "    abdomen: Zrotation Xrotation Yrotation" in lines
    assert sum(1 for ln in lines if ln.startswith("  ")) == 43


def test_info_stdin_and_empty_motion():
    src = ("HIERARCHY\nROOT r\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xposition Yposition Zposition\n"
           "}\nMOTION\nFrames: 0\nFrame Time: 0.5\n")
    r = run("info", "-", input=src)
    assert r.exit_code == 0, r.output
    assert "file:      -" in r.stdout and "frames:    0 at 0.5 s (2 fps)" in r.stdout
    assert "units:" not in r.stdout
    doc = json.loads(run("info", "--json", "-", input=src).stdout)
    assert doc["frames"] == 0 and "units" not in doc


def test_info_missing_file(tmp_path):
    r = run("info", tmp_path / "nope.bvh")
    assert r.exit_code == 2
    assert r.stderr == f"error: {tmp_path / 'nope.bvh'}: no such file\n"
    r = run("info", tmp_path)
    assert r.exit_code == 2


def test_out_of_memory_is_one_error_line(tmp_path, monkeypatch):
    # An option far out of scale (convert --fps 1e9) runs out of memory in numpy.
    import mocapcli.cli.inspect as inspect_cli

    def huge(*args, **kwargs):
        raise MemoryError("Unable to allocate 41.0 GiB")

    src = ("HIERARCHY\nROOT r\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xposition Yposition Zposition\n"
           "}\nMOTION\nFrames: 1\nFrame Time: 0.5\n0 0 0\n")
    monkeypatch.setattr(inspect_cli, "summarize", huge)
    r = run("info", "-", input=src)
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert r.stderr == ("error: standard input: not enough memory (Unable to allocate 41.0 GiB); "
                        "is the file or an option far too large?\n")


def test_info_bad_units_option(real_data):
    path = real_file(real_data, "pybvh/cmu_12_01_walk.bvh")
    r = run("info", path, "--units", "parsec")
    assert r.exit_code == 2 and r.stderr.startswith("error: unknown unit 'parsec'")
    assert "Traceback" not in r.output


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(motions(max_joints=10, max_frames=5))
def test_info_never_crashes_on_valid_input(motion):
    src = format_bvh(motion)
    for args in (["info", "-"], ["info", "--json", "--joints", "-"]):
        r = CliRunner().invoke(main, args, input=src)
        assert r.exit_code == 0, (r.output, r.exception)
        assert r.stderr == ""
    doc = json.loads(r.stdout)
    assert doc["frames"] == motion.n_frames
    assert doc["joints"] == int((~motion.skeleton.end_sites).sum())
    assert doc["channels"] == motion.skeleton.n_channels
    if motion.n_frames:
        assert np.isfinite(doc["units"]["height"])
