"""Rotations about the world axes, mirrored and scaled rotations (unit quaternions,
w first, as in :mod:`mocapcli.core.quat`)."""

from __future__ import annotations

import numpy as np

from mocapcli.core import quat
from mocapcli.samples.conventions import X, Y, Z


def about_axis(axis, angle):
    """Rotations by ``angle (...)`` radians about the unit vector ``axis (3,)`` ->
    ``(..., 4)``."""
    return quat.from_axis_angle(np.broadcast_to(axis, np.shape(angle) + (3,)), angle)


def rx(a):
    """Rotations by ``a (...)`` radians about +X (a positive angle pitches +Z down)."""
    return about_axis(X, a)


def ry(a):
    """Rotations by ``a (...)`` radians about +Y (a positive angle turns +Z to +X)."""
    return about_axis(Y, a)


def rz(a):
    """Rotations by ``a (...)`` radians about +Z (a positive angle turns +X to +Y)."""
    return about_axis(Z, a)


def mirror_rotation(q):
    """The mirror image of a rotation through the YZ plane (left <-> right)."""
    return q * np.array([1.0, 1.0, -1.0, -1.0])


def power(q, fraction):
    """``q ** fraction`` along the shorter arc."""
    q = np.where(q[..., :1] < 0, -q, q)
    return quat.exp(fraction * quat.log(q))
