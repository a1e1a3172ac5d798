"""``mocapcli convert``: formats, edits, stdout, determinism, errors."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import real_file
from strategies import read_cached

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.values import FrameRange
from mocapcli.io import export
from mocapcli.io.bvh import parse_bvh, read_bvh
from mocapcli.ops import transform

WALK = "pybvh/cmu_12_01_walk.bvh"
BANDAI = "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh"


def run(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input)


def ok(result):
    assert result.exit_code == 0, (result.output, result.exception)
    return result


@pytest.mark.parametrize("fmt", export.FORMATS)
def test_every_format_by_suffix_and_by_option(real_data, tmp_path, fmt):
    src = real_file(real_data, WALK)
    out = tmp_path / f"walk.{fmt}"
    ok(run("convert", src, "-o", out))
    assert out.read_bytes() == export.motion_bytes(read_cached(src), fmt)
    other = tmp_path / "walk.data"
    ok(run("convert", src, "-o", other, "--format", fmt))
    assert other.read_bytes() == out.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, other.name])


def test_bvh_round_trip_through_the_cli(real_data, tmp_path):
    src = real_file(real_data, BANDAI)
    out = tmp_path / "same.bvh"
    ok(run("convert", src, "-o", out, "--precision", "10"))
    a, b = read_bvh(src), read_bvh(out)
    assert quat.angle(a.rotations, b.rotations).max() < 1e-9
    assert a.skeleton.channels == b.skeleton.channels
    assert np.array_equal(a.skeleton.offsets, b.skeleton.offsets)
    # default precision: 6 decimals
    ok(run("convert", src, "-o", out))
    row = out.read_text().splitlines()[-1].split()
    assert all(len(x.split(".")[1]) == 6 for x in row)
    ok(run("convert", src, "-o", out, "--precision", "2"))
    assert all(len(x.split(".")[1]) == 2 for x in out.read_text().splitlines()[-1].split())


def test_output_is_deterministic(real_data, tmp_path):
    src = real_file(real_data, WALK)
    for name, extra in (("a.bvh", ["--fps", "30", "--mirror", "x"]), ("a.npz", []),
                        ("a.csv", ["--positions"]), ("a.json", ["--trim", "5:50"]),
                        ("p.npz", ["--positions", "--scale", "0.0564"])):
        first, second = tmp_path / f"1{name}", tmp_path / f"2{name}"
        ok(run("convert", src, "-o", first, *extra))
        ok(run("convert", src, "-o", second, *extra))
        assert first.read_bytes() == second.read_bytes(), name


def test_edits(real_data, tmp_path):
    src = real_file(real_data, WALK)
    m = read_cached(src)
    out = tmp_path / "edit.npz"
    ok(run("convert", src, "-o", out, "--trim", "1:241", "--fps", "60", "--scale", "0.05",
           "--mirror", "z", "--rotation-order", "xyz"))
    with np.load(out) as npz:
        z = dict(npz)
    expected = transform.convert(m, trim=FrameRange(1, 241), fps=60.0, scale_factor=0.05,
                                 mirror_axis="z", order="XYZ")
    assert np.array_equal(z["rotations"], expected.rotations)
    assert np.array_equal(z["translations"], expected.translations)
    assert float(z["frame_time"]) == 1 / 60
    channels = json.loads(str(z["channels"]))
    assert channels[1] == ["Xrotation", "Yrotation", "Zrotation"]


def test_trim_and_rotation_order_in_bvh(real_data, tmp_path):
    src = real_file(real_data, WALK)
    out = tmp_path / "part.bvh"
    ok(run("convert", src, "-o", out, "--trim", "-100:", "--rotation-order", "ZXY",
           "--precision", "9"))
    part = read_bvh(out)
    m = read_cached(src)
    assert part.n_frames == 100 and part.frame_time == m.frame_time
    assert {o for o in part.skeleton.rotation_orders if o} == {"ZXY"}
    assert quat.angle(part.rotations, m.rotations[-100:]).max() < 1e-8
    text = out.read_text()
    assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" in text


def test_positions_output(real_data, tmp_path):
    src = real_file(real_data, WALK)
    m = read_cached(src)
    out = tmp_path / "pos.csv"
    ok(run("convert", src, "-o", out, "--positions", "--precision", "8"))
    lines = out.read_text().splitlines()
    assert lines[0].startswith("frame,time,Hips.x,Hips.y,Hips.z,LHipJoint.x")
    table = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    assert np.abs(table[:, 2:] - world_positions(m).reshape(m.n_frames, -1)).max() <= 5e-9
    r = run("convert", src, "-o", tmp_path / "pos.bvh", "--positions")
    assert r.exit_code == 2 and "--positions needs a csv, json or npz output" in r.stderr
    assert not (tmp_path / "pos.bvh").exists()


def test_stdout_and_stdin(real_data, tmp_path):
    src = real_file(real_data, WALK)
    r = ok(run("convert", src, "-o", "-", "--trim", "0:3"))
    m = parse_bvh(r.stdout)
    assert m.n_frames == 3
    r = ok(run("convert", src, "-o", "-", "--format", "json", "--trim", "0:2"))
    assert json.loads(r.stdout)["n_frames"] == 2
    r = ok(run("convert", "-", "-o", tmp_path / "x.bvh", input=src.read_bytes()))
    assert read_bvh(tmp_path / "x.bvh").n_frames == read_cached(src).n_frames
    r = CliRunner().invoke(main, ["convert", str(src), "-o", "-", "--format", "npz"])
    assert r.exit_code == 0 and np.load(io.BytesIO(r.stdout_bytes))["rotations"].shape[0] == 524


@pytest.mark.parametrize("args, message", [
    (["--trim", "10"], "must look like START:END"),
    (["--trim", "500:100"], "empty or outside"),
    (["--fps", "0"], "0"),
    (["--scale", "-1"], "-1"),
    (["--rotation-order", "ZXZ"], "ZXZ"),
    (["--mirror", "q"], "q"),
    (["--precision", "40"], "40"),
])
def test_bad_options_give_exit_2_and_no_output(real_data, tmp_path, args, message):
    out = tmp_path / "out.bvh"
    r = run("convert", real_file(real_data, WALK), "-o", out, *args)
    assert r.exit_code == 2, r.output
    assert message in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


def test_output_errors(real_data, tmp_path):
    src = real_file(real_data, WALK)
    r = run("convert", src, "-o", tmp_path / "missing" / "out.bvh")
    assert r.exit_code == 2 and "output folder does not exist" in r.stderr
    r = run("convert", src, "-o", tmp_path / "out.txt")
    assert r.exit_code == 2 and "cannot tell the format" in r.stderr
    assert list(tmp_path.iterdir()) == []
    existing = tmp_path / "keep.bvh"
    existing.write_text("keep")
    r = run("convert", src, "-o", existing, "--trim", "9:1")
    assert r.exit_code == 2 and existing.read_text() == "keep"


def test_nonroot_positions_option(real_data, tmp_path):
    src = real_file(real_data, BANDAI)
    out = tmp_path / "add.npz"
    ok(run("convert", src, "-o", out, "--nonroot-positions", "add"))
    ok(run("convert", src, "-o", tmp_path / "rep.npz"))
    with np.load(out) as a, np.load(tmp_path / "rep.npz") as r:
        add, rep = dict(a), dict(r)
    sk = read_cached(src).skeleton
    assert np.allclose(add["translations"][:, 1:] - rep["translations"][:, 1:], sk.offsets[1:])
    # written back as BVH in add mode, the channels are the file's own numbers
    out = tmp_path / "add.bvh"
    ok(run("convert", src, "-o", out, "--nonroot-positions", "add", "--precision", "6"))
    a = out.read_text().splitlines()[-1].split()[:12]
    b = src.read_text().splitlines()[-1].split()[:12]
    assert [float(x) for x in a[:3]] == pytest.approx([float(x) for x in b[:3]], abs=1e-6)


EDITS = [[], ["--fps", "30"], ["--mirror", "x"], ["--scale", "2"], ["--rotation-order", "XYZ"],
         ["--positions"]]


@pytest.mark.parametrize("suffix, args", [(s, a) for s in export.FORMATS for a in EDITS
                                          if not (s == "bvh" and a == ["--positions"])])
def test_a_clip_without_frames_converts(tmp_path, suffix, args):
    src = tmp_path / "empty.bvh"
    src.write_text("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition "
                   "Zposition Zrotation Xrotation Yrotation\n\tJOINT LeftArm\n\t{\n"
                   "\t\tOFFSET 1 0 0\n"
                   "\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t}\n\tJOINT RightArm\n\t{\n"
                   "\t\tOFFSET -1 0 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t}\n}\n"
                   "MOTION\nFrames: 0\nFrame Time: 0.1\n")
    out = tmp_path / f"out.{suffix}"
    ok(run("convert", src, "-o", out, *args))
    assert out.exists()
    if suffix == "bvh":
        assert read_bvh(out).n_frames == 0


# ------------------------------------------------------------------ glTF through convert

#: Rotations of a GLB round trip: float32 storage (~1e-7 relative), as a rotation angle.
GLB_ROTATION_TOL_RAD = 1e-5


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_convert_writes_and_reads_gltf_by_suffix(tmp_path, suffix):
    """glTF is one more entry of the format table: every command reads it, convert
    writes it (float32 storage, so rotations come back to ~1e-7)."""
    from conftest import SAMPLES
    src = SAMPLES / "walk.bvh"
    out, back = tmp_path / f"walk{suffix}", tmp_path / "back.bvh"
    assert run("convert", src, "-o", out).exit_code == 0
    result = run("convert", out, "-o", back, "--precision", "9")
    assert result.exit_code == 0, result.output
    a, b = read_bvh(str(src)), read_bvh(str(back))
    assert b.skeleton.names == a.skeleton.names and b.frame_time == a.frame_time
    assert quat.angle(a.rotations, b.rotations).max() < GLB_ROTATION_TOL_RAD
    info = run("info", out)
    assert info.exit_code == 0 and "root Hips" in info.output


def test_convert_picks_a_gltf_animation_by_name_or_index(real_data, tmp_path):
    fox = real_file(real_data, "formats/gltf/khronos-sample-assets/Fox.glb")
    by_name, by_index = tmp_path / "run.bvh", tmp_path / "two.bvh"
    assert run("convert", fox, "--animation", "Run", "-o", by_name).exit_code == 0
    assert run("convert", fox, "--animation", "2", "-o", by_index).exit_code == 0
    assert by_name.read_bytes() == by_index.read_bytes()   # 'Run' is animation 2
    walk = tmp_path / "walk.bvh"
    assert run("convert", fox, "--animation", "Walk", "-o", walk).exit_code == 0
    assert walk.read_bytes() != by_name.read_bytes()
    missing = tmp_path / "none.bvh"
    result = run("convert", fox, "--animation", "Nope", "-o", missing)
    assert result.exit_code == 2 and "'Survey', 'Walk', 'Run'" in result.output
    assert not missing.exists()
