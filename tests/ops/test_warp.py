"""Motion warping: keys met, offsets are the offset curves, exact no-ops, local edits, time
warps (the curves themselves are tested in test_curves.py)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import real_file
from warpblend_support import human_skeleton, walk

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.errors import MotionError, SpecError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops import timing
from mocapcli.ops.curves import offset_spline
from mocapcli.ops.keys import parse_key, parse_keys, parse_time_keys
from mocapcli.ops.warp import time_warp, warp

#: The issue's promise for every key (radians / file length units).
KEY_TOL = 1e-6


def _offset_rotvec(out, src, j):
    """Per-frame rotation offset of joint j: log(q^-1 q')."""
    return quat.to_rotvec(quat.inv_mul(src.rotations[:, j], out.rotations[:, j]))


# --------------------------------------------------------------------- parsing keys

def _fields(key):
    """The key as (joint, frame, time, kind, value with NaN as None, ease, chain)."""
    value = [None if v != v else v for v in key.value]
    return key.joint, key.frame, key.time, key.kind, value, key.ease, key.chain


def test_parse_key_forms():
    assert _fields(parse_key("RightHand@100:world=10,150,20")) == (
        "RightHand", 100, None, "world_position", [10.0, 150.0, 20.0], None, None)
    assert _fields(parse_key("LeftForeArm@40:rot=0,30,0:ease=0.25")) == (
        "LeftForeArm", 40, None, "rotate_deg", [0.0, 30.0, 0.0], 0.25, None)
    assert _fields(parse_key("Hips@1.5s:pos=_,95,")) == (
        "Hips", None, 1.5, "position", [None, 95.0, None], None, None)
    assert parse_key("mixamorig:RightHand@3:world=1,2,3:chain=RightShoulder").joint == \
        "mixamorig:RightHand"
    assert parse_key("RightHand@3:world=1,2,3:chain=3").chain == 3
    assert parse_key("LeftFoot@3:move=0,5,0").value == (0.0, 5.0, 0.0)
    assert parse_key("LeftFoot@3:move=0,5,0").kind == "world_offset"


def test_a_key_written_both_ways_is_the_same_key():
    text = parse_key("LeftFoot@1.5s:move=0,5,0:ease=0.3")
    (mapping,) = parse_keys([{"time": 1.5, "joint": "LeftFoot", "world_offset": [0, 5, 0],
                              "ease": 0.3}]).keys
    assert _fields(text) == _fields(mapping)
    assert mapping.where == "[0]" and text.where is None


@pytest.mark.parametrize("text, words", [
    ("RightHand:world=1,2,3", "JOINT@FRAME"),
    ("RightHand@x:world=1,2,3", "not a frame number"),
    ("RightHand@10.5:world=1,2,3", "whole number"),
    ("RightHand@10:world=1,2", "three"),
    ("RightHand@10:world=1,a,2", "'a'"),
    ("RightHand@10:spin=1,2,3", "unknown field 'spin'"),
    ("RightHand@10", "exactly one of"),
    ("RightHand@10:rot=1,2,3:pos=1,2,3", "exactly one of"),
    ("RightHand@10:rot=_,2,3", "'_'"),
])
def test_parse_key_errors(text, words):
    with pytest.raises(SpecError, match=words):
        parse_key(text)


def test_parse_time_keys_forms_and_order():
    a = parse_time_keys("0:0, 1:0.5,2:2")
    b = parse_time_keys([[0, 0], [1, 0.5], [2, 2]])
    c = parse_time_keys([{"out": 0, "src": 0}, {"out": 1, "src": 0.5}, {"out": 2, "src": 2}])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    with pytest.raises(SpecError, match="source times must increase strictly"):
        parse_time_keys("0:0,1:1,2:1")
    with pytest.raises(SpecError, match="output times must increase strictly"):
        parse_time_keys("0:0,1:1,1:2")
    with pytest.raises(SpecError, match="OUT_T:SRC_T"):
        parse_time_keys("0:0,1")


# ------------------------------------------------------------------------- warping

@pytest.fixture(scope="module")
def clip():
    return walk(120, frame_time=1 / 30, turn_deg_per_s=20)


def test_every_kind_of_key_is_met(clip):
    p = world_positions(clip)
    j_hand = clip.skeleton.joint_index("RightHand")
    target = p[50, j_hand] + [6.0, 8.0, -4.0]
    foot = p[70, clip.skeleton.joint_index("LeftFoot")] + [2.0, 3.0, 1.0]
    keys = [{"frame": 50, "joint": "RightHand", "world_position": target.tolist()},
            {"frame": 30, "joint": "LeftForeArm", "rotate_deg": [10, -25, 40]},
            {"time": 2.0, "joint": "Hips", "position": [None, 80.0, None]},
            "LeftFoot@70:world=" + ",".join(repr(float(v)) for v in foot)]
    result = warp(clip, parse_keys(keys))
    out = result.motion
    q = out.rotations
    assert np.abs(np.linalg.norm(q, axis=-1) - 1).max() < 1e-12
    want = quat.mul(clip.rotations[30, clip.skeleton.joint_index("LeftForeArm")],
                    quat.from_euler(np.radians([10, -25, 40]), "XYZ"))
    assert quat.angle(q[30, clip.skeleton.joint_index("LeftForeArm")], want) < KEY_TOL
    assert abs(out.translations[60, 0, 1] - 80.0) < KEY_TOL
    pw = world_positions(out)
    assert np.linalg.norm(pw[50, j_hand] - target) < KEY_TOL
    assert np.linalg.norm(pw[70, clip.skeleton.joint_index("LeftFoot")] - foot) < KEY_TOL
    rep = result.report()
    assert rep["max_position_error"] < KEY_TOL and rep["max_rotation_error_rad"] < KEY_TOL
    assert [k["joint"] for k in rep["keys"]] == ["RightHand", "LeftForeArm", "Hips", "LeftFoot"]
    assert rep["keys"][0]["ik_chain"] == ["RightArm", "RightForeArm"]
    # Only the position key's components move: X and Z of the hips are untouched.
    np.testing.assert_array_equal(out.translations[:, 0, [0, 2]], clip.translations[:, 0, [0, 2]])


def test_world_offset_moves_from_where_the_joint_is(clip):
    p = world_positions(clip)
    j = clip.skeleton.joint_index("LeftFoot")
    result = warp(clip, parse_keys(["LeftFoot@40:move=0,12,3"]))
    assert np.linalg.norm(world_positions(result.motion)[40, j] - (p[40, j] + [0, 12, 3])) \
        < KEY_TOL
    k = result.report()["keys"][0]
    assert k["kind"] == "world_offset" and k["offset"] == [0, 12, 3]
    zero = warp(clip, parse_keys(["LeftFoot@40:move=0,0,0"])).motion
    np.testing.assert_array_equal(zero.rotations, clip.rotations)


def test_zero_offsets_return_the_input_exactly(clip):
    p = world_positions(clip)
    j = clip.skeleton.joint_index("LeftHand")
    keys = [{"frame": 10, "joint": "LeftArm", "rotate_deg": [0, 0, 0]},
            {"frame": 20, "joint": "Hips", "position": clip.translations[20, 0].tolist()},
            {"frame": 40, "joint": "LeftHand", "world_position": p[40, j].tolist()}]
    for hold in (False, True):
        out = warp(clip, parse_keys(keys), hold=hold).motion
        np.testing.assert_array_equal(out.rotations, clip.rotations)
        np.testing.assert_array_equal(out.translations, clip.translations)


def test_frames_outside_an_eased_window_are_unchanged(clip):
    dt = clip.frame_time
    ease = 0.4
    out = warp(clip, parse_keys(["LeftForeArm@60:rot=0,40,0"]), ease=ease).motion
    t = clip.times
    inside = (t > 60 * dt - ease) & (t < 60 * dt + ease)
    np.testing.assert_array_equal(out.rotations[~inside], clip.rotations[~inside])
    np.testing.assert_array_equal(out.translations, clip.translations)
    j = clip.skeleton.joint_index("LeftForeArm")
    changed = np.flatnonzero(quat.angle(out.rotations[:, j], clip.rotations[:, j]) > 0)
    assert set(changed) == set(np.flatnonzero(inside)) - {0}  # frame 48 is at zero offset
    others = [k for k in range(clip.n_joints) if k != j]
    np.testing.assert_array_equal(out.rotations[:, others], clip.rotations[:, others])


def test_windows_are_in_seconds_not_frames():
    slow = walk(60, frame_time=1 / 30)
    fast = timing.resample(slow, 120)
    a = warp(slow, parse_keys(["LeftArm@1.0s:rot=0,0,30"]), ease=0.3).motion
    b = warp(fast, parse_keys(["LeftArm@1.0s:rot=0,0,30"]), ease=0.3).motion
    j = slow.skeleton.joint_index("LeftArm")
    ra = np.linalg.norm(_offset_rotvec(a, slow, j), axis=-1)
    rb = np.linalg.norm(_offset_rotvec(b, fast, j), axis=-1)
    # The same curve sampled at both rates: every 4th fast frame is a slow frame.
    np.testing.assert_allclose(rb[::4], ra, atol=1e-9)
    # (log(q^-1 q) is a rounding error away from 0, so "changed" means a real offset.)
    changed = slow.times[ra > 1e-12]
    assert changed.min() > 0.7 - 1e-9 and changed.max() < 1.3 + 1e-9


def test_warped_minus_original_is_the_spline(clip):
    keys = [{"frame": 30, "joint": "LeftArm", "rotate_deg": [0, 20, 0]},
            {"frame": 42, "joint": "LeftArm", "rotate_deg": [30, 0, -10]}]
    out = warp(clip, parse_keys(keys), ease=0.5).motion
    j = clip.skeleton.joint_index("LeftArm")
    r = _offset_rotvec(out, clip, j)
    dt = clip.frame_time
    want = [quat.to_rotvec(quat.from_euler(np.radians(k["rotate_deg"]), "XYZ")) for k in keys]
    sp, a, b = offset_spline(np.array([30, 42]) * dt, np.array(want), ease=[0.5, 0.5])
    t = clip.times
    m = (t > a) & (t < b)
    np.testing.assert_allclose(r[m], sp(t[m]), atol=1e-12)
    np.testing.assert_array_equal(out.rotations[~m, j], clip.rotations[~m, j])


def test_hold_keeps_offsets_outside_the_keys(clip):
    keys = [{"frame": 40, "joint": "Spine", "rotate_deg": [0, 15, 0]},
            {"frame": 80, "joint": "Spine", "rotate_deg": [0, -10, 5]}]
    out = warp(clip, parse_keys(keys), hold=True).motion
    r = _offset_rotvec(out, clip, clip.skeleton.joint_index("Spine"))
    first = quat.to_rotvec(quat.from_euler(np.radians([0, 15, 0]), "XYZ"))
    last = quat.to_rotvec(quat.from_euler(np.radians([0, -10, 5]), "XYZ"))
    np.testing.assert_allclose(r[:41], np.broadcast_to(first, (41, 3)), atol=1e-12)
    np.testing.assert_allclose(r[80:], np.broadcast_to(last, (40, 3)), atol=1e-12)


def test_document_form_and_overrides(clip):
    doc = {"ease": 0.2, "keys": [{"frame": 60, "joint": "Head", "rotate_deg": [0, 10, 0]}]}
    a = warp(clip, parse_keys(doc))
    assert a.report()["ease_s"] == 0.2
    changed = np.flatnonzero(np.any(a.motion.rotations != clip.rotations, axis=(1, 2)))
    assert changed.min() >= 60 - 6 and changed.max() <= 60 + 6
    b = warp(clip, parse_keys({**doc, "hold": True}))
    assert b.report()["mode"] == "hold"
    assert not np.array_equal(b.motion.rotations[0], clip.rotations[0])
    # An explicit ease wins over the file's hold.
    c = warp(clip, parse_keys({**doc, "hold": True}), ease=0.5)
    assert c.report()["mode"] == "ease" and c.report()["ease_s"] == 0.5
    with pytest.raises(SpecError, match="either ease or hold"):
        warp(clip, parse_keys(doc), ease=0.3, hold=True)


def test_two_hands_at_one_frame_are_solved_together(clip):
    p = world_positions(clip)
    sk = clip.skeleton
    jl, jr = sk.joint_index("LeftHand"), sk.joint_index("RightHand")
    keys = [{"frame": 45, "joint": "LeftHand", "chain": "LeftShoulder",
             "world_position": (p[45, jl] + [-5, 12, 8]).tolist()},
            {"frame": 45, "joint": "RightHand", "chain": 4,
             "world_position": (p[45, jr] + [5, 10, 10]).tolist()}]
    out = warp(clip, parse_keys(keys)).motion
    pw = world_positions(out)
    assert np.linalg.norm(pw[45, jl] - keys[0]["world_position"]) < KEY_TOL
    assert np.linalg.norm(pw[45, jr] - keys[1]["world_position"]) < KEY_TOL


def test_world_key_sees_other_keys_at_its_frame(clip):
    """The IK solves against the final pose: a hips move at the same time is included."""
    p = world_positions(clip)
    j = clip.skeleton.joint_index("RightHand")
    keys = [{"frame": 50, "joint": "Hips", "position": [None, 70.0, None]},
            {"frame": 56, "joint": "Spine", "rotate_deg": [0, 20, 0]},
            {"frame": 50, "joint": "RightHand", "world_position": p[50, j].tolist()}]
    out = warp(clip, parse_keys(keys)).motion
    assert np.linalg.norm(world_positions(out)[50, j] - p[50, j]) < KEY_TOL


def test_interacting_world_keys_converge(clip):
    """Chain joints keyed by IK at one frame ease into another world key's frame."""
    p = world_positions(clip)
    sk = clip.skeleton
    jh, jf = sk.joint_index("RightHand"), sk.joint_index("Head")
    keys = [{"frame": 50, "joint": "RightHand", "world_position": (p[50, jh] + [0, 10, 5]).tolist(),
             "chain": "Spine"},
            {"frame": 53, "joint": "Head", "world_position": (p[53, jf] + [0, -3, 6]).tolist(),
             "chain": 2}]
    result = warp(clip, parse_keys(keys), ease=0.5)
    pw = world_positions(result.motion)
    assert np.linalg.norm(pw[50, jh] - keys[0]["world_position"]) < KEY_TOL
    assert np.linalg.norm(pw[53, jf] - keys[1]["world_position"]) < KEY_TOL


# -------------------------------------------------------------------------- errors

H = {"frame": 5, "joint": "Head"}
R0 = {"rotate_deg": [0, 0, 0]}
R1 = {"rotate_deg": [0, 1, 0]}


@pytest.mark.parametrize("keys, words", [
    ([{**H, "joint": "Nope", **R0}], r"keys\[0\]\.joint: unknown joint 'Nope'"),
    ([{**H, "frame": 500, **R0}], r"keys\[0\]\.frame: frame 500 is outside"),
    ([{"time": 99, "joint": "Head", **R0}], r"keys\[0\]\.time: 99 s is outside"),
    ([{**H, "rotate_deg": [0, 0]}], r"keys\[0\]\.rotate_deg: expected three"),
    ([{**H, "rotate_deg": [0, "x", 0]}], r"keys\[0\]\.rotate_deg: component 1"),
    ([{**H, "rotate_deg": [0, float("nan"), 0]}], r"rotate_deg: component 1"),
    ([H], r"keys\[0\]: give exactly one of"),
    ([{**H, "time": 1, **R0}], "exactly one of frame or time"),
    ([{**H, "spin": 3, **R0}], r"keys\[0\]\.spin: unknown field"),
    ([{**H, "joint": "Head_End", **R1}], "End Site"),
    ([{**H, "position": [0, 1, 0]}], "has no Xposition/Yposition/Zposition"),
    ([{**H, **R1, "ease": 0}], r"ease: must be a positive"),
    ([{**H, **R1, "chain": 2}], "only world_position and world_offset"),
    ([{**H, "joint": "RightHand", "world_position": [0, 1, 0], "chain": "LeftArm"}],
     "'LeftArm' is not above 'RightHand'"),
    ([{**H, **R1}, "Nope@3:rot=1,2,3"], r"--key 'Nope@3:rot=1,2,3'\.joint: unknown joint"),
    ("Head@3:rot=1,2", r"--key 'Head@3:rot=1,2': rot needs three"),
])
def test_bad_keys_are_named(clip, keys, words):
    with pytest.raises(SpecError, match=words):
        warp(clip, parse_keys(keys))


def test_duplicate_keys_are_rejected_not_averaged(clip):
    keys = [{"frame": 5, "joint": "Head", "rotate_deg": [0, 1, 0]},
            {"frame": 5, "joint": "Head", "rotate_deg": [0, 2, 0]}]
    with pytest.raises(SpecError, match=r"keys\[0\] and keys\[1\] both set the rotation of 'Head' "
                                        "at frame 5"):
        warp(clip, parse_keys(keys))
    with pytest.raises(SpecError, match="both set the Y translation of 'Hips' at frame 6"):
        warp(clip, parse_keys(["Hips@6:pos=_,80,_", "Hips@0.2s:pos=_,81,_"]))
    # Different components of one joint at one frame are fine.
    out = warp(clip, parse_keys(["Hips@6:pos=1,_,_", "Hips@6:pos=_,81,_"])).motion
    np.testing.assert_array_equal(out.translations[6, 0, :2], [1.0, 81.0])
    with pytest.raises(SpecError, match="also moves"):
        warp(clip, parse_keys(["RightForeArm@9:rot=1,2,3", "RightHand@9:world=1,2,3"]))
    with pytest.raises(SpecError, match="both set the world position"):
        warp(clip, parse_keys(["RightHand@9:world=1,2,3", "RightHand@9:world=1,2,4"]))


def test_unreachable_world_target_is_an_error(clip):
    with pytest.raises(SpecError, match=r"keys\[0\]\.world_position: target is out of reach "
                                        r"of 'RightHand' by [0-9.]+ units with chain RightArm, "
                                        "RightForeArm"):
        warp(clip, parse_keys([{"frame": 10, "joint": "RightHand",
                                "world_position": [500, 500, 500]}]))


# ----------------------------------------------------------------------- time warps

def test_identity_time_warp_is_a_no_op(clip):
    out, rep = time_warp(clip, [[0, 0], [clip.duration, clip.duration]])
    np.testing.assert_array_equal(out.rotations, clip.rotations)
    np.testing.assert_array_equal(out.translations, clip.translations)
    assert rep["frames_out"] == clip.n_frames


def test_time_warp_is_monotone_where_a_cubic_would_reverse(clip):
    dt = clip.frame_time
    # Source times inside the clip (3.97 s): a cubic through these keys runs back by
    # 0.37 s after 1.2 s, within the clip, where it would show.
    keys = np.array([[0, 0], [1, 1], [1.2, 2], [3, 2.1]]) * 1.0
    out, rep = time_warp(clip, keys)
    assert rep["min_rate"] >= 0
    assert out.n_frames == int(np.floor(3.0 / dt + 1e-9)) + 1
    # Recover each output frame's source position from where the root is on the walk's
    # path (it never crosses itself): the recovered positions never go back.
    grid = np.linspace(0.0, clip.n_frames - 1, 100 * (clip.n_frames - 1) + 1)
    path = timing.sample(clip, grid)[1][:, 0, [0, 2]]
    ground = out.translations[:, 0, [0, 2]]
    found = grid[np.argmin(np.linalg.norm(ground[:, None] - path[None], axis=-1), axis=1)]
    assert np.all(np.diff(found) >= 0)
    assert found[-1] == pytest.approx(2.1 / dt, abs=0.01)


def test_time_keys_land_on_their_source_frames(clip):
    dt = clip.frame_time
    keys = [[0, 0], [30 * dt, 15 * dt], [90 * dt, 100 * dt], [110 * dt, 119 * dt]]
    out, _ = time_warp(clip, keys)
    assert out.n_frames == 111
    for o, s in ((0, 0), (30, 15), (90, 100), (110, 119)):
        assert quat.angle(out.rotations[o], clip.rotations[s]).max() < 1e-9
        np.testing.assert_allclose(out.translations[o], clip.translations[s], atol=1e-9)


def test_time_warp_round_trip(clip):
    """Slow down then speed up again: back to the input (slerp resampling error only)."""
    d = clip.duration
    there, _ = time_warp(clip, [[0, 0], [2 * d, d]])
    back, _ = time_warp(there, [[0, 0], [d, 2 * d]])
    assert back.n_frames == clip.n_frames
    # Smooth 30 fps data resampled twice by slerp: well under a tenth of a degree.
    assert np.degrees(quat.angle(back.rotations, clip.rotations).max()) < 0.1


@pytest.mark.parametrize("keys, words", [
    ("0:0,1:1,2:0.5", "source times must increase strictly"),
    ("1:0,2:1", "must have a source time after 0"),
    ("0:0,1:99", "outside the clip"),
    ("0:0", "last output time must be after 0"),
])
def test_bad_time_keys(clip, keys, words):
    with pytest.raises(SpecError, match=words):
        time_warp(clip, keys)


def test_time_warp_comes_first_then_keys_at_output_frames(clip):
    dt = clip.frame_time
    result = warp(clip, parse_keys({"time_keys": [[0, 0], [2 * clip.duration, clip.duration]],
                         "keys": [{"frame": 200, "joint": "Hips", "position": [None, 70, None]}]}))
    out = result.motion
    assert out.n_frames == 2 * (clip.n_frames - 1) + 1
    assert abs(out.translations[200, 0, 1] - 70.0) < KEY_TOL
    assert result.report()["time_warp"]["frames_out"] == out.n_frames
    with pytest.raises(SpecError, match="frame 300 is outside the clip"):
        warp(clip, parse_keys(["Hips@300:pos=_,70,_"]), time_keys=[[0, 0], [1, 1]])
    assert dt > 0


# ------------------------------------------------------------------------ real data

@pytest.mark.realdata
def test_real_cmu_walk_reach(real_data):
    m = read_bvh(str(real_file(real_data, "pybvh/cmu_12_01_walk.bvh")))
    p = world_positions(m)
    sk = m.skeleton
    jh, jf = sk.joint_index("RightHand"), sk.joint_index("LeftFoot")
    keys = [{"frame": 200, "joint": "RightHand",
             "world_position": (p[200, jh] + [1.5, 2, 1]).tolist()},
            {"frame": 300, "joint": "LeftFoot",
             "world_position": (p[300, jf] + [0, 0.8, 0]).tolist()},
            {"time": 1.0, "joint": "Spine", "rotate_deg": [0, 10, 0]}]
    result = warp(m, parse_keys(keys), ease=0.4)
    pw = world_positions(result.motion)
    assert np.linalg.norm(pw[200, jh] - keys[0]["world_position"]) < KEY_TOL
    assert np.linalg.norm(pw[300, jf] - keys[1]["world_position"]) < KEY_TOL
    assert result.report()["max_rotation_error_rad"] < KEY_TOL
    # Frames far from every key are exactly the input.
    far = np.r_[0:60, 420:m.n_frames]
    np.testing.assert_array_equal(result.motion.rotations[far], m.rotations[far])


@pytest.mark.realdata
def test_real_bandai_walk_hand_key_and_time_warp(real_data):
    m = read_bvh(str(real_file(real_data, "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh")))
    sk = m.skeleton
    dur = m.duration
    tk = [[0, 0], [dur * 0.6, dur * 0.3], [dur * 1.2, dur]]
    warped, _ = time_warp(m, tk)
    p = world_positions(warped)
    j = sk.joint_index("Hand_R")
    target = p[100, j] + [3.0, 6.0, 2.0]
    result = warp(m, parse_keys({"time_keys": tk, "keys": [
        {"frame": 100, "joint": "Hand_R", "world_position": target.tolist()}]}))
    assert result.motion.n_frames == warped.n_frames
    assert np.linalg.norm(world_positions(result.motion)[100, j] - target) < KEY_TOL
    far = np.r_[0:80, 125:warped.n_frames]
    np.testing.assert_array_equal(result.motion.rotations[far], warped.rotations[far])


def test_world_key_on_a_reference_root_rig():
    sk = human_skeleton(reference_root=True)
    m = walk(60, skeleton=sk)
    p = world_positions(m)
    j = sk.joint_index("LeftHand")
    target = p[30, j] + [0, 9, 9]
    out = warp(m, parse_keys([{"frame": 30, "joint": "LeftHand",
                               "world_position": target.tolist()}])).motion
    assert np.linalg.norm(world_positions(out)[30, j] - target) < KEY_TOL
    # The hips are moved by their own channels, not by turning joint_Root, and a hand key
    # at the same frame sees the moved hips.
    hips = sk.joint_index("Hips")
    keys = [{"frame": 30, "joint": "Hips", "world_offset": [0, -8, 5]},
            {"frame": 30, "joint": "LeftHand", "world_position": target.tolist()}]
    result = warp(m, parse_keys(keys))
    pw = world_positions(result.motion)
    assert np.linalg.norm(pw[30, hips] - (p[30, hips] + [0, -8, 5])) < KEY_TOL
    assert np.linalg.norm(pw[30, j] - target) < KEY_TOL
    np.testing.assert_array_equal(result.motion.rotations[:, 0], m.rotations[:, 0])
    assert result.report()["keys"][0]["moved_by"] == "its position channels"
    same = warp(m, parse_keys([{"frame": 30, "joint": "Hips", "world_offset": [0, 0, 0]}])).motion
    np.testing.assert_array_equal(same.translations, m.translations)
    with pytest.raises(MotionError):
        sk.joint_index("Nope")
