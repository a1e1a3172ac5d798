"""Motion: validation, read-only arrays, views and frame selection."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import chain_skeleton, random_motion
from numpy.testing import assert_array_equal

from mocapcli.core import quat
from mocapcli.core.motion import UNIT_NORM_TOL, Motion
from mocapcli.errors import MotionError


def make(T=5, seed=3):
    return random_motion(chain_skeleton(3), T, np.random.default_rng(seed))


def test_views():
    m = make(5)
    assert m.n_frames == 5 and m.n_joints == 4
    assert m.fps == pytest.approx(30.0)
    assert m.duration == pytest.approx(4 / 30)
    assert_array_equal(m.times, np.arange(5) / 30)
    assert_array_equal(m.root_positions, m.translations[:, 0])
    empty = m.frames(slice(0, 0))
    assert empty.n_frames == 0 and empty.duration == 0.0


def test_arrays_copied_and_read_only():
    sk = chain_skeleton(2)
    rot = quat.identity((3, sk.n_joints))
    tr = np.broadcast_to(sk.offsets, (3,) + sk.offsets.shape).copy()
    m = Motion(sk, rot, tr, 0.5)
    rot[0, 0] = [0, 1, 0, 0]
    tr[0, 0] = 99
    assert m.rotations[0, 0, 0] == 1.0 and m.translations[0, 0, 0] == 0.0
    with pytest.raises(ValueError):
        m.rotations[0, 0, 0] = 2
    with pytest.raises(ValueError):
        m.translations[0, 0, 0] = 2
    with pytest.raises(AttributeError):
        m.frame_time = 1.0


def test_frame_time_kept_exactly():
    m = make()
    m2 = m.replace(frame_time=0.0083333)
    assert m2.frame_time == 0.0083333
    assert isinstance(m2.frame_time, float)


@pytest.mark.parametrize("change, message", [
    (dict(rotations=np.zeros((5, 4, 3))), "rotations must have shape"),
    (dict(translations=np.zeros((5, 3, 3))), "translations must have shape"),
    (dict(frame_time=0.0), "frame time must be a positive"),
    (dict(frame_time=-1.0), "frame time must be a positive"),
    (dict(frame_time=float("nan")), "frame time must be a positive"),
    (dict(frame_time=float("inf")), "frame time must be a positive"),
])
def test_validation(change, message):
    with pytest.raises(MotionError, match=message):
        make().replace(**change)


def test_rejects_non_finite_and_non_unit():
    m = make()
    rot = m.rotations.copy()
    rot[2, 1, 0] = np.nan
    with pytest.raises(MotionError, match="NaN or infinite"):
        m.replace(rotations=rot)
    tr = m.translations.copy()
    tr[1, 0, 1] = np.inf
    with pytest.raises(MotionError, match="NaN or infinite"):
        m.replace(translations=tr)
    rot = m.rotations.copy()
    rot[0, 0] *= 1 + 3 * UNIT_NORM_TOL
    with pytest.raises(MotionError, match="unit quaternions"):
        m.replace(rotations=rot)
    rot = m.rotations.copy()
    rot[0, 0] *= 1 + 0.5 * UNIT_NORM_TOL  # within tolerance: accepted
    m.replace(rotations=rot)


def test_fixed_translations_must_equal_offsets():
    m = make()
    tr = m.translations.copy()
    tr[3, 2, 0] += 1e-12  # joint 2 has no position channels
    with pytest.raises(MotionError, match="equal the offsets"):
        m.replace(translations=tr)
    tr = m.translations.copy()
    tr[3, 0, 0] += 1.0  # the root's position is animated: fine
    assert m.replace(translations=tr).translations[3, 0, 0] == tr[3, 0, 0]


def test_skeleton_type_checked():
    with pytest.raises(MotionError, match="must be a Skeleton"):
        make().replace(skeleton="nope")


def test_frames_and_from_rotations():
    m = make(6)
    one = m.frames(2)
    assert one.n_frames == 1
    assert_array_equal(one.rotations[0], m.rotations[2])
    picked = m.frames(np.array([5, 0]))
    assert_array_equal(picked.translations, m.translations[[5, 0]])
    sk = m.skeleton
    fr = Motion.from_rotations(sk, m.rotations, 0.1, root_positions=m.root_positions)
    assert_array_equal(fr.translations, m.translations)
    fr0 = Motion.from_rotations(sk, m.rotations, 0.1)
    assert_array_equal(fr0.translations, np.broadcast_to(sk.offsets, fr0.translations.shape))


def test_replace_revalidates_and_leaves_original():
    m = make()
    before = m.rotations.copy()
    m2 = m.replace(rotations=quat.identity(m.rotations.shape[:2]))
    assert_array_equal(m.rotations, before)
    assert m2 is not m and m2.skeleton is m.skeleton
