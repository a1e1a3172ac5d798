"""spacetime_edit on the sample motions: the issue's must-shows and every kind of edit.

Physical claims are checked on the *output motion*: its COM is recomputed from its
joints with the report's mass model, flights are fitted with parabolas, feet are
measured in world space.
"""

from __future__ import annotations

import numpy as np
import pytest
from spacetime_support import (
    com_from_report,
    edited,
    flight_acceleration,
    sample,
    stance_drift,
    up_index,
)

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.errors import CheckFailed, MotionError, SpecError
from mocapcli.io.bvh import format_bvh
from mocapcli.ops.spacetime import spacetime_edit

#: The issue's bounds.
EMPTY_EDIT_POS = 0.01          # m: an empty edit returns the input within 1 cm
GRAVITY_REL = 0.02             # flight vertical acceleration within 2% of the edited g
FOOT_DRIFT = 0.01              # m: planted feet stay within 1 cm of their footprints
FOOTPRINT_POS = 0.01           # m: moved footprints are landed within 1 cm
#: What the implementation actually reaches, so regressions show long before the
#: issue's bounds are broken: flights are exact parabolas, feet exact to ~0.1 mm.
EXACT_FLIGHT_REL = 1e-5
EXACT_FOOT = 5e-4


def positions_m(motion, result):
    return world_positions(motion) * result.character.units.metres_per_unit


# ------------------------------------------------------------------- empty edit

@pytest.mark.parametrize("name", ["jump.bvh", "run.bvh", "walk.bvh"])
def test_empty_edit_returns_the_input(name):
    res = edited(name)
    src = sample(name)
    assert res.converged, res.problems
    assert res.motion.n_frames == src.n_frames
    d = np.linalg.norm(positions_m(res.motion, res) - positions_m(src, res), axis=-1)
    assert d.max() < EMPTY_EDIT_POS
    assert d.max() < 1e-6          # in fact the re-solved fit is the fit itself
    fit = res.report["fit"]
    for key in ("com_rms_m", "com_max_m", "flight_acceleration_error_m_s2",
                "friction_cone_violation_N", "flights"):
        assert key in fit


# ---------------------------------------------------------------- gravity edits

def test_moon_jump_flight_follows_the_edited_gravity():
    res = edited("jump.bvh", "{gravity: 1.62}")
    assert res.converged, res.problems
    rep = res.report
    up = up_index(rep)
    flights = [f for f in rep["output"]["flights"] if f["frames"] >= 4]
    assert len(flights) == 1
    acc = flight_acceleration(res.motion, rep, flights[0])
    assert abs(-acc[up] / 1.62 - 1) < GRAVITY_REL
    assert abs(-acc[up] / 1.62 - 1) < EXACT_FLIGHT_REL
    assert np.abs(np.delete(acc, up)).max() < 1e-4
    # Same take-off velocity v under a sixth of the gravity: the flight lasts until the
    # COM has dropped by the fit's take-off-to-landing drop D.
    ph = res.character.phases[1]
    sol = res.fit.solution
    v = sol(np.array([ph.start]), 1)[0, up]
    D = sol(np.array([ph.start]))[0, up] - sol(np.array([ph.end]))[0, up]
    want = (v + np.sqrt(v * v + 2 * 1.62 * D)) / 1.62
    assert flights[0]["duration_s"] == pytest.approx(want, abs=1e-6)
    # The fit's own flight obeys the same law under 9.81.
    assert ph.duration == pytest.approx((v + np.sqrt(v * v + 2 * 9.81 * D)) / 9.81, rel=1e-6)
    assert stance_drift(res.motion, res) < FOOT_DRIFT
    assert stance_drift(res.motion, res) < EXACT_FOOT


def test_moon_jump_apex_matches_take_off_velocity():
    res = edited("jump.bvh", "{gravity: 1.62}")
    rep = res.report
    up = up_index(rep)
    com = com_from_report(res.motion, rep)
    fl = rep["output"]["flights"][0]
    t = res.plan.times
    sel = (t >= fl["start_s"]) & (t <= fl["end_s"])
    dt = res.motion.frame_time
    v0 = (com[sel][1, up] - com[sel][0, up]) / dt + 0.5 * 1.62 * dt   # parabola slope
    rise = com[sel][:, up].max() - com[sel][0, up]
    # apex - take-off = v^2 / (2 g) (algorithms.md), sampled at frames.
    assert rise == pytest.approx(v0 * v0 / (2 * 1.62), rel=0.01)


def test_moon_jump_keeps_the_push_off_and_moves_the_landing():
    res = edited("jump.bvh", "{gravity: 1.62}")
    prints = res.report["output"]["footprints"]
    assert prints[0]["moved_m"] == 0 and prints[1]["moved_m"] == 0
    # The landing moves on by the extra horizontal travel of the longer flight.
    v = res.fit.solution(np.array([res.character.phases[1].start]), 1)[0]
    extra = np.hypot(v[0], v[2]) * (res.report["output"]["flights"][0]["duration_s"]
                                    - res.character.phases[1].duration)
    assert prints[2]["moved_m"] == pytest.approx(extra, rel=1e-6)
    for fp in prints:
        assert fp["error_m"] < FOOTPRINT_POS


def test_flight_time_keep_keeps_durations():
    res = edited("jump.bvh", "{gravity: 1.62, flight_time: keep}")
    assert res.converged, res.problems
    assert res.motion.n_frames == sample("jump.bvh").n_frames
    fl = res.report["output"]["flights"][0]
    acc = flight_acceleration(res.motion, res.report, fl)
    assert abs(-acc[up_index(res.report)] / 1.62 - 1) < GRAVITY_REL


def test_moon_run_every_flight_is_ballistic():
    res = edited("run.bvh", "{gravity: 1.62}")
    assert res.converged, res.problems
    rep = res.report
    up = up_index(rep)
    flights = [f for f in rep["output"]["flights"] if f["resynthesized"]]
    assert len(flights) >= 8
    for fl in flights:
        acc = flight_acceleration(res.motion, rep, fl)
        assert abs(-acc[up] / 1.62 - 1) < GRAVITY_REL
    assert stance_drift(res.motion, res) < FOOT_DRIFT
    assert rep["edit"]["residuals"]["unilateral_violation_N"] < 1e-6


# ------------------------------------------------------------------- footprints

def test_moved_footprints_are_landed():
    edit = "{footprints: [{index: 2, move: [0.05, 0.3]}, {index: 3, move: [0.05, 0.3]}]}"
    res = edited("jump.bvh", edit)
    assert res.converged, res.problems
    ch = res.character
    pos = positions_m(res.motion, res)
    for k in (2, 3):
        fp = ch.footprints[k]
        sel = res.targets.footprint[:, fp.foot] == k
        foot = ch.feet[fp.foot]
        # Mean ground point of ankle and toe over the stance, as footprints are defined.
        plant = pos[sel][:, [foot.ankle, foot.toe]].mean(axis=(0, 1))
        want = fp.position + [0.05, 0, 0.3]
        assert np.linalg.norm((plant - want)[[0, 2]]) < FOOTPRINT_POS
        assert res.report["output"]["footprints"][k]["moved_m"] == pytest.approx(
            np.hypot(0.05, 0.3))
    # The longer jump keeps its flight ballistic under the same gravity.
    fl = res.report["output"]["flights"][0]
    acc = flight_acceleration(res.motion, res.report, fl)
    assert abs(-acc[1] / 9.81 - 1) < GRAVITY_REL
    # ... and takes off faster: the push-off matches the new footprints.
    before = res.fit.solution(np.array([ch.phases[1].start]), 1)[0, 2]
    after = res.edited(np.array([res.plan.timing.new[1]]), 1)[0, 2]
    assert after > before + 0.5 * 0.3 / ch.phases[1].duration


def test_widen_moves_left_and_right_footprints_apart():
    res = edited("walk.bvh", "{widen: 0.15}")
    assert res.converged, res.problems
    ch = res.character
    for fp, out in zip(ch.footprints, res.report["output"]["footprints"]):
        assert out["moved_m"] == pytest.approx(0.075, abs=2e-3)
        side = ch.feet[fp.foot].side
        dx = res.plan.moves[fp.index].translation[0]   # the walk heads +Z, left is +X
        assert (dx > 0) == (side == "left")
        assert out["error_m"] < FOOTPRINT_POS
    assert stance_drift(res.motion, res) < EXACT_FOOT


def test_rotated_footprint_turns_the_foot():
    res = edited("walk.bvh", "{footprints: [{index: 4, rotate_deg: 20}]}")
    fp = res.character.footprints[4]
    foot = res.character.feet[fp.foot]
    sel = res.targets.footprint[:, fp.foot] == 4
    src = world_positions(sample("walk.bvh"))[sel][:, [foot.ankle, foot.toe]]
    out = world_positions(res.motion)[sel][:, [foot.ankle, foot.toe]]

    def yaw(p):
        d = p[:, 1] - p[:, 0]
        return np.arctan2(d[:, 0], d[:, 2])

    turned = np.degrees(np.median(yaw(out) - yaw(src)))
    assert turned == pytest.approx(20.0, abs=0.5)


# -------------------------------------------------------------------- obstacles

def test_com_obstacle_is_cleared():
    base = edited("jump.bvh")
    apex = max(f["apex_height_m"] for f in base.report["output"]["flights"])
    t_apex = float(base.plan.times[np.argmax(com_from_report(base.motion, base.report)[:, 1])])
    res = edited("jump.bvh", f"{{obstacle: {{handle: com, time: {t_apex}, "
                             f"min_height: {apex + 0.15}}}}}")
    assert res.converged, res.problems
    com = com_from_report(res.motion, res.report)
    t_new = float(res.plan.timing.to_new(t_apex))
    j = int(round(t_new / res.motion.frame_time))
    floor = res.character.floor
    assert com[j, 1] - floor >= apex + 0.15 - 1e-3
    # Higher over the same gravity takes longer in the air, and stays ballistic.
    fl = res.report["output"]["flights"][0]
    assert fl["duration_s"] > base.report["output"]["flights"][0]["duration_s"]
    acc = flight_acceleration(res.motion, res.report, fl)
    assert abs(-acc[1] / 9.81 - 1) < GRAVITY_REL


def test_foot_obstacle_lifts_the_swing_foot():
    res = edited("jump.bvh", "{obstacle: {handle: left_foot, time: 1.5, min_height: 0.5}}")
    j = int(round(1.5 / res.motion.frame_time))
    foot = res.character.feet[0]
    pos = positions_m(res.motion, res)
    low = pos[j, list(foot.points), 1].min() - res.character.floor
    assert low >= 0.5 - 1e-3
    assert stance_drift(res.motion, res) < EXACT_FOOT


# ----------------------------------------------------------------------- timing

def test_time_scale_slows_the_run_and_keeps_it_physical():
    res = edited("run.bvh", "{time_scale: 1.25}")
    src = sample("run.bvh")
    assert res.converged, res.problems
    assert res.motion.duration == pytest.approx(src.duration * 1.25, abs=src.frame_time)
    for fl in res.report["output"]["flights"]:
        if fl["frames"] >= 4:
            acc = flight_acceleration(res.motion, res.report, fl)
            assert abs(-acc[1] / 9.81 - 1) < GRAVITY_REL
    assert stance_drift(res.motion, res) < FOOT_DRIFT


def test_phase_duration_edit():
    res = edited("jump.bvh", "{phases: [{index: 1, duration_scale: 1.3}]}")
    old = res.character.phases[1].duration
    new = res.plan.timing.new
    assert new[2] - new[1] == pytest.approx(1.3 * old)
    assert new[1] == pytest.approx(res.character.phases[1].start)


# ------------------------------------------------------------------------- body

def test_leg_scale_lengthens_the_legs_exactly():
    res = edited("jump.bvh", "{leg_scale: 1.1}")
    src = sample("jump.bvh").skeleton
    out = res.motion.skeleton
    legs = set()
    for f in res.character.feet:
        legs.update((f.knee, f.ankle))
    for j in range(src.n_joints):
        want = src.offsets[j] * (1.1 if j in legs else 1.0)
        np.testing.assert_allclose(out.offsets[j], want, atol=1e-12)
    assert stance_drift(res.motion, res) < FOOT_DRIFT


def test_locked_knee_keeps_its_angle():
    res = edited("walk.bvh", "{locked_joint: LeftLeg}")
    j = res.motion.skeleton.joint_index("LeftLeg")
    q = res.motion.rotations[:, j]
    assert quat.angle(q, q[:1]).max() < 1e-9
    assert stance_drift(res.motion, res) < FOOT_DRIFT


def test_bone_lengths_are_exact():
    res = edited("jump.bvh", "{gravity: 1.62}")
    src = sample("jump.bvh")
    assert np.array_equal(res.motion.skeleton.offsets, src.skeleton.offsets)
    fixed = ~src.skeleton.animated_translation
    rest = src.skeleton.offsets[fixed]
    assert np.array_equal(res.motion.translations[:, fixed],
                          np.broadcast_to(rest, (res.motion.n_frames,) + rest.shape))


# -------------------------------------------------------------- objective terms

def _stance_forces(res):
    t = np.linspace(0, res.plan.times[-1], 4 * res.plan.times.size)
    ph = res.plan.timing.phase_of(t)
    stance = np.array([res.character.phases[i].kind == "stance" for i in ph])
    F = res.plan.mass * (res.edited(t, 2) + [0, res.plan.gravity, 0])
    return t, stance, F


def test_soft_landing_lowers_the_landing_force():
    hard = edited("jump.bvh")
    soft = edited("jump.bvh", "{soft_landing: 5}")

    def landing_peak(res):
        t, stance, F = _stance_forces(res)
        land = res.plan.timing.new[2]
        sel = stance & (t >= land) & (t <= land + 0.15)
        return np.abs(F[sel] - [0, res.plan.mass * res.plan.gravity, 0]).max()

    assert landing_peak(soft) < 0.9 * landing_peak(hard)


def test_slippery_floor_lowers_horizontal_forces():
    base = edited("walk.bvh")
    slip = edited("walk.bvh", "{slippery: 5}")

    def horizontal(res):
        _, stance, F = _stance_forces(res)
        return np.sqrt(np.mean(F[stance][:, [0, 2]] ** 2))

    assert horizontal(slip) < 0.9 * horizontal(base)


def test_friction_limit_is_respected():
    res = edited("jump.bvh", "{friction: 0.4}")
    _, stance, F = _stance_forces(res)
    ratio = np.hypot(F[stance, 0], F[stance, 2]) / np.maximum(F[stance, 1], 1e-9)
    # The pyramid |F_x|, |F_z| <= mu F_up bounds the magnitude by sqrt(2) mu.
    assert np.abs(F[stance][:, [0, 2]]).max(axis=1).max() <= 0.4 * F[stance, 1].max() + 1e-6
    assert (np.abs(F[stance][:, [0, 2]]) <= 0.4 * F[stance, 1:2] + 1e-6).all()
    assert ratio.max() <= 0.4 * np.sqrt(2) + 1e-6


def test_balance_pulls_the_com_over_the_support():
    base = edited("walk.bvh")
    bal = edited("walk.bvh", "{balance: 3}")

    def distance(res):
        t = res.plan.times
        centre = res.plan.support_centre(t)
        ok = np.isfinite(centre[:, 0])
        return np.mean(np.linalg.norm((res.edited(t)[ok] - centre[ok])[:, [0, 2]], axis=1))

    assert distance(bal) < 0.8 * distance(base)


def test_mass_scale_is_reported_and_physical():
    res = edited("jump.bvh", "{mass_scale: 1.2}")
    assert res.report["mass_model"]["total_mass_kg"] == pytest.approx(84.0)
    assert res.report["edit"]["residuals"]["unilateral_violation_N"] < 1e-6


# ------------------------------------------------------------ errors, convergence

@pytest.mark.parametrize("edit, message", [
    ({"footprints": [{"index": 99, "move": [0, 0.1]}]},
     "edit.footprints[0].index: footprint 99 is out of range (this clip has 4 footprints"),
    ({"phases": [{"index": 7, "duration_scale": 2}]}, "edit.phases[0].index: phase 7 is out"),
    ({"obstacle": {"handle": "tail", "time": 1.0, "min_height": 0.5}},
     "edit.obstacle.handle: no foot 'tail'"),
    ({"obstacle": {"handle": "com", "time": 9.0, "min_height": 0.5}},
     "past the end of the clip"),
    ({"locked_joint": "Tail"}, "edit.locked_joint: unknown joint 'Tail'"),
    ({"locked_joint": "LeftUpLeg"}, "is a hip"),
    ({"contacts": [{"foot": "left", "frames": [0, 500]}]}, "past the clip's last frame"),
])
def test_impossible_edits_raise_spec_errors(edit, message):
    with pytest.raises(SpecError) as err:
        spacetime_edit(sample("jump.bvh"), edit)
    assert message in str(err.value)


def test_bad_parameters_raise():
    with pytest.raises(MotionError):
        spacetime_edit(sample("jump.bvh"), {}, max_iter=0)
    with pytest.raises(SpecError):
        spacetime_edit(sample("jump.bvh"), {"gravity": -9.81})


def test_iteration_cap_reports_non_convergence():
    res = spacetime_edit(sample("jump.bvh"), {"gravity": 1.62}, max_iter=1, strict=False)
    assert not res.converged
    assert any("reach linearization" in p for p in res.problems)
    assert res.report["converged"] is False and res.report["problems"]
    with pytest.raises(CheckFailed, match="did not converge: fit: reach") as err:
        spacetime_edit(sample("jump.bvh"), {"gravity": 1.62}, max_iter=1)
    assert err.value.report["converged"] is False


def test_result_is_deterministic():
    a = spacetime_edit(sample("jump.bvh"), {"gravity": 1.62}, strict=False)
    b = edited("jump.bvh", "{gravity: 1.62}")
    assert format_bvh(a.motion) == format_bvh(b.motion)
    assert a.report == b.report


def test_explicit_contacts_replace_detection():
    ch = edited("jump.bvh").character
    contacts = [{"foot": ch.feet[fp.foot].side, "frames": [fp.start, fp.end - 1]}
                for fp in ch.footprints]
    res = spacetime_edit(sample("jump.bvh"), {"contacts": contacts}, strict=False)
    assert [(f.foot, f.start, f.end) for f in res.character.footprints] == \
        [(f.foot, f.start, f.end) for f in ch.footprints]


def test_heavier_body_pushes_within_the_same_strength():
    res = edited("jump.bvh", "{mass_scale: 2.0}")
    assert res.converged, res.problems
    base = edited("jump.bvh")
    # Every stance keeps within the fit's peak ground force there, although the body
    # is twice as heavy: the stances change (pushing longer, not harder).
    t, stance, F = _stance_forces(res)
    assert res.plan.max_up_force
    for lo, hi, cap in res.plan.max_up_force:
        sel = stance & (t >= lo) & (t <= hi)
        if sel.any():
            assert F[sel, 1].max() <= cap * (1 + 1e-6)
    moved = np.abs(res.edited(res.plan.times) - base.edited(base.plan.times)).max()
    assert moved > 0.01


def test_too_heavy_to_carry_does_not_converge():
    res = edited("jump.bvh", "{mass_scale: 3.0}")
    assert not res.converged
    assert any("cannot carry the heavier body" in p for p in res.problems)
