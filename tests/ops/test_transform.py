"""Scale, rotation-order change and mirroring."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import all_real_files, chain_skeleton, random_motion, real_file
from numpy.testing import assert_array_equal
from strategies import read_cached

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions, world_rotations
from mocapcli.core.naming import mirror_pairs
from mocapcli.core.values import FrameRange
from mocapcli.errors import MotionError
from mocapcli.io.bvh import format_bvh, parse_bvh
from mocapcli.ops import timing, transform


def test_scale(real_data):
    m = read_cached(real_file(real_data, "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh"))
    s = transform.scale(m, 0.01)
    assert_array_equal(s.rotations, m.rotations)
    assert_array_equal(s.skeleton.offsets, m.skeleton.offsets * 0.01)
    assert_array_equal(s.translations, m.translations * 0.01)
    assert np.allclose(world_positions(s), world_positions(m) * 0.01, rtol=0, atol=1e-12)
    assert s.skeleton.channels == m.skeleton.channels and s.frame_time == m.frame_time
    for bad in (0, -1, float("nan"), float("inf")):
        with pytest.raises(MotionError, match="scale factor"):
            transform.scale(m, bad)


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "YZX", "zyx"])
def test_rotation_order_changes_channels_not_rotations(real_data, order):
    m = read_cached(real_file(real_data, "yuki-koyama-bvh11/131_01.bvh"))  # ZYX and ZXY
    assert len(set(o for o in m.skeleton.rotation_orders if o)) == 2
    r = transform.rotation_order(m, order)
    assert_array_equal(r.rotations, m.rotations)
    assert_array_equal(r.translations, m.translations)
    sk = r.skeleton
    want = tuple(f"{a}rotation" for a in order.upper())
    for j, chans in enumerate(sk.channels):
        if m.skeleton.rotation_order(j):
            assert chans[-3:] == want
            assert chans[:-3] == tuple(c for c in m.skeleton.channels[j] if "position" in c)
        else:
            assert chans == m.skeleton.channels[j]
    # written and read back: the same rotations in the new layout
    back = parse_bvh(format_bvh(r, precision=10))
    assert back.skeleton.channels == sk.channels
    assert quat.angle(back.rotations, m.rotations).max() < 1e-9


def test_rotation_order_completes_partial_joints():
    sk = chain_skeleton(3).with_channels((
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
        ("Xrotation",), ("Yrotation", "Zrotation"), ()))
    m = random_motion(sk, 10, np.random.default_rng(4))
    r = transform.rotation_order(m, "ZXY")
    assert r.skeleton.channels[1] == ("Zrotation", "Xrotation", "Yrotation")
    assert r.skeleton.channels[2] == ("Zrotation", "Xrotation", "Yrotation")
    assert r.skeleton.channels[3] == ()
    back = parse_bvh(format_bvh(r, precision=10))
    assert quat.angle(back.rotations, m.rotations).max() < 1e-9


@pytest.mark.parametrize("bad", ["ZXZ", "XYX", "ZZY", "AB", "", "XY"])
def test_rotation_order_errors(bad):
    m = random_motion(chain_skeleton(2), 2, np.random.default_rng(0))
    with pytest.raises(MotionError, match="Tait-Bryan"):
        transform.rotation_order(m, bad)


MIRROR_RIGS = {
    "fairmotion/01_01.bvh": [("LeftHand", "RightHand"), ("LHipJoint", "RHipJoint"),
                             ("LThumb", "RThumb")],
    "yuki-koyama-bvh11/131_01.bvh": [("lhand", "rhand"), ("LeftWrist", "RightWrist")],
    "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh": [("Hand_L", "Hand_R"),
                                                             ("UpperLeg_L", "UpperLeg_R")],
    "jaanga-cookbook/bvh-cmu-daz/16_15.bvh": [("lThigh", "rThigh"), ("leftEye", "rightEye"),
                                              ("lPinky2", "rPinky2")],
    "iclone-cmu-mocap/002_01.bvh": [("CC_Base_L_Thigh", "CC_Base_R_Thigh"),
                                    ("CC_Base_L_Eye", "CC_Base_R_Eye")],
    "20tab-bvh-python/test_freebvh.bvh": [("mixamorig:LeftHand", "mixamorig:RightHand"),
                                          ("mixamorig:LeftUpLeg", "mixamorig:RightUpLeg")],
}


@pytest.mark.parametrize("rel", sorted(MIRROR_RIGS))
def test_mirror_pairs_left_and_right(real_data, rel):
    sk = read_cached(real_file(real_data, rel)).skeleton
    pairs = mirror_pairs(sk)
    for left, right in MIRROR_RIGS[rel]:
        assert pairs[sk.joint_index(left)] == sk.joint_index(right)
        assert pairs[sk.joint_index(right)] == sk.joint_index(left)
    assert all(pairs[pairs[j]] == j for j in range(sk.n_joints))
    assert pairs[0] == 0
    # every joint whose name says left or right has a partner
    for j, name in enumerate(sk.names):
        low = name.lower()
        if ("left" in low or "right" in low) and not sk.end_sites[j]:
            assert pairs[j] != j, name


def test_mirror_twice_is_identity_on_every_real_file(real_data):
    bad = []
    for path in all_real_files(real_data):
        m = read_cached(path)
        mm = transform.mirror(m)
        twice = transform.mirror(mm)
        if not (np.array_equal(twice.rotations, m.rotations)
                and np.array_equal(twice.translations, m.translations)
                and np.array_equal(twice.skeleton.offsets, m.skeleton.offsets)):
            bad.append(path.name)
        # the mirrored world pose is the reflection of the original, left and right swapped
        pairs = np.array(mirror_pairs(m.skeleton))
        flip = np.array([-1.0, 1.0, 1.0])
        pos, mpos = world_positions(m)[::5], world_positions(mm)[::5]
        if np.abs(mpos - pos[:, pairs] * flip).max() > 1e-9 * max(1.0, np.abs(pos).max()):
            bad.append(f"{path.name}: positions")
    assert not bad, bad


def test_mirror_reflects_world_rotations(real_data):
    m = read_cached(real_file(real_data, "fairmotion/01_01.bvh")).frames(slice(0, 300, 7))
    for axis, a in (("x", 0), ("y", 1), ("z", 2)):
        mm = transform.mirror(m, axis)
        pairs = np.array(mirror_pairs(m.skeleton))
        M = np.eye(3)
        M[a, a] = -1
        R = quat.to_matrix(world_rotations(m))[:, pairs]
        assert np.abs(quat.to_matrix(world_rotations(mm)) - M @ R @ M).max() < 1e-12
    with pytest.raises(MotionError, match="mirror axis"):
        transform.mirror(m, "w")


def test_mirror_refuses_inconsistent_pairs():
    sk = chain_skeleton(3).with_names(("root", "LeftArm", "RightArm", "RightArm_End"))
    m = random_motion(sk, 2, np.random.default_rng(0))
    with pytest.raises(MotionError, match="cannot mirror"):
        transform.mirror(m)


def test_convert_applies_edits_in_order(real_data):
    m = read_cached(real_file(real_data, "pybvh/cmu_12_01_walk.bvh"))
    out = transform.convert(m, trim=FrameRange(1, 241), fps=30.0, scale_factor=2.0, mirror_axis="x",
                            order="ZXY")
    # 240 frames of 0.0083333 s last 1.99999 s: 60 frames at 30 fps (not 61)
    assert out.n_frames == 60 and out.frame_time == 1 / 30
    expected = transform.rotation_order(transform.mirror(transform.scale(
        timing.resample(m.frames(slice(1, 241)), 30.0), 2.0), "x"), "ZXY")
    assert_array_equal(out.rotations, expected.rotations)
    assert_array_equal(out.translations, expected.translations)
    assert out.skeleton.channels == expected.skeleton.channels
    assert transform.convert(m) is m
