"""``check``: every measure against an independent computation.

The clips are built here: the samples' 1.75 m character standing still (its toe tips on
the floor, its feet planted for the whole clip), with one defect of known size planted
in it: a foot slide, a drop through the floor, a one-frame pop, a bent knee, a stretched
bone, an oscillation of known frequency. What each measure must report follows from the
construction (closed forms, or a quaternion computed directly), not from the measure's
code; sizes agree within :data:`SIZE_TOL` and the flagged frames are the defect's frames.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.errors import CheckFailed, MotionError, SpecError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.check import MEASURES, check, parse_max
from mocapcli.ops.check.ballistics import STANDARD_GRAVITY
from mocapcli.ops.check.limits import HUMAN_RANGES
from mocapcli.ops.check.profiles import PROFILES
from mocapcli.samples import JUMP, human_skeleton

#: The issue's bar: reported sizes within 5 % of the planted ones.
SIZE_TOL = 0.05
FPS = 60
DT = 1.0 / FPS
#: Frames of the standing clips: 4 s.
T = 240
CM = 0.01   # the character is in centimetres


def standing(frames: int = T) -> tuple:
    """(skeleton, rotations (T, J, 4), translations (T, J, 3)) of the character standing
    in its rest pose (a T-pose with flat feet, toe tips on y = 0), for editing."""
    sk = human_skeleton()
    rot = quat.identity((frames, sk.n_joints)).copy()
    tr = np.broadcast_to(sk.offsets, (frames, sk.n_joints, 3)).copy()
    return sk, rot, tr


def clip(sk, rot, tr, frame_time: float = DT) -> Motion:
    return Motion(sk, rot, tr, frame_time)


def measured(motion: Motion, name: str, threshold: float, **options) -> dict:
    report = check(motion, max={name: threshold}, fail=False, units="cm", **options).report()
    return report["measures"][name]


def ranges(mask: np.ndarray) -> list[list[int]]:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(idx) > 1)
    starts = np.r_[idx[0], idx[cuts + 1]]
    ends = np.r_[idx[cuts], idx[-1]]
    return [[int(a), int(b)] for a, b in zip(starts, ends, strict=True)]


def smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def close(value: float, expected: float) -> bool:
    return abs(value - expected) <= SIZE_TOL * abs(expected)


# ------------------------------------------------------------------- feet

def test_a_planted_slide_is_measured_and_flagged_where_it_exceeds_the_threshold():
    slide, a, b = 0.03, 90, 120                   # 3 cm between frames 90 and 120
    sk, rot, tr = standing()
    shift = slide / CM * smoothstep((np.arange(T) - a) / (b - a))
    tr[:, 0, 0] += shift                           # the whole body, both feet planted
    motion = clip(sk, rot, tr)
    limit = 0.01
    dist = measured(motion, "skate_distance", limit)
    assert close(dist["value"], slide), dist
    # Over the threshold from the frame the slide passes 1 cm to the end of the plant.
    assert dist["frames"] == ranges(shift * CM > limit)
    plants = dist["detail"]["plants"]
    assert {(p["start"], p["end"]) for p in plants} == {(0, T - 1)}
    # The path is 3 cm over the 4 s plant.
    speed = measured(motion, "skate_speed", 0.005)
    assert close(speed["value"], slide / (T * DT)), speed
    assert speed["frames"] == [[0, T - 1]]
    # Under its thresholds, the same slide passes.
    assert measured(motion, "skate_distance", 0.05)["passed"]


def test_feet_that_stay_put_do_not_skate():
    sk, rot, tr = standing()
    for name in ("skate_distance", "skate_speed"):
        m = measured(clip(sk, rot, tr), name, 1e-6)
        assert m["value"] == 0 and m["passed"] and m["frames"] == [], m


def test_floor_penetration_depth_and_frames():
    depth, a, b = 0.02, 100, 120
    sk, rot, tr = standing()
    tr[a:b + 1, 0, 1] -= depth / CM
    m = measured(clip(sk, rot, tr), "penetration", 0.01)
    assert close(m["value"], depth), m
    assert m["frames"] == [[a, b]]
    assert m["detail"]["frames_below_floor"] == b - a + 1
    # The floor moves with --floor: 2 cm lower, nothing is below it.
    assert measured(clip(sk, rot, tr), "penetration", 0.01, floor=-depth)["value"] < 1e-9


# ------------------------------------------------------------------- smoothness

def test_jerk_of_a_sinusoid_is_its_third_derivative():
    amplitude, hz = 0.01, 2.0                      # 1 cm at 2 Hz, 8 whole periods
    sk, rot, tr = standing()
    t = np.arange(T) * DT
    w = 2 * np.pi * hz
    tr[:, 0, 0] += amplitude / CM * np.sin(w * t)
    peak = amplitude * w ** 3                      # |d3/dt3 A sin(wt)| = A w^3 |cos(wt)|
    limit = 0.5 * peak
    m = measured(clip(sk, rot, tr), "jerk", limit)
    assert close(m["value"], peak / np.sqrt(2)), (m["value"], peak / np.sqrt(2))
    # Every body joint translates with the root: all the same.
    assert all(close(v, peak / np.sqrt(2)) for v in m["detail"]["rms_jerk_m_s3"].values())
    # Flagged where the analytic jerk exceeds the threshold (a frame of slack at each
    # crossing for the difference's discretization; the ends lack a full stencil).
    analytic = peak * np.abs(np.cos(w * t)) > limit
    flagged = np.zeros(T, dtype=bool)
    for a, b in m["frames"]:
        flagged[a:b + 1] = True
    wrong = np.flatnonzero(flagged[2:-2] != analytic[2:-2]) + 2
    edges = np.flatnonzero(np.diff(analytic.astype(int))) + 0.5
    assert all(np.min(np.abs(edges - f)) <= 1.5 for f in wrong), wrong


def test_jitter_is_the_rms_above_10_hz_and_ignores_slow_motion():
    sk, rot, tr = standing()
    t = np.arange(T) * DT
    tr[:, 0, 2] += 5.0 * np.sin(2 * np.pi * 1.0 * t) + 40.0 * t    # sway and travel
    slow = measured(clip(sk, rot, tr), "jitter", 0.01)
    assert slow["value"] < 1e-4, slow                  # < 2 % of the jitter below
    noise = 0.002                                      # 2 mm at 20 Hz
    tr[:, 0, 0] += noise / CM * np.sin(2 * np.pi * 20.0 * t)
    m = measured(clip(sk, rot, tr), "jitter", 0.001)
    assert close(m["value"], noise / np.sqrt(2)), m["value"]
    assert not m["passed"]


def test_jitter_does_not_apply_below_twice_the_cut_off():
    sk, rot, tr = standing(60)
    m = measured(clip(sk, rot, tr, frame_time=1 / 15), "jitter", 0.01)
    assert not m["applies"] and "10 Hz" in m["why"]


# ------------------------------------------------------------------- pops

def _swaying(frames: int = T) -> tuple:
    """The standing character whose spine sways 3 degrees at 0.5 Hz (about 0.1 degree
    per frame), so that every frame-to-frame rotation of the spine is non-zero."""
    sk, rot, tr = standing(frames)
    t = np.arange(frames) * DT
    spine = sk.joint_index("Spine")
    rot[:, spine] = quat.from_axis_angle([0, 0, 1], np.radians(3.0) * np.sin(np.pi * t))
    return sk, rot, tr, spine


def test_a_one_frame_pop_is_its_size_on_its_frame():
    sk, rot, tr, spine = _swaying()
    size, frame = 20.0, 50
    jump = quat.from_axis_angle([1, 0, 0], np.radians(size))
    rot[frame, spine] = quat.mul(jump, rot[frame, spine])
    m = measured(clip(sk, rot, tr), "pop", 10.0)
    # The step into the pop, less the spine's own step there (~0.1 degree).
    into = np.degrees(quat.angle(rot[frame - 1, spine], rot[frame, spine]))
    own = np.degrees(quat.angle(rot[frame - 2, spine], rot[frame - 1, spine]))
    assert close(m["value"], into - own) and close(m["value"], size), m
    assert m["frames"] == [[frame, frame]]
    assert m["detail"]["joint"] == "Spine" and m["detail"]["frame"] == frame


def test_a_lasting_jump_is_a_pop_where_it_lands():
    sk, rot, tr, spine = _swaying()
    size, frame = 12.0, 140
    jump = quat.from_axis_angle([0, 1, 0], np.radians(size))
    rot[frame:, spine] = quat.mul(jump, rot[frame:, spine])
    m = measured(clip(sk, rot, tr), "pop", 6.0)
    assert close(m["value"], size), m
    assert m["frames"] == [[frame, frame]]


def test_a_fast_smooth_swing_is_no_pop():
    sk, rot, tr = standing()
    t = np.arange(T) * DT
    arm = sk.joint_index("LeftArm")
    # 80 degrees at 1.5 Hz: up to 12.6 degrees per frame, changing smoothly.
    rot[:, arm] = quat.from_axis_angle([0, 0, 1], np.radians(80.0) * np.sin(3 * np.pi * t))
    m = measured(clip(sk, rot, tr), "pop", 3.0)
    assert m["passed"] and m["value"] < 1.0, m


# ------------------------------------------------------------------- bones

def test_bone_drift_of_a_position_channel_joint():
    sk, rot, tr = standing()
    knee = sk.joint_index("LeftLeg")
    channels = list(sk.channels)
    channels[knee] = ("Xposition", "Yposition", "Zposition") + tuple(channels[knee])
    sk = sk.with_channels(tuple(channels))
    stretch, a, b = 0.015, 30, 40                       # 1.5 cm longer thigh
    rest = np.linalg.norm(sk.offsets[knee])
    tr[a:b + 1, knee] *= 1 + stretch / CM / rest
    m = measured(clip(sk, rot, tr), "bone_drift", 0.01)
    assert close(m["value"], stretch), m
    assert m["frames"] == [[a, b]]
    assert list(m["detail"]["max_drift_m"]) == ["LeftLeg"]


def test_bone_drift_needs_position_channels():
    assert not measured(clip(*standing()), "bone_drift", 0.01)["applies"]


# ------------------------------------------------------------------- limits

def test_knee_flexion_beyond_the_range_and_hyperextension():
    sk, rot, tr = standing()
    left, right = sk.joint_index("LeftLeg"), sk.joint_index("RightLeg")
    # The character faces +Z: turning the knee about +X takes the ankle back (flexion).
    bent, a, b = 150.0, 40, 60
    rot[a:b + 1, left] = quat.from_axis_angle([1, 0, 0], np.radians(bent))
    back, c, d = 12.0, 80, 90
    rot[c:d + 1, right] = quat.from_axis_angle([1, 0, 0], np.radians(-back))
    motion = clip(sk, rot, tr)
    limits = measured(motion, "joint_limits", 10.0)
    beyond = bent - HUMAN_RANGES["knee_flexion"].most
    assert close(limits["value"], beyond), limits
    assert limits["frames"] == [[a, b]] and "LeftLeg" in limits["where"]
    hyper = measured(motion, "hyperextension", 10.0)
    assert close(hyper["value"], back), hyper
    assert hyper["frames"] == [[c, d]] and "RightLeg" in hyper["where"]


def test_elbow_hyperextension_is_bending_against_the_clip_s_own_bend():
    sk, rot, tr = standing()
    elbow = sk.joint_index("LeftForeArm")
    t = np.arange(T) * DT
    # The elbow flexes 30-90 degrees about the upper arm's Y axis, then bends 15
    # degrees the other way for frames 200-210.
    angle = np.radians(60.0 + 30.0 * np.sin(2 * np.pi * t))
    angle[200:211] = np.radians(-15.0)
    rot[:, elbow] = quat.from_axis_angle([0, 1, 0], angle)
    m = measured(clip(sk, rot, tr), "hyperextension", 10.0)
    assert close(m["value"], 15.0), m
    assert m["frames"] == [[200, 210]]


# ------------------------------------------------------------------- ballistics

def test_a_constructed_jump_falls_at_g_and_a_slowed_one_does_not():
    jump = read_bvh(str(SAMPLES / "jump.bvh"))
    exact = measured(jump, "ballistic", 0.5)
    assert exact["value"] < 1e-3, exact
    # Inside the designed flight (take-off at 1.3 s, 0.4 s in the air).
    first, last = JUMP.take_off * FPS, (JUMP.take_off + JUMP.flight) * FPS
    (flight,) = exact["detail"]["flights"]
    assert first <= flight["start"] and flight["end"] <= last
    # Stretched to 1.2 times the duration, every acceleration is divided by 1.44.
    slow = jump.replace(frame_time=jump.frame_time * 1.2)
    m = measured(slow, "ballistic", 1.0)
    assert close(m["value"], STANDARD_GRAVITY * (1 - 1 / 1.44)), m
    (flight,) = m["detail"]["flights"]
    assert m["frames"] == [[flight["start"], flight["end"]]]


def test_ballistics_need_a_flight():
    m = measured(clip(*standing()), "ballistic", 1.0)
    assert not m["applies"] and "flight" in m["why"]


# ------------------------------------------------------------------- root and loops

def test_root_drift_of_an_in_place_clip():
    sk, rot, tr = standing()
    travel = 0.15
    tr[:, 0, 0] += travel / CM * np.arange(T) / (T - 1)
    m = measured(clip(sk, rot, tr), "root_drift", 0.1, in_place=True)
    assert close(m["value"], travel), m
    assert m["frames"] == ranges(travel * np.arange(T) / (T - 1) > 0.1)
    assert not measured(clip(sk, rot, tr), "root_drift", 0.1)["applies"]


def test_loop_seam_of_a_whole_and_a_broken_cycle():
    # One whole sway period: the last frame leads into the first like any other.
    sk, rot, tr, spine = _swaying(T // 2)            # 2 s = one period of 0.5 Hz
    whole = measured(clip(sk, rot, tr), "loop_seam", 1.0, loop=True)
    assert whole["value"] < 0.05 and whole["passed"], whole
    # Cut at 3/4 of the period: the seam jumps from the pose at 1.5 s to the pose at 0.
    sk, rot, tr, spine = _swaying(90)
    broken = measured(clip(sk, rot, tr), "loop_seam", 1.0, loop=True)
    t_last = 89 * DT
    seam = 3.0 * abs(np.sin(np.pi * t_last) - 0.0)       # degrees about one axis
    steps = 3.0 * np.abs(np.diff(np.sin(np.pi * np.arange(90) * DT)))
    assert close(broken["value"], seam - np.median(steps)), broken
    assert broken["frames"] == [[0, 0], [89, 89]]
    assert not measured(clip(sk, rot, tr), "loop_seam", 1.0)["applies"]


# ------------------------------------------------------------------- the operation

@pytest.mark.parametrize(("sample", "profile"), [
    ("walk.bvh", "walk"), ("walk_tired.bvh", "walk"), ("walk_fast.bvh", "walk"),
    ("run.bvh", "run"), ("jump.bvh", "run")])
def test_the_constructed_samples_pass_their_profile(sample, profile):
    result = check(read_bvh(str(SAMPLES / sample)), profile=profile, fail=False)
    assert result.passed, result.summary()


def test_a_failing_check_raises_naming_the_measures_and_frames():
    sk, rot, tr = standing()
    tr[100:121, 0, 1] -= 2.0
    with pytest.raises(CheckFailed, match=r"penetration 0\.02 m > 0\.01 .*frames 100-120"):
        check(clip(sk, rot, tr), max={"penetration": 0.01})


def test_every_measure_is_reported_with_its_unit():
    report = check(clip(*standing()), fail=False).report()
    assert list(report["measures"]) == list(MEASURES)
    for name, m in report["measures"].items():
        assert m["unit"] == MEASURES[name].unit
        assert m["threshold"] == PROFILES["any"].limits[name]


def test_max_names_and_values_are_checked():
    assert parse_max(["pop=5", "jerk=1e3,jitter=0.01"]) == {"pop": 5.0, "jerk": 1000.0,
                                                           "jitter": 0.01}
    for bad, why in (("pops=5", "did you mean 'pop'"), ("pop=-1", "non-negative"),
                     ("pop=nan", "non-negative"), ("pop", "NAME=VALUE"),
                     ({"pop": True}, "non-negative")):
        with pytest.raises(SpecError, match=why):
            parse_max(bad)
    with pytest.raises(MotionError, match="profile"):
        check(clip(*standing()), profile="swim")


def test_the_constructed_run_falls_at_g_in_every_flight():
    run = read_bvh(str(SAMPLES / "run.bvh"))
    m = measured(run, "ballistic", 0.1)
    flights = m["detail"]["flights"]
    assert len(flights) == 10                       # 5 cycles, a flight after every step
    assert m["value"] < 1e-2, m                     # the design is an exact parabola
    for f in flights:
        assert abs(f["acceleration_m_s2"][1] + STANDARD_GRAVITY) < 1e-2


def test_every_real_file_is_checked_without_error(real_data):
    files = sorted(real_data.rglob("*.bvh"))
    assert files
    for path in files:
        report = check(read_bvh(str(path)), fail=False).report()
        for name, m in report["measures"].items():
            assert not m["applies"] or np.isfinite(m["value"]), (path, name, m)
