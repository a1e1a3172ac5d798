"""Every BVH dialect seen in practice reads to the same motion; writing keeps the layout."""

from __future__ import annotations

from decimal import Decimal

import numpy as np
import pytest
from bvh_template import LINE, LINES, TEMPLATE, VALUES, replace_line, text
from numpy.testing import assert_array_equal
from scipy.spatial.transform import Rotation
from strategies import rotation_error

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.errors import MocapError, MotionError
from mocapcli.io.bvh import (
    channel_values,
    format_bvh,
    motion_from_channels,
    parse_bvh,
    read_bvh,
)

#: Reading is one float64 Euler-to-quaternion conversion per joint.
READ_TOL = 1e-14


def same_motion(a, b, exact_offsets=True):
    assert a.skeleton.names == b.skeleton.names
    assert_array_equal(a.skeleton.parents, b.skeleton.parents)
    assert a.skeleton.rotation_orders == b.skeleton.rotation_orders
    if exact_offsets:
        assert_array_equal(a.skeleton.offsets, b.skeleton.offsets)
    assert a.frame_time == b.frame_time
    assert rotation_error(a.rotations, b.rotations).max() <= READ_TOL
    assert np.abs(a.translations - b.translations).max() <= READ_TOL


@pytest.fixture(scope="module")
def reference():
    return parse_bvh(TEMPLATE)


def test_template_against_scipy(reference):
    m = reference
    sk = m.skeleton
    assert sk.names == ("Hips", "Chest", "Head", "Head_End", "LeftLeg", "LeftLeg_End")
    assert_array_equal(sk.parents, [-1, 0, 1, 2, 0, 4])
    assert_array_equal(sk.end_sites, [False, False, False, True, False, True])
    assert_array_equal(sk.offsets[3], [0, 3, 1])
    assert m.frame_time == 0.0333333 and m.n_frames == 3
    expect = {
        "Hips": Rotation.from_euler("ZXY", VALUES[:, 3:6], degrees=True),
        "Chest": Rotation.from_euler("ZXY", VALUES[:, 6:9], degrees=True),
        "Head": Rotation.from_euler("ZYX", VALUES[:, 9:12], degrees=True),
        "LeftLeg": Rotation.from_euler("XYZ", VALUES[:, 12:15], degrees=True),
    }
    for name, r in expect.items():
        j = sk.joint_index(name)
        assert rotation_error(m.rotations[:, j], r.as_quat(scalar_first=True)).max() < READ_TOL
    assert_array_equal(m.translations[:, 0], VALUES[:, :3])
    assert_array_equal(m.rotations[:, 3], np.tile([1.0, 0, 0, 0], (3, 1)))  # End Site
    # quaternion signs are continuous over time (the reader unrolls)
    assert np.all(np.einsum("tji,tji->tj", m.rotations[1:], m.rotations[:-1]) >= 0)


@pytest.mark.parametrize("variant", [
    "spaces", "tabs_and_spaces", "crlf", "mixed_endings", "lone_cr", "bom", "trailing_blank",
    "blank_lines_in_hierarchy", "leading_blank", "trailing_spaces", "braces_inline",
    "lowercase_keywords", "uppercase_keywords", "end_site_case", "lowercase_channels",
    "frames_tab", "no_final_newline", "exponent_numbers",
])
def test_dialect_reads_the_same(reference, variant):
    lines = list(LINES)
    ending = "\n"
    if variant == "spaces":
        lines = [ln.replace("\t", "    ") for ln in lines]
    elif variant == "tabs_and_spaces":
        lines = [ln.replace("\t", " \t ") for ln in lines]
        lines[-1] = lines[-1].replace(" ", "\t")
    elif variant == "crlf":
        ending = "\r\n"
    elif variant == "mixed_endings":
        body = "".join(ln + ("\r\n" if k % 2 else "\n") for k, ln in enumerate(lines))
        return same_motion(parse_bvh(body), reference)
    elif variant == "lone_cr":
        ending = "\r"
    elif variant == "bom":
        return same_motion(parse_bvh("\ufeff" + TEMPLATE), reference)
    elif variant == "trailing_blank":
        lines += ["", "   ", ""]
    elif variant == "blank_lines_in_hierarchy":
        lines = lines[:3] + [""] + lines[3:8] + ["  \t"] + lines[8:]
    elif variant == "leading_blank":
        lines = ["", "  "] + lines
    elif variant == "trailing_spaces":
        lines = [ln + "  \t" for ln in lines]
    elif variant == "braces_inline":
        joined = "\n".join(lines).replace("\n\t{", " {").replace("\n\t\t{", " {") \
            .replace("\n\t\t\t{", " {").replace("ROOT Hips\n{", "ROOT Hips {")
        assert "{" not in [ln.strip() for ln in joined.splitlines()]
        return same_motion(parse_bvh(joined), reference)
    elif variant == "lowercase_keywords":
        lines = [_keywords(ln, str.lower) for ln in lines]
    elif variant == "uppercase_keywords":
        lines = [_keywords(ln, str.upper) for ln in lines]
    elif variant == "end_site_case":
        forms = iter(["end site", "END SITE", "eNd SiTe"])
        lines = [ln.replace("End Site", next(forms)) if "End Site" in ln else ln
                 for ln in lines]
    elif variant == "lowercase_channels":
        lines = [ln.replace("rotation", "ROTATION").replace("Xposition", "xposition")
                 for ln in lines]
        m = parse_bvh(text(lines))
        assert m.skeleton.channels[0][0] == "xposition"  # kept as written
        assert "CHANNELS 6 xposition Yposition" in format_bvh(m)
        return same_motion(m, reference)
    elif variant == "frames_tab":
        lines[LINE["Frames"] - 1] = "Frames:\t3"
        lines[LINE["Frame Time"] - 1] = "Frame Time:\t0.0333333"
    elif variant == "no_final_newline":
        return same_motion(parse_bvh(TEMPLATE.rstrip("\n")), reference)
    elif variant == "exponent_numbers":
        lines[LINE["frame0"] - 1] = "1e0 9.05E1 -325e-2 +10 -2.0e1 30. 5 6 -7 80 -9 100 -11 12 170"
    same_motion(parse_bvh(text(lines, ending)), reference)


def _keywords(line, case):
    for kw in ("HIERARCHY", "ROOT", "JOINT", "OFFSET", "CHANNELS", "End Site", "MOTION",
               "Frames:", "Frame Time:"):
        line = line.replace(kw, case(kw))
    return line


def test_frame_time_without_leading_zero():
    m = parse_bvh(text(replace_line(LINE["Frame Time"], "Frame Time: .0083333")))
    assert m.frame_time == 0.0083333
    assert "Frame Time: 0.0083333\n" in format_bvh(m)
    m = parse_bvh(text(replace_line(LINE["Frame Time"], "Frame Time:   0.008333333333333333")))
    assert m.frame_time == 0.008333333333333333
    assert "Frame Time: 0.008333333333333333\n" in format_bvh(m)  # never rounded


def test_names_with_colons_and_spaces():
    src = TEMPLATE.replace("ROOT Hips", "ROOT mixamorig:Hips").replace(
        "JOINT Chest", "JOINT Bip01 Spine 1").replace("JOINT Head", "JOINT  Head  Top ")
    m = parse_bvh(src)
    assert m.skeleton.names[:3] == ("mixamorig:Hips", "Bip01 Spine 1", "Head Top")
    assert m.skeleton.names[3] == "Head Top_End"
    out = format_bvh(m)
    assert "ROOT mixamorig:Hips\n" in out and "JOINT Bip01 Spine 1\n" in out
    assert parse_bvh(out).skeleton.names == m.skeleton.names


def test_latin1_names(tmp_path):
    path = tmp_path / "latin.bvh"
    path.write_bytes(TEMPLATE.replace("JOINT Chest", "JOINT Brustkorb_\xe9\xdf").encode("latin-1"))
    m = read_bvh(str(path))
    assert m.skeleton.names[1] == "Brustkorb_\xe9\xdf"
    # UTF-8 input with the same name reads the same
    path.write_bytes(TEMPLATE.replace("JOINT Chest", "JOINT Brustkorb_\xe9\xdf").encode("utf-8"))
    assert read_bvh(str(path)).skeleton.names[1] == "Brustkorb_\xe9\xdf"


def test_rotations_before_positions_on_the_root(reference):
    lines = replace_line(LINE["root_channels"],
                         "\tCHANNELS 6 Zrotation Xrotation Yrotation Xposition Yposition Zposition")
    vals = VALUES.copy()
    vals[:, :6] = np.hstack([VALUES[:, 3:6], VALUES[:, :3]])
    lines = lines[:-3] + [" ".join(f"{v:g}" for v in row) for row in vals]
    m = parse_bvh(text(lines))
    assert m.skeleton.channels[0] == ("Zrotation", "Xrotation", "Yrotation",
                                      "Xposition", "Yposition", "Zposition")
    same_motion(m, reference)
    out = format_bvh(m)
    assert "CHANNELS 6 Zrotation Xrotation Yrotation Xposition Yposition Zposition" in out
    assert_array_equal(channel_values(m)[:, 3:6], vals[:, 3:6])  # positions stay in place


def test_position_channels_on_non_root_joints():
    lines = replace_line(LINE["head_channels"],
                         "\t\t\tCHANNELS 5 Yposition Zrotation Yrotation Xrotation Xposition")
    vals = np.hstack([VALUES[:, :9], [[0.5], [1.5], [2.5]], VALUES[:, 9:12],
                      [[-1.0], [-2.0], [-3.0]], VALUES[:, 12:]])
    lines = lines[:-3] + [" ".join(repr(float(v)) for v in row) for row in vals]
    src = text(lines)
    rep = parse_bvh(src)
    add = parse_bvh(src, nonroot_positions="add")
    head = rep.skeleton.joint_index("Head")
    offset = rep.skeleton.offsets[head]
    assert_array_equal(rep.translations[:, head], np.column_stack(
        [[-1.0, -2.0, -3.0], [0.5, 1.5, 2.5], np.full(3, offset[2])]))
    assert_array_equal(add.translations[:, head], np.column_stack(
        [offset[0] + np.array([-1.0, -2.0, -3.0]), offset[1] + np.array([0.5, 1.5, 2.5]),
         np.full(3, offset[2])]))
    assert not np.allclose(world_positions(rep), world_positions(add))
    for mode, m in (("replace", rep), ("add", add)):
        back = parse_bvh(format_bvh(m, precision=12, nonroot_positions=mode),
                         nonroot_positions=mode)
        assert np.abs(back.translations - m.translations).max() < 1e-12
        assert_array_equal(channel_values(m, nonroot_positions=mode)[:, [9, 13]], vals[:, [9, 13]])
    with pytest.raises(Exception, match="nonroot_positions"):
        parse_bvh(src, nonroot_positions="sideways")


@pytest.mark.parametrize("channels, order", [
    ("CHANNELS 1 Yrotation", "Y"), ("CHANNELS 1 Xrotation", "X"),
    ("CHANNELS 2 Zrotation Xrotation", "ZX"), ("CHANNELS 2 Yrotation Zrotation", "YZ"),
])
def test_one_and_two_channel_rotation_joints(channels, order):
    lines = replace_line(LINE["head_channels"], "\t\t\t" + channels)
    k = len(order)
    vals = np.hstack([VALUES[:, :9], VALUES[:, 9:9 + k], VALUES[:, 12:]])
    lines = lines[:-3] + [" ".join(repr(float(v)) for v in row) for row in vals]
    m = parse_bvh(text(lines))
    head = m.skeleton.joint_index("Head")
    expected = Rotation.from_euler(order, vals[:, 9:9 + k], degrees=True).as_quat(scalar_first=True)
    assert rotation_error(m.rotations[:, head], expected).max() < READ_TOL
    back = parse_bvh(format_bvh(m, precision=12))
    assert back.skeleton.channels == m.skeleton.channels
    assert quat.angle(back.rotations, m.rotations).max() < 1e-12
    assert np.abs(channel_values(m)[:, 9:9 + k] - vals[:, 9:9 + k]).max() < 1e-9


def test_zero_channel_joints():
    # CHANNELS 0, and a JOINT with no CHANNELS line at all: both are fixed joints
    for line in ("\t\t\tCHANNELS 0", None):
        lines = replace_line(LINE["head_channels"], line)
        vals = np.hstack([VALUES[:, :9], VALUES[:, 12:]])
        lines = lines[:-3] + [" ".join(repr(float(v)) for v in row) for row in vals]
        m = parse_bvh(text(lines))
        head = m.skeleton.joint_index("Head")
        assert m.skeleton.channels[head] == ()
        assert_array_equal(m.rotations[:, head], np.tile([1.0, 0, 0, 0], (3, 1)))
        out = format_bvh(m)
        assert "\t\t\tCHANNELS 0\n" in out
        assert parse_bvh(out).skeleton.channels == m.skeleton.channels


def test_no_frames_and_channel_less_skeleton():
    m = parse_bvh(text(LINES[:LINE["Frames"] - 1] + ["Frames: 0", "Frame Time: 0.01"]))
    assert m.n_frames == 0 and m.rotations.shape == (0, 6, 4)
    back = parse_bvh(format_bvh(m))
    assert back.n_frames == 0 and back.frame_time == 0.01
    src = ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 2\n"
           "Frame Time: 1\n\n\n")
    m = parse_bvh(src)
    assert m.n_frames == 2 and m.skeleton.n_channels == 0


def test_writer_keeps_the_file_layout(reference):
    out = format_bvh(reference)
    lines = out.splitlines()
    # the same structure line for line (indentation is normalized to tabs)
    assert [ln.split()[0] for ln in lines[:LINE["MOTION"]]] == \
        [ln.split()[0] for ln in LINES[:LINE["MOTION"]]]
    assert lines[LINE["root_channels"] - 1] == LINES[LINE["root_channels"] - 1]
    assert "\t\t\t\tOFFSET 0 3 1" in lines  # End Site offsets exactly as read
    assert "\tOFFSET 1.5 90 -2" in lines
    assert lines[LINE["Frames"] - 1] == "Frames: 3"
    assert lines[LINE["Frame Time"] - 1] == "Frame Time: 0.0333333"
    assert len(lines) == len(LINES)
    assert out.endswith("\n") and "\r" not in out
    # 6 decimals by default; negative zero is written as 0
    assert lines[LINE["frame0"] - 1].split()[0] == "1.000000"
    tr = np.array(reference.translations)
    tr[0, 0, 0] = -0.0
    m = reference.replace(translations=tr)
    assert format_bvh(m).splitlines()[LINE["frame0"] - 1].split()[0] == "0.000000"


def test_precision_option(reference):
    for p in (0, 3, 10, 17):
        row = format_bvh(reference, precision=p).splitlines()[LINE["frame0"] - 1].split()
        assert row[1] == f"{90.5:.{p}f}"
    for bad in (-1, 18, 2.5, "6"):
        with pytest.raises(Exception, match="precision"):
            format_bvh(reference, precision=bad)


def test_writer_formats_like_printf():
    # the vectorized digit writer agrees with %.*f except within float rounding of a
    # decimal midpoint, where the last digit may go the other way (still deterministic)
    from mocapcli.io.bvh import format_rows

    rng = np.random.default_rng(8)
    vals = np.concatenate([rng.normal(scale=100, size=5000), rng.normal(scale=1e-4, size=500),
                           rng.integers(-10**6, 10**6, 500) / 8.0,  # exact binary halves
                           [0.5, 1.5, 2.5, -0.5, 0.125, 1e-7, -1e-7, 999999.9999995,
                            123456789.123456789, 1e15, -3e16, 0.0, -0.0]])
    for p in (0, 1, 6, 9):
        got = format_rows(vals[None], p).split()
        want = [f"{v:.{p}f}" for v in vals]
        want = [w[1:] if w.startswith("-") and float(w) == 0 else w for w in want]
        scaled = vals * 10.0 ** p
        near_midpoint = np.abs(np.abs(scaled - np.floor(scaled)) - 0.5) < 1e-15 * np.abs(scaled)
        for g, w, v, odd in zip(got, want, vals, near_midpoint, strict=True):
            if g != w:
                assert odd, (p, v, g, w)
                assert abs(Decimal(g) - Decimal(w)) == Decimal(10) ** -p
        assert sum(g != w for g, w in zip(got, want, strict=True)) <= 2


@pytest.mark.parametrize("name", ["", " Hips", "Hips ", "Left  Arm", "a\tb", "a\nb", "Hips {", "{"])
def test_writer_refuses_names_it_cannot_write(reference, name):
    sk = reference.skeleton.with_names((name,) + reference.skeleton.names[1:])
    with pytest.raises(MocapError, match="cannot be written to BVH"):
        format_bvh(reference.replace(skeleton=sk))


@pytest.mark.parametrize("bad, message", [
    (lambda v: v[:, :-1], "channel values"),
    (lambda v: np.where(np.arange(v.size).reshape(v.shape) == 7, np.nan, v), "NaN"),
])
def test_motion_from_channels_checks_what_it_skips_in_motion(bad, message):
    # motion_from_channels builds the Motion without re-validating it, so it must
    # refuse values the Motion checks would have refused.
    sk = parse_bvh(text(LINES)).skeleton
    with pytest.raises(MotionError, match=message):
        motion_from_channels(sk, bad(VALUES.astype(float)), 0.01)
    with pytest.raises(MotionError, match="frame time"):
        motion_from_channels(sk, VALUES.astype(float), 0.0)
