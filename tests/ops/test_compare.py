"""compare.diff: per-joint rotation and position differences and their worst frames."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import real_file
from strategies import read_cached

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.ops import timing
from mocapcli.ops.compare import diff


@pytest.fixture(scope="module")
def walk(real_data):
    return read_cached(real_file(real_data, "pybvh/cmu_12_01_walk.bvh"))


def perturb(m: Motion, joint: str, frame: int, degrees: float) -> Motion:
    j = m.skeleton.joint_index(joint)
    rot = np.array(m.rotations)
    kick = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(degrees))
    rot[frame, j] = quat.mul(rot[frame, j], kick)
    return m.replace(rotations=rot)


def reorder(m: Motion, order: list[int]) -> Motion:
    """The same motion with its joints stored in another topological order."""
    sk = m.skeleton
    new_index = np.empty(sk.n_joints, dtype=int)
    new_index[order] = np.arange(sk.n_joints)
    parents = [-1 if sk.parents[j] < 0 else int(new_index[sk.parents[j]]) for j in order]
    nsk = Skeleton(tuple(sk.names[j] for j in order), parents, sk.offsets[order],
                   tuple(sk.channels[j] for j in order), sk.end_sites[order])
    return Motion(nsk, m.rotations[:, order], m.translations[:, order], m.frame_time)


def test_identical_is_zero(walk):
    d = diff(walk, walk)
    assert d.comparable and not d.problems
    assert d.max_rotation_deg == 0.0 and d.max_position == 0.0
    assert d.within(0.0, 0.0)
    assert len(d.joints) == walk.n_joints
    # sign flips of quaternions are not differences
    flipped = walk.replace(rotations=-walk.rotations)
    assert diff(walk, flipped).max_rotation_deg < 1e-12


def test_perturbation_found_at_the_right_joint_and_frame(walk):
    m2 = perturb(walk, "LeftForeArm", 123, 2.5)
    d = diff(walk, m2)
    worst_rot, worst_pos = d.worst()
    assert worst_rot.name == "LeftForeArm" and worst_rot.rotation_frame == 123
    assert worst_rot.max_rotation_deg == pytest.approx(2.5, abs=1e-9)
    by_name = {j.name: j for j in d.joints}
    # only that joint's local rotation changed ...
    assert all(j.max_rotation_deg < 1e-12 for j in d.joints if j.name != "LeftForeArm")
    # ... which moves it descendants in the world, at that frame, and nothing else
    moved = {j.name for j in d.joints if j.max_position > 1e-12}
    sk = walk.skeleton
    below = {sk.names[k] for k in sk.descendants("LeftForeArm")} - {"LeftForeArm"}
    assert moved == below
    assert by_name["LeftHand"].position_frame == 123
    expected = np.linalg.norm(world_positions(m2) - world_positions(walk), axis=-1).max()
    assert d.max_position == pytest.approx(expected)
    assert not d.within(2.4, 1.0) and d.within(2.6, 1.0)
    assert not d.within(2.6, 0.5 * d.max_position)


def test_joint_order_does_not_matter(walk):
    sk = walk.skeleton
    # move the right leg's subtree (and its End Site) behind everything else
    right = list(sk.descendants("RHipJoint"))
    order = [j for j in range(sk.n_joints) if j not in right] + right
    other = reorder(walk, order)
    assert other.skeleton.names != sk.names
    d = diff(walk, other)
    assert d.comparable and d.max_rotation_deg < 1e-12 and d.max_position < 1e-12
    d = diff(walk, reorder(perturb(walk, "RightFoot", 40, 1.0), order))
    wr, _ = d.worst()
    assert (wr.name, wr.rotation_frame) == ("RightFoot", 40)


def test_mismatches_are_reported(walk):
    short = timing.trim(walk, 0, 100)
    d = diff(walk, short)
    assert not d.comparable and d.problems == (f"frame counts differ: {walk.n_frames} vs 100",)
    assert not d.within(1e9, 1e9) and d.joints == ()
    renamed = walk.replace(skeleton=walk.skeleton.with_names(
        ("Pelvis",) + walk.skeleton.names[1:]))
    d = diff(walk, renamed)
    assert not d.comparable and "skeletons differ" in d.problems[0] and "Pelvis" in d.problems[0]
    slower = walk.replace(frame_time=0.01)
    d = diff(walk, slower)
    assert d.comparable and d.problems == ("frame times differ: 0.0083333 vs 0.01",)
    assert d.max_rotation_deg == 0 and not d.within(1.0, 1.0)
    # same names, other tree
    sk = walk.skeleton
    j = sk.joint_index("LeftHand")
    parents = np.array(sk.parents)
    parents[j] = sk.joint_index("LeftArm")
    retree = Skeleton(sk.names, parents, sk.offsets, sk.channels, sk.end_sites)
    d = diff(walk, Motion(retree, walk.rotations, walk.translations, walk.frame_time))
    assert not d.comparable and "different tree" in d.problems[0]


def test_to_dict(walk):
    d = diff(walk, perturb(walk, "Head", 5, 1.0))
    doc = d.to_dict(0.5, 0.1)
    assert doc["within"] is False and doc["tol_deg"] == 0.5
    assert doc["max_rotation_deg"] == pytest.approx(1.0)
    assert {j["name"] for j in doc["joints"]} == set(walk.skeleton.names)
    assert set(doc["joints"][0]) == {"name", "max_rotation_deg", "rotation_frame",
                                     "max_position", "position_frame"}
    assert "within" not in d.to_dict()
    empty = walk.frames(slice(0, 0))
    assert diff(empty, empty).within(0, 0)
