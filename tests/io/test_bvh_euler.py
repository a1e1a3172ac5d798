"""euler_channels: the writer's continuous Euler angles for every order and arity."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocapcli.core import quat
from mocapcli.io.bvh import euler_channels

#: Angles from euler_channels compose back to the input to float precision (the
#: unwrapping adds multiples of 2 pi, exact to a few ulps of the angle's size).
COMPOSE_TOL = 1e-12


def smooth_rotations(rng, n=600, step=0.05):
    """A random walk of rotations with steps of about ``step`` radians (scipy)."""
    steps = Rotation.from_rotvec(rng.normal(scale=step, size=(n, 3)))
    out = np.empty((n, 4))
    r = Rotation.random(rng=rng)
    for t in range(n):
        r = steps[t] * r
        out[t] = r.as_quat(scalar_first=True)
    return out


@pytest.mark.parametrize("order", quat.EULER_ORDERS[:6])
def test_three_axis_angles_compose_and_are_continuous(order):
    rng = np.random.default_rng(606)
    q = smooth_rotations(rng)
    q *= rng.choice([-1.0, 1.0], size=(len(q), 1))  # signs do not matter
    e = euler_channels(q, order)
    assert quat.angle(quat.from_euler(e, order), q).max() < COMPOSE_TOL
    assert np.all(np.abs(e[0]) <= np.pi)
    steps = np.abs(np.diff(e, axis=0))
    # away from gimbal lock, angles move about as much as the rotation does
    mid = e[1:, 1] - np.pi * np.round(e[1:, 1] / np.pi)
    away = np.cos(mid) > 0.3
    rot_step = quat.angle(q[1:], q[:-1])
    assert np.all(steps[away].max(axis=1) < 4 * rot_step[away] / 0.3)
    assert steps.max() < np.pi


@pytest.mark.parametrize("order", ["ZX", "XZ", "YX", "XY", "ZY", "YZ"])
def test_two_axis_angles_beyond_ninety_degrees(order):
    rng = np.random.default_rng(707)
    t = np.linspace(0, 1, 400)
    # both angles sweep well past +-90 and +-180 degrees, smoothly
    angles = np.column_stack([4 * np.sin(3 * t) + rng.normal(0, 0.01), 5 * t - 2.5])
    q = quat.from_euler(angles, order)
    e = euler_channels(q, order)
    assert e.shape == (400, 2)
    assert quat.angle(quat.from_euler(e, order), q).max() < COMPOSE_TOL
    # the two-axis solution is unique up to 2 pi: the curves are the input's
    d = e - angles
    assert np.abs(d - 2 * np.pi * np.round(d / (2 * np.pi))).max() < 1e-12
    assert np.abs(np.diff(e, axis=0)).max() < 0.1


@pytest.mark.parametrize("axis", "XYZ")
def test_one_axis_angles_unwrap(axis):
    a = np.linspace(-10, 10, 500)  # several full turns
    q = quat.from_euler(a[:, None], axis)
    e = euler_channels(q, axis)[:, 0]
    assert np.abs(np.diff(e)).max() < 0.05
    d = e - a
    assert np.abs(d - 2 * np.pi * np.round(d / (2 * np.pi))).max() < 1e-12
    assert abs(e[0]) <= np.pi


def test_broadcast_over_joints():
    rng = np.random.default_rng(808)
    q = np.stack([smooth_rotations(rng, 50) for _ in range(3)], axis=1)  # (T, 3, 4)
    e = euler_channels(q, "ZXY")
    assert e.shape == (50, 3, 3)
    for j in range(3):
        assert np.array_equal(e[:, j], euler_channels(q[:, j], "ZXY"))
