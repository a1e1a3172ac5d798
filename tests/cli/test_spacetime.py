"""The spacetime-edit command: contacts listing, edits from files, report, exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from spacetime_support import SAMPLES, com_from_report, flight_acceleration

from mocapcli.cli import main
from mocapcli.io.bvh import read_bvh

JUMP = SAMPLES / "jump.bvh"
#: The issue's bound on the edited flight's vertical acceleration.
GRAVITY_REL = 0.02


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_bad_report_path_leaves_no_output(tmp_path):
    out = tmp_path / "out.bvh"
    res = run("spacetime-edit", JUMP, "-o", out, "--report", tmp_path / "missing" / "r.json")
    assert res.exit_code == 2 and "output folder does not exist" in res.output
    assert not out.exists()


def test_list_contacts_text_and_json():
    res = run("spacetime-edit", JUMP, "--list-contacts")
    assert res.exit_code == 0, res.output
    assert "footprints (edit: footprints[].index):" in res.output
    assert "phases (edit: phases[].index):" in res.output
    assert "flight" in res.output and "LeftFoot" in res.output
    res = run("spacetime-edit", JUMP, "--list-contacts", "--json")
    info = json.loads(res.output)
    assert info["flights"] == 1 and len(info["footprints"]) == 4
    assert [p["kind"] for p in info["phases"]] == ["stance", "flight", "stance"]
    assert info["units"]["unit"] == "cm"


def test_moon_jump_from_an_edit_file(tmp_path):
    edit = write(tmp_path, "moon.yaml", "# the moon\ngravity: 1.62\n")
    out, rep = tmp_path / "moon.bvh", tmp_path / "moon.json"
    res = run("spacetime-edit", JUMP, "--edit", edit, "-o", out, "--report", rep)
    assert res.exit_code == 0, res.output
    assert "gravity 9.81 -> 1.62 m/s^2" in res.output
    assert "vertical acceleration -1.6200 m/s^2" in res.output
    report = json.loads(rep.read_text())
    for key in ("mass_model", "contacts", "fit", "edit", "output", "units"):
        assert key in report
    assert report["converged"] is True
    seg = report["mass_model"]["segments"][0]
    assert {"from", "to", "com_ratio", "mass_kg"} <= set(seg)
    motion = read_bvh(str(out))
    fl = report["output"]["flights"][0]
    acc = flight_acceleration(motion, report, fl)
    assert abs(-acc[1] / 1.62 - 1) < GRAVITY_REL
    # The written file's own COM reaches the reported apex (6 decimals of cm in the file).
    com = com_from_report(motion, report)
    t = np.arange(motion.n_frames) * motion.frame_time
    sel = (t >= fl["start_s"]) & (t <= fl["end_s"])
    assert com[sel, 1].max() - report["floor_m"] == pytest.approx(fl["apex_height_m"], abs=1e-5)


def test_output_is_deterministic(tmp_path):
    edit = write(tmp_path, "e.yaml", "gravity: 3.7\nfootprints: [{index: 2, move: [0, 0.2]}]\n")
    a, b = tmp_path / "a.bvh", tmp_path / "b.bvh"
    ra, rb = tmp_path / "a.json", tmp_path / "b.json"
    assert run("spacetime-edit", JUMP, "--edit", edit, "-o", a, "--report", ra).exit_code == 0
    assert run("spacetime-edit", JUMP, "--edit", edit, "-o", b, "--report", rb).exit_code == 0
    assert a.read_bytes() == b.read_bytes()
    ja, jb = json.loads(ra.read_text()), json.loads(rb.read_text())
    ja.pop("output"), jb.pop("output")
    assert ja == jb


def test_empty_edit_without_edit_file(tmp_path):
    out = tmp_path / "same.bvh"
    res = run("spacetime-edit", JUMP, "-o", out, "--json")
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    assert report["edit_file"] is None and report["converged"]
    src, got = read_bvh(str(JUMP)), read_bvh(str(out))
    assert got.n_frames == src.n_frames
    assert np.abs(got.translations - src.translations).max() < 1e-3   # cm, 6 decimals


def test_unknown_key_exits_2_with_file_and_line(tmp_path):
    edit = write(tmp_path, "bad.yaml",
                 "gravity: 1.62\nfootprints:\n  - {index: 0, shift: [1, 0]}\n")
    out = tmp_path / "out.bvh"
    res = run("spacetime-edit", JUMP, "--edit", edit, "-o", out)
    assert res.exit_code == 2
    assert f"error: {edit}:3: edit.footprints[0].shift: unknown key 'shift'" in res.output
    assert not out.exists()


def test_negative_gravity_exits_2(tmp_path):
    edit = write(tmp_path, "neg.yaml", "gravity: -9.81\n")
    out = tmp_path / "out.bvh"
    res = run("spacetime-edit", JUMP, "--edit", edit, "-o", out)
    assert res.exit_code == 2
    assert f"{edit}:1: edit.gravity: must be positive" in res.output
    assert not out.exists()


def test_footprint_out_of_range_exits_2(tmp_path):
    edit = write(tmp_path, "far.yaml", "footprints:\n  - index: 12\n    move: [0, 0.3]\n")
    out, rep = tmp_path / "out.bvh", tmp_path / "rep.json"
    res = run("spacetime-edit", JUMP, "--edit", edit, "-o", out, "--report", rep)
    assert res.exit_code == 2
    assert f"{edit}:2: edit.footprints[0].index: footprint 12 is out of range" in res.output
    assert "see --list-contacts" in res.output
    assert not out.exists() and not rep.exists()


def test_not_valid_yaml_exits_2(tmp_path):
    edit = write(tmp_path, "broken.yaml", "gravity: [1.62\n")
    res = run("spacetime-edit", JUMP, "--edit", edit, "-o", tmp_path / "o.bvh")
    assert res.exit_code == 2 and f"{edit}:2: YAML: " in res.output
    # Read like a pipeline spec: a repeated key is an error, not "the last one wins".
    twice = write(tmp_path, "twice.yaml", "gravity: 1.62\ngravity: 3.7\n")
    res = run("spacetime-edit", JUMP, "--edit", twice, "-o", tmp_path / "o.bvh")
    assert res.exit_code == 2 and f"{twice}:2: duplicate key 'gravity'" in res.output
    assert not (tmp_path / "o.bvh").exists()


def test_not_converged_exits_1_with_residuals(tmp_path):
    edit = write(tmp_path, "moon.yaml", "gravity: 1.62\n")
    out, rep = tmp_path / "out.bvh", tmp_path / "rep.json"
    res = run("spacetime-edit", JUMP, "--edit", edit, "-o", out, "--report", rep,
              "--max-iter", "1")
    assert res.exit_code == 1
    assert "did not converge" in res.output and "reach linearization" in res.output
    # The output and the residuals are written so they can be inspected.
    report = json.loads(rep.read_text())
    assert report["converged"] is False and report["problems"]
    assert "residuals" in report["edit"] and out.exists()


def test_output_required_unless_listing():
    res = CliRunner().invoke(main, ["spacetime-edit", str(JUMP)])
    assert res.exit_code == 2 and "-o/--output" in res.output


def test_help_has_an_example():
    res = run("spacetime-edit", "--help")
    assert res.exit_code == 0 and "Example:" in res.output and "--list-contacts" in res.output
