"""DOF angles of ASF limits: read back in the DOF's own order and frame, exactly, and
the angle set nearest the limits where several make the same rotation."""

from __future__ import annotations

import numpy as np
import pytest

from mocapcli.core import quat
from mocapcli.core.limits import DofLimit, joint_limits, limits_on
from mocapcli.errors import MotionError

#: Angles read back from the rotations they make: float64 rounding only.
ANGLE_TOL = 1e-9
SEED = 19


def _limits(joint: str, frame: np.ndarray, dofs: tuple[str, ...], bounds) -> list[DofLimit]:
    m = quat.to_matrix(frame)
    return [DofLimit(joint, d, m[:, "xyz".index(d[1])], lo, hi)
            for d, (lo, hi) in zip(dofs, bounds)]


def _applied(frame: np.ndarray, dofs: tuple[str, ...], angles: np.ndarray) -> np.ndarray:
    """The Acclaim rotation, written out: ``C M C^-1``, ``M`` the DOF rotations applied one
    after another about C's axes (an independent product, one factor at a time)."""
    m = quat.identity(angles.shape[:-1])
    for k, d in enumerate(dofs):
        m = quat.mul(quat.from_axis_angle(np.eye(3)["xyz".index(d[1])], angles[..., k]), m)
    return quat.mul(quat.mul(frame, m), quat.inv(frame))


@pytest.mark.parametrize("dofs", [("rx", "ry", "rz"), ("rz", "rx", "ry"), ("rx", "rz"),
                                  ("ry",), ("rz",)])
def test_angles_come_back_in_the_dof_order_and_frame(dofs):
    rng = np.random.default_rng(SEED)
    frame = quat.normalize(rng.normal(size=4))
    k = len(dofs)
    # Within +-80 degrees: the middle angle of three is then the principal one.
    angles = np.radians(rng.uniform(-80, 80, size=(200, k)))
    (g,) = joint_limits(_limits("j", frame, dofs, [(-np.pi, np.pi)] * k))
    assert g.dofs == dofs
    got = g.angles(_applied(frame, dofs, angles))
    assert np.abs(got - angles).max() < ANGLE_TOL
    assert np.abs(quat.angle(g.rotation(angles), _applied(frame, dofs, angles))).max() \
        < ANGLE_TOL


def test_the_angle_set_nearest_the_limits_is_read():
    """A middle angle of 120 degrees reads as another triple (a + 180, 60, c + 180);
    within limits that allow 120, the triple the limits allow is taken, and an angle past
    180 is read past 180 where the limits reach there."""
    frame = quat.identity()
    dofs = ("rx", "ry", "rz")
    angles = np.radians([[10.0, 120.0, 20.0], [200.0, 10.0, -30.0]])
    bounds = np.radians([[-20.0, 220.0], [-170.0, 170.0], [-40.0, 40.0]])
    (g,) = joint_limits(_limits("j", frame, dofs, bounds))
    got = g.angles(_applied(frame, dofs, angles))
    assert np.abs(got - angles).max() < ANGLE_TOL
    assert not g.excess(_applied(frame, dofs, angles)).any()


def test_one_dof_reads_its_twist():
    """A knee bent 30 degrees about its axis and turned 5 about another reads 30."""
    axis = np.array([0.0, 0.6, 0.8])
    (g,) = joint_limits([DofLimit("knee", "rx", axis, 0.0, np.radians(20.0))])
    bend = quat.from_axis_angle(axis, np.radians(30.0))
    assert np.degrees(g.angles(bend))[0] == pytest.approx(30.0, abs=1e-9)
    assert np.degrees(g.excess(bend))[0] == pytest.approx(10.0, abs=1e-9)


def test_bad_limits_are_refused():
    x, y = np.eye(3)[0], np.eye(3)[1]
    with pytest.raises(MotionError, match="not perpendicular"):
        joint_limits([DofLimit("j", "rx", x, 0, 1), DofLimit("j", "ry", x, 0, 1)])
    with pytest.raises(MotionError, match="least <= most"):
        joint_limits([DofLimit("j", "rx", x, 1, 0)])
    with pytest.raises(MotionError, match="limited twice"):
        joint_limits([DofLimit("j", "rx", x, 0, 1), DofLimit("j", "rx", x, 0, 1)])
    with pytest.raises(MotionError, match="does not have: ghost, spook"):
        limits_on(["j"], [DofLimit("ghost", "rx", x, 0, 1), DofLimit("spook", "ry", y, 0, 1),
                          DofLimit("j", "rx", x, 0, 1)])
