"""The ``retarget-ik`` and ``contacts`` commands: options, reports, exit codes, no partial
outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.io.bvh import read_bvh

WALK = SAMPLES / "walk.bvh"
TALL = SAMPLES / "target_tall.bvh"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("command", ["retarget-ik", "contacts"])
def test_help_ends_with_an_example(command):
    r = run(command, "--help")
    assert r.exit_code == 0
    assert "Example:" in r.output


def test_retarget_to_a_target_file_writes_its_skeleton_and_reports(tmp_path):
    out = tmp_path / "tall.bvh"
    r = run("retarget-ik", WALK, "--to", TALL, "-o", out, "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    m, t = read_bvh(str(out)), read_bvh(str(TALL))
    assert m.skeleton.names == t.skeleton.names and m.frame_time == t.frame_time
    for key in ("plant_error_m", "foot_skating_m_s", "max_bone_length_change", "ik",
                "unmapped_source", "unmapped_target", "map", "scale"):
        assert key in rep
    assert rep["plant_error_m"]["max"] < 0.005
    assert rep["rigs"]["target"] == "mixamo"


def test_retarget_summary_goes_to_stderr(tmp_path):
    out = tmp_path / "tall.bvh"
    r = CliRunner().invoke(main, ["retarget-ik", str(WALK), "--to", str(TALL), "-o", str(out)])
    assert r.exit_code == 0
    assert "rigs:" in r.stderr and "plant error max" in r.stderr
    assert r.stdout == ""


def test_scale_bones_takes_several_pairs_after_the_option(tmp_path):
    out = tmp_path / "legs.bvh"
    r = run("retarget-ik", WALK, "--scale-bones", "*UpLeg=1.2", "*Leg=1.2", "-o", out)
    assert r.exit_code == 0, r.output
    src, m = read_bvh(str(WALK)), read_bvh(str(out))
    j = src.skeleton.joint_index("LeftLeg")
    assert m.skeleton.bone_lengths[j] == pytest.approx(1.2 * src.skeleton.bone_lengths[j])
    assert m.frame_time == src.frame_time


def test_no_contacts_to_the_same_file_is_the_identity(tmp_path):
    out = tmp_path / "same.bvh"
    r = run("retarget-ik", WALK, "--to", WALK, "--no-contacts", "-o", out, "--precision", 12)
    assert r.exit_code == 0, r.output
    a, b = read_bvh(str(WALK)), read_bvh(str(out))
    assert quat.angle(a.rotations, b.rotations).max() < 1e-9
    assert np.abs(a.translations - b.translations).max() < 1e-9


def test_map_file_and_pins(tmp_path):
    mp = tmp_path / "map.yaml"
    mp.write_text("Hips: mixamorig:Hips\nLeftUpLeg: mixamorig:LeftUpLeg\n"
                  "LeftLeg: mixamorig:LeftLeg\nLeftFoot: mixamorig:LeftFoot\n")
    out = tmp_path / "o.bvh"
    r = run("retarget-ik", WALK, "--to", TALL, "--map", mp, "--pin", "mixamorig:Head:10-30",
            "-o", out, "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["map"] == {"Hips": "mixamorig:Hips", "LeftUpLeg": "mixamorig:LeftUpLeg",
                          "LeftLeg": "mixamorig:LeftLeg", "LeftFoot": "mixamorig:LeftFoot"}
    assert "mixamorig:RightArm" in rep["unmapped_target"]


@pytest.mark.parametrize("args, message", [
    ([], "give --to TARGET.bvh or --scale-bones"),
    (["--to", TALL, "--scale-bones", "Hips=1.1"], "exclude each other"),
    (["extra=1"], "unexpected argument"),
    (["--scale-bones", "Hips"], "JOINT=FACTOR"),
    (["--scale-bones", "Nope=2"], "no joint matches 'Nope'"),
    (["--to", TALL, "--pin", "Nope:1-2"], "no target joint 'Nope'"),
    (["--to", TALL, "--pin", "mixamorig:Head:5-99999"], "outside"),
    (["--to", TALL, "--map", "missing.yaml"], "missing.yaml"),
])
def test_errors_exit_2_without_an_output(tmp_path, args, message):
    out = tmp_path / "o.bvh"
    r = run("retarget-ik", WALK, *args, "-o", out)
    assert r.exit_code == 2
    assert message in r.output
    assert not out.exists()
    assert "Traceback" not in r.output


@pytest.mark.parametrize("text, message", [
    ("Hips: [1, 2]\n", "must map a joint name"),
    ("- Hips\n", "must be a mapping"),
    ("Hips: mixamorig:Hips\n  bad: [\n", "map.yaml:2: YAML: "),
    ("Hips: mixamorig:Hips\nHips: mixamorig:Spine\n", "map.yaml:2: duplicate key 'Hips'"),
    ("Hips: Nope\n", "target has no joint 'Nope'"),
])
def test_bad_map_files_name_the_file(tmp_path, text, message):
    mp = tmp_path / "map.yaml"
    mp.write_text(text)
    out = tmp_path / "o.bvh"
    r = run("retarget-ik", WALK, "--to", TALL, "--map", mp, "-o", out)
    assert r.exit_code == 2
    assert message in r.output
    assert not out.exists()


def test_contacts_lists_phases(tmp_path):
    r = run("contacts", WALK)
    assert r.exit_code == 0, r.output
    assert "LeftFoot (left heel)" in r.output and "drift (cm)" in r.output
    r = run("contacts", WALK, "--json", "--speed", "0.3", "--joints", "LeftFoot,RightFoot")
    rep = json.loads(r.output)
    assert set(rep["points"]) == {"LeftFoot", "RightFoot"}
    assert rep["thresholds"]["speed_m_s"] == 0.3
    assert all(p["joint"] in ("LeftFoot", "RightFoot") for p in rep["phases"])


def test_contacts_errors_exit_2():
    r = run("contacts", WALK, "--joints", "Nope")
    assert r.exit_code == 2 and "unknown joint 'Nope'" in r.output
    r = run("contacts", WALK, "--hysteresis", "0.5")
    assert r.exit_code == 2
