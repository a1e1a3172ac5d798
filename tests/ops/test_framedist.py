"""Point-cloud frame distance: the closed-form alignment, the sliding windows, matches."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_motion
from warpblend_support import human_skeleton, walk

from mocapcli.errors import MotionError
from mocapcli.ops.framedist import (
    align_clouds,
    best_match,
    distance_matrix,
    point_clouds,
    window_distances,
)

#: Clouds are metres; sums of a few hundred squared metres cancel to about 1e-15 m^2,
#: whose square root is ~3e-8 m.
EXACT_M = 1e-7
#: The angle and translation of an exact match are recovered to rounding.
ANGLE_TOL = 1e-9


def _turn(p, angle, shift):
    """Points ``(..., 3)`` (a, b, up) turned about the up axis and moved on the ground."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.array(p, dtype=np.float64)
    out[..., 0] = c * p[..., 0] - s * p[..., 1] + shift[0]
    out[..., 1] = s * p[..., 0] + c * p[..., 1] + shift[1]
    return out


def test_a_rigidly_moved_cloud_is_at_distance_zero_and_its_motion_is_recovered():
    rng = np.random.default_rng(5)
    q = rng.normal(0, 0.5, (40, 3))
    angle, shift = 0.7, (1.5, -2.0)
    p = _turn(q, angle, shift)
    r = align_clouds(p, q)
    assert r.distance < EXACT_M
    assert abs(r.angle - angle) < ANGLE_TOL
    np.testing.assert_allclose(r.translation, shift, atol=1e-9)
    np.testing.assert_allclose(_turn(q, r.angle, r.translation), p, atol=1e-9)


def test_the_closed_form_is_the_minimum_over_all_turns():
    rng = np.random.default_rng(6)
    p = rng.normal(0, 0.4, (60, 3))
    q = _turn(p, -1.1, (0.3, 0.8)) + rng.normal(0, 0.05, (60, 3))
    w = rng.uniform(0.1, 1.0, 60)
    best = align_clouds(p, q, w)
    wn = w / w.sum()
    angles = np.linspace(-np.pi, np.pi, 20001)
    # For each turn the best translation moves the weighted centroids together.
    moved = np.stack([_turn(q, t, (0.0, 0.0)) for t in angles])            # (A, N, 3)
    d = p - moved
    d[..., :2] -= np.sum(wn[:, None] * d[..., :2], axis=1, keepdims=True)
    rms = np.sqrt(np.sum(wn * np.sum(d ** 2, axis=-1), axis=1))
    assert best.distance <= rms.min() + 1e-12
    # The grid's step is 3e-4 rad: its minimum is within that of the closed form's.
    assert rms.min() - best.distance < 1e-6
    assert abs(angles[np.argmin(rms)] - best.angle) < 1e-3


def test_heights_are_not_aligned():
    rng = np.random.default_rng(7)
    p = rng.normal(0, 0.5, (30, 3))
    q = p.copy()
    q[:, 2] += 0.25          # the same pose, 25 cm higher: a different pose on the floor
    assert abs(align_clouds(p, q).distance - 0.25) < 1e-12


@pytest.mark.parametrize("length, start", [(1, 0), (5, 0), (7, -3), (4, -6)])
def test_sliding_windows_equal_the_direct_alignment(length, start):
    a = point_clouds(walk(60, speed=120))
    b = point_clouds(walk(50, speed=160, amplitude=1.3, phase=0.8, heading_deg=50,
                          start=(80, -40)))
    frame = 30
    d = window_distances(a, frame, b, length=length, start=start)
    w = np.broadcast_to(a.weights, (length, len(a.weights))).reshape(-1)
    p = a.positions[frame + start:frame + start + length].reshape(-1, 3)
    for j in range(b.n_frames):
        lo = j + start
        if lo < 0 or lo + length > b.n_frames:
            assert d[j] == np.inf
            continue
        q = b.positions[lo:lo + length].reshape(-1, 3)
        assert abs(d[j] - align_clouds(p, q, w).distance) < EXACT_M


def test_a_clip_finds_its_own_frames_in_a_turned_and_moved_copy():
    # Random poses: no two frames alike (a synthetic walk repeats every cycle).
    m = random_motion(human_skeleton(), 60, np.random.default_rng(8))
    a = point_clouds(m, units="cm", up="y")
    # The same clip, turned 120 degrees and moved: every frame's best match is itself.
    b = type(a)(_turn(a.positions, 2.1, (3.0, -1.0)), a.weights, a.joints, a.frame_time)
    for frame in (5, 30, 55):
        j, dist = best_match(a, frame, b, length=3, start=-1)
        assert j == frame and dist < EXACT_M


def test_distance_matrix_rows_are_window_distances():
    a = point_clouds(walk(30))
    b = point_clouds(walk(25, phase=1.0, speed=150))
    mat = distance_matrix(a, b, length=4, start=-1)
    assert mat.shape == (30, 25)
    assert np.all(np.isinf(mat[0])) and np.all(np.isinf(mat[-2:])) and np.isfinite(mat[27]).any()
    np.testing.assert_array_equal(mat[10], window_distances(a, 10, b, length=4, start=-1))


def test_candidates_limit_the_search_and_bad_windows_are_refused():
    a = point_clouds(walk(40))
    b = point_clouds(walk(40))
    j, _ = best_match(a, 20, b, length=3, start=-1, candidates=np.arange(25, 35))
    assert 25 <= j < 35
    with pytest.raises(MotionError, match="does not fit"):
        window_distances(a, 39, b, length=3)
    with pytest.raises(MotionError, match="different joints"):
        window_distances(a, 10, point_clouds(walk(40), joints=["Hips", "Head"]), length=3)
    with pytest.raises(MotionError, match="no frame"):
        best_match(a, 10, b, length=3, candidates=np.zeros(40, dtype=bool))


def test_window_features_give_the_sliding_window_distances():
    """The all-pairs product form equals window_distances, for windows far from the
    origin too (each window is centred before the product)."""
    from mocapcli.ops.framedist import feature_distances, window_features

    a = point_clouds(walk())
    moved = a.positions + np.array([40.0, -25.0, 0.0])       # metres away from the origin
    length = 9
    starts = np.arange(a.n_frames - length + 1)
    fa = window_features(a.positions, a.weights, starts, length=length)
    fb = window_features(moved, a.weights, starts[::7], length=length)
    d = feature_distances(fa, fb)
    for col, j in enumerate(starts[::7]):
        want = window_distances(a, int(j), a, length=length)[starts]
        np.testing.assert_allclose(d[:, col], want, atol=EXACT_M)


def test_window_features_refuse_a_window_outside_the_frames():
    from mocapcli.ops.framedist import window_features

    a = point_clouds(walk())
    with pytest.raises(MotionError, match="outside"):
        window_features(a.positions, a.weights, [a.n_frames - 3], length=5)
