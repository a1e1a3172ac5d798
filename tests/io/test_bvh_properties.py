"""Property tests: random skeletons and motions survive format_bvh -> parse_bvh."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import motions

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.io.bvh import format_bvh, parse_bvh

#: At 12 decimals a degree value is rounded by 5e-13 deg (~1e-14 rad) per channel; the
#: Euler extraction adds float64 rounding (to_euler is exact to ~2e-14 rad even at
#: gimbal lock).
ROT_TOL = 1e-11
#: Translations are up to 500 units: 12 decimals keep them to 5e-13.
POS_TOL = 1e-11

SETTINGS = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def _by_name(m, names):
    idx = [m.skeleton.joint_index(n) for n in names]
    return m.rotations[:, idx], m.translations[:, idx]


@SETTINGS
@given(motions(), st.sampled_from(["replace", "add"]))
def test_random_motions_survive_format_and_parse(motion, mode):
    text = format_bvh(motion, precision=12, nonroot_positions=mode)
    back = parse_bvh(text, nonroot_positions=mode)
    a, b = motion.skeleton, back.skeleton
    # skeletons are depth-first, so the file keeps the joint order
    order = list(range(a.n_joints))
    assert b.names == tuple(a.names[j] for j in order)
    assert [b.names[p] if p >= 0 else None for p in b.parents] == \
        [a.names[a.parents[j]] if a.parents[j] >= 0 else None for j in order]
    assert b.channels == tuple(a.channels[j] for j in order)
    assert np.array_equal(b.offsets, a.offsets[order])
    assert np.array_equal(b.end_sites, a.end_sites[order])
    assert back.frame_time == motion.frame_time
    assert back.n_frames == motion.n_frames
    rot, tr = _by_name(back, a.names)
    if motion.n_frames:
        assert quat.angle(rot, motion.rotations).max() < ROT_TOL
        assert np.abs(tr - motion.translations).max() < POS_TOL
        pos_a = world_positions(motion)
        pos_b = world_positions(back)[:, [b.joint_index(n) for n in a.names]]
        assert np.abs(pos_a - pos_b).max() < 1e-9 * max(1.0, np.abs(pos_a).max())
    # the written layout is a fixed point: writing what was read gives the same header
    header = text.split("\nMOTION\n")[0]
    assert format_bvh(back, precision=12, nonroot_positions=mode).split("\nMOTION\n")[0] == header


@SETTINGS
@given(motions(max_frames=3, min_frames=1))
def test_default_precision_is_within_its_rounding(motion):
    # %.6f degrees: each channel within 5e-7 deg, so a rotation of <= 3 channels within
    # 3 * 5e-7 deg, plus float noise
    back = parse_bvh(format_bvh(motion))
    rot, tr = _by_name(back, motion.skeleton.names)
    assert np.degrees(quat.angle(rot, motion.rotations)).max() < 3 * 5e-7 + 1e-9
    assert np.abs(tr - motion.translations).max() <= 5e-7 + 1e-9
