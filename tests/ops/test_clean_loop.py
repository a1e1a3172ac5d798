"""loop: the best window by point-cloud distance, the blended seam, bad input.

The seam is measured here from the written motion alone, by forward kinematics and the
heading frame of :mod:`mocapcli.core.heading`, not by the module's own measure.
"""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES, real_file
from strategies import read_cached

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.heading import heading_frame, to_heading_frame, yaw_rotation
from mocapcli.core.kinematics import world_positions
from mocapcli.core.values import FrameRange
from mocapcli.errors import MotionError, SpecError
from mocapcli.ops.clean import loop as lp
from mocapcli.ops.dtw.features import key_joints
from mocapcli.ops.timing import resample
from mocapcli.samples import walk

#: The Bandai dataset-2 walk of the task, and two more walks of other styles.
BANDAI_WALK = "bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh"
OTHER_WALKS = ["bandai-namco/dataset-2/dataset-2_walk_elderly_001.bvh",
               "bandai-namco/dataset-2/dataset-2_walk_youthful_001.bvh"]
#: Metres per centimetre: every clip here is in centimetres, Y up.
CM = 0.01
#: Recomputing world positions in float64: "equal".
EXACT = 1e-9


def features(motion):
    """(T, K, 3) key joints in each frame's heading frame, metres."""
    frame = heading_frame(motion, "y")
    return to_heading_frame(world_positions(motion)[:, list(key_joints(motion.skeleton))],
                            frame) * CM


def rms(x):
    return np.sqrt(np.mean(np.sum(x ** 2, axis=-1), axis=-1))


def jumps(loop_f, rec_f, first, end):
    """Pose jump at the seam (one-sided limits from the two frames on each side),
    velocity jump (the loop's change of velocity against the recording's at that
    phase), and the recording's medians of the frame-to-frame changes."""
    seam, rec = loop_f[0] - loop_f[-1], rec_f[end] - rec_f[end - 1]
    left = loop_f[-1] + 0.5 * (loop_f[-1] - loop_f[-2])
    right = loop_f[0] - 0.5 * (loop_f[1] - loop_f[0])
    before = (seam - (loop_f[-1] - loop_f[-2])) - (rec - (rec_f[end - 1] - rec_f[end - 2]))
    after = ((loop_f[1] - loop_f[0]) - seam) - ((rec_f[end + 1] - rec_f[end]) - rec)
    step = np.diff(rec_f[first:end + 1], axis=0)
    return (rms(right - left), max(rms(before), rms(after)),
            np.median(rms(step)), np.median(rms(np.diff(step, axis=0))))


@pytest.fixture(scope="module")
def bandai(real_data):
    clip = read_cached(real_file(real_data, BANDAI_WALK))
    return clip, lp.loop(clip)


def test_a_loop_auto_walk_has_seam_jumps_below_the_median_frame_change(bandai):
    clip, result = bandai
    r = result.report
    first, end = r["first"], r["end"]
    assert r["chosen"] and end - first == result.motion.n_frames
    assert end - first >= lp.DEFAULT_MIN_LENGTH_S / clip.frame_time
    pose, velocity, median_pose, median_velocity = jumps(features(result.motion),
                                                         features(clip), first, end)
    assert pose <= median_pose, (pose, median_pose)
    assert velocity <= median_velocity, (velocity, median_velocity)
    # The report says the same.
    assert r["after"]["pose_jump_m"] == pytest.approx(pose, rel=1e-6)
    assert r["after"]["velocity_jump_m"] == pytest.approx(velocity, rel=1e-6)
    # And the blend is what does it: the raw cut jumps more.
    raw = jumps(features(clip)[first:end], features(clip), first, end)
    assert raw[1] > 2 * velocity and raw[0] > 2 * pose


@pytest.mark.parametrize("name", OTHER_WALKS)
def test_other_walks_loop_as_well(real_data, name):
    clip = read_cached(real_file(real_data, name))
    r = lp.loop(clip).report
    assert r["after"]["pose_jump_m"] <= r["after"]["median_pose_change_m"]
    assert r["after"]["velocity_jump_m"] <= r["after"]["median_velocity_change_m"]


def test_the_loop_starts_on_the_recorded_frame(bandai):
    clip, result = bandai
    first = result.report["first"]
    assert np.abs(world_positions(result.motion)[0] - world_positions(clip)[first]).max() \
        <= EXACT


def test_root_ground_motion_goes_on_through_the_seam(bandai):
    clip, result = bandai
    out, r = result.motion, result.report
    g = world_positions(out)[:, out.skeleton.body_root] * CM
    g[:, 1] = 0.0
    yaw0 = heading_frame(out.frames(slice(0, 1)), "y").yaw[0]
    dx, dz = r["cycle_displacement_m"]
    next_start = g[0] + quat.mul_vec(yaw_rotation(yaw0, "y"), [dx, 0.0, dz])
    steps = np.diff(np.concatenate([g, next_start[None], next_start[None] + (g[1] - g[0])]),
                    axis=0)
    speed = np.linalg.norm(steps, axis=-1)
    change = np.abs(np.diff(speed))
    # The step into the next cycle changes the ground speed no more than the clip's
    # own steps do.
    assert change[-2:].max() <= np.percentile(change[:-2], 95), (change[-2:], np.median(change))
    # A walk's cycle goes forward about one stride.
    assert 0.8 < np.hypot(dx, dz) < 2.0


def test_a_periodic_clip_loops_on_its_cycle():
    clip = resample(walk(), 30)                          # the gait cycle is 1.1 s
    first, end, distance = lp.find_window(clip)
    assert end - first == 33 and distance < 1e-3
    r = lp.loop(clip).report
    # Seamless: the velocity changes as in the recording; the pose's one-sided limits
    # differ by what the motion's own curvature gives.
    assert r["after"]["velocity_jump_m"] < EXACT
    assert r["after"]["pose_jump_m"] < 0.5 * r["after"]["median_pose_change_m"]


def test_a_fixed_window_is_kept():
    clip = resample(walk(), 30)
    result = lp.loop(clip, frames=FrameRange(5, 60))
    r = result.report
    assert (r["first"], r["end"], r["chosen"]) == (5, 60, False)
    assert result.motion.n_frames == 55
    # A window half a cycle off needs the blend: it closes the seam anyway.
    assert r["before"]["pose_jump_m"] > r["after"]["median_pose_change_m"]
    assert r["after"]["pose_jump_m"] <= r["after"]["median_pose_change_m"]


def test_parse_loop_frames():
    assert lp.parse_loop_frames("AUTO") == lp.AUTO
    assert lp.parse_loop_frames("10:80") == FrameRange(10, 80)
    assert lp.parse_loop_frames([3, 40]) == FrameRange(3, 40)
    with pytest.raises(SpecError, match="loop frames"):
        lp.parse_loop_frames("often")


@pytest.mark.parametrize("kwargs, message", [
    ({"frames": FrameRange(0, 500)}, "loop frames: 0:500"),
    ({"frames": FrameRange(10, None)}, "END 331 must be a frame"),
    ({"frames": FrameRange(10, 12)}, "at least 4 frames"),
    ({"min_length": 100.0}, "loop min-length"),
    ({"min_length": 0.0}, "loop min-length"),
])
def test_bad_input_is_refused(kwargs, message):
    with pytest.raises(MotionError, match=message):
        lp.loop(walk(), **kwargs)


@pytest.mark.parametrize("args, option", [
    (["--frames", "0:5000"], "loop frames"),
    (["--frames", "sometimes"], "loop frames"),
    (["--min-length", "100"], "min-length"),
    (["--min-length", "0"], "--min-length"),
])
def test_the_command_refuses_bad_input_in_one_line(tmp_path, args, option):
    out = tmp_path / "out.bvh"
    r = CliRunner().invoke(main, ["loop", str(SAMPLES / "walk.bvh"), "-o", str(out), *args])
    assert r.exit_code == 2, r.output
    assert option in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()
