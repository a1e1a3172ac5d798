"""Tests for mocapcli.ops.fourier (Unuma-style Fourier interpolation of cyclic motions).

Most tests run on the synthetic walker of ``fourier_support``: its period is known
exactly, its stance feet really are planted, and its "styles" can be set.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import chain_skeleton, real_file
from fourier_support import (
    ANKLE_HEIGHT,
    NORMAL,
    TIRED,
    _rx,
    _rz,
    arm_swing,
    gait,
    stance_slide,
    trunk_lean_deg,
)

from mocapcli.core import quat
from mocapcli.core.heading import heading_frame
from mocapcli.core.kinematics import forward, world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.rig import Rig
from mocapcli.core.skeleton import Skeleton
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops import fourier
from mocapcli.ops.fourier import synthesis as fourier_synthesis
from mocapcli.ops.timing import sample

#: Exact identities (all harmonics through their own samples; s = 0 / 1 coefficient
#: identities): float64 FFT and quaternion round trips, with room for ~1e4 flops.
EXACT = 1e-9
#: Unit-norm tolerance of output quaternions (they are normalized; float64 rounding).
UNIT = 1e-12

def resampled_cycle(m: Motion, c: fourier.CycleAnalysis, phases) -> tuple[np.ndarray, np.ndarray]:
    """The clip's own rotations/translations at phases of its analysed cycle (before any
    alignment shift), resampled independently of the op."""
    return sample(m, c.start_frame + c.period_frames * np.asarray(phases))


# ---------------------------------------------------------------------------
# The builder itself
# ---------------------------------------------------------------------------

def test_gait_builder_plants_feet_and_has_its_period():
    m = gait(4.0, 60.0, curvature=1 / 500, heading0=0.4)
    pos = world_positions(m)
    idx = m.skeleton.joint_index
    for foot in ("LeftFoot", "RightFoot"):
        p = pos[:, idx(foot)]
        on_floor = p[:, 1] < ANKLE_HEIGHT + 1e-6
        speed = np.linalg.norm(np.diff(p, axis=0), axis=1) * 60
        # IK reaches the targets: stance feet do not move (a few um/s of FP noise).
        assert on_floor.mean() > 0.55
        assert speed[on_floor[1:] & on_floor[:-1]].max() < 1e-6
        assert p[:, 1].min() > ANKLE_HEIGHT - 1e-6
    k = int(round(1.1 * 60))
    later = m.rotations[k:, 1:]
    assert np.degrees(quat.angle(m.rotations[:-k, 1:], later)).max() < 1e-6


# ---------------------------------------------------------------------------
# Analysis and synthesis
# ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def walk() -> Motion:
    return gait(6.0, 30.0, period=1.137, phase0=0.13)


@pytest.fixture(scope="module")
def tired() -> Motion:
    return gait(7.0, 30.0, phase0=0.61, **{**TIRED, "period": 1.317})


def test_all_harmonics_reproduce_the_resampled_cycle(walk):
    c = fourier.analyze(walk, harmonics=0)
    M = c.samples_per_cycle
    assert c.harmonics == c.max_harmonics == (M - 1) // 2
    phases = np.arange(M) / M
    np.testing.assert_allclose(fourier.evaluate(c, phases), c.samples, rtol=0, atol=EXACT)
    out = fourier.synthesize(c, M, frame_time=c.period / M, start_phase=0.0)
    rot, tr = resampled_cycle(walk, c, phases)
    J = c.layout.rot_joints
    assert np.abs(quat.angle(out.rotations[:, J], rot[:, J])).max() < EXACT
    # The root channels (height) also come back exactly.
    pel = forward(walk.skeleton.parents, rot, tr)[1][:, 0]
    np.testing.assert_allclose(out.root_positions[:, 1], pel[:, 1], rtol=0, atol=EXACT)


def test_residual_is_reported_true_and_non_increasing(walk):
    c = fourier.analyze(walk, harmonics=0)
    M, H = c.samples_per_cycle, c.max_harmonics
    phases = np.arange(M) / M
    prev = np.inf
    for N in range(1, H + 1):
        cn = fourier.analyze(walk, harmonics=N)
        rep = cn.residual_summary()
        assert rep["rotation_rms_deg"] <= prev + 1e-12
        prev = rep["rotation_rms_deg"]
        # The reported residual is the actual RMS error of the N-harmonic series.
        err = fourier.evaluate(cn, phases) - cn.samples
        np.testing.assert_allclose(cn.residuals(), np.sqrt(np.mean(err ** 2, axis=0)), atol=EXACT)
    assert prev < EXACT
    assert fourier.analyze(walk, harmonics=1).residual_summary()["rotation_rms_deg"] > 0.1


def test_s0_gives_a_and_s1_gives_b_phase_aligned(walk, tired):
    r0 = fourier.style(walk, tired, 0.0, harmonics=8)
    ca, cb = r0.analyses["A"], r0.analyses["B"]
    for s, c, m in ((0.0, ca, walk), (1.0, cb, tired)):
        M = c.samples_per_cycle
        phases = np.arange(M) / M
        # Output phase k/M - shift is phase k/M of the cycle before alignment.
        out = fourier.synthesize(ca, M, style=(ca, cb), s=s, frame_time=c.period / M,
                                 start_phase=-c.shift)
        rot, _ = resampled_cycle(m, c, phases)
        J = c.layout.rot_joints
        err = quat.angle(out.rotations[:, J], rot[:, J])
        # Within the N-harmonic residual of that cycle (same RMS definition).
        rms = np.degrees(np.sqrt(np.mean(err ** 2) * J.size / (J.size + 1)))
        assert rms <= 1.05 * c.residual_summary()["rotation_rms_deg"] + 1e-6
        # At the coefficient level the identities are exact.
        np.testing.assert_allclose(fourier.evaluate(ca, phases, style=(ca, cb), s=s),
                                   fourier.evaluate(c, phases), atol=EXACT)
        assert rms > 0.01  # the comparison is not vacuous: 8 harmonics leave a residual
    assert cb.shift != 0.0


def test_output_loops_with_no_jump_in_value_or_velocity(walk, tired):
    r = fourier.style(walk, tired, 0.5)
    ca, cb = r.analyses["A"], r.analyses["B"]
    P = 0.5 * (ca.period + cb.period)
    assert r.report["period_s"] == pytest.approx(P, rel=1e-12)
    M = 40
    out = fourier.synthesize(ca, 3 * M + 2, style=(ca, cb), s=0.5, frame_time=P / M)
    q = out.rotations[:, 1:]
    # Value and velocity one period later are the same (the loop closes smoothly).
    assert quat.angle(q[M:2 * M + 2], q[:M + 2]).max() < 1e-9
    # The root's step per frame repeats too: its length and rise exactly, its direction
    # up to the clip's (tiny, estimated) turning rate.
    vel = np.diff(out.root_positions, axis=0)
    ground = np.linalg.norm(vel[:, [0, 2]], axis=1)
    np.testing.assert_allclose(ground[M:2 * M + 1], ground[:M + 1], atol=1e-9)
    np.testing.assert_allclose(vel[M:2 * M + 1, 1], vel[:M + 1, 1], atol=1e-9)
    np.testing.assert_allclose(vel[M:2 * M + 1], vel[:M + 1], atol=1e-4)
    # And in the default output (30 fps) the seam frames are not special: the largest
    # angular acceleration at a phase wrap is no larger than elsewhere.
    o = r.motion
    psi = ca.start_phase + o.times / P
    wraps = np.flatnonzero(np.diff(np.floor(psi)) > 0)
    acc = np.degrees(quat.angle(o.rotations[2:, 1:], quat.mul(o.rotations[1:-1, 1:], quat.inv_mul(
        o.rotations[:-2, 1:], o.rotations[1:-1, 1:])))).max(axis=1)
    assert wraps.size >= 3
    assert acc[np.clip(wraps - 1, 0, acc.size - 1)].max() <= acc.max()
    a = acc[np.clip(wraps - 1, 0, acc.size - 1)]
    assert a.max() <= 1.5 * np.percentile(acc, 99)


def test_loop_writes_whole_cycles_that_loop_as_a_file(walk, tired):
    # The plain blend (no planting): its speed and period blend linearly.
    r = fourier.style(walk, tired, 0.5, loop=True, duration=3.0, plant_feet=False)
    lp = r.report["loop"]
    P = r.report["period_s"]
    m, k = lp["frames_per_cycle"], lp["cycles"]
    assert m == round(P / walk.frame_time) and k == round(3.0 / P)
    assert abs(lp["time_scale"] - 1) < 0.5 / m
    out = r.motion
    assert out.n_frames == k * m and out.frame_time == walk.frame_time
    # One more cycle continues exactly where the file starts again.
    longer = fourier.style(walk, tired, 0.5, loop=True, duration=(k + 1) * P,
                           plant_feet=False).motion
    assert quat.angle(longer.rotations[k * m:, 1:], out.rotations[:m, 1:]).max() < 1e-9
    step = longer.root_positions[k * m] - longer.root_positions[(k - 1) * m]
    # Speeds and periods blend linearly, so the stride is the blended speed times the
    # blended period; the retiming keeps it.
    speed = 0.5 * (r.report["motions"]["A"]["root"]["speed"]
                   + r.report["motions"]["B"]["root"]["speed"])
    np.testing.assert_allclose(np.linalg.norm(step[[0, 2]]), speed * P, rtol=2e-3)
    with pytest.raises(MotionError, match="a looping output has one style"):
        fourier.style(walk, tired, 0.5, s_end=1.0, loop=True)


@pytest.mark.parametrize("period, fps", [(0.93, 30.0), (1.137, 30.0), (1.31, 30.0), (1.05, 120.0)])
def test_period_detection_within_half_a_frame_and_1_percent(period, fps):
    m = gait(5.0 if fps == 30 else 3.0, fps, period=period, phase0=0.37)
    rng = np.random.default_rng(81920417)
    noisy = quat.normalize(m.rotations + rng.normal(0, 0.004, m.rotations.shape))
    m = m.replace(rotations=noisy)
    est = fourier.detect_period(m)
    assert abs(est.period - period) < 0.5 * m.frame_time
    assert abs(est.period - period) < 0.01 * period
    assert est.contact_period == pytest.approx(period, abs=2 * m.frame_time)
    # Invariance to where the clip starts.
    for k in (5, 11, 23):
        e = fourier.detect_period(m.frames(slice(k, None)))
        assert abs(e.period - period) < 0.5 * m.frame_time
        assert abs(e.period - est.period) < 0.25 * m.frame_time


def test_period_detection_copes_with_two_and_a_half_cycles():
    period = 1.21
    m = gait(2.5 * period, 30.0, period=period, phase0=0.8)
    est = fourier.detect_period(m)
    assert abs(est.period - period) < 0.5 * m.frame_time
    c = fourier.analyze(m)
    assert c.start_frame + c.period_frames <= m.n_frames - 1


def test_contacts_correct_a_step_period():
    # A walker whose trunk bounces hard twice per stride and whose legs hardly move:
    # the autocorrelation's first strong peak is the step; heel strikes say stride.
    m = gait(6.0, 30.0, period=1.2, stride=20.0, arm=0.0, twist=0.0, bob=8.0,
             spine_bounce=1.0, lift=2.0)
    est = fourier.detect_period(m, min_period=0.3)
    steps = [p for p, _ in est.candidates if abs(p - 0.6) < 0.05]
    assert steps, "the test motion should have a step peak"
    assert est.source == "autocorrelation, corrected by foot contacts"
    assert abs(est.period - 1.2) < 0.5 * m.frame_time


def test_phase_interpolation_takes_the_shorter_arc():
    assert abs(fourier.interpolate_phase(3.0, -3.0, 0.5)) == pytest.approx(np.pi)
    assert fourier.interpolate_phase(3.0, -3.0, 0.0) == pytest.approx(3.0)
    assert fourier.interpolate_phase(3.0, -3.0, 1.0) == pytest.approx(-3.0)
    assert fourier.interpolate_phase(3.0, -3.0, 0.25) == pytest.approx(3.0 + 0.25 * (2 * np.pi - 6))
    # -pi and pi are the same phase
    assert abs(fourier.interpolate_phase(-3.0, 3.0, 0.5)) == pytest.approx(np.pi)


def _two_joint_cycle(phase: float, amplitude=0.3, n=245, period=1.0, fps=61.0) -> Motion:
    # 61 frames per cycle: the analysis samples fall on frames (no resampling error).
    sk = chain_skeleton(3)
    t = np.arange(n) / fps
    w = 2 * np.pi * t / period
    rot = quat.identity((n, sk.n_joints))
    rot[:, 1] = _rx(0.5 * np.cos(w))                   # the reference joint
    rot[:, 2] = _rx(amplitude * np.cos(w + phase))     # the joint whose phase differs
    return Motion.from_rotations(sk, rot, 1 / fps, root_positions=np.zeros((n, 3)))


def test_blending_phases_plus_and_minus_3_passes_through_pi():
    a, b = _two_joint_cycle(3.0), _two_joint_cycle(-3.0)
    r = fourier.style(a, b, 0.5, period=1.0, harmonics=1, align="j1")
    out = r.motion
    ref = quat.to_rotvec(out.rotations[:, 1])[:, 0]
    j2 = quat.to_rotvec(out.rotations[:, 2])[:, 0]
    # Phase pi relative to the reference: j2 = -0.3 / 0.5 * ref. Amplitude stays 0.3
    # (a Cartesian blend of the coefficients would give 0.3 |cos 3| = 0.297; a naive
    # phase average would give +0.3 cos, the opposite sign).
    np.testing.assert_allclose(j2, -0.6 * ref, atol=1e-9)
    assert np.abs(j2).max() == pytest.approx(0.3, abs=2e-3)


def test_extrapolated_amplitudes_stop_at_zero():
    a, b = _two_joint_cycle(0.0, 0.3), _two_joint_cycle(0.0, 0.05)
    j2 = {}
    for s in (1.0, 1.1, 1.5):
        out = fourier.style(a, b, s, period=1.0, harmonics=1, align="j1").motion
        j2[s] = quat.to_rotvec(out.rotations[:, 2])[:, 0]
    assert np.abs(j2[1.0]).max() == pytest.approx(0.05, abs=1e-6)
    assert np.abs(j2[1.1]).max() == pytest.approx(0.025, abs=1e-6)
    # 1.5 * 0.05 - 0.5 * 0.3 < 0: the swing stops rather than reversing.
    assert np.abs(j2[1.5]).max() < 1e-9


def test_unit_quaternions_throughout(walk, tired):
    for kw in ({"s": 0.5}, {"s": 2.5}, {"s": -1.0}, {"s": 0.0, "s_end": 1.5},
               {"s": 1.0, "transfer": gait(3.0, 30.0, period=0.95, stride=150.0)}):
        out = fourier.style(walk, tired, **kw).motion
        assert np.abs(np.linalg.norm(out.rotations, axis=-1) - 1).max() < UNIT
        assert np.all(np.einsum("tji,tji->tj", out.rotations[1:], out.rotations[:-1]) >= 0)


def test_constant_pose_cycle_has_only_a_mean():
    m = gait(3.0, 30.0)
    still = m.replace(rotations=np.broadcast_to(m.rotations[:1], m.rotations.shape),
                      translations=np.broadcast_to(m.translations[:1], m.translations.shape))
    c = fourier.analyze(still, period=1.0)
    assert np.abs(c.spectrum[:, 1:]).max() < 1e-12
    out = fourier.synthesize(c, 50)
    assert quat.angle(out.rotations, m.rotations[:1]).max() < EXACT
    np.testing.assert_allclose(out.root_positions, m.root_positions[:1].repeat(50, 0), atol=1e-9)


# ---------------------------------------------------------------------------
# Style measures move with s
# ---------------------------------------------------------------------------

def test_style_measures_move_monotonically_with_s(walk, tired):
    values = {}
    for s in (0.0, 0.5, 1.0, 1.5):
        out = fourier.style(walk, tired, s).motion
        values[s] = (trunk_lean_deg(out), arm_swing(out), fourier.detect_period(out).period)
    lean = [values[s][0] for s in (0.0, 0.5, 1.0, 1.5)]
    swing = [values[s][1] for s in (0.0, 0.5, 1.0, 1.5)]
    period = [values[s][2] for s in (0.0, 0.5, 1.0, 1.5)]
    assert np.all(np.diff(lean) > 0) and np.all(np.diff(swing) < 0) and np.all(np.diff(period) > 0)
    assert lean[0] == pytest.approx(trunk_lean_deg(walk), abs=0.2)
    assert lean[2] == pytest.approx(trunk_lean_deg(tired), abs=0.2)
    assert swing[0] == pytest.approx(arm_swing(walk), rel=0.02)
    assert swing[2] == pytest.approx(arm_swing(tired), rel=0.02)
    assert period[1] == pytest.approx((1.137 + 1.317) / 2, rel=0.01)
    assert period[3] == pytest.approx(1.137 + 1.5 * 0.18, rel=0.01)


# ---------------------------------------------------------------------------
# Root trajectory
# ---------------------------------------------------------------------------

def test_trajectory_starts_at_a_and_keeps_its_direction_and_blends_speed():
    a = gait(5.0, 30.0, heading0=0.7, start=(120.0, -40.0), phase0=0.3)
    b = gait(6.0, 30.0, heading0=-2.0, start=(0.0, 0.0), phase0=0.8, **TIRED)
    r = fourier.style(a, b, 0.5, plant_feet=False)      # the blended velocity, unplanted
    out = r.motion
    np.testing.assert_allclose(out.root_positions[0, [0, 2]], a.root_positions[0, [0, 2]], atol=0.5)
    d = out.root_positions[-1] - out.root_positions[0]
    assert np.degrees(abs(np.arctan2(d[0], d[2]) - 0.7)) < 0.2
    speed = 0.5 * (NORMAL["stride"] / NORMAL["period"] + TIRED["stride"] / TIRED["period"])
    assert r.report["motions"]["A"]["root"]["speed"] == pytest.approx(130 / 1.1, rel=1e-4)
    assert r.report["motions"]["B"]["root"]["stride_length"] == pytest.approx(100, rel=1e-3)
    assert np.linalg.norm(d[[0, 2]]) / out.duration == pytest.approx(speed, rel=0.01)


def test_trajectory_of_a_curved_walk_keeps_turning():
    kappa = 1 / 400.0
    a = gait(6.0, 30.0, curvature=kappa)
    b = gait(6.0, 30.0, curvature=kappa, phase0=0.4, **TIRED)
    out = fourier.style(a, b, 0.5, duration=12.0).motion
    hf = heading_frame(out, "y")
    speed = 0.5 * (130 / 1.1 + 100 / 1.32)
    rate = (hf.yaw[-1] - hf.yaw[0]) / out.duration
    assert rate == pytest.approx(speed * kappa, rel=0.02)


def test_planting_feet_stops_the_blend_sliding(walk, tired):
    plain = fourier.style(walk, tired, 0.5, plant_feet=False)
    planted = fourier.style(walk, tired, 0.5, plant_feet=True)
    assert stance_slide(walk) < 1.0 and stance_slide(tired) < 1.0        # cm/s
    assert stance_slide(plain.motion) > 5.0
    assert stance_slide(planted.motion) < 0.3 * stance_slide(plain.motion)
    feet = planted.report["feet"]
    # The op's own figure (where both feet are down and disagree, they share the slide).
    assert feet["planted"] and feet["foot_slide_m_s"] < 0.6 * feet["foot_slide_unplanted_m_s"]
    assert plain.report["feet"]["foot_slide_m_s"] == pytest.approx(
        feet["foot_slide_unplanted_m_s"])
    # Only the root's path and the legs holding the plants change (fix-feet): every
    # other joint's rotation is the blend's.
    legs = {j for f in Rig.from_skeleton(walk.skeleton).feet for j in (f.hip, f.knee, f.ankle)}
    J = [j for j in planted.analyses["A"].layout.rot_joints if j not in legs]
    assert len(J) < len(planted.analyses["A"].layout.rot_joints)
    assert quat.angle(plain.motion.rotations[:, J], planted.motion.rotations[:, J]).max() < EXACT
    assert planted.report["feet"]["legs"]["drift_m"]["after"] < 1e-3


def test_planting_a_planted_walk_keeps_its_path(walk, tired):
    plain = fourier.style(walk, tired, 0.0, plant_feet=False).motion
    planted = fourier.style(walk, tired, 0.0, plant_feet=True).motion
    d = np.linalg.norm(plain.root_positions[-1] - plain.root_positions[0])
    err = np.linalg.norm(planted.root_positions - plain.root_positions, axis=1).max()
    assert err < 0.01 * d


def test_planting_works_with_ramps_loops_and_transfer(walk, tired):
    ramp = fourier.style(walk, tired, 0.0, s_end=1.5, plant_feet=True, duration=8.0)
    assert "at_s_end" in ramp.report["feet"]
    loop = fourier.style(walk, tired, 0.5, plant_feet=True, loop=True, duration=0.0)
    m = loop.report["loop"]["frames_per_cycle"]
    assert loop.motion.n_frames == m
    fast = gait(4.0, 30.0, period=0.95, stride=150.0, phase0=0.2)
    trans = fourier.style(walk, tired, 1.0, transfer=fast, plant_feet=True)
    for out in (ramp.motion, loop.motion, trans.motion):
        assert np.abs(np.linalg.norm(out.rotations, axis=-1) - 1).max() < UNIT
    assert stance_slide(trans.motion) < stance_slide(fourier.style(
        walk, tired, 1.0, transfer=fast, plant_feet=False).motion)


# ---------------------------------------------------------------------------
# Alignment, averaging, transfer, ramps
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["correlation", "contacts", "LeftUpLeg"])
def test_alignment_recovers_a_time_shift(walk, method):
    shifted = gait(6.0, 30.0, period=1.137, phase0=0.13 + 0.29)
    ca = fourier.analyze(walk, label="A")
    cb = fourier.align_phase(ca, fourier.analyze(shifted, label="B"), method)
    phases = np.linspace(0, 1, 50, endpoint=False)
    err = np.abs(fourier.evaluate(cb, phases) - fourier.evaluate(ca, phases))[:, ca.layout.rot]
    # Correlation and the joint's phase recover the shift to the resampling error;
    # contact onsets are whole frames (1/34 of a cycle).
    tol = 0.25 if method == "contacts" else 0.01
    assert err.max() < tol


def test_cycles_are_averaged_and_an_outlier_rejected():
    period = 1.0
    clean = gait(4 * period, 30.0, period=period)        # exactly 4 cycles + 1 frame
    rot = clean.rotations.copy()
    j = clean.skeleton.joint_index("Chest")
    rot[62:78, j] = quat.mul(rot[62:78, j], _rz(np.full(16, 0.6)))  # inside cycle 2
    bumped = clean.replace(rotations=rot)
    c = fourier.analyze(bumped, period=period, cycles=4)
    assert c.start_frame == 0.0
    assert c.cycles_rejected == (2,) and c.cycles_used == (0, 1, 3)
    ref = fourier.analyze(clean, period=period, cycles=4)
    assert ref.cycles_rejected == () and ref.start_frame == 0.0
    # The average of the three clean cycles is the clean cycle (the root velocities
    # only nearly: the first and last frames' velocities are one-sided differences).
    rot = np.r_[np.arange(c.layout.rel.stop)]
    np.testing.assert_allclose(c.samples[:, rot], ref.samples[:, rot], atol=1e-9)
    np.testing.assert_allclose(c.samples, ref.samples, atol=0.05)
    first3 = fourier.analyze(bumped, period=period, cycles=3)     # too few to reject
    assert np.abs(first3.samples - ref.samples).max() > 0.01


def test_transfer_with_c_equal_to_a_is_interpolation_and_beta_0_is_c(walk, tired):
    # The mixing itself (planting re-derives the root path from the feet afterwards).
    inter = fourier.style(walk, tired, 0.7, plant_feet=False).motion
    trans = fourier.style(walk, tired, 0.7, transfer=walk, plant_feet=False).motion
    assert quat.angle(inter.rotations, trans.rotations).max() < EXACT
    np.testing.assert_allclose(inter.translations, trans.translations, atol=1e-6)
    fast = gait(4.0, 30.0, period=0.95, stride=150.0, phase0=0.2)
    zero = fourier.style(walk, tired, 0.0, transfer=fast, plant_feet=False)
    alone = fourier.synthesize(fourier.analyze(fast), fast.n_frames)
    assert quat.angle(zero.motion.rotations, alone.rotations).max() < EXACT
    # The difference is applied: C's lean grows by B's minus A's, its period likewise.
    full = fourier.style(walk, tired, 1.0, transfer=fast)
    gain = trunk_lean_deg(tired) - trunk_lean_deg(walk)
    assert trunk_lean_deg(full.motion) - trunk_lean_deg(fast) == pytest.approx(gain, abs=0.3)
    p = {k: v["period_s"] for k, v in full.report["motions"].items()}
    assert full.report["period_s"] == pytest.approx(p["C"] + p["B"] - p["A"], rel=1e-12)
    assert p["C"] == pytest.approx(0.95, rel=0.01)


def test_ramp_changes_style_smoothly(walk, tired):
    flat = fourier.style(walk, tired, 0.3).motion
    same = fourier.style(walk, tired, 0.3, s_end=0.3).motion
    assert np.array_equal(flat.rotations, same.rotations)
    ramp = fourier.style(walk, tired, 0.0, s_end=1.0, duration=12.0).motion
    q = ramp.rotations[:, 1:]
    step = quat.angle(q[1:], q[:-1])
    acc = np.abs(np.diff(step, axis=0)).max()
    assert acc < 3 * np.abs(np.diff(quat.angle(flat.rotations[1:, 1:], flat.rotations[:-1, 1:]),
                                    axis=0)).max()
    lean_start = trunk_lean_deg(ramp.frames(slice(0, 40)))
    lean_end = trunk_lean_deg(ramp.frames(slice(-40, None)))
    assert lean_start == pytest.approx(trunk_lean_deg(walk), abs=1.0)
    assert lean_end == pytest.approx(trunk_lean_deg(tired), abs=1.0)


def test_a_ramp_shorter_than_a_cycle_is_fine(walk, tired):
    # The period shrinks fast: extrapolating the ramp past the end would go negative.
    out = fourier.style(walk, tired, 1.0, s_end=-4.0, duration=0.5).motion
    assert out.n_frames == 16 and np.all(np.isfinite(out.translations))


def test_ramps_are_evaluated_in_blocks_without_changing_them(walk, tired, monkeypatch):
    whole = fourier.style(walk, tired, -0.5, s_end=2.0, duration=9.0).motion
    monkeypatch.setattr(fourier_synthesis, "_BLOCK", 7)
    blocks = fourier.style(walk, tired, -0.5, s_end=2.0, duration=9.0).motion
    assert quat.angle(whole.rotations, blocks.rotations).max() < 1e-12
    np.testing.assert_allclose(whole.translations, blocks.translations, atol=1e-9)


def _z_up(m: Motion) -> Motion:
    """The same motion with Z up: the whole body turned +90 degrees about X."""
    turn = _rx(np.pi / 2)
    rot = m.rotations.copy()
    rot[:, 0] = quat.mul(turn, rot[:, 0])
    tr = m.translations.copy()
    tr[:, 0] = quat.mul_vec(turn, tr[:, 0])
    return m.replace(rotations=rot, translations=tr)


def test_z_up_clips_give_the_same_result_turned(walk, tired):
    y = fourier.style(walk, tired, 0.6)
    z = fourier.style(_z_up(walk), _z_up(tired), 0.6, up="auto")
    assert "up Z" in z.report["units"]
    py = quat.mul_vec(_rx(np.pi / 2), world_positions(y.motion))
    np.testing.assert_allclose(world_positions(z.motion), py, atol=1e-6)


def test_few_frames_per_cycle_are_upsampled_for_the_harmonics():
    m = gait(6.0, 12.0, period=1.0)           # 12 frames per cycle
    c = fourier.analyze(m, harmonics=8)
    assert c.samples_per_cycle == 17 and c.harmonics == 8
    # All harmonics still pass through the (upsampled) samples.
    M = c.samples_per_cycle
    every = fourier.analyze(m, harmonics=0)
    assert every.samples_per_cycle == 13
    np.testing.assert_allclose(fourier.evaluate(every, np.arange(13) / 13), every.samples,
                               atol=EXACT)
    out = fourier.synthesize(c, M, frame_time=c.period / M, start_phase=0.0)
    rot, _ = resampled_cycle(m, c, np.arange(M) / M)
    J = c.layout.rot_joints
    assert quat.angle(out.rotations[:, J], rot[:, J]).max() < np.radians(2.0)


# ---------------------------------------------------------------------------
# Skeletons and errors
# ---------------------------------------------------------------------------

def _renamed(m: Motion, old: str, new: str) -> Motion:
    names = tuple(new if n == old else n for n in m.skeleton.names)
    return Motion(m.skeleton.with_names(names), m.rotations, m.translations, m.frame_time)


def test_skeletons_must_match_by_name(walk, tired):
    with pytest.raises(MotionError, match=r"only in A: LeftHand_End; only in B: LeftHandTip"):
        fourier.style(walk, _renamed(tired, "LeftHand_End", "LeftHandTip"), 0.5)
    sk = tired.skeleton
    parents = sk.parents.copy()
    parents[sk.joint_index("Head")] = sk.joint_index("Chest")
    moved = Motion(Skeleton(sk.names, parents, sk.offsets, sk.channels, sk.end_sites),
                   tired.rotations, tired.translations, tired.frame_time)
    with pytest.raises(MotionError,
                       match=r"different parents: Head \(parent Neck in A, Chest in B\)"):
        fourier.style(walk, moved, 0.5)


def test_long_difference_lists_are_shortened(walk):
    sk = walk.skeleton
    other = Motion(sk.with_names(tuple("x_" + n for n in sk.names)), walk.rotations,
                   walk.translations, walk.frame_time)
    with pytest.raises(MotionError, match=r"only in A: Hips, .*, \.\.\. \(18 more\); only in B"):
        fourier.style(walk, other, 0.5)


def test_joint_order_does_not_matter(walk, tired):
    sk = tired.skeleton
    legs = [j for j in range(sk.n_joints) if "Leg" in sk.names[j] or "Foot" in sk.names[j]
            or "Toe" in sk.names[j]]
    rest = [j for j in range(sk.n_joints) if j not in legs]
    order = np.array(rest[:1] + legs + rest[1:])
    where = {int(o): i for i, o in enumerate(order)}
    psk = Skeleton([sk.names[i] for i in order],
                   [-1] + [where[int(sk.parents[i])] for i in order[1:]],
                   sk.offsets[order], [sk.channels[i] for i in order], sk.end_sites[order])
    perm = Motion(psk, tired.rotations[:, order], tired.translations[:, order], tired.frame_time)
    a = fourier.style(walk, tired, 0.5).motion
    b = fourier.style(walk, perm, 0.5).motion
    assert quat.angle(a.rotations, b.rotations).max() < EXACT


@pytest.mark.parametrize("kwargs, message", [
    ({"period": "soon"}, r"period of the motions must be 'auto' or seconds, got 'soon'"),
    ({"period": -1.0}, r"must be a positive number of seconds"),
    ({"cycles": 9}, r"A \(6 s\) holds [0-9.]+ cycles of 1.1[0-9]* s; 9 cycles requested"),
    ({"period": 7.0}, r"A \(6 s\) holds 0.86 cycles of 7 s; 1 cycle requested"),
    ({"harmonics": -1}, r"harmonics must be 0 \(all\) or more, got -1"),
    ({"s": -9.0}, r"period extrapolates to"),
    ({"align": "Tail"}, r"unknown joint 'Tail'"),
    ({"duration": -1.0}, r"duration must be a non-negative"),
    ({"s": float("nan")}, r"s must be a finite number, got nan"),
    ({"s_end": float("inf")}, r"s_end must be a finite number, got inf"),
])
def test_errors_name_the_problem(walk, tired, kwargs, message):
    s = kwargs.pop("s", 0.5)
    with pytest.raises(MotionError, match=message):
        fourier.style(walk, tired, s, **kwargs)


def test_too_short_and_aperiodic_clips_are_refused():
    with pytest.raises(MotionError, match="too short to find a cycle"):
        fourier.detect_period(gait(0.5, 30.0))
    rng = np.random.default_rng(5523)
    m = gait(4.0, 30.0)
    drift = np.cumsum(rng.normal(0, 0.05, m.rotations.shape[:2] + (3,)), axis=0)
    walkabout = m.replace(rotations=quat.from_rotvec(drift))
    with pytest.raises(MotionError, match="no repeating cycle found"):
        fourier.detect_period(walkabout)


def test_different_length_units_are_refused(walk, tired):
    from mocapcli.ops.transform import scale
    with pytest.raises(MotionError, match="same length unit"):
        fourier.style(walk, scale(tired, 0.01), 0.5)


def test_inputs_are_not_modified(walk, tired):
    before = walk.rotations.copy(), tired.translations.copy()
    fourier.style(walk, tired, 1.5)
    assert np.array_equal(before[0], walk.rotations)
    assert np.array_equal(before[1], tired.translations)


def test_deterministic(walk, tired):
    a = fourier.style(walk, tired, 0.8).motion
    b = fourier.style(walk, tired, 0.8).motion
    assert np.array_equal(a.rotations, b.rotations)
    assert np.array_equal(a.translations, b.translations)


# ---------------------------------------------------------------------------
# Real style pairs
# ---------------------------------------------------------------------------

BANDAI = "bandai-namco/dataset-1/dataset-1_walk_{}_001.bvh"
XIA = "deep-motion-editing-xia/{}.bvh"


def _analysed_window(m: Motion, c: fourier.CycleAnalysis) -> Motion:
    a = int(np.floor(c.start_frame))
    return m.frames(slice(a, int(np.ceil(c.start_frame + c.cycles * c.period_frames)) + 1))


@pytest.mark.realdata
@pytest.mark.parametrize("a_name, b_name, measure, direction", [
    (BANDAI.format("normal"), BANDAI.format("tired"), "lean", +1),
    (BANDAI.format("normal"), BANDAI.format("tired"), "swing", -1),
    (BANDAI.format("normal"), BANDAI.format("tired"), "period", +1),
    (BANDAI.format("normal"), BANDAI.format("happy"), "swing", +1),
    (BANDAI.format("normal"), BANDAI.format("happy"), "lean", +1),
    (BANDAI.format("normal"), BANDAI.format("happy"), "period", -1),
    (XIA.format("neutral_01_000"), XIA.format("strutting_01_000"), "lean", -1),
    (XIA.format("neutral_01_000"), XIA.format("strutting_01_000"), "period", -1),
    (XIA.format("neutral_01_000"), XIA.format("sexy_01_000"), "lean", -1),
    (XIA.format("neutral_01_000"), XIA.format("sexy_01_000"), "period", +1),
])
def test_real_style_pairs_move_monotonically(real_data, a_name, b_name, measure, direction):
    a = read_bvh(str(real_file(real_data, a_name)))
    b = read_bvh(str(real_file(real_data, b_name)))
    fn = {"lean": trunk_lean_deg, "swing": arm_swing,
          "period": lambda m: fourier.detect_period(m).period}[measure]
    results = {s: fourier.style(a, b, s) for s in (0.0, 0.5, 1.0, 1.5)}
    values = np.array([fn(results[s].motion) for s in (0.0, 0.5, 1.0, 1.5)])
    ca, cb = results[0.0].analyses["A"], results[0.0].analyses["B"]
    if measure == "period":
        va, vb = ca.period, cb.period
    else:
        va, vb = fn(_analysed_window(a, ca)), fn(_analysed_window(b, cb))
    print(measure, values, va, vb)
    assert np.all(direction * np.diff(values) > 0), values
    # From A's value (over A's analysed cycle) through B's, and beyond at s = 1.5.
    spread = abs(vb - va)
    assert abs(values[0] - va) < 0.15 * spread, (values, va, vb)
    assert abs(values[2] - vb) < 0.15 * spread, (values, va, vb)
    assert direction * (values[3] - vb) > 0.15 * spread


@pytest.mark.realdata
@pytest.mark.parametrize("name", [BANDAI.format("normal"), BANDAI.format("tired"),
                                  BANDAI.format("happy"), XIA.format("neutral_01_000"),
                                  XIA.format("strutting_01_000")])
def test_real_walk_periods_agree_with_foot_contacts(real_data, name):
    m = read_bvh(str(real_file(real_data, name)))
    est = fourier.detect_period(m)
    assert est.source == "autocorrelation"
    assert est.contact_intervals >= 2
    assert est.period == pytest.approx(est.contact_period, rel=0.05)
    assert 0.85 < est.period < 1.5


# ---------------------------------------------------------------------------
# The pipeline step and the example config
# ---------------------------------------------------------------------------

def test_step_calls_the_op_with_the_cli_parameter_names(walk, tired):
    import inspect

    from mocapcli.pipeline.steps import get_step
    step = get_step("fourier-style")
    assert step.function is fourier.style and step.motion_param == "a"
    assert set(step.references) == {"a", "b", "transfer"}
    names = set(inspect.signature(fourier.style).parameters)
    assert {p.name for p in step.params} == names
    defaults = {p.name: p.default for p in step.params if not p.required}
    result = step.function(a=walk, b=tired, **{**defaults, "s": 0.25})
    assert isinstance(result.motion, Motion) and result.report["s"] == 0.25
    assert result.report["motions"]["B"]["period_s"] > 0


def test_example_config_is_valid_for_the_registry():
    import yaml
    from conftest import REPO, SAMPLES

    from mocapcli.pipeline.steps import get_step
    spec = yaml.safe_load((REPO / "configs" / "fourier_style.yaml").read_text())
    assert spec["version"] == 1
    assert [st["with"]["s"] for st in spec["steps"]] == [0.0, 0.5, 1.0, 1.5]
    for st in spec["steps"]:
        step = get_step(st["op"])
        assert step is not None
        declared = {p.name for p in step.params}
        assert set(st["with"]) <= declared
        assert all(st["with"][r] in spec["inputs"] for r in ("a", "b"))
    assert set(spec["outputs"]) == {st["id"] for st in spec["steps"]}
    assert {(REPO / "configs" / p).resolve() for p in spec["inputs"].values()} == {
        SAMPLES / "walk.bvh", SAMPLES / "walk_tired.bvh"}


@pytest.mark.realdata
def test_real_blend_plants_its_feet(real_data):
    a = read_bvh(str(real_file(real_data, BANDAI.format("normal"))))
    b = read_bvh(str(real_file(real_data, BANDAI.format("tired"))))
    plain = fourier.style(a, b, 0.5, plant_feet=False)
    planted = fourier.style(a, b, 0.5, plant_feet=True)
    # cm/s: the recordings themselves slide ~2-4 cm/s; a plain blend ~20, planted ~4.
    assert stance_slide(a) < 5 and stance_slide(b) < 5
    assert stance_slide(plain.motion) > 10
    assert stance_slide(planted.motion) < 0.35 * stance_slide(plain.motion)
    assert planted.report["feet"]["foot_slide_m_s"] < 0.05


# ---------------------------------------------------------------------------
# data-samples (generated by the project, in the repo)
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name, period", [("walk", 1.1), ("walk_tired", 1.3), ("run", 0.7)])
def test_sample_periods_are_found(name, period):
    from conftest import SAMPLES
    m = read_bvh(str(SAMPLES / f"{name}.bvh"))
    est = fourier.detect_period(m)
    # The samples repeat exactly: a tenth of a frame.
    assert abs(est.period - period) < 0.1 * m.frame_time
    assert est.contact_period == pytest.approx(period, abs=m.frame_time)


def test_sample_walks_blend_monotonically_normal_to_tired():
    from conftest import SAMPLES
    a = read_bvh(str(SAMPLES / "walk.bvh"))
    b = read_bvh(str(SAMPLES / "walk_tired.bvh"))
    outs = [fourier.style(a, b, s, plant_feet=True).motion for s in (0.0, 0.5, 1.0, 1.5)]
    lean = np.array([trunk_lean_deg(m) for m in outs])
    swing = np.array([arm_swing(m) for m in outs])
    assert np.all(np.diff(lean) > 2.0) and np.all(np.diff(swing) < -5.0)
    assert lean[0] == pytest.approx(trunk_lean_deg(a), abs=0.2)
    assert lean[2] == pytest.approx(trunk_lean_deg(b), abs=0.2)
    assert swing[0] == pytest.approx(arm_swing(a), rel=0.02)
    assert swing[2] == pytest.approx(arm_swing(b), rel=0.02)
    assert all(stance_slide(m) < 2.0 for m in outs)                  # cm/s


# ---------------------------------------------------------------------------
# Planted feet by default (issue 14, item 4)
# ---------------------------------------------------------------------------

#: Default output's stance slide / the larger input's, half way between two recorded
#: walk styles. The root's velocity can cancel the slide of one contact point at a
#: time: where a blend's heel and toe (or two feet) disagree they share it, so the
#: planted blend slides a little more than the recordings (1.44x measured on Bandai
#: normal/elderly); the plain blend slides 7x as much.
PLANTED_SLIDE_RATIO = 1.5
#: The data-samples walks are synthetic and perfectly planted (0.0 cm/s): an absolute
#: bound, cm/s (planted blends 1.0-1.6, plain blends 3.6 at s = 0.5 and 7.4 at s = 1.5).
SAMPLE_SLIDE_CM_S = 2.0
STYLES_2 = "bandai-namco/dataset-2/dataset-2_walk_{}_001.bvh"


@pytest.mark.realdata
def test_default_blend_of_two_bandai_styles_plants_its_feet(real_data):
    a = read_bvh(str(real_file(real_data, STYLES_2.format("normal"))))
    b = read_bvh(str(real_file(real_data, STYLES_2.format("elderly"))))
    inputs = max(stance_slide(a), stance_slide(b))
    out = fourier.style(a, b, 0.5)
    assert out.report["feet"]["planted"]
    assert stance_slide(out.motion) <= PLANTED_SLIDE_RATIO * inputs
    assert stance_slide(fourier.style(a, b, 0.5, plant_feet=False).motion) > 5 * inputs


@pytest.mark.parametrize("s", [0.5, 1.5])
def test_default_blend_of_the_sample_walks_plants_its_feet(s):
    from conftest import SAMPLES
    a = read_bvh(str(SAMPLES / "walk.bvh"))
    b = read_bvh(str(SAMPLES / "walk_tired.bvh"))
    assert stance_slide(fourier.style(a, b, s).motion) < SAMPLE_SLIDE_CM_S
    assert stance_slide(fourier.style(a, b, s, plant_feet=False).motion) > SAMPLE_SLIDE_CM_S


@pytest.mark.realdata
def test_default_blend_slides_no_more_than_its_inputs(real_data):
    # The root's velocity alone left 1.2-1.45x the recordings' slide on Bandai blends
    # (heel and toe disagree) and 1.1-1.6 cm/s on the perfectly planted sample walks;
    # the legs' IK holding (fix-feet) after it leaves every plant still.
    from conftest import SAMPLES
    pairs = [(real_file(real_data, STYLES_2.format("normal")),
              real_file(real_data, STYLES_2.format("elderly"))),
             (SAMPLES / "walk.bvh", SAMPLES / "walk_tired.bvh")]
    for pa, pb in pairs:
        a, b = read_bvh(str(pa)), read_bvh(str(pb))
        assert stance_slide(fourier.style(a, b, 0.5).motion) <= max(stance_slide(a),
                                                                    stance_slide(b))
