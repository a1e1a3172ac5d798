"""root-motion: in-place, extract (and apply: the round trip), ground; bad input."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES, chain_skeleton, random_motion, real_file
from strategies import read_cached

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.heading import facing, heading_angles
from mocapcli.core.kinematics import world_positions, world_transforms
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.clean import rootmotion as rm
from mocapcli.samples import walk

#: "Identical" for a float64 recomputation of world positions in file units
#: (centimetres, a few metres from the origin): the task's 1e-9.
EXACT = 1e-9
#: Real walks: the Bandai reference-root rig (joint_Root above Hips, every joint with
#: position channels) and a CMU rig (Hips is the root).
REAL_WALKS = ["bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh",
              "bandai-namco/dataset-2/dataset-2_walk-turn-left_normal_002.bvh",
              "pybvh/cmu_12_01_walk.bvh"]


@pytest.fixture(scope="module", params=REAL_WALKS)
def real_walk(request, real_data):
    return read_cached(real_file(real_data, request.param))


def _clips(real_walk):
    return [walk(), real_walk]


def _ground_path(motion):
    g = world_positions(motion)[:, motion.skeleton.body_root].copy()
    g[:, 1] = 0.0                                     # every clip here is Y-up
    return g


# ---------------------------------------------------------------------------- in-place

def test_in_place_keeps_local_motion_and_zeroes_the_ground_path(real_walk):
    for clip in _clips(real_walk):
        still = rm.in_place(clip, "y")
        assert np.array_equal(still.rotations, clip.rotations)       # yaw kept, bit for bit
        assert np.abs(_ground_path(still)).max() <= EXACT
        # Every body joint relative to the body root's ground point: the same motion (a
        # reference root above the body, Bandai's joint_Root, stays where it was).
        body = list(clip.skeleton.descendants(clip.skeleton.body_root))
        rel_before = world_positions(clip)[:, body] - _ground_path(clip)[:, None]
        rel_after = world_positions(still)[:, body] - _ground_path(still)[:, None]
        assert np.abs(rel_after - rel_before).max() <= EXACT
        # Heights untouched.
        assert np.abs(world_positions(still)[..., 1] - world_positions(clip)[..., 1]).max() \
            <= EXACT


def test_in_place_keeps_the_heading_of_a_turn(real_data):
    clip = read_cached(real_file(real_data, REAL_WALKS[1]))     # turns about 95 degrees
    still = rm.in_place(clip, "y")
    before = heading_angles(facing(world_positions(clip), clip.skeleton, "y"), "y")
    after = heading_angles(facing(world_positions(still), still.skeleton, "y"), "y")
    assert abs(np.degrees(before[-1] - before[0])) > 60
    assert np.abs(after - before).max() <= EXACT


# ----------------------------------------------------------------------------- extract

def test_extract_adds_a_root_motion_joint_and_keeps_the_world_pose(real_walk):
    for clip in _clips(real_walk):
        track = rm.extract(clip, "y")
        sk = track.skeleton
        assert sk.names[0] == rm.ROOT_MOTION_JOINT and sk.names[1:] == clip.skeleton.names
        assert np.array_equal(sk.offsets[0], np.zeros(3))
        assert np.abs(world_positions(track)[:, 1:] - world_positions(clip)).max() <= EXACT
        # The track is on the ground and turns about the up axis only.
        assert np.abs(track.translations[:, 0, 1]).max() == 0.0
        axis_up = quat.mul_vec(track.rotations[:, 0], [0.0, 1.0, 0.0])
        assert np.abs(axis_up - [0, 1, 0]).max() <= EXACT
        # It travels as far as the pelvis does (smoothing keeps a steady walk's path).
        travel = np.linalg.norm(track.translations[-1, 0] - track.translations[0, 0])
        pelvis = np.linalg.norm(_ground_path(clip)[-1] - _ground_path(clip)[0])
        assert travel == pytest.approx(pelvis, rel=0.05)


def test_extract_unsmoothed_is_the_pelvis_ground_projection(real_walk):
    track = rm.extract(real_walk, "y", smooth=0.0, yaw=False)
    assert np.abs(track.translations[:, 0] - _ground_path(real_walk)).max() <= EXACT
    assert np.array_equal(track.rotations[:, 0], quat.identity((real_walk.n_frames,)))


def test_extract_faces_the_track_where_the_body_faces(real_data):
    clip = read_cached(real_file(real_data, REAL_WALKS[1]))
    track = rm.extract(clip, "y")
    fwd = quat.mul_vec(track.rotations[:, 0], [0.0, 0.0, 1.0])      # yaw 0 faces +Z
    body = facing(world_positions(clip), clip.skeleton, "y")
    # Within the pelvis's swing about the smoothed heading.
    assert np.degrees(np.arccos(np.clip(np.sum(fwd * body, -1), -1, 1))).max() < 15


def test_extract_then_apply_gives_back_the_clip(real_walk):
    for clip in _clips(real_walk):
        for yaw in (True, False):
            back = rm.apply_root_motion(rm.extract(clip, "y", yaw=yaw))
            assert back.skeleton.names == clip.skeleton.names
            assert np.array_equal(back.skeleton.parents, clip.skeleton.parents)
            assert np.abs(back.translations - clip.translations).max() <= EXACT
            assert np.degrees(quat.angle(back.rotations, clip.rotations)).max() <= EXACT


def test_extract_round_trips_through_a_bvh_file(tmp_path):
    out = tmp_path / "rm.bvh"
    r = CliRunner().invoke(main, ["root-motion", str(SAMPLES / "walk.bvh"), "-o", str(out),
                                  "--mode", "extract"])
    assert r.exit_code == 0, r.output
    back = tmp_path / "back.bvh"
    r = CliRunner().invoke(main, ["root-motion", str(out), "-o", str(back), "--mode", "apply"])
    assert r.exit_code == 0, r.output
    a, b = read_bvh(str(SAMPLES / "walk.bvh")), read_bvh(str(back))
    # The file's six decimals, not the arithmetic, bound this one.
    assert np.abs(world_positions(a) - world_positions(b)).max() < 1e-3


def test_extracting_twice_is_extracting_once():
    clip = walk()
    once = rm.extract(clip, "y")
    twice = rm.extract(once, "y")
    assert twice.skeleton.names == once.skeleton.names
    assert np.abs(twice.translations - once.translations).max() <= EXACT


# ------------------------------------------------------------------------------ ground

@pytest.mark.parametrize("facing_deg", [0.0, 90.0, -135.0])
def test_ground_starts_at_the_origin_facing_the_given_way(real_walk, facing_deg):
    out = rm.ground(real_walk, "y", facing_deg=facing_deg)
    assert np.abs(_ground_path(out)[0]).max() <= EXACT
    n = int(round(rm.START_HEADING_S / out.frame_time)) + 1
    yaw = heading_angles(facing(world_positions(out)[:n], out.skeleton, "y"), "y")
    mean = np.degrees(np.arctan2(np.sin(yaw).mean(), np.cos(yaw).mean()))
    assert quat.wrap_angle(np.radians(mean - facing_deg)) == pytest.approx(0.0, abs=1e-9)
    # A rigid move over the ground: heights and joint-to-joint distances kept.
    p, q = world_positions(real_walk), world_positions(out)
    assert np.abs(p[..., 1] - q[..., 1]).max() <= EXACT
    d = lambda x: np.linalg.norm(x[1:] - x[:-1], axis=-1)      # noqa: E731
    assert np.abs(d(p) - d(q)).max() <= EXACT


def test_root_motion_reports_the_path_before_and_after(real_walk):
    r = rm.root_motion(real_walk, "in-place").report
    assert r["mode"] == "in-place" and r["up"] == "y"
    assert r["before"]["path_length_m"] > 1.0 and r["after"]["path_length_m"] == 0.0
    r = rm.root_motion(real_walk, "extract").report
    assert r["track_joint"] == rm.ROOT_MOTION_JOINT
    assert r["after"]["path_length_m"] == pytest.approx(r["before"]["path_length_m"])
    assert 0 < r["sway_m"] < 0.15
    r = rm.root_motion(real_walk, "ground", facing_deg=30).report
    assert r["after"]["start_ground_m"] == pytest.approx([0, 0], abs=1e-9)
    assert r["after"]["start_heading_deg"] == pytest.approx(30.0)


# ---------------------------------------------------------------------------- bad input

def test_bad_input_is_refused():
    clip = walk()
    with pytest.raises(MotionError, match="root-motion mode"):
        rm.root_motion(clip, "sideways")
    with pytest.raises(MotionError, match="RootMotion"):
        rm.root_motion(clip, "apply")
    with pytest.raises(MotionError, match="smooth"):
        rm.root_motion(clip, "extract", smooth=-1.0)
    sk = chain_skeleton(3)
    still = random_motion(sk.with_channels((("Zrotation", "Xrotation", "Yrotation"),)
                                           + sk.channels[1:]), 5, np.random.default_rng(3))
    with pytest.raises(MotionError, match="position channels"):
        rm.in_place(still, "y")


@pytest.mark.parametrize("args, option", [
    (["--mode", "sideways"], "--mode"),
    (["--mode", "extract", "--smooth", "-1"], "--smooth"),
    (["--mode", "apply"], "RootMotion"),
])
def test_the_command_refuses_bad_input_in_one_line(tmp_path, args, option):
    out = tmp_path / "out.bvh"
    r = CliRunner().invoke(main, ["root-motion", str(SAMPLES / "walk.bvh"), "-o", str(out),
                                  *args])
    assert r.exit_code == 2, r.output
    assert option in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


def test_world_transforms_are_what_extract_keeps():
    # The reference-root case in miniature: a static top joint above the body.
    clip = walk()
    wr, wp = world_transforms(rm.extract(clip, "y"))
    wr0, wp0 = world_transforms(clip)
    assert np.degrees(quat.angle(wr[:, 1:], wr0)).max() <= EXACT
