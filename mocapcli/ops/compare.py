"""Comparing two motions joint by joint (the ``diff`` command)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError

__all__ = ["diff", "MotionDiff", "JointDiff", "default_position_tolerance", "DEFAULT_TOL_DEG",
           "DEFAULT_TOL_POS_OF_HEIGHT"]

#: ``diff``'s default tolerances: local rotation (degrees), and world position as a
#: fraction of the body height (0.1 mm on a 1 m tall figure, in any length unit).
DEFAULT_TOL_DEG = 0.01
DEFAULT_TOL_POS_OF_HEIGHT = 1e-4


def default_position_tolerance(motion: Motion) -> float:
    """The default position tolerance for comparing with ``motion`` (file units):
    :data:`DEFAULT_TOL_POS_OF_HEIGHT` of its body height (0 without frames)."""
    if motion.n_frames == 0:
        return 0.0
    return DEFAULT_TOL_POS_OF_HEIGHT * resolve_units(motion).height


@dataclass(frozen=True)
class JointDiff:
    name: str
    max_rotation_deg: float      # local rotation, quaternion geodesic
    rotation_frame: int
    max_position: float          # world position, file units
    position_frame: int


@dataclass(frozen=True)
class MotionDiff:
    """Result of :func:`diff`. ``comparable`` is False when skeletons or frame counts
    differ, in which case ``problems`` says why and there are no per-joint figures."""

    comparable: bool
    problems: tuple[str, ...]
    joints: tuple[JointDiff, ...] = field(default=())
    frame_time_a: float = 0.0
    frame_time_b: float = 0.0

    @property
    def max_rotation_deg(self) -> float:
        return max((j.max_rotation_deg for j in self.joints), default=0.0)

    @property
    def max_position(self) -> float:
        return max((j.max_position for j in self.joints), default=0.0)

    def worst(self) -> tuple[JointDiff | None, JointDiff | None]:
        if not self.joints:
            return None, None
        return (max(self.joints, key=lambda j: j.max_rotation_deg),
                max(self.joints, key=lambda j: j.max_position))

    def within(self, tol_deg: float, tol_pos: float) -> bool:
        """True when the clips are comparable, share their timing, and every joint is
        within both tolerances."""
        for name, tol in (("rotation tolerance", tol_deg), ("position tolerance", tol_pos)):
            if not (np.isfinite(tol) and tol >= 0):
                raise MotionError(f"{name} must be a non-negative number, got {tol}")
        return (self.comparable and not self.problems and self.max_rotation_deg <= tol_deg
                and self.max_position <= tol_pos)

    def to_dict(self, tol_deg: float | None = None, tol_pos: float | None = None) -> dict:
        out: dict = {
            "comparable": self.comparable,
            "problems": list(self.problems),
            "max_rotation_deg": self.max_rotation_deg,
            "max_position": self.max_position,
            "position_units": "file units",
            "joints": [j.__dict__ for j in self.joints],
        }
        if tol_deg is not None and tol_pos is not None:
            out.update(tol_deg=tol_deg, tol_pos=tol_pos, within=self.within(tol_deg, tol_pos))
        return out


def diff(a: Motion, b: Motion) -> MotionDiff:
    """Per-joint maximum rotation and world-position differences between two motions.

    Joints are matched by name, so the joint order may differ. Rotation error is the
    geodesic angle between local rotations (sign-invariant), position error the
    distance between FK world positions. A different frame time is reported as a
    problem but does not stop the comparison.
    """
    problems = []
    sa, sb = a.skeleton, b.skeleton
    if set(sa.names) != set(sb.names):
        d = sa.differences(sb)
        return MotionDiff(False, tuple(["skeletons differ: " + "; ".join(d)]),
                          frame_time_a=a.frame_time, frame_time_b=b.frame_time)
    order = np.array([sb.joint_index(n) for n in sa.names])
    if any(sb.names[order[sa.parents[j]]] != sb.names[sb.parents[order[j]]]
           for j in range(1, sa.n_joints)):
        return MotionDiff(False, ("skeletons have the same joints but a different tree",),
                          frame_time_a=a.frame_time, frame_time_b=b.frame_time)
    if a.n_frames != b.n_frames:
        return MotionDiff(False, (f"frame counts differ: {a.n_frames} vs {b.n_frames}",),
                          frame_time_a=a.frame_time, frame_time_b=b.frame_time)
    if a.frame_time != b.frame_time:
        problems.append(f"frame times differ: {a.frame_time!r} vs {b.frame_time!r}")
    if a.n_frames == 0:
        return MotionDiff(True, tuple(problems), (), a.frame_time, b.frame_time)
    rot_err = np.degrees(quat.angle(a.rotations, b.rotations[:, order]))
    pos_err = np.linalg.norm(world_positions(a) - world_positions(b)[:, order], axis=-1)
    joints = tuple(
        JointDiff(name, float(rot_err[:, j].max()), int(rot_err[:, j].argmax()),
                  float(pos_err[:, j].max()), int(pos_err[:, j].argmax()))
        for j, name in enumerate(sa.names)
    )
    return MotionDiff(True, tuple(problems), joints, a.frame_time, b.frame_time)
