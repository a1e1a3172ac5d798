"""The ``blend`` command: modes, printed weights, exit codes, no partial outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from warpblend_support import human_skeleton, walk, write

from mocapcli.cli import main
from mocapcli.core.kinematics import world_positions
from mocapcli.io.bvh import read_bvh
from mocapcli.io.export import REPORT_DIGITS


@pytest.fixture()
def files(tmp_path):
    a = walk(60)
    b = walk(80, amplitude=1.4, heading_deg=60, period=1.3)
    c = walk(70, amplitude=0.6, lean_deg=15)
    return [write(m, tmp_path / f"{n}.bvh") for m, n in ((a, "a"), (b, "b"), (c, "c"))]


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_help_has_an_example():
    r = run("blend", "--help")
    assert r.exit_code == 0 and "Example:" in r.output and "--transition" in r.output


def test_weight_blend(files, tmp_path):
    out = tmp_path / "out.bvh"
    r = run("blend", files[0], files[1], "-o", out, "--weight", 0.25)
    assert r.exit_code == 0, r.output
    assert f"weights: {files[0]} 0.75, {files[1]} 0.25" in r.output
    assert read_bvh(str(out)).n_frames == 65


def test_weights_and_json(files, tmp_path):
    out = tmp_path / "out.bvh"
    r = run("blend", *files, "-o", out, "--weights", "1,1,2", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["weights"] == [0.25, 0.25, 0.5] and rep["mode"] == "weights"
    assert rep["frames"] == read_bvh(str(out)).n_frames


def test_target_blend_prints_weights(files, tmp_path):
    out = tmp_path / "out.bvh"
    b = read_bvh(files[1])
    p = world_positions(b)[20, b.skeleton.joint_index("RightHand")]
    r = run("blend", *files, "-o", out, "--target-joint", "RightHand",
            "--target-pos", ",".join(repr(float(v)) for v in p), "--at-frame", 20)
    assert r.exit_code == 0, r.output
    assert "IDW weights (power 1)" in r.output
    assert f"1.000000  {files[1]}" in r.output and f"0.000000  {files[0]}" in r.output
    r = run("blend", *files, "-o", out, "--target-joint", "RightHand", "--target-pos", "0,100,0",
            "--at-frame", 20, "--power", 2, "--json")
    rep = json.loads(r.stdout)
    d = np.array(rep["distances"])
    # Reports keep REPORT_DIGITS significant digits.
    np.testing.assert_allclose(rep["weights"], d ** -2 / np.sum(d ** -2),
                               rtol=10.0 ** (1 - REPORT_DIGITS))


@pytest.mark.parametrize("method", ["crossfade", "inertialize"])
def test_transition(files, tmp_path, method):
    out = tmp_path / "out.bvh"
    args = ("blend", files[0], files[1], "-o", out, "--transition", "--at", 30, "--frames", 12,
            "--method", method, "--curve", "smoothstep")
    rep = json.loads(run(*args, "--json").stdout)
    assert rep["b_start_chosen"] is True and rep["match_window_frames"] == 3
    r = run(*args)
    assert r.exit_code == 0, r.output
    assert "transition at frame 30 over 12 frames" in r.output
    assert f"entry: frame {rep['b_start']} of {files[1]} (best match, point-cloud distance " \
        f"{rep['match_distance_m'] * 100:.1f} cm over 3 frames)" in r.output
    assert read_bvh(str(out)).n_frames == 30 + 80 - rep["b_start"]


@pytest.mark.parametrize("given, frame", [("0", 0), ("5", 5), ("auto", None), ("AUTO", None)])
def test_b_start_is_a_frame_or_auto(files, tmp_path, given, frame):
    out = tmp_path / "out.bvh"
    args = ("blend", files[0], files[1], "-o", out, "--transition", "--at", 30, "--frames", 12,
            "--b-start", given)
    r = run(*args, "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["b_start_chosen"] == (frame is None)
    assert read_bvh(str(out)).n_frames == 30 + 80 - rep["b_start"]
    if frame is not None:
        assert rep["b_start"] == frame
        assert f"entry: frame {frame} of {files[1]} (given" in run(*args).output


@pytest.mark.parametrize("given, words", [
    ("x", "expected 'auto' or a frame number"),
    ("-2", "expected 'auto' or a frame number"),
    ("75", "b_start 75 is outside"),
])
def test_bad_b_start_exits_2_without_output(files, tmp_path, given, words):
    out = tmp_path / "out.bvh"
    r = run("blend", files[0], files[1], "-o", out, "--transition", "--at", 30, "--frames", 12,
            "--b-start", given)
    assert r.exit_code == 2, r.output
    assert words in r.output and "Traceback" not in r.output
    assert not out.exists()


@pytest.mark.parametrize("extra, words", [
    (["--weight", "0.5", "--weights", "1,1"], "choose one of"),
    (["--weights", "1,x"], "comma-separated numbers"),
    (["--target-pos", "1,2"], "expected 3 numbers"),
    (["--target-joint", "Nope", "--target-pos", "1,2,3", "--at-frame", "2"],
     "unknown joint 'Nope'"),
    (["--target-joint", "Head", "--target-pos", "1,2,3", "--at-frame", "70"],
     "frame 70 is outside"),
    (["--transition", "--at", "55", "--frames", "10"], "needs"),
])
def test_user_errors_exit_2_without_output(files, tmp_path, extra, words):
    out = tmp_path / "out.bvh"
    r = run("blend", files[0], files[1], "-o", out, *extra)
    assert r.exit_code == 2, r.output
    assert words in r.output and "Traceback" not in r.output
    assert not out.exists()


def test_mismatched_skeletons_name_the_joints(files, tmp_path):
    other = write(walk(30, skeleton=human_skeleton(reference_root=True)), tmp_path / "ref.bvh")
    out = tmp_path / "out.bvh"
    r = run("blend", files[0], other, "-o", out)
    assert r.exit_code == 2
    assert f"skeletons differ ({files[0]} vs {other}): only in second: joint_Root" in r.output
    assert not out.exists()


def test_one_clip_is_a_usage_error(files, tmp_path):
    r = run("blend", files[0], "-o", tmp_path / "o.bvh")
    assert r.exit_code == 2 and "at least two clips" in r.output


def test_warp_and_blend_as_pipeline_steps(files, tmp_path):
    """The steps take the commands' parameters; reports land in the manifest."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"""\
version: 1
inputs:
  a: {files[0]}
  b: {files[1]}
  c: {files[2]}
steps:
  - id: raised
    op: warp
    with:
      motion: a
      keys: [{{frame: 20, joint: LeftHand, world_offset: [0, 10, 5]}}, "Head@1s:rot=0,20,0"]
      ease: 0.3
  - id: slow
    op: warp
    with: {{motion: raised, time_keys: [[0, 0], [3, 1.5]]}}
  - id: half
    op: blend
    with: {{motions: [slow, b], weight: 0.5}}
  - id: three
    op: blend
    with: {{motions: [a, b, c], weights: [1, 2, 1]}}
  - id: joined
    op: blend
    with: {{motions: [a, c], transition: true, at: 30, frames: 10, method: inertialize}}
outputs:
  half: half.bvh
  three: three.bvh
  joined: joined.bvh
""")
    out = tmp_path / "out"
    r = run("run", spec, "-C", out)
    assert r.exit_code == 0, r.output
    manifest = json.loads((out / "manifest.json").read_text())
    reports = {s["id"]: s.get("report") for s in manifest["steps"]}
    assert reports["raised"]["max_position_error"] < 1e-6
    assert reports["slow"]["time_warp"]["frames_out"] == 91
    assert reports["three"]["weights"] == [0.25, 0.5, 0.25]
    assert read_bvh(str(out / "joined.bvh")).n_frames == 30 + 70 - reports["joined"]["b_start"]
    assert read_bvh(str(out / "half.bvh")).n_frames == (89 + 79) // 2 + 1   # mean length
