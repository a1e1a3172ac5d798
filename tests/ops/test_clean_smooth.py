"""Smoothing (``smooth``, ``clean --smooth``): noise removed, peaks kept, nothing flips.

Real clips of the corpus, cropped to a few seconds, with seeded noise of 1 degree
(RMS angle, random axes) on every rotation and 5 mm (RMS) on the root position. The
"clean" clip each result is compared with is the recording band-limited at
:data:`CLEAN_BAND_HZ` by an independent method (component-wise zero-phase filtering of
its sign-continuous quaternions): a recording carries its own mocap jitter, and no
filter can be asked to reproduce that jitter while removing the injected noise.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import real_file
from scipy import signal

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError, SpecError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.clean.smooth import (
    Butterworth,
    OneEuro,
    SavitzkyGolay,
    parse_smooth,
    smooth_motion,
)
from mocapcli.ops.timing import trim
from mocapcli.samples import walk

#: 120 fps recordings: CMU 12_01 (a walk) and Xia's neutral walk, with the seconds
#: skipped at the start (CMU 12_01 begins with a T-pose) and kept.
CLIPS = {"pybvh/cmu_12_01_walk.bvh": (0.5, 3.5),
         "deep-motion-editing-xia/neutral_01_000.bvh": (0.25, 2.4)}
#: The band of the clean clips: a walk's joint rotations lie well below it.
CLEAN_BAND_HZ = 5.0
#: Injected noise: RMS rotation angle and RMS root displacement, as the issue states.
NOISE_DEG, NOISE_M = 1.0, 0.005
#: The issue's requirements.
MIN_JERK_DROP = 5.0
PEAK_TOLERANCE = 0.02
MAX_FLIP_DEG = 1.0
#: Joints whose peak amplitude is compared: those that swing at least this far from
#: their mean (legs, arms, spine and root). The noise left after a low-pass moves a
#: joint's largest angle by up to about 0.4 degree, which is 2 % of 20 degrees; for a
#: finger that moves 5 degrees no filter can keep its peak within 2 %.
MOVING_JOINT_DEG = 20.0
#: The ±180 case: the root spins this many turns over the clip (through ±180 degrees
#: of heading three times).
SPIN_TURNS = 1.5
#: One setting of each filter, each meeting every requirement on these clips.
FILTERS = ("butterworth:6", "savgol:21", "one-euro:5,5")
#: What is left of the noise after a 6 Hz low-pass of a 60 fps clip: the residual of
#: 1 degree of white noise in a fifth of the band is 0.26 degree per axis; its largest
#: over a clip's frames is about 4 standard deviations.
RESIDUAL_DEG = 2.0


def _band_limited(m: Motion, hz: float) -> Motion:
    sos = signal.butter(4, hz, fs=m.fps, output="sos")
    q = quat.normalize(signal.sosfiltfilt(sos, quat.unroll(m.rotations, 0), axis=0))
    tr = m.translations.copy()
    moving = m.skeleton.animated_translation
    tr[:, moving] = signal.sosfiltfilt(sos, m.translations[:, moving], axis=0)
    return m.replace(rotations=q, translations=tr)


def _spun(m: Motion, turns: float) -> Motion:
    yaw = np.linspace(0.0, 2 * np.pi * turns, m.n_frames)
    spin = quat.from_axis_angle([0.0, 1.0, 0.0], yaw)
    rot = m.rotations.copy()
    rot[:, 0] = quat.mul(spin, m.rotations[:, 0])
    # w >= 0, as Euler angles read from a file give them: the sign jumps where the
    # heading passes 180 degrees.
    return m.replace(rotations=np.where(rot[..., :1] < 0, -rot, rot))


def _noisy(m: Motion, rng: np.random.Generator) -> Motion:
    sk = m.skeleton
    turning = np.array([bool(sk.rotation_order(j)) for j in range(sk.n_joints)])
    rotvec = rng.normal(0.0, np.radians(NOISE_DEG) / np.sqrt(3), m.rotations.shape[:2] + (3,))
    rotvec[:, ~turning] = 0.0
    rot = quat.normalize(quat.mul(m.rotations, quat.from_rotvec(rotvec)))
    tr = m.translations.copy()
    u = resolve_units(m)
    tr[:, 0] += rng.normal(0.0, float(u.from_metres(NOISE_M)) / np.sqrt(3), tr[:, 0].shape)
    return m.replace(rotations=rot, translations=tr)


def _jerk(m: Motion) -> float:
    """Mean norm of the third time derivative of every joint's world position."""
    d3 = np.diff(world_positions(m), 3, axis=0) / m.frame_time ** 3
    return float(np.mean(np.linalg.norm(d3, axis=-1)))


def _peaks(m: Motion) -> np.ndarray:
    """(J,) each joint's largest angle from its mean rotation (radians)."""
    q = quat.unroll(m.rotations, 0)
    return quat.angle(q, quat.normalize(q.mean(axis=0))[None]).max(axis=0)


def _flips_deg(result: Motion, clean: Motion, joints=slice(None)) -> float:
    """The largest change, from one frame to the next, of the rotation between the
    result and the clean clip (degrees): a sign flip or a wrap is a jump of this error;
    the filter's smooth residual moves it by hundredths of a degree per frame."""
    err = quat.inv_mul(clean.rotations[:, joints], result.rotations[:, joints])
    return float(np.degrees(quat.angle(err[1:], err[:-1])).max())


def _clip(real_data, name: str, turns: float) -> tuple[Motion, Motion]:
    m = read_bvh(real_file(real_data, name))
    start_s, seconds = CLIPS[name]
    start = int(round(start_s / m.frame_time))
    m = trim(m, start, start + int(round(seconds / m.frame_time)))
    clean = _band_limited(m, CLEAN_BAND_HZ)
    if turns:
        clean = _spun(clean, turns)
    return clean, _noisy(clean, np.random.default_rng(18))


@pytest.fixture(scope="module", params=[(c, s) for c in CLIPS for s in (0.0, SPIN_TURNS)],
                ids=lambda p: f"{p[0].split('/')[-1]}{'-spin' if p[1] else ''}")
def clip(request, real_data):
    return _clip(real_data, *request.param)


@pytest.fixture(scope="module", params=list(CLIPS), ids=lambda c: f"{c.split('/')[-1]}-spin")
def spinning_clip(request, real_data):
    """The clips with the root spun through 180 degrees, where quaternion signs change."""
    return _clip(real_data, request.param, SPIN_TURNS)


@pytest.mark.parametrize("spec", FILTERS)
def test_jerk_falls_and_nothing_flips(clip, spec):
    clean, noisy = clip
    smoothed = smooth_motion(noisy, parse_smooth(spec)).motion
    assert _jerk(noisy) / _jerk(smoothed) >= MIN_JERK_DROP
    assert _flips_deg(smoothed, clean) <= MAX_FLIP_DEG


@pytest.mark.parametrize("spec", FILTERS)
def test_peak_amplitudes_are_kept(clip, spec):
    clean, noisy = clip
    smoothed = smooth_motion(noisy, parse_smooth(spec)).motion
    before, after = _peaks(clean), _peaks(smoothed)
    moving = before > np.radians(MOVING_JOINT_DEG)
    assert moving.sum() >= 5
    assert np.max(np.abs(after[moving] - before[moving]) / before[moving]) <= PEAK_TOLERANCE


def test_the_flip_measure_sees_a_naive_filter_flip(spinning_clip):
    """Filtering raw quaternion components (no sign continuity, no reference) flips."""
    clean, noisy = spinning_clip
    assert np.any(quat.dot(noisy.rotations[1:, 0], noisy.rotations[:-1, 0]) < 0), \
        "the spun clip's root quaternions change sign"
    naive = noisy.replace(rotations=quat.normalize(
        Butterworth(6.0).apply(noisy.rotations, noisy.frame_time)))
    assert _flips_deg(naive, clean) > 10 * MAX_FLIP_DEG


def test_a_joint_turning_through_180_degrees_is_smoothed_without_a_flip():
    """A synthetic joint spinning at a steady 1 rev/s about a tilted axis, with noise."""
    rng = np.random.default_rng(5)
    base = walk()
    j = base.skeleton.joint_index("Head")
    t = base.times
    axis = np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2])
    truth = quat.from_axis_angle(axis, 2 * np.pi * t)
    rot = base.rotations.copy()
    rot[:, j] = truth
    clean = base.replace(rotations=rot)
    noise = quat.from_rotvec(rng.normal(0, np.radians(NOISE_DEG) / np.sqrt(3), (len(t), 3)))
    rot[:, j] = quat.mul(truth, noise)
    out = smooth_motion(base.replace(rotations=rot), parse_smooth("butterworth:6")).motion
    err = np.degrees(quat.angle(out.rotations[:, j], truth))
    assert err.max() < RESIDUAL_DEG
    assert _flips_deg(out, clean, [j]) <= MAX_FLIP_DEG


def test_fixed_channels_are_left_exactly():
    m = walk()
    out = smooth_motion(m, parse_smooth("butterworth:6")).motion
    fixed = ~m.skeleton.animated_translation
    assert np.array_equal(out.translations[:, fixed], m.translations[:, fixed])
    still = [j for j in range(m.n_joints) if not m.skeleton.rotation_order(j)]
    assert np.array_equal(out.rotations[:, still], m.rotations[:, still])


@pytest.mark.parametrize("text, value", [
    ("butterworth:6", Butterworth(6.0)), ("Butterworth:2.5", Butterworth(2.5)),
    ("savgol:31", SavitzkyGolay(31)), ("one-euro:1,0.5", OneEuro(1.0, 0.5)),
    ("one_euro:1,0", OneEuro(1.0, 0.0)),
])
def test_parse(text, value):
    assert parse_smooth(text) == value
    assert parse_smooth(str(value)) == value


@pytest.mark.parametrize("text, words", [
    ("gauss:3", "unknown filter 'gauss'"), ("butterworth", "KIND:ARGS"),
    ("butterworth:0", "greater than 0"), ("butterworth:x", "expected a number"),
    ("butterworth:6,7", "takes 1 value"), ("savgol:30", "odd number"),
    ("savgol:3", "greater than 4"), ("savgol:21.5", "whole number"),
    ("one-euro:1", "takes 2 values"), ("one-euro:1,-1", "beta"),
    ("one-euro:0,1", "minimum cutoff"),
])
def test_parse_errors(text, words):
    with pytest.raises(SpecError, match="^smooth: ") as err:
        parse_smooth(text)
    assert words in str(err.value)


def test_mapping_errors_carry_the_key():
    with pytest.raises(SpecError) as err:
        parse_smooth({"kind": "savgol", "window": 30})
    assert err.value.key == ".window"
    with pytest.raises(SpecError) as err:
        parse_smooth({"kind": "butterworth", "cutoff": 6})
    assert err.value.key == ".cutoff"


@pytest.mark.parametrize("spec, words", [
    ("butterworth:30", "at or above the Nyquist frequency (30 Hz)"),
    ("butterworth:45", "at or above the Nyquist"),
    ("savgol:333", "longer than the clip (331 frames)"),
])
def test_values_the_clip_refuses(spec, words):
    with pytest.raises(MotionError, match="^smooth: ") as err:
        smooth_motion(walk(), parse_smooth(spec))
    assert words in str(err.value)


def test_short_clips_and_the_largest_window():
    m = trim(walk(), 0, 9)
    assert smooth_motion(m, parse_smooth("butterworth:6")).motion.n_frames == 9
    assert smooth_motion(m, parse_smooth("savgol:9")).motion.n_frames == 9
