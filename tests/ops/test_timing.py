"""Trimming, resampling (slerp), sampling at fractional frames, concatenation."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import chain_skeleton, random_motion, real_file
from numpy.testing import assert_array_equal
from strategies import read_cached

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.values import parse_frame_range
from mocapcli.errors import MocapError, MotionError
from mocapcli.ops import timing

MAX_FREQ_HZ = 1.0
MAX_AMPLITUDE_RAD = 0.8


def smooth_motion(n_frames=241, fps=120.0, seed=11) -> Motion:
    """Joint rotations following slow sinusoids in the exponential map."""
    rng = np.random.default_rng(seed)
    sk = chain_skeleton(5, length=10.0)
    t = np.arange(n_frames) / fps
    J = sk.n_joints
    freq = rng.uniform(0.3, MAX_FREQ_HZ, (J, 3))
    phase = rng.uniform(0, 2 * np.pi, (J, 3))
    amp = rng.uniform(0.2, MAX_AMPLITUDE_RAD, (J, 3))
    rotvec = amp * np.sin(2 * np.pi * freq * t[:, None, None] + phase)
    rot = quat.from_rotvec(rotvec)
    rot[:, -1] = [1, 0, 0, 0]  # the End Site
    root = np.column_stack([np.sin(t) * 50, 90 + 2 * np.cos(3 * t), t * 100])
    return Motion.from_rotations(sk, rot, 1.0 / fps, root_positions=root)


# ----------------------------------------------------------------------------- trim

@pytest.mark.parametrize("text, expected", [
    ("10:20", (10, 20)), (":20", (0, 20)), ("10:", (10, 50)), (":", (0, 50)),
    ("-10:", (40, 50)), (":-5", (0, 45)), ("-20:-10", (30, 40)), (" 3 : 7 ", (3, 7)),
    ("0:50", (0, 50)), ("49:50", (49, 50)),
])
def test_parse_frame_range(text, expected):
    assert parse_frame_range(text).resolve(50) == expected


@pytest.mark.parametrize("text, message", [
    ("10", "must look like START:END"), ("a:b", "must be integers"), ("1.5:3", "integers"),
    ("20:10", "empty or outside"), ("5:5", "empty or outside"), ("0:51", "outside 0:50"),
    ("-51:", "outside"), ("60:", "outside"), ("1:2:3", "integers"),
])
def test_parse_frame_range_errors(text, message):
    with pytest.raises(MocapError, match=message):
        parse_frame_range(text).resolve(50)


def test_trim():
    m = random_motion(chain_skeleton(3), 50, np.random.default_rng(1))
    part = timing.trim(m, 10, 20)
    assert part.n_frames == 10 and part.frame_time == m.frame_time
    assert_array_equal(part.rotations, m.rotations[10:20])
    assert_array_equal(part.translations, m.translations[10:20])
    assert_array_equal(timing.trim(m, -5).rotations, m.rotations[45:])
    assert_array_equal(timing.trim(m, 0, -1).rotations, m.rotations[:49])
    assert timing.trim(m).n_frames == 50
    for bad in ((20, 10), (0, 0), (0, 51), (-51, None), (50, None)):
        with pytest.raises(MotionError):
            timing.trim(m, *bad)


# ----------------------------------------------------------------------------- sample

def test_sample_integer_positions_are_exact_and_fractions_interpolate():
    m = smooth_motion()
    rot, tr = timing.sample(m, np.arange(m.n_frames))
    assert_array_equal(rot, m.rotations)
    assert_array_equal(tr, m.translations)
    rot, tr = timing.sample(m, [2.25])
    expected = quat.slerp(m.rotations[2], m.rotations[3], 0.25)
    assert quat.angle(rot[0], expected).max() < 1e-12
    assert np.abs(tr[0] - (0.75 * m.translations[2] + 0.25 * m.translations[3])).max() < 1e-12
    # clamped at the ends
    rot, tr = timing.sample(m, [-3.0, m.n_frames + 5.0])
    assert_array_equal(rot[0], m.rotations[0])
    assert_array_equal(np.abs(rot[1]), np.abs(m.rotations[-1]))  # sign may be unrolled


def test_sample_keeps_unanimated_translations_bit_identical():
    m = smooth_motion()
    _, tr = timing.sample(m, np.linspace(0, m.n_frames - 1, 777))
    fixed = ~m.skeleton.animated_translation
    assert_array_equal(tr[:, fixed], np.broadcast_to(m.skeleton.offsets[fixed], tr[:, fixed].shape))


# ----------------------------------------------------------------------------- resample

#: Interpolating between 30 Hz samples misses the curve by about (angular
#: acceleration) * h^2 / 8, h = 1/30 s. Each rotation-vector component accelerates by
#: at most amplitude * (2 pi f)^2, so three of them by sqrt(3) times that.
ROUND_TRIP_DEG = np.degrees(np.sqrt(3) * MAX_AMPLITUDE_RAD * (2 * np.pi * MAX_FREQ_HZ) ** 2
                            * (1 / 30) ** 2 / 8)


def test_resample_same_rate_is_identity():
    m = smooth_motion()
    assert timing.resample(m, 120.0) is m
    assert timing.resample(m, 1.0 / m.frame_time) is m


def test_resample_down_and_up_is_close_on_smooth_data():
    m = smooth_motion()
    down = timing.resample(m, 30.0)
    assert down.frame_time == 1.0 / 30.0
    assert down.n_frames == 61  # 2 s at 30 fps, both ends included
    # 120 -> 30 keeps every 4th frame exactly (integer positions)
    assert quat.angle(down.rotations, m.rotations[::4]).max() < 1e-12
    assert np.abs(down.translations - m.translations[::4]).max() < 1e-9
    up = timing.resample(down, 120.0)
    assert up.n_frames == m.n_frames
    err = np.degrees(quat.angle(up.rotations, m.rotations)).max()
    assert 1e-4 < err < ROUND_TRIP_DEG  # small, but the check is not vacuous
    height = np.ptp(world_positions(m)[..., 1])
    assert np.abs(world_positions(up) - world_positions(m)).max() < 0.01 * height


def test_resample_keeps_the_duration():
    m = smooth_motion(n_frames=250)
    for fps in (30.0, 24.0, 60.0, 100.0, 119.0, 121.0, 240.0, 7.3):
        r = timing.resample(m, fps)
        assert r.frame_time == 1.0 / fps
        assert r.duration <= m.duration + 1e-9
        assert r.duration > m.duration - r.frame_time
        assert np.all(np.einsum("tji,tji->tj", r.rotations[1:], r.rotations[:-1]) >= 0)


def test_resample_real_clip(real_data):
    m = read_cached(real_file(real_data, "pybvh/cmu_12_01_walk.bvh"))
    m = timing.trim(m, 1)  # frame 0 is the converter's T-pose
    back = timing.resample(timing.resample(m, 30.0), 120.0)
    n = back.n_frames
    err = np.degrees(quat.angle(back.rotations, m.rotations[:n]))
    # a real walk at 30 Hz loses a little, most at the toes' quick push-off
    assert np.median(err) < 0.05 and np.percentile(err, 99) < 3.0 and err.max() < 15.0
    height = np.ptp(world_positions(m)[..., 1])
    assert np.abs(world_positions(back) - world_positions(m)[:n]).max() < 0.02 * height
    # 0.0083333 s is 120.0005 fps: at exactly 120 fps the last frame would fall 0.002
    # frames past the end, so the clip is one frame shorter
    assert timing.resample(m, 120.0).n_frames == m.n_frames - 1


def test_resample_and_sample_without_frames():
    m = smooth_motion().frames(slice(0, 0))
    r = timing.resample(m, 30.0)
    assert r.n_frames == 0 and r.frame_time == 1 / 30
    with pytest.raises(MotionError, match="no frames"):
        timing.sample(m, [0.0])
    one = smooth_motion().frames(slice(0, 1))
    r = timing.resample(one, 7.0)
    assert r.n_frames == 1 and np.array_equal(r.rotations, one.rotations)


@pytest.mark.parametrize("fps", [0.0, -30.0, float("nan"), float("inf")])
def test_resample_errors(fps):
    with pytest.raises(MotionError, match="fps must be a positive number"):
        timing.resample(smooth_motion(), fps)


# ----------------------------------------------------------------------------- concatenate

def test_concatenate():
    m = smooth_motion()
    a, b = timing.trim(m, 0, 100), timing.trim(m, 100)
    flipped = b.replace(rotations=-b.rotations)
    joined = timing.concatenate([a, flipped])
    assert joined.n_frames == m.n_frames
    assert quat.angle(joined.rotations, m.rotations).max() < 1e-15
    assert np.all(np.einsum("tji,tji->tj", joined.rotations[1:], joined.rotations[:-1]) >= 0)
    other = random_motion(chain_skeleton(4), 3, np.random.default_rng(0))
    with pytest.raises(MotionError, match="skeletons differ"):
        timing.concatenate([m, other])
    with pytest.raises(MotionError, match="nothing to concatenate"):
        timing.concatenate([])


# -------------------------------------------------------------------------- reverse

def test_reverse_plays_the_frames_backwards_exactly():
    m = random_motion(chain_skeleton(4), 40, np.random.default_rng(7))
    back = timing.reverse(m)
    assert back.frame_time == m.frame_time and back.n_frames == m.n_frames
    assert_array_equal(back.rotations, m.rotations[::-1])
    assert_array_equal(back.translations, m.translations[::-1])
    # Twice is the identity, bit for bit.
    again = timing.reverse(back)
    assert_array_equal(again.rotations, m.rotations)
    assert_array_equal(again.translations, m.translations)


def test_reverse_is_a_time_warp_of_slope_minus_one(real_data):
    # p'(t) = p(T - t), so world velocities are negated at the mirrored time.
    m = read_cached(real_file(real_data, "pybvh/cmu_12_01_walk.bvh"))
    p, q = world_positions(m), world_positions(timing.reverse(m))
    assert_array_equal(q, p[::-1])
    v = np.diff(p, axis=0) / m.frame_time
    w = np.diff(q, axis=0) / m.frame_time
    assert np.allclose(w, -v[::-1], rtol=0, atol=1e-9 * np.abs(v).max())


def test_reverse_of_a_clip_without_frames_is_an_error():
    m = random_motion(chain_skeleton(3), 5, np.random.default_rng(2))
    with pytest.raises(MotionError, match="no frames"):
        timing.reverse(m.frames(slice(0, 0)))


def test_reverse_as_a_command_and_a_step(tmp_path):
    from click.testing import CliRunner
    from conftest import SAMPLES

    from mocapcli.cli import main
    from mocapcli.io.bvh import read_bvh

    walk = SAMPLES / "walk.bvh"
    out = tmp_path / "back.bvh"
    r = CliRunner().invoke(main, ["reverse", str(walk), "-o", str(out), "--precision", "9"])
    assert r.exit_code == 0, r.output
    want = timing.reverse(read_bvh(walk))
    got = read_bvh(out)
    assert np.allclose(got.rotations, want.rotations, atol=1e-9)
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"version: 1\ninputs: {{walk: {walk}}}\nsteps:\n"
                    "  - {id: back, op: reverse}\n"
                    "outputs:\n  back: {path: back.bvh, precision: 9}\n")
    r = CliRunner().invoke(main, ["run", str(spec), "-C", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "out" / "back.bvh").read_bytes() == out.read_bytes()
