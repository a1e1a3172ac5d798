"""The retarget measures (tests/retarget_measures.py) read what they claim, and the
stance pieces that fixed issue 14's Bandai defects do what they say."""

from __future__ import annotations

import numpy as np
import pytest
import retarget_measures as measures
from conftest import SAMPLES, real_file

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.rig import Rig
from mocapcli.core.units import resolve_units
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.retarget.options import scale_bones_skeleton
from mocapcli.ops.retarget.plants import lift_feet
from mocapcli.ops.retarget.stance import flat_feet, offset_to, side_line, stance

#: A rigid turn of the whole clip moves an angle measure by the turn, up to how far the
#: measured line is from the plane of the turn (degrees).
TURN_TOL_DEG = 0.5
#: Bandai's shoulder offsets differ from an exact mirror by 0.0003 cm in 9.96.
BANDAI_OFFSET_TOL = 1e-4
#: The sample walk (cm) pushed this far through the floor.
SINK_CM = 5.0
#: A lifted foot point ends at most this far below the floor (cm): round-off.
LIFT_TOL_CM = 1e-6

BANDAI = "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh"


def _walk() -> Motion:
    return read_bvh(SAMPLES / "walk.bvh")


def _turned(m: Motion, axis, degrees: float) -> Motion:
    """``m`` with its root turned about ``axis`` through the world origin."""
    q = quat.from_axis_angle(np.asarray(axis, float), np.radians(degrees))
    rot, trans = m.rotations.copy(), m.translations.copy()
    rot[:, 0] = quat.mul(q, rot[:, 0])
    trans[:, 0] = quat.mul_vec(q, trans[:, 0])
    return Motion(m.skeleton, rot, trans, m.frame_time)


def test_toe_asymmetry_compares_the_sides_on_their_own_plants():
    inc = np.array([[10.0, 99.0], [12.0, 40.0], [99.0, 40.0], [11.0, 42.0]])
    plants = np.array([[True, False], [True, True], [False, True], [True, True]])
    # Medians 11 (left) and 40 (right); the 99s are off their side's plants.
    assert measures.toe_asymmetry(inc, plants) == pytest.approx(29.0)
    assert measures.toe_asymmetry(inc, plants & np.array([True, False])) == 0.0


def test_toe_inclination_follows_a_turn_about_the_left_axis():
    m = _walk()
    # Turning the body about +X (its left) by -20 degrees lifts its front (+Z) and so
    # its toes by 20 degrees: 20 degrees less below horizontal.
    before = measures.toe_inclination(m, "y")
    after = measures.toe_inclination(_turned(m, [1, 0, 0], -20.0), "y")
    flat = np.abs(before) < 30          # far from vertical, where elevation is additive
    assert flat.any()
    assert np.abs((after - before)[flat] + 20.0).max() < TURN_TOL_DEG


def test_shoulder_tilt_and_facing_follow_turns_about_forward_and_up():
    m = _walk()
    tilt = measures.shoulder_tilt(m, "y")
    rolled = measures.shoulder_tilt(_turned(m, [0, 0, 1], 10.0), "y")
    # A turn about +Z (forward) by +10 degrees raises the left shoulder.
    assert np.abs(rolled - tilt - 10.0).max() < TURN_TOL_DEG
    face = measures.facing(m, "y")
    turned = measures.facing(_turned(m, [0, 1, 0], 30.0), "y")
    assert np.degrees(np.abs(measures.angle_difference(turned, face) - np.radians(30.0))
                      ).max() < 1e-9


def test_arm_ratio_reads_a_longer_right_collar():
    m = _walk()
    assert np.abs(measures.arm_ratio(m) - 1.0).max() < 0.05
    # The collar bone into the right upper arm, 1.5 times as long.
    long_right = scale_bones_skeleton(m.skeleton, {"RightShoulder": 1.5})
    trans = np.broadcast_to(long_right.offsets, m.translations.shape).copy()
    trans[:, 0] = m.translations[:, 0]
    r = measures.arm_ratio(Motion(long_right, m.rotations, trans, m.frame_time))
    assert r.mean() > 1.2


def test_penetration_is_the_depth_below_the_given_floor():
    m = _walk()
    floor = measures.floor_height(m, "y")
    assert measures.penetration(m, "y", floor, 0.01) < 0.001
    trans = m.translations.copy()
    trans[:, 0, 1] -= SINK_CM
    sunk = Motion(m.skeleton, m.rotations, trans, m.frame_time)
    depth = measures.penetration(sunk, "y", floor, 0.01)
    assert depth == pytest.approx(SINK_CM / 100 + measures.penetration(m, "y", floor, 0.01),
                                  abs=1e-9)


def test_compare_needs_the_source_at_the_output_times():
    m = _walk()
    with pytest.raises(ValueError, match="same|output's frame times"):
        measures.compare(m, "y", 0.0, 0.01, m.frames(slice(0, 10)), "y", 0.0, 0.01,
                         np.zeros((m.n_frames, 2), bool))


def test_bandai_chest_line_is_measured_at_the_shoulders(real_data):
    sk = read_bvh(real_file(real_data, BANDAI)).skeleton
    r = Rig.from_skeleton(sk).roles
    chest, left, right = r["Chest"], r["LeftUpperArm"], r["RightUpperArm"]
    line = side_line(sk, chest, left, right)
    # Bandai's shoulders sit +-4.98 cm along the chest's local Z; the upper-arm joints
    # at rest (arms along the spine, left up, right down) tilt that line by 47 deg.
    assert np.allclose(line / np.linalg.norm(line), [0, 0, 1], atol=BANDAI_OFFSET_TOL)
    through_arms = offset_to(sk, chest, left) - offset_to(sk, chest, right)
    tilt = np.degrees(np.arccos(through_arms[2] / np.linalg.norm(through_arms)))
    assert tilt > 40


def test_bandai_stance_feet_roll_alike_and_toes_lie_flat(real_data):
    m = read_bvh(real_file(real_data, BANDAI))
    sk, rig, u = m.skeleton, Rig.from_skeleton(m.skeleton), resolve_units(m)
    flat = flat_feet(m, sk, rig, u)
    assert set(flat.toes) == {rig.roles["LeftToes"], rig.roles["RightToes"]}
    W = stance(sk, rig, "y", foot_pitch=flat.pitch, first_frame=m.rotations[0], flat=flat)
    # Each foot's left axis (from its flat-foot frames) lies along the body's left, +X.
    for S in ("Left", "Right"):
        foot = rig.roles[S + "Foot"]
        left = quat.mul_vec(W[foot], flat.lateral[foot])
        left = left - left[2] * np.array([0, 0, 1.0])   # its part across the foot
        assert np.allclose(left / np.linalg.norm(left), [1, 0, 0], atol=0.05), S


def test_lift_feet_puts_every_foot_point_on_or_above_the_floor():
    m = _walk()
    rig = Rig.from_skeleton(m.skeleton)
    trans = m.translations.copy()
    trans[:, 0, 1] -= 1.0        # a centimetre down: the toes and tips dip under
    sunk = Motion(m.skeleton, m.rotations, trans, m.frame_time)
    u = resolve_units(m)
    floor = measures.floor_height(m, "y")
    assert measures.lowest_foot_point(sunk, "y").min() < floor - 0.5
    lifted = lift_feet(sunk, rig, floor, u)
    below_ankle = [j for j in measures.foot_points(m) if j not in {f.ankle for f in rig.feet}]
    h = world_positions(lifted)[:, below_ankle, 1]
    # Points the ankles' own height allows are lifted onto the floor; no joint moves
    # that is not below an ankle.
    ankles_low = world_positions(lifted)[:, [f.ankle for f in rig.feet], 1].min(axis=1)
    ok = ankles_low > floor
    assert h[ok].min() >= floor - LIFT_TOL_CM
    moved = np.flatnonzero(quat.angle(lifted.rotations, sunk.rotations).max(axis=0) > 0)
    assert set(moved) <= set(measures.foot_points(m))
