"""Foot contacts: phases from height and speed, hysteresis, durations, units, real data."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import real_file

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops import contacts
from mocapcli.ops.contacts import contact_points, detect, plant_errors, skating
from mocapcli.ops.transform import scale

#: Plant positions are means of exactly stationary samples: exact up to round-off.
ROUNDOFF = 1e-9


def _feet_skeleton() -> Skeleton:
    """Hips (6 channels) with two legs down to a foot and a toe, in centimetres."""
    names = ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "LeftToe_End",
             "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "RightToe_End")
    parents = [-1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9]
    offsets = [[0, 0, 0], [10, 0, 0], [0, -45, 0], [0, -45, 0], [0, -8, 14], [0, 0, 6],
               [-10, 0, 0], [0, -45, 0], [0, -45, 0], [0, -8, 14], [0, 0, 6]]
    rot = ("Zrotation", "Xrotation", "Yrotation")
    ch = [("Xposition", "Yposition", "Zposition") + rot] + [rot] * 4 + [()] + [rot] * 4 + [()]
    ends = [False] * 5 + [True] + [False] * 4 + [True]
    return Skeleton(names, parents, offsets, ch, ends)


def _stepper(T: int = 120, fps: float = 60.0, stance=((10, 40), (70, 100))):
    """Hips glide forward; the whole body is rigid, so the feet move with the hips, except
    that during ``stance`` windows the hips stop and drop the feet onto the ground."""
    sk = _feet_skeleton()
    rot = quat.identity((T, sk.n_joints))
    root = np.zeros((T, 3))
    speed = 100.0                            # cm/s while moving
    z = 0.0
    for t in range(T):
        planted = any(a <= t <= b for a, b in stance)
        if t > 0 and not planted:
            z += speed / fps
        root[t, 2] = z
        root[t, 1] = 98.0 + (0.0 if planted else 10.0)   # feet 10 cm up while moving
    return Motion.from_rotations(sk, rot, 1.0 / fps, root_positions=root)


def test_contact_points_are_heel_and_toe_of_each_foot():
    pts = contact_points(_feet_skeleton())
    assert [(p.name, p.side, p.role) for p in pts] == [
        ("LeftFoot", "left", "heel"), ("LeftToeBase", "left", "toe"),
        ("RightFoot", "right", "heel"), ("RightToeBase", "right", "toe")]


def test_phases_are_the_stationary_low_windows_with_their_plant_positions():
    m = _stepper()
    c = detect(m)
    pos = world_positions(m)
    for p in c.points:
        phases = [ph for ph in c.phases if ph.joint == p.name]
        assert [(ph.start, ph.end) for ph in phases] == [(10, 40), (70, 100)]
        for ph in phases:
            assert np.allclose(ph.position, pos[ph.start, p.joint], atol=ROUNDOFF)
            assert ph.drift <= ROUNDOFF
    assert c.mask.sum() == 4 * (31 + 31)
    assert np.array_equal(c.switches(), [10, 41, 70, 101])


def test_thresholds_are_physical_whatever_the_file_unit():
    m = _stepper()
    in_m = scale(m, 0.01)                                 # the same clip in metres
    a = detect(m, units="cm")
    b = detect(in_m, units="m")
    assert np.array_equal(a.mask, b.mask)
    assert [(ph.start, ph.end) for ph in a.phases] == [(ph.start, ph.end) for ph in b.phases]


def test_hysteresis_keeps_a_contact_through_noise_around_the_threshold():
    rng = np.random.default_rng(0)
    m = _stepper(stance=((10, 100),))
    # Jitter the feet so their speed wanders around the entry threshold (0.15 m/s) but
    # stays well under three times it.
    tr = m.translations.copy()
    tr[11:100, 0, 0] += rng.uniform(-0.8, 0.8, 89)
    noisy = m.replace(translations=tr)
    plain = detect(noisy, speed=0.15, hysteresis=1.0, min_gap=0.0, min_duration=0.0)
    held = detect(noisy, speed=0.15, hysteresis=3.0, min_gap=0.0, min_duration=0.0)
    k = [p.name for p in held.points].index("LeftFoot")
    assert len([ph for ph in held.phases if ph.joint == "LeftFoot"]) == 1
    assert held.mask[12:99, k].all()
    assert len([ph for ph in plain.phases if ph.joint == "LeftFoot"]) > 1


def test_short_contacts_are_dropped_and_short_gaps_closed():
    m = _stepper(stance=((10, 12), (50, 70), (73, 90)))
    c = detect(m, min_duration=0.1, min_gap=0.1)          # 6 frames at 60 fps
    heel = [(ph.start, ph.end) for ph in c.phases if ph.joint == "LeftFoot"]
    assert heel == [(50, 90)]


def test_named_joints_and_bad_thresholds():
    m = _stepper()
    c = detect(m, joints=["LeftFoot"])
    assert [p.name for p in c.points] == ["LeftFoot"]
    with pytest.raises(MotionError, match="unknown joint"):
        detect(m, joints=["Nope"])
    with pytest.raises(MotionError, match="no contact joints given"):
        detect(m, joints=[])
    for kw in ({"height": -1}, {"speed": float("nan")}, {"hysteresis": 0.5}):
        with pytest.raises(MotionError):
            detect(m, **kw)


def test_skating_and_plant_errors_measure_sliding():
    m = _stepper()
    c = detect(m)
    names = [p.name for p in c.points]
    assert skating(m, c.mask, names, c.units)["max"] <= ROUNDOFF
    tr = m.translations.copy()
    tr[10:41, 0, 0] += np.linspace(0, 3.0, 31)            # slide 3 cm during the stance
    slid = m.replace(translations=tr)
    sk8 = skating(slid, c.mask, names, c.units)
    assert sk8["max"] == pytest.approx(0.03 / 30 * 60, rel=1e-6)     # 6 cm/s
    assert sk8["per_joint"]["LeftFoot"]["max"] == pytest.approx(0.06, rel=1e-6)
    err = plant_errors(slid, c.phases)
    assert err["LeftFoot"] == pytest.approx(3.0, rel=1e-6)


def test_report_lists_points_and_phases():
    rep = detect(_stepper()).report()
    assert rep["points"]["LeftToeBase"]["phases"] == 2
    assert rep["phases"][0]["start"] == 10 and rep["phases"][0]["frames"] == 31
    assert rep["thresholds"]["speed_m_s"] == contacts.DEFAULT_SPEED


@pytest.mark.parametrize("rel, lo, hi", [
    ("bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh", 0.3, 0.6),
    ("pybvh/cmu_12_01_walk.bvh", 0.3, 0.6),
    ("iclone-cmu-mocap/002_01.bvh", 0.2, 0.6),
])
def test_real_walks_alternate_their_feet(real_data, rel, lo, hi):
    m = read_bvh(real_file(real_data, rel))
    c = detect(m)
    for p in c.points:
        frac = c.point_mask(p.joint).mean()
        assert lo <= frac <= hi, (p.name, frac)
    # Walking: each heel is planted at some time when the other is not.
    heels = [k for k, p in enumerate(c.points) if p.role == "heel"]
    assert len(heels) == 2
    a, b = c.mask[:, heels[0]], c.mask[:, heels[1]]
    assert (a & ~b).any() and (b & ~a).any()


def test_daz_feet_use_their_end_sites_as_toes(real_data):
    m = read_bvh(real_file(real_data, "jaanga-cookbook/bvh-cmu-daz/16_15.bvh"))
    pts = contact_points(m.skeleton)
    assert {p.name for p in pts if p.role == "toe"} == {"lFoot_End", "rFoot_End"}
    assert detect(m).phases


# ---------------------------------------------------------------- mask helpers

def test_runs_are_half_open_and_in_order():
    mask = np.array([1, 1, 0, 0, 1, 0, 1, 1, 1], dtype=bool)
    assert contacts.runs(mask) == [(0, 2), (4, 5), (6, 9)]
    assert contacts.runs(np.zeros(4, dtype=bool)) == []
    assert contacts.runs(np.ones(3, dtype=bool)) == [(0, 3)]
    assert contacts.runs(np.zeros(0, dtype=bool)) == []


def test_fill_gaps_closes_only_inner_gaps_up_to_the_length():
    mask = np.array([0, 1, 0, 1, 0, 0, 1, 0, 0, 0, 1, 0], dtype=bool)
    got = contacts.fill_gaps(mask, 2)
    want = np.array([0, 1, 1, 1, 1, 1, 1, 0, 0, 0, 1, 0], dtype=bool)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(contacts.fill_gaps(mask, 0), mask)
    assert got is not mask and mask[2] == 0  # the input is not modified
