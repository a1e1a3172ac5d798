"""NPZ, CSV and JSON output: contents, conventions, determinism."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest
from bvh_template import TEMPLATE
from numpy.testing import assert_array_equal

from mocapcli.core.kinematics import world_positions
from mocapcli.errors import MocapError
from mocapcli.io import export
from mocapcli.io.bvh import channel_labels, channel_values, parse_bvh


@pytest.fixture(scope="module")
def motion():
    return parse_bvh(TEMPLATE)


@pytest.mark.parametrize("path, given, fmt", [
    ("a.bvh", None, "bvh"), ("a.NPZ", None, "npz"), ("dir.x/a.csv", None, "csv"),
    ("a.json", None, "json"), ("-", None, "bvh"), ("a.txt", "csv", "csv"), ("-", "json", "json"),
])
def test_format_from_path(path, given, fmt):
    assert export.format_from_path(path, given) == fmt


@pytest.mark.parametrize("path, given", [("a.txt", None), ("noext", None), ("a.bvh", "xml")])
def test_format_from_path_errors(path, given):
    with pytest.raises(MocapError):
        export.format_from_path(path, given)


def test_npz_holds_the_motion_exactly(motion):
    data = export.motion_bytes(motion, "npz")
    z = np.load(io.BytesIO(data))
    assert_array_equal(z["rotations"], motion.rotations)
    assert_array_equal(z["translations"], motion.translations)
    assert float(z["frame_time"]) == motion.frame_time
    assert tuple(z["names"].tolist()) == motion.skeleton.names
    assert_array_equal(z["parents"], motion.skeleton.parents)
    assert_array_equal(z["offsets"], motion.skeleton.offsets)
    assert_array_equal(z["end_sites"], motion.skeleton.end_sites)
    assert [tuple(c) for c in json.loads(str(z["channels"]))] == list(motion.skeleton.channels)
    assert "w-first" in str(z["conventions"])
    assert "positions" not in z.files
    zp = np.load(io.BytesIO(export.motion_bytes(motion, "npz", positions=True)))
    assert_array_equal(zp["positions"], world_positions(motion))


def test_npz_does_not_store_the_time_of_writing(motion):
    # zip entries carry a timestamp: it must be a constant for the bytes to be
    # reproducible across runs (not just within one second)
    with zipfile.ZipFile(io.BytesIO(export.motion_bytes(motion, "npz"))) as z:
        assert {info.date_time for info in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}


def test_outputs_are_deterministic(motion):
    for fmt in export.FORMATS:
        for positions in ((False, True) if fmt != "bvh" else (False,)):
            a = export.motion_bytes(motion, fmt, positions=positions)
            b = export.motion_bytes(motion.replace(), fmt, positions=positions)
            assert a == b, fmt


def test_csv_channels_and_positions(motion):
    text = export.motion_bytes(motion, "csv", precision=6).decode()
    # The first line is the skeleton (a comment, for reading back), then the header.
    assert text.startswith("#mocapcli-motion {")
    lines = text.splitlines()[1:]
    assert lines[0].split(",") == ["frame", "time"] + channel_labels(motion.skeleton)
    assert len(lines) == 1 + motion.n_frames
    table = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    assert_array_equal(table[:, 0], np.arange(motion.n_frames))
    assert np.abs(table[:, 1] - motion.times).max() <= 5e-7
    assert np.abs(table[:, 2:] - channel_values(motion)).max() <= 5e-7
    text = export.motion_bytes(motion, "csv", positions=True, precision=9).decode()
    lines = text.splitlines()
    names = motion.skeleton.names
    assert lines[0].split(",")[2:5] == [f"{names[0]}.x", f"{names[0]}.y", f"{names[0]}.z"]
    table = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    pos = world_positions(motion).reshape(motion.n_frames, -1)
    assert np.abs(table[:, 2:] - pos).max() <= 5e-10


def test_json_document(motion):
    doc = json.loads(export.motion_bytes(motion, "json", precision=4))
    assert doc["format"] == "mocapcli-motion" and doc["version"] == 1
    assert doc["frame_time"] == motion.frame_time and doc["n_frames"] == motion.n_frames
    assert doc["skeleton"]["names"] == list(motion.skeleton.names)
    assert doc["skeleton"]["parents"] == motion.skeleton.parents.tolist()
    assert doc["columns"] == channel_labels(motion.skeleton)
    assert np.abs(np.array(doc["frames"]) - channel_values(motion)).max() <= 5e-5
    assert "degrees" in doc["content"]
    doc = json.loads(export.motion_bytes(motion, "json", positions=True))
    assert "positions" in doc["content"]
    assert np.abs(np.array(doc["frames"]) - world_positions(motion).reshape(3, -1)).max() <= 5e-7


def test_bvh_cannot_hold_positions(motion):
    with pytest.raises(MocapError, match="--positions"):
        export.motion_bytes(motion, "bvh", positions=True)


def test_empty_motion_exports(motion):
    empty = motion.frames(slice(0, 0))
    for fmt in export.FORMATS:
        assert export.motion_bytes(empty, fmt)
        if fmt != "bvh":
            assert export.motion_bytes(empty, fmt, positions=True)
    assert np.load(io.BytesIO(export.motion_bytes(empty, "npz", positions=True)))[
        "positions"].shape == (0, motion.n_joints, 3)
    assert json.loads(export.motion_bytes(empty, "json", positions=True))["frames"] == []
    assert export.motion_bytes(empty, "csv").decode().count("\n") == 2  # skeleton, header


def test_write_motion_writes_each_format(tmp_path, motion):
    for fmt in export.FORMATS:
        out = tmp_path / f"m.{fmt}"
        export.write_motion(motion, str(out))
        assert out.read_bytes() == export.motion_bytes(motion, fmt)
    out = tmp_path / "m.data"
    export.write_motion(motion, str(out), fmt="json")
    assert json.loads(out.read_text())["format"] == "mocapcli-motion"


def test_to_jsonable_makes_plain_json_data():
    from pathlib import PurePosixPath

    from mocapcli.io.export import to_jsonable

    class Report:
        def to_dict(self):
            return {"n": np.int64(3)}

    obj = {"a": np.arange(3), "b": (np.float32(0.5), float("nan"), np.inf), 1: Report(),
           "p": PurePosixPath("out/x.bvh"), "ok": np.bool_(True)}
    assert to_jsonable(obj) == {"a": [0, 1, 2], "b": [0.5, None, None], "1": {"n": 3},
                                "p": "out/x.bvh", "ok": True}
    tagged = to_jsonable([object(), 2], lambda v: "thing" if type(v) is object else
                         NotImplemented)
    assert tagged == ["thing", 2]
    with pytest.raises(TypeError, match="cannot write a object as JSON"):
        to_jsonable({"x": object()})
