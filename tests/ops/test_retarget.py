"""Retargeting: correspondence, stance, exact no-op, bone lengths, contacts, real rigs."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES, real_file

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.rig import RIGS, Rig
from mocapcli.core.values import BoneScale, parse_bone_scales, parse_pins
from mocapcli.errors import MocapError, MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops import retarget as rt
from mocapcli.ops.registry import operation
from mocapcli.ops.retarget.stance import offset_to
from mocapcli.ops.timing import resample

#: The issue's no-op promise (radians).
IDENTITY_TOL = 1e-9
#: Plant error allowed on contact frames (metres).
PLANT_TOL = 0.005
#: Planted-foot horizontal speed limits (m/s): median and max.
SKATE_MEDIAN, SKATE_MAX = 0.01, 0.05
#: "Never worse than the source": the synthetic samples plant their feet perfectly
#: (1e-7 m/s), so the comparison allows the IK tolerance (0.01 mm) per frame at 60 fps.
SKATE_SLACK = 1e-5 * 60
#: Angular acceleration near contact switches relative to the source's largest.
ACCEL_RATIO = 1.5
#: Bone lengths are set from the target's offsets: equal up to FK round-off.
BONE_TOL = 1e-9

SAMPLE_WALK = SAMPLES / "walk.bvh"
SAMPLE_TALL = SAMPLES / "target_tall.bvh"


def _bone_lengths(m: Motion) -> np.ndarray:
    """(T, J-1) distances from each non-root joint to its parent (FK)."""
    pos = world_positions(m)
    p = m.skeleton.parents[1:]
    return np.linalg.norm(pos[:, 1:] - pos[:, p], axis=-1)


def _check_retarget(src: Motion, res: rt.RetargetResult, target):
    """The issue's criteria for one retarget."""
    out, rep = res.motion, res.report
    tgt_sk = target.skeleton if isinstance(target, Motion) else target
    # Target skeleton, channel layout and frame time.
    assert out.skeleton.names == tgt_sk.names
    assert out.skeleton.channels == tgt_sk.channels
    if isinstance(target, Motion):
        assert out.frame_time == target.frame_time
    assert np.all(np.isfinite(out.rotations)) and np.all(np.isfinite(out.translations))
    # Bone lengths are the target's (joints without animated translation).
    fixed = ~tgt_sk.animated_translation.any(axis=1)[1:]
    assert np.abs(_bone_lengths(out)[:, fixed] - tgt_sk.bone_lengths[1:][fixed]).max() < BONE_TOL
    assert rep["max_bone_length_change"] < BONE_TOL
    # Plants held within 5 mm on every contact frame.
    assert rep["plant_error_m"]["max"] <= PLANT_TOL
    # Planted-foot skating: small, and never worse than the source's own.
    sk8 = rep["foot_skating_m_s"]
    assert sk8["output"]["median"] <= SKATE_MEDIAN
    assert sk8["output"]["max"] <= SKATE_MAX
    assert sk8["output"]["median"] <= sk8["source"]["median"] + SKATE_SLACK
    assert sk8["output"]["max"] <= sk8["source"]["max"] + SKATE_SLACK
    # No IK pop near contact switches.
    assert rep["acceleration_near_switches_ratio"] <= ACCEL_RATIO
    assert rep["contacts"]["phases"] > 0
    return out


# ------------------------------------------------------------------- no-op

def test_same_skeleton_without_constraints_returns_the_input(real_data):
    for rel in ("pybvh/cmu_12_01_walk.bvh", "bandai-namco/dataset-1/dataset-1_walk_normal_002.bvh",
                "iclone-cmu-mocap/002_01.bvh"):
        m = read_bvh(real_file(real_data, rel))
        out = rt.retarget(m, m, contacts=False).motion
        assert quat.angle(out.rotations, m.rotations).max() <= IDENTITY_TOL
        assert np.array_equal(out.translations, m.translations)
        assert out.frame_time == m.frame_time and out.skeleton.names == m.skeleton.names


def test_same_skeleton_from_the_samples_is_an_exact_no_op():
    m = read_bvh(SAMPLE_WALK)
    res = rt.retarget(m, m, contacts=False)
    assert quat.angle(res.motion.rotations, m.rotations).max() <= IDENTITY_TOL
    assert res.report["scale"] == 1.0
    assert res.report["unmapped_target"] == []


# ------------------------------------------------------------ correspondence

@pytest.mark.parametrize("rel, rig, expect", [
    ("pybvh/cmu_12_01_walk.bvh", "cmu", {"LeftUpperLeg": "LeftUpLeg", "Chest": "Spine1",
                                         "LeftShoulder": "LeftShoulder",
                                         "LeftToes": "LeftToeBase"}),
    ("yuki-koyama-bvh11/131_01.bvh", "cmu-3dsmax", {"LeftUpperLeg": "LeftHip",
                                                     "LeftUpperArm": "LeftShoulder",
                                                     "LeftHand": "LeftWrist", "Chest": "Chest2"}),
    ("jaanga-cookbook/bvh-cmu-daz/16_15.bvh", "cmu-daz", {"Hips": "hip", "LeftUpperLeg": "lThigh",
                                                          "RightLowerArm": "rForeArm"}),
    ("bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh", "bandai",
     {"Hips": "Hips", "LeftFoot": "Foot_L", "RightToes": "Toes_R"}),
    ("20tab-bvh-python/test_freebvh.bvh", "mixamo", {"Chest": "mixamorig:Spine2",
                                                     "LeftToes": "mixamorig:LeftToeBase"}),
    ("iclone-cmu-mocap/002_01.bvh", "cc3", {"Hips": "CC_Base_Hip",
                                            "LeftLowerLeg": "CC_Base_L_Calf"}),
    ("lafan1-resolved/Geno_bind.bvh", "geno", {"Chest": "Spine3", "LeftToes": "LeftToeBase"}),
    ("20tab-bvh-python/test_mocapbank.bvh", "mocapbank", {"LeftUpperArm": "LeftShoulder",
                                                          "LeftFoot": "LeftAnkle"}),
])
def test_built_in_rigs_are_recognised_and_agree_with_the_structure(real_data, rel, rig, expect):
    sk = read_bvh(real_file(real_data, rel)).skeleton
    found = Rig.from_skeleton(sk)
    assert found.family == rig
    for role, name in expect.items():
        assert sk.names[found.roles[role]] == name
    # The structural heuristic finds the same limbs without the table.
    heur = Rig.from_skeleton(sk, "heuristic")
    for role, j in found.roles.items():
        assert heur.roles.get(role) == j, role
    assert rig in RIGS


def test_auto_map_pairs_roles_and_reports_unmapped_joints(real_data):
    cmu = read_bvh(real_file(real_data, "pybvh/cmu_12_01_walk.bvh")).skeleton
    geno = read_bvh(real_file(real_data, "lafan1-resolved/Geno_bind.bvh")).skeleton
    jm = rt.joint_map(cmu, geno)
    names = jm.names(cmu, geno)
    assert names["LeftUpLeg"] == "LeftUpLeg" and names["Spine1"] == "Spine3"
    assert names["LeftToeBase"] == "LeftToeBase" and names["Head"] == "Head"
    # Two source spine joints onto four: matched by chain position, the rest reported.
    assert "Spine1" in jm.unmapped_target or "Spine2" in jm.unmapped_target
    assert "LHipJoint" in jm.unmapped_source
    assert len(set(t for _, t in jm.pairs)) == len(jm.pairs)


def test_user_map_uses_only_its_pairs_and_checks_names(real_data):
    cmu = read_bvh(real_file(real_data, "pybvh/cmu_12_01_walk.bvh")).skeleton
    band = read_bvh(real_file(real_data,
                              "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh")).skeleton
    jm = rt.joint_map(cmu, band, {"Hips": "Hips", "LeftUpLeg": "UpperLeg_L", "Head": None})
    assert jm.names(cmu, band) == {"Hips": "Hips", "LeftUpLeg": "UpperLeg_L"}
    with pytest.raises(MotionError, match="target has no joint 'Nope'"):
        rt.joint_map(cmu, band, {"Hips": "Nope"})
    with pytest.raises(MotionError, match="source has no joint"):
        rt.joint_map(cmu, band, {"Nope": "Hips"})
    with pytest.raises(MotionError, match="mapped from both"):
        rt.joint_map(cmu, band, {"Hips": "Hips", "Spine": "Hips"})


# ---------------------------------------------------------------- the stance

def test_stance_puts_bones_in_the_canonical_directions(real_data):
    for rel in ("pybvh/cmu_12_01_walk.bvh", "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh",
                "20tab-bvh-python/test_mocapbank.bvh", "iclone-cmu-mocap/002_01.bvh"):
        m = read_bvh(real_file(real_data, rel))
        sk = m.skeleton
        rig = Rig.from_skeleton(sk)
        W = rt.stance(sk, rig, "y", foot_pitch=0.3, first_frame=m.rotations[0])
        r = rig.roles

        def bone(j, c, W=W, sk=sk):
            return quat.mul_vec(W[j], offset_to(sk, j, c))

        for S, d in (("Left", [1, 0, 0]), ("Right", [-1, 0, 0])):
            for a, b in (("UpperArm", "LowerArm"), ("LowerArm", "Hand")):
                v = bone(r[S + a], r[S + b])
                assert np.allclose(v / np.linalg.norm(v), d, atol=1e-9), (rel, S, a)
            v = bone(r[S + "UpperLeg"], r[S + "LowerLeg"])
            assert np.allclose(v / np.linalg.norm(v), [0, -1, 0], atol=1e-9)
        # The hips' left-right line is along +X.
        lh, rh = r["LeftUpperLeg"], r["RightUpperLeg"]
        v = quat.mul_vec(W[r["Hips"]], offset_to(sk, r["Hips"], lh)
                         - offset_to(sk, r["Hips"], rh))
        assert np.allclose(v / np.linalg.norm(v), [1, 0, 0], atol=1e-9)


# -------------------------------------------------------------- real retargets

PAIRS = [
    ("pybvh/cmu_12_01_walk.bvh", "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh"),
    ("bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh", "pybvh/cmu_12_01_walk.bvh"),
    ("pybvh/cmu_12_01_walk.bvh", "20tab-bvh-python/test_freebvh.bvh"),
    ("pybvh/cmu_12_01_walk.bvh", "lafan1-resolved/Geno_bind.bvh"),
    ("bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh", "iclone-cmu-mocap/002_01.bvh"),
]


@pytest.mark.parametrize("src_rel, tgt_rel", PAIRS)
def test_real_retargets_meet_the_contact_and_smoothness_criteria(real_data, src_rel, tgt_rel):
    src = read_bvh(real_file(real_data, src_rel))
    if src_rel.startswith("pybvh/"):
        src = src.frames(slice(1, None))        # frame 0 is the converter's T-pose
    tgt = read_bvh(real_file(real_data, tgt_rel))
    if tgt_rel.startswith("pybvh/"):
        tgt = tgt.frames(slice(1, None))
    res = rt.retarget(src, tgt)
    out = _check_retarget(src, res, tgt)
    # The source was resampled to the target's rate.
    assert out.n_frames == resample(src, 1.0 / tgt.frame_time).n_frames
    assert res.report["rigs"]["source"] != "heuristic" and res.report["rigs"]["target"] != \
        "heuristic"


def test_the_sample_walk_onto_the_tall_sample():
    src, tgt = read_bvh(SAMPLE_WALK), read_bvh(SAMPLE_TALL)
    res = rt.retarget(src, tgt)
    _check_retarget(src, res, tgt)
    assert res.report["rigs"]["target"] == "mixamo"
    assert res.report["scale"] > 1.0          # a taller character walks further


def test_bone_orientations_follow_the_source_in_world_space(real_data):
    # Without contacts, each mapped limb bone points the way the source's does.
    src = read_bvh(real_file(real_data, "pybvh/cmu_12_01_walk.bvh")).frames(slice(1, 121))
    tgt = read_bvh(real_file(real_data, "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh"))
    res = rt.retarget(src, tgt, contacts=False)
    s2 = resample(src, 1.0 / tgt.frame_time)
    ps, pt = world_positions(s2), world_positions(res.motion)
    sr, tr = Rig.from_skeleton(s2.skeleton), Rig.from_skeleton(tgt.skeleton)
    for S in ("Left", "Right"):
        for a, b in (("UpperLeg", "LowerLeg"), ("LowerLeg", "Foot"), ("UpperArm", "LowerArm"),
                     ("LowerArm", "Hand")):
            vs = ps[:, sr.roles[S + b]] - ps[:, sr.roles[S + a]]
            vt = pt[:, tr.roles[S + b]] - pt[:, tr.roles[S + a]]
            cos = np.sum(vs * vt, axis=1) / np.linalg.norm(vs, axis=1) / np.linalg.norm(vt, axis=1)
            assert cos.min() > 1 - 1e-9, (S, a)


# ------------------------------------------------------------ options

def test_scale_bones_lengthens_the_legs_and_keeps_the_plants():
    src = read_bvh(SAMPLE_WALK)
    res = rt.retarget(src, scale_bones=parse_bone_scales({"*UpLeg": 1.3, "*Leg": 1.3}))
    out = res.motion
    sk = src.skeleton
    for name in ("LeftLeg", "LeftFoot", "RightLeg", "RightFoot"):
        j = sk.joint_index(name)
        assert out.skeleton.bone_lengths[j] == pytest.approx(1.3 * sk.bone_lengths[j])
    assert res.report["scale"] == pytest.approx(1.3)
    _check_retarget(src, res, out.skeleton)
    assert out.frame_time == src.frame_time


def test_pins_hold_a_joint_over_a_range():
    src, tgt = read_bvh(SAMPLE_WALK), read_bvh(SAMPLE_TALL)
    res = rt.retarget(src, tgt, pins=parse_pins(["mixamorig:LeftHand:40-80"]))
    pos = world_positions(res.motion)
    j = res.motion.skeleton.joint_index("mixamorig:LeftHand")
    drift = np.linalg.norm(pos[40:81, j] - pos[40, j], axis=1).max()
    assert drift * 0.01 < 1e-3                      # cm file: under a millimetre
    # A source joint name works too, through the map.
    rt.retarget(src, tgt, pins=parse_pins(["LeftHand:10-20"]), contacts=False)


def test_no_contacts_is_pure_rotation_transfer():
    src, tgt = read_bvh(SAMPLE_WALK), read_bvh(SAMPLE_TALL)
    res = rt.retarget(src, tgt, contacts=False)
    assert res.ik is None and res.report["contacts"] == {"used": False}


@pytest.mark.parametrize("kwargs, message", [
    ({}, "give a target skeleton"),
    ({"to": "x", "scale_bones": {"*": 2}}, "not both"),
    ({"scale_bones": {"Nope": 2.0}}, "no joint matches"),
    ({"scale_bones": {"Hips": -1}}, "must be positive"),
    ({"scale_bones": "Hips"}, "JOINT=FACTOR"),
    ({"scale_bones": {"Hips": 1.1}, "pins": ["Hips:5-999999"]}, "outside"),
    ({"scale_bones": {"Hips": 1.1}, "pins": ["Nope"]}, "no target joint"),
    ({"scale_bones": {"Hips": 1.1}, "blend": -1.0}, "blend"),
    ({"scale_bones": {"Hips": 1.1}, "joint_map": "fuzzy"}, "joint map must be"),
])
def test_bad_options_raise_motion_errors(kwargs, message):
    """User values go through the declaration's parsing, as both front ends do."""
    src = read_bvh(SAMPLE_WALK)
    op = operation("retarget-ik")
    with pytest.raises(MocapError, match=message):
        typed = {k: op.param(k).parse(v) if op.param(k).kind == "data" else v
                 for k, v in kwargs.items()}
        rt.retarget(src, **typed)


def test_parse_pins_and_scale_bones():
    assert [p.resolve(10) for p in parse_pins(["LeftHand", "RightFoot:3-9", "Hips:-4"])] == [
        ("LeftHand", 0, 9), ("RightFoot", 3, 9), ("Hips", 0, 4)]
    assert parse_bone_scales(["a=1.5,b=2", "c=0.5"]) == (
        BoneScale("a", 1.5), BoneScale("b", 2.0), BoneScale("c", 0.5))


def test_angular_acceleration_of_a_constant_spin_is_zero():
    src = read_bvh(SAMPLE_WALK)
    T = 30
    spin = quat.from_axis_angle([0, 1, 0], np.linspace(0, 1, T))
    rot = np.broadcast_to(quat.identity(), (T, src.n_joints, 4)).copy()
    rot[:, 0] = spin
    m = Motion.from_rotations(src.skeleton, rot, src.frame_time)
    assert rt.angular_acceleration(m).max() < 1e-6


def test_a_skeleton_target_takes_the_source_units_unless_given():
    src, tgt = read_bvh(SAMPLE_WALK), read_bvh(SAMPLE_TALL).skeleton
    res = rt.retarget(src, tgt, units=0.0254, contacts=False)
    assert res.report["target_units"]["metres_per_unit"] == 0.0254
    assert res.report["target_units"]["unit_source"] == "guessed"
    res = rt.retarget(src, tgt, target_units="mm", target_up="z", contacts=False)
    assert res.report["target_units"]["metres_per_unit"] == 0.001
    assert res.report["target_units"]["up"] == "z"
    with pytest.raises(MotionError, match="unknown unit 'parsec'"):
        rt.retarget(src, tgt, target_units="parsec", contacts=False)
