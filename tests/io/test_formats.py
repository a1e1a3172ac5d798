"""Every format reads back what mocapcli writes: npz, csv and json round trips through
the command line on real BVH dialects, the format table, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from bvh_template import TEMPLATE
from click.testing import CliRunner
from conftest import real_file

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.errors import MocapError
from mocapcli.io import bvh, export, formats, readback

#: Rotations must come back within this (radians): the issue's bound for lossless.
ROUND_TRIP_RAD = 1e-9
#: Translations likewise (file units): npz is exact, csv/json give back the BVH file's
#: own decimals (6 or fewer in these files), so only float rounding (1e-13) remains.
ROUND_TRIP_LENGTH = 1e-9

#: Decimals of the text outputs in the round trips: 9 keeps them below 1e-9 rad
#: (``--precision``'s help), whatever the source's digits.
TEXT_PRECISION = "9"

#: Real BVH dialects: CMU (cgspeed-style), Bandai, LaFAN1 (positions on every joint),
#: Mixamo (20tab), truebones, and a MotionBuilder CMU conversion (ZXY, End Sites).
DIALECTS = (
    "pybvh/cmu_12_01_walk.bvh",
    "bandai-namco/dataset-1/dataset-1_dash_active_001.bvh",
    "lafan1-resolved/Geno_bind.bvh",
    "20tab-bvh-python/test_freebvh.bvh",
    "jaanga-cookbook/bvh-truebones/1754.bvh",
    "formats/asf-amc/imusim/16_15.bvh",
)


def run_cli(*args: str):
    return CliRunner().invoke(main, [str(a) for a in args])


def assert_same_motion(a, b):
    sa, sb = a.skeleton, b.skeleton
    assert sa.names == sb.names
    assert np.array_equal(sa.parents, sb.parents)
    assert np.array_equal(sa.offsets, sb.offsets)
    assert sa.channels == sb.channels
    assert np.array_equal(sa.end_sites, sb.end_sites)
    assert a.frame_time == b.frame_time
    assert a.n_frames == b.n_frames
    assert quat.angle(a.rotations, b.rotations).max() <= ROUND_TRIP_RAD
    assert np.abs(a.translations - b.translations).max() <= ROUND_TRIP_LENGTH


@pytest.mark.parametrize("relative", DIALECTS)
@pytest.mark.parametrize("fmt", ["npz", "csv", "json"])
def test_round_trip_through_the_command_line(real_data, tmp_path, relative, fmt):
    source = real_file(real_data, relative)
    table = tmp_path / f"x.{fmt}"
    back = tmp_path / "y.bvh"
    # Nine decimals: the BVH files' own values (Bandai's 5.1072e-06) survive the text
    # formats and the BVH written at the end (six decimals would round them).
    assert run_cli("convert", source, "-o", table, "--precision", TEXT_PRECISION).exit_code == 0
    result = run_cli("convert", table, "-o", back, "--precision", TEXT_PRECISION)
    assert result.exit_code == 0, result.output
    assert_same_motion(bvh.read_bvh(str(source)), bvh.read_bvh(str(back)))
    info = run_cli("info", table)
    assert info.exit_code == 0 and "joints:" in info.output


def test_npz_is_exact_and_bvh_text_identical(real_data, tmp_path):
    source = real_file(real_data, DIALECTS[0])
    motion = bvh.read_bvh(str(source))
    back = readback.parse_npz(export.motion_bytes(motion, "npz"), "x.npz")
    assert np.array_equal(back.rotations, motion.rotations)
    assert bvh.format_bvh(back) == bvh.format_bvh(motion)


def test_nonroot_add_mode_is_stated_and_used(tmp_path):
    motion = bvh.parse_bvh(TEMPLATE, nonroot_positions="add")
    for fmt in ("csv", "json"):
        data = export.motion_bytes(motion, fmt, nonroot_positions="add")
        back = formats.parse_motion(data, f"x.{fmt}")     # the reader's default: replace
        assert_same_motion(motion, back)


def test_json_written_with_the_default_keeps_its_bytes():
    # Old files and goldens: the key appears only for the non-default mode.
    motion = bvh.parse_bvh(TEMPLATE)
    assert "nonroot_positions" not in json.loads(export.motion_bytes(motion, "json"))


def test_format_table():
    assert {"bvh", "npz", "csv", "json", "asf", "amc"} <= set(formats.READABLE)
    assert formats.input_format("a.NPZ").name == "npz"
    assert formats.input_format("clip", b"HIERARCHY\n").name == "bvh"
    assert formats.input_format("-", b"PK\x03\x04rest").name == "npz"
    assert formats.input_format("-", b"{\"format\": 1}").name == "json"
    assert formats.input_format("a.txt", b"junk").name == "bvh"      # the fallback
    assert formats.input_format("a.bvh", None, "csv").name == "csv"
    with pytest.raises(MocapError):
        formats.output_format("a.txt")


def test_stdin_is_recognised_by_its_contents():
    motion = bvh.parse_bvh(TEMPLATE)
    data = export.motion_bytes(motion, "json", precision=9)
    result = CliRunner().invoke(main, ["info", "-"], input=data)
    assert result.exit_code == 0, result.output
    assert "joints:" in result.output


def _csv(tmp_path, edit):
    motion = bvh.parse_bvh(TEMPLATE)
    lines = export.motion_bytes(motion, "csv").decode().splitlines(keepends=True)
    path = tmp_path / "bad.csv"
    path.write_text("".join(edit(lines)))
    return path


@pytest.mark.parametrize("edit, where", [
    (lambda ls: ls[:3] + [ls[3].replace(",", ";", 1)] + ls[4:], ":4: expected"),
    (lambda ls: ls[:2] + [ls[2].replace(ls[2].split(",")[3], "x")] + ls[3:], ":3: not a number"),
    (lambda ls: ls[1:], ":1: has no '#mocapcli-motion' first line"),
    (lambda ls: [ls[0].replace('"frame_time":', '"frame_time":-')] + ls[1:], ":1: frame_time"),
])
def test_bad_csv_names_the_line_and_writes_nothing(tmp_path, edit, where):
    path = _csv(tmp_path, edit)
    out = tmp_path / "out.bvh"
    result = run_cli("convert", path, "-o", out)
    assert result.exit_code == 2
    assert f"{path}{where}" in result.stderr, result.stderr
    assert not out.exists()


def test_bad_npz_and_json_name_the_key(tmp_path):
    motion = bvh.parse_bvh(TEMPLATE)
    z = dict(np.load(__import__("io").BytesIO(export.motion_bytes(motion, "npz"))))
    z["rotations"] = z["rotations"] * 2.0
    path = tmp_path / "bad.npz"
    np.savez(path, **z)
    result = run_cli("info", path)
    assert result.exit_code == 2 and "bad.npz: key 'rotations'" in result.stderr
    del z["offsets"]
    np.savez(path, **z)
    assert "key 'offsets': missing" in run_cli("info", path).stderr
    doc = json.loads(export.motion_bytes(motion, "json"))
    doc["frames"][1] = doc["frames"][1][:-1]
    jpath = tmp_path / "bad.json"
    jpath.write_text(json.dumps(doc))
    result = run_cli("convert", jpath, "-o", tmp_path / "o.bvh")
    assert result.exit_code == 2 and "bad.json: key 'frames[1]'" in result.stderr
    assert not (tmp_path / "o.bvh").exists()


def test_positions_files_are_refused_with_the_reason(tmp_path):
    motion = bvh.parse_bvh(TEMPLATE)
    for fmt in ("csv", "json"):
        path = tmp_path / f"p.{fmt}"
        path.write_bytes(export.motion_bytes(motion, fmt, positions=True))
        result = run_cli("info", path)
        assert result.exit_code == 2 and "world joint positions" in result.stderr


def test_pipeline_reads_an_npz_input(tmp_path):
    motion = bvh.parse_bvh(TEMPLATE)
    (tmp_path / "in.npz").write_bytes(export.motion_bytes(motion, "npz"))
    (tmp_path / "p.yaml").write_text("version: 1\ninputs:\n  walk: in.npz\nsteps:\n"
                                     "  - {id: back, op: reverse}\noutputs:\n"
                                     "  back: back.bvh\n")
    result = run_cli("run", tmp_path / "p.yaml", "-C", tmp_path / "out")
    assert result.exit_code == 0, result.output
    back = bvh.read_bvh(str(tmp_path / "out" / "back.bvh"))
    assert back.skeleton.names == motion.skeleton.names
