"""Per-joint rotation limits, as skeleton files state them (ASF ``limits``).

A limit bounds one degree of freedom of a joint: the angle about one axis of the
joint's own rest frame. The Acclaim format (ASF) gives them per bone and per DOF; they
are kept here in the joint's frame of a :class:`~mocapcli.core.skeleton.Skeleton` read
from it (the joint at the bone's start), so that operations (``ops.ik``,
``ops.check``) can use them without knowing the file format.

What a DOF's angle is
---------------------
ASF limits bound the AMC values, and an AMC value is an Euler angle: a bone with
axis rotation ``C`` and DOF ``rx ry rz`` (applied in that order, about ``C``'s axes)
has the local rotation ``L = C Rz(c) Ry(b) Rx(a) C^-1`` (Acclaim's ``C M C^-1``; see
:mod:`mocapcli.io.acclaim`). So the angles are read back the same way
(:meth:`JointLimits.angles`): ``M = C^-1 L C`` decomposed into Euler angles in the
bone's own DOF order, which gives an AMC's values back exactly. ``C`` is rebuilt from
the DOF axes (its columns; a missing third column is the cross product of the other
two). With fewer than three DOF the decomposition is exact for the rotations the bone
can make, and a projection for others: one DOF reads the twist about its axis (the
swing-twist split, so the other two axes of ``C`` do not matter); two DOF ``AB``
(``M = R_B(b) R_A(a)``) read the first angle from where ``M`` takes the second axis.

An Euler triple is not unique: ``(a, b, c)`` and ``(a + pi, pi - b, c + pi)`` are the
same rotation, and so is any angle plus a whole turn. A rotation is within its limits
if any of the angle sets that make it is, so :meth:`JointLimits.angles` returns the set
nearest the limits (the AMC's own values, for a clip within them).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.errors import MotionError

__all__ = ["DofLimit", "JointLimits", "joint_limits", "limits_on", "channel_angles", "DOF_NAMES"]

Array = NDArray[np.float64]

#: The rotational DOF names of an ASF bone, and the axis each turns about.
DOF_NAMES = ("rx", "ry", "rz")
_AXES = {"X": 0, "Y": 1, "Z": 2}
_EYE = np.eye(3)
#: DOF axes of one joint must be perpendicular to this (cosine): ASF axes are the
#: columns of a rotation, written with 6 digits.
_PERPENDICULAR_COS = 1e-4


@dataclass(frozen=True, eq=False)
class DofLimit:
    """The range of one rotational degree of freedom.

    Parameters
    ----------
    joint : str
        The joint's name.
    dof : str
        The file's name of the DOF (``"rx"``, ``"ry"``, ``"rz"``).
    axis : (3,) ndarray
        The unit axis of the rotation in the joint's rest frame (the parent's frame at
        rest; for an ASF bone, the column of its ``axis`` rotation C).
    least, most : float
        Radians; ``-inf`` or ``inf`` where the file says ``-inf`` / ``inf``.
    """

    joint: str
    dof: str
    axis: NDArray[np.float64]
    least: float
    most: float


def channel_angles(q: Array, order: str) -> Array:
    """Angles ``(..., k)`` of rotations ``q (..., 4)`` for a 1-3 letter intrinsic order.

    Three letters: :func:`~mocapcli.core.quat.to_euler`. Two-letter orders ``AB``
    (``R = R_A(a) R_B(b)``) read ``a`` from where the rotation takes axis ``B`` (``R_B``
    leaves it alone), then ``b`` from ``R_A(a)^-1 R``: exact for any representable
    rotation, including ``|b| > pi / 2``. One letter: the twist about that axis.
    """
    if len(order) == 3:
        return quat.to_euler(q, order)
    if len(order) == 2:
        eA, eB = _EYE[_AXES[order[0]]], _EYE[_AXES[order[1]]]
        v = quat.mul_vec(q, eB)
        a = np.arctan2(v @ np.cross(eA, eB), v @ eB)
        rest = quat.inv_mul(quat.from_axis_angle(eA, a), q)
        b = 2.0 * np.arctan2(rest[..., 1 + _AXES[order[1]]], rest[..., 0])
        return np.stack([a, quat.wrap_angle(b)], axis=-1)
    a = _AXES[order]
    return quat.wrap_angle(2.0 * np.arctan2(q[..., 1 + a], q[..., 0]))[..., None]


def _excess(angles: Array, bounds: Array) -> Array:
    """``(..., k)`` radians by which ``angles`` lie outside ``bounds (k, 2)`` (0 inside)."""
    return np.maximum(np.maximum(angles - bounds[:, 1], bounds[:, 0] - angles), 0.0)


def _nearest_turn(angles: Array, bounds: Array) -> Array:
    """Each angle, plus or minus whole turns, as near its bounds as it can be."""
    best = angles
    for turns in (-1.0, 1.0):
        moved = angles + turns * 2.0 * np.pi
        best = np.where(_excess(moved, bounds) < _excess(best, bounds), moved, best)
    return best


@dataclass(frozen=True, eq=False)
class JointLimits:
    """The limited DOF of one joint, and the frame their angles are read in.

    Attributes
    ----------
    joint : str
    dofs : tuple of str
        DOF names in the order they apply (the ASF's ``dof`` order).
    frame : (4,) ndarray
        The quaternion ``C`` whose columns are the DOF axes.
    bounds : (k, 2) ndarray
        ``(least, most)`` radians per DOF, in ``dofs`` order.
    """

    joint: str
    dofs: tuple[str, ...]
    frame: Array
    bounds: Array

    @property
    def order(self) -> str:
        """The intrinsic (BVH) order of the angles, the DOF order reversed: ``rx ry rz``
        applied X first is ``Rz Ry Rx``, ``"ZYX"``."""
        return "".join(d[1].upper() for d in self.dofs[::-1])

    def angles(self, rotations: Array) -> Array:
        """``(..., k)`` radians, in ``dofs`` order, of local rotations ``(..., 4)``: the
        angle set nearest the bounds (see the module docstring)."""
        m = quat.mul(quat.inv_mul(self.frame, rotations), self.frame)
        order = self.order
        first = channel_angles(m, order)[..., ::-1]
        candidates = [first]
        if len(order) == 3:
            # (a, b, c) and (a + pi, pi - b, c + pi) make the same rotation.
            candidates.append(first * np.array([1.0, -1.0, 1.0]) + np.pi)
        best = _nearest_turn(candidates[0], self.bounds)
        cost = _excess(best, self.bounds).sum(axis=-1)
        for angles in candidates[1:]:
            angles = _nearest_turn(angles, self.bounds)
            c = _excess(angles, self.bounds).sum(axis=-1)
            # The principal set unless the other is nearer the limits.
            better = c < cost - 1e-12
            best = np.where(better[..., None], angles, best)
            cost = np.minimum(cost, c)
        return best

    def excess(self, rotations: Array) -> Array:
        """``(..., k)`` radians beyond the bounds of each DOF (0 within them)."""
        return _excess(self.angles(rotations), self.bounds)

    def rotation(self, angles: Array) -> Array:
        """Local rotations ``(..., 4)`` of DOF angles ``(..., k)`` (``dofs`` order)."""
        m = quat.from_euler(np.asarray(angles)[..., ::-1], self.order)
        return quat.mul(quat.mul(self.frame, m), quat.inv(self.frame))


def _frame(joint: str, axes: dict[int, Array]) -> Array:
    """The rotation whose columns are the given axes (by column index), completed."""
    cols: dict[int, Array] = {k: np.asarray(v, dtype=np.float64) for k, v in axes.items()}
    for k, v in cols.items():
        n = np.linalg.norm(v)
        if not (np.isfinite(n) and abs(n - 1.0) < _PERPENDICULAR_COS):
            raise MotionError(f"limits of {joint}: the axis of r{'xyz'[k]} is not a unit "
                              "vector")
    keys = sorted(cols)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            if abs(cols[a] @ cols[b]) > _PERPENDICULAR_COS:
                raise MotionError(f"limits of {joint}: the axes of r{'xyz'[a]} and "
                                  f"r{'xyz'[b]} are not perpendicular")
    if len(cols) == 1:
        (k, v), = cols.items()
        # Any perpendicular completion: one DOF reads its twist, which ignores it.
        helper = _EYE[int(np.argmin(np.abs(v)))]
        cols[(k + 1) % 3] = np.cross(v, helper) / np.linalg.norm(np.cross(v, helper))
    if len(cols) == 2:
        missing = 3 - sum(cols)
        cols[missing] = np.cross(cols[(missing + 1) % 3], cols[(missing + 2) % 3])
    matrix = np.stack([cols[0], cols[1], cols[2]], axis=-1)
    # Six-digit axes: make the matrix orthonormal before turning it into a quaternion.
    u, _, vt = np.linalg.svd(matrix)
    return quat.from_matrix(u @ vt)


def joint_limits(limits: Sequence[DofLimit]) -> tuple[JointLimits, ...]:
    """Group DOF limits by joint (in the order the joints first appear), checked: DOF
    names ``rx``/``ry``/``rz`` once each per joint, perpendicular unit axes, ``least <=
    most``. Raises :class:`~mocapcli.errors.MotionError`.

    Examples
    --------
    >>> import numpy as np
    >>> from mocapcli.core.limits import DofLimit, joint_limits
    >>> knee, = joint_limits([DofLimit("ltibia", "rx", np.array([1.0, 0, 0]),
    ...                                np.radians(-10), np.radians(170))])
    >>> knee.order, np.degrees(knee.bounds).round(6).tolist()
    ('X', [[-10.0, 170.0]])
    """
    grouped: dict[str, list[DofLimit]] = {}
    for lim in limits:
        if not isinstance(lim, DofLimit):
            raise MotionError(f"limits must be DofLimit values, got {type(lim).__name__}")
        grouped.setdefault(lim.joint, []).append(lim)
    out = []
    for joint, lims in grouped.items():
        dofs = tuple(lim.dof for lim in lims)
        for d in dofs:
            if d not in DOF_NAMES:
                raise MotionError(f"limits of {joint}: unknown DOF {d!r} (use rx, ry, rz)")
        if len(set(dofs)) != len(dofs):
            raise MotionError(f"limits of {joint}: a DOF is limited twice")
        bounds = np.array([[lim.least, lim.most] for lim in lims], dtype=np.float64)
        if np.isnan(bounds).any() or np.any(bounds[:, 0] > bounds[:, 1]):
            raise MotionError(f"limits of {joint}: each needs least <= most")
        frame = _frame(joint, {"xyz".index(lim.dof[1]): lim.axis for lim in lims})
        out.append(JointLimits(joint, dofs, frame, bounds))
    return tuple(out)


def limits_on(skeleton_names: Sequence[str], limits: Sequence[DofLimit],
              ) -> tuple[JointLimits, ...]:
    """:func:`joint_limits`, checked against a skeleton's joint names: limits naming
    joints it lacks raise :class:`~mocapcli.errors.MotionError` naming them."""
    grouped = joint_limits(limits)
    names = set(skeleton_names)
    missing = [g.joint for g in grouped if g.joint not in names]
    if missing:
        shown = ", ".join(missing[:8]) + (f" and {len(missing) - 8} more"
                                          if len(missing) > 8 else "")
        raise MotionError(f"limits name joint{'s' if len(missing) > 1 else ''} the motion "
                          f"does not have: {shown}")
    return grouped
