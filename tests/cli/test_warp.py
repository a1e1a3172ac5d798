"""The ``warp`` command: options, keys files, reports, exit codes, no partial outputs."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
from click.testing import CliRunner
from warpblend_support import walk, write

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.io.bvh import read_bvh

#: Keys are met to 1e-6; the BVH text written with 9 decimals keeps that.
KEY_TOL = 1e-6


@pytest.fixture()
def clip(tmp_path):
    m = walk(90)
    return m, write(m, tmp_path / "walk.bvh")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_help_has_an_example():
    r = run("warp", "--help")
    assert r.exit_code == 0
    assert "Example:" in r.output and "--key" in r.output and "JOINT@WHEN:KIND=X,Y,Z" in r.output


def test_keys_on_the_command_line(clip, tmp_path):
    m, path = clip
    out = tmp_path / "out.bvh"
    p = world_positions(m)[30, m.skeleton.joint_index("RightHand")] + [3, 5, 2]
    world = ",".join(f"{v:.6f}" for v in p)
    r = run("warp", path, "-o", out, "--precision", 9, "--key", f"RightHand@30:world={world}",
            "--key", "LeftForeArm@1.5s:rot=0,30,0", "--key", "Hips@60:pos=_,85,_:ease=0.2")
    assert r.exit_code == 0, r.output
    assert "3 keys (ease 0.5 s)" in r.output
    assert "IK on RightArm, RightForeArm" in r.output
    w = read_bvh(str(out))
    target = np.array([float(v) for v in world.split(",")])
    assert np.linalg.norm(world_positions(w)[30, w.skeleton.joint_index("RightHand")] - target) \
        < KEY_TOL
    assert abs(w.translations[60, 0, 1] - 85) < KEY_TOL
    j = m.skeleton.joint_index("LeftForeArm")
    want = quat.mul(m.rotations[45, j], quat.from_euler(np.radians([0, 30, 0]), "XYZ"))
    assert quat.angle(w.rotations[45, j], want) < 1e-8


def test_keys_file_with_time_keys_and_json(clip, tmp_path):
    _, path = clip
    keys = tmp_path / "keys.yaml"
    keys.write_text(textwrap.dedent("""\
        ease: 0.3
        time_keys: [[0, 0], [4, 2.5]]
        keys:
          - {frame: 60, joint: LeftForeArm, rotate_deg: [0, 30, 0]}
          - {time: 2.0, joint: Hips, position: [null, 80, null]}
    """))
    out = tmp_path / "out.bvh"
    r = run("warp", path, "-o", out, "--keys", keys, "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["ease_s"] == 0.3 and rep["frames"] == 121
    assert rep["time_warp"]["frames_out"] == 121
    assert [k["frame"] for k in rep["keys"]] == [60, 60]
    assert read_bvh(str(out)).n_frames == 121
    # Command-line options override the file; --key adds to its keys.
    r = run("warp", path, "-o", out, "--keys", keys, "--hold", "--time", "0:0,2:2",
            "--key", "Head@10:rot=5,0,0", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["mode"] == "hold" and rep["frames"] == 61 and len(rep["keys"]) == 3


def test_bad_key_in_a_file_names_file_line_and_key(clip, tmp_path):
    _, path = clip
    keys = tmp_path / "keys.yaml"
    keys.write_text(textwrap.dedent("""\
        keys:
          - {frame: 10, joint: Head, rotate_deg: [0, 5, 0]}
          - frame: 20
            joint: Head
            rotate_deg: [0, oops, 0]
    """))
    out = tmp_path / "out.bvh"
    r = run("warp", path, "-o", out, "--keys", keys)
    assert r.exit_code == 2
    assert f"error: {keys}:3: keys[1].rotate_deg: component 1 is 'oops'" in r.output
    assert not out.exists()


@pytest.mark.parametrize("args, words", [
    (["--key", "Nope@3:rot=0,1,0"], "--key 'Nope@3:rot=0,1,0'.joint: unknown joint 'Nope'"),
    (["--key", "Head@900:rot=0,1,0"], "frame 900 is outside the clip (0..89)"),
    (["--key", "Head@3:rot=0,1"], "rot needs three comma-separated numbers"),
    (["--key", "Head@3:rot=0,1,0", "--key", "Head@0.1s:rot=1,0,0"],
     "both set the rotation of 'Head' at frame 3"),
    (["--time", "0:0,1:2,2:1"], "--time: source times must increase strictly"),
    (["--time", "0:0,1:9"], "outside the clip"),
    (["--key", "RightHand@5:world=900,900,900"], "out of reach"),
    (["--ease", "0.3", "--hold", "--key", "Head@3:rot=0,1,0"], "exclude each other"),
])
def test_user_errors_exit_2_without_output(clip, tmp_path, args, words):
    _, path = clip
    out = tmp_path / "out.bvh"
    r = run("warp", path, "-o", out, *args)
    assert r.exit_code == 2, r.output
    assert words in r.output
    assert "Traceback" not in r.output
    assert not out.exists()


def test_invalid_yaml_and_unknown_fields(clip, tmp_path):
    _, path = clip
    out = tmp_path / "out.bvh"
    bad = tmp_path / "bad.yaml"
    bad.write_text("keys: [ {frame: 1,\n")
    r = run("warp", path, "-o", out, "--keys", bad)
    assert r.exit_code == 2 and f"{bad}:" in r.output and "YAML: " in r.output
    twice = tmp_path / "twice.yaml"
    twice.write_text("ease: 0.5\nease: 0.2\nkeys: []\n")
    r = run("warp", path, "-o", out, "--keys", twice)
    assert r.exit_code == 2 and f"error: {twice}:2: duplicate key 'ease'" in r.output
    odd = tmp_path / "odd.yaml"
    odd.write_text("eas: 0.5\nkeys: []\n")
    r = run("warp", path, "-o", out, "--keys", odd)
    assert r.exit_code == 2 and f"error: {odd}: unknown field 'eas'" in r.output
    assert not out.exists()


def test_no_keys_is_a_no_op(clip, tmp_path):
    m, path = clip
    out = tmp_path / "out.bvh"
    r = run("warp", path, "-o", out)
    assert r.exit_code == 0 and "unchanged" in r.output
    assert out.read_bytes() == run_bytes(path, tmp_path)


def run_bytes(path, tmp_path):
    again = tmp_path / "again.bvh"
    assert run("convert", path, "-o", again).exit_code == 0
    return again.read_bytes()


def test_output_is_deterministic(clip, tmp_path):
    _, path = clip
    outs = []
    for i in range(2):
        out = tmp_path / f"o{i}.bvh"
        assert run("warp", path, "-o", out, "--key", "LeftArm@20:rot=10,0,0",
                   "--time", "0:0,2:2.5").exit_code == 0
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
