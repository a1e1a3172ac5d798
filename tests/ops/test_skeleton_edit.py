"""Skeleton edits: removed joints, rerooting, rest poses, renames, End Sites, unify.

Each edit keeps the animation: the world positions of every kept joint equal the
input's up to round-off. Real clips are cropped to keep the tests short.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import chain_skeleton, random_motion, real_file

from mocapcli.core import quat
from mocapcli.core.kinematics import forward, world_positions
from mocapcli.core.rig import humanoid_rig
from mocapcli.core.units import UP_AXES
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops import skeleton_edit
from mocapcli.ops.graph.build import graph_build
from mocapcli.ops.registry import OPERATION_MODULES, operation
from mocapcli.ops.skeleton_edit import STAGES, skeleton
from mocapcli.ops.skeleton_edit.endsites import add_end_sites
from mocapcli.ops.skeleton_edit.remove import keep_joints, remove_joints
from mocapcli.ops.skeleton_edit.rename import merge_renames, parse_renames, rename_joints
from mocapcli.ops.skeleton_edit.reroot import reroot
from mocapcli.ops.skeleton_edit.restpose import rest_pose
from mocapcli.ops.skeleton_edit.unify import unify
from mocapcli.samples import walk

#: World positions kept by an edit: the round-off of a few quaternion products on
#: lengths of a few hundred units (the brief's bound; measured about 1e-13).
WORLD_TOL = 1e-9
#: Directions of a T-pose's bones: exact up to the same round-off.
DIRECTION_TOL = 1e-9
#: The hips' bone to the spine is up within this (a rig's hip line is square to it
#: within a few thousandths of a degree; measured 3e-6).
HIPS_UP_TOL = 1e-4
#: Blender stores bone heads and tails in float32: its directions agree to about 1e-7.
BLENDER_DIRECTION_TOL = 1e-5

CMU = "pybvh/cmu_12_01_walk.bvh"
BANDAI = "bandai-namco/dataset-2/dataset-2_run_normal_003.bvh"
LAFAN = "lafan1-resolved/Geno_bind.bvh"
MIXAMO = "20tab-bvh-python/test_freebvh.bvh"
#: Seven CMU joints: the hip and back helpers, a neck joint, fingers and thumbs.
CMU_REMOVED = ("LHipJoint", "RHipJoint", "LowerBack", "Neck", "LeftFingerBase", "LThumb",
               "RightHandIndex1")
#: Frames of a real clip the tests use.
CROP = slice(0, 120)


def _clip(real_data, relative, crop=CROP):
    return read_bvh(str(real_file(real_data, relative))).frames(crop)


def _kept_error(before, after) -> float:
    """Largest world-position difference of the joints ``after`` kept (by name)."""
    idx = [before.skeleton.joint_index(n) for n in after.skeleton.names]
    return float(np.abs(world_positions(after) - world_positions(before)[:, idx]).max())


def _rest_positions(sk):
    return forward(sk.parents, quat.identity((sk.n_joints,)), sk.offsets)[1]


# ------------------------------------------------------------------- the composition
def test_every_edit_is_a_registered_operation_and_a_stage():
    for stage in STAGES:
        assert stage.op in OPERATION_MODULES and operation(stage.op).name == stage.op
    names = [p.name for p in operation("skeleton").params]
    assert {"remove", "keep_only", "reroot", "rest_pose", "rename", "add_end_sites",
            "like"} <= set(names)
    assert len(names) == len(set(names))


def test_the_order_is_fixed_whatever_the_options_order():
    m = walk()
    a = skeleton(m, rename={"Hips": "pelvis"}, rest_pose="tpose", remove=["Spine"])
    b = skeleton(m, remove=["Spine"], rest_pose="tpose", rename={"Hips": "pelvis"})
    assert a.report["order"] == b.report["order"] == ["remove-joints", "rest-pose",
                                                      "rename-joints"]
    assert np.array_equal(a.motion.rotations, b.motion.rotations)
    # Edits name joints as the input does: Spine is removed before Hips is renamed.
    assert a.motion.skeleton.names[0] == "pelvis" and "Spine" not in a.motion.skeleton.names
    with pytest.raises(MotionError, match="unknown option 'wobble'"):
        skeleton(m, wobble=True)


def test_the_stage_table_is_the_one_clean_uses():
    from mocapcli.ops import clean, compose
    assert skeleton_edit.Stage is compose.Stage is clean.Stage


# ------------------------------------------------------------------------ remove
def test_removing_seven_cmu_joints_keeps_every_kept_joint_in_place(real_data):
    m = _clip(real_data, CMU)
    out = remove_joints(m, CMU_REMOVED)
    sk = out.motion.skeleton
    assert not set(CMU_REMOVED) & set(sk.names)
    assert sk.n_joints == m.n_joints - 9            # and the two End Sites below them
    assert _kept_error(m, out.motion) <= WORLD_TOL
    # LowerBack and Neck turn: Spine and Neck1 need position channels; LHipJoint and
    # RHipJoint never turn in this clip, so the legs need none.
    assert {"Spine", "Neck1"} <= set(out.report["position_channels_added"])
    assert sk.position_axes(sk.joint_index("LeftUpLeg")) == ()


def test_removing_helpers_that_turn_still_keeps_positions():
    rng = np.random.default_rng(7)
    sk = chain_skeleton(5)
    m = random_motion(sk, 40, rng)
    out = remove_joints(m, ["j1", "j3"])
    assert out.motion.skeleton.names == ("j0", "j2", "j4", "j4_End")
    assert _kept_error(m, out.motion) <= WORLD_TOL
    assert out.report["position_channels_added"] == ["j2", "j4"]


def test_keep_only_keeps_the_listed_joints_and_their_end_sites(real_data):
    m = _clip(real_data, CMU)
    keep = ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "Spine1", "Head")
    out = keep_joints(m, keep)
    assert out.motion.skeleton.names == ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "Spine1",
                                         "Head", "Head_End")
    assert _kept_error(m, out.motion) <= WORLD_TOL
    with pytest.raises(MotionError, match="the root 'Hips' must be kept"):
        keep_joints(m, ["Spine1"])


def test_unknown_joints_and_the_root_are_refused_with_close_names():
    m = walk()
    with pytest.raises(MotionError, match=r"remove: no joint 'LeftFot' \(did you mean "
                                          r"'LeftFoot'"):
        remove_joints(m, ["LeftFot"])
    with pytest.raises(MotionError, match="cannot remove the root 'Hips'"):
        remove_joints(m, ["Hips"])


# ------------------------------------------------------------------------ reroot
def test_reroot_where_the_reversed_bones_do_not_turn():
    rng = np.random.default_rng(11)
    sk = chain_skeleton(5)
    m = random_motion(sk, 30, rng)
    rot = m.rotations.copy()
    rot[:, 1:3] = rot[:1, 1:3]          # j1 and j2 keep one rotation: a rigid carrier
    m = m.replace(rotations=rot)
    out = reroot(m, "j2").motion
    assert out.skeleton.names[0] == "j2"
    assert out.skeleton.parents.tolist() == [-1, 0, 1, 0, 3, 4]   # j1, j0 | j3, j4, End
    assert _kept_error(m, out) <= WORLD_TOL
    assert out.skeleton.position_axes(0) == (0, 1, 2)
    assert all(out.skeleton.position_axes(j) == () for j in range(1, out.n_joints))


def test_reroot_is_refused_where_a_reversed_bone_turns(real_data):
    m = _clip(real_data, CMU)
    with pytest.raises(MotionError, match=r"reroot: 'LeftLeg' is not a well-defined root: the "
                                          r"bone from 'LHipJoint' to 'LeftUpLeg' turns"):
        reroot(m, "LeftLeg")
    with pytest.raises(MotionError, match="End Site"):
        reroot(m, "Head_End")


# --------------------------------------------------------------------- rest pose
def _assert_tpose(sk, up: str) -> None:
    """Arms out to the sides, legs down, spine up (Y up: left is +X)."""
    rig = humanoid_rig(sk)
    P = _rest_positions(sk)
    u = np.zeros(3)
    u[UP_AXES[up]] = 1.0
    left = np.array([1.0, 0.0, 0.0])

    def direction(a, b):
        a, b = (rig.roles[r] if isinstance(r, str) else r for r in (a, b))
        v = P[b] - P[a]
        return v / np.linalg.norm(v)

    for side, d in (("Left", left), ("Right", -left)):
        assert np.abs(direction(side + "UpperArm", side + "LowerArm") - d).max() <= DIRECTION_TOL
        assert np.abs(direction(side + "LowerArm", side + "Hand") - d).max() <= DIRECTION_TOL
        assert np.abs(direction(side + "UpperLeg", side + "LowerLeg") + u).max() <= DIRECTION_TOL
        assert np.abs(direction(side + "LowerLeg", side + "Foot") + u).max() <= DIRECTION_TOL
    spine = [rig.roles["Hips"], *rig.spine]
    for k, (a, b) in enumerate(zip(spine, spine[1:], strict=False)):
        if np.linalg.norm(P[b] - P[a]) < 1e-9:   # CMU's LowerBack sits on the hips
            continue
        # The hips level their left-right line first; their bone to the spine is then
        # up as far as it is square to that line.
        tol = HIPS_UP_TOL if k == 0 else DIRECTION_TOL
        assert np.abs(direction(a, b) - u).max() <= tol


@pytest.mark.parametrize("relative", [CMU, BANDAI, LAFAN, MIXAMO])
def test_tpose_rest_keeps_world_positions(real_data, relative):
    m = _clip(real_data, relative)
    out = rest_pose(m, "tpose").motion
    assert _kept_error(m, out) <= WORLD_TOL
    assert out.skeleton.names == m.skeleton.names
    _assert_tpose(out.skeleton, "y")


def test_the_input_rest_poses_are_not_tposes(real_data):
    """The check above can fail: Bandai's rest (bones along local +X) is no T-pose."""
    with pytest.raises(AssertionError):
        _assert_tpose(_clip(real_data, BANDAI).skeleton, "y")


def test_tpose_with_z_up():
    m = walk()
    z_up = quat.from_axis_angle([1.0, 0.0, 0.0], np.pi / 2)
    rot = m.rotations.copy()
    rot[:, 0] = quat.mul(z_up, rot[:, 0])
    tr = m.translations.copy()
    tr[:, 0] = quat.mul_vec(z_up, tr[:, 0])
    m = m.replace(rotations=rot, translations=tr)
    out = rest_pose(m, "tpose", up="z").motion
    assert _kept_error(m, out) <= WORLD_TOL
    _assert_tpose(out.skeleton, "z")


def test_rest_pose_at_a_frame_makes_that_frame_the_rest(real_data):
    m = _clip(real_data, BANDAI)
    out = rest_pose(m, 30).motion
    assert _kept_error(m, out) <= WORLD_TOL
    turning = [j for j in range(out.n_joints) if out.skeleton.rotation_order(j)]
    assert float(quat.angle(quat.identity(), out.rotations[30, turning]).max()) <= 1e-7


def test_rest_pose_of_another_file_on_the_same_skeleton(real_data):
    m = _clip(real_data, CMU)
    tposed = rest_pose(m, "tpose").motion
    out = rest_pose(m, like=tposed.skeleton).motion
    assert _kept_error(m, out) <= WORLD_TOL
    a, b = out.skeleton.offsets, tposed.skeleton.offsets
    long = np.linalg.norm(b, axis=-1) > 1e-6
    cos = np.einsum("ij,ij->i", a[long], b[long]) / (np.linalg.norm(a[long], axis=-1)
                                                   * np.linalg.norm(b[long], axis=-1))
    assert np.abs(cos - 1).max() <= DIRECTION_TOL
    with pytest.raises(MotionError, match="the rest file is on another skeleton"):
        rest_pose(m, like=_clip(real_data, BANDAI).skeleton)


# ---------------------------------------------------------- rename and End Sites
def test_rename_by_map_and_pairs():
    m = walk()
    names = merge_renames({"Hips": "pelvis"}, ["Head=head"])
    out = rename_joints(m, names)
    assert out.skeleton.names[0] == "pelvis" and "head" in out.skeleton.names
    assert np.array_equal(out.rotations, m.rotations)
    assert parse_renames("Spine=spine_01") == {"Spine": "spine_01"}
    with pytest.raises(MotionError, match="would both be named 'Spine'"):
        rename_joints(m, {"Chest": "Spine"})
    with pytest.raises(MotionError, match=r"no joint 'Hipz' \(did you mean 'Hips'"):
        rename_joints(m, {"Hipz": "x"})


def test_end_sites_continue_the_leaf_bone():
    m = remove_joints(walk(), ["LeftHand", "RightToeBase"]).motion
    out = add_end_sites(m, length=0.25)
    assert out.report["added"] == ["LeftForeArm_End", "RightFoot_End"]
    sk = out.motion.skeleton
    for leaf in ("LeftForeArm", "RightFoot"):
        j, e = sk.joint_index(leaf), sk.joint_index(leaf + "_End")
        assert sk.end_sites[e] and sk.parents[e] == j
        assert np.allclose(sk.offsets[e], 0.25 * sk.offsets[j], rtol=0, atol=1e-12)
    idx = [sk.joint_index(n) for n in m.skeleton.names]
    assert np.array_equal(world_positions(out.motion)[:, idx], world_positions(m))


# ---------------------------------------------------------------------- unify
def test_unify_puts_bandai_and_cmu_on_one_skeleton_graph_build_accepts(real_data):
    cmu = _clip(real_data, CMU, slice(0, 240))
    bandai = _clip(real_data, BANDAI, slice(0, 60))
    with pytest.raises(MotionError, match="on different skeletons"):
        graph_build({"cmu": cmu, "bandai": bandai}, threshold=0.5)
    on_cmu = unify(bandai, cmu).motion
    assert on_cmu.skeleton is cmu.skeleton and on_cmu.frame_time == cmu.frame_time
    built = graph_build({"cmu": cmu, "bandai": on_cmu}, threshold=0.5)
    assert built.graph.n_nodes > 0
    assert unify(cmu, cmu).report["retargeted"] is False
