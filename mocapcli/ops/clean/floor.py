"""Floor: planted feet on the floor, and nothing below it.

Two steps, both moves of the root along the up axis (the pose is not changed):

1. **Feet on the floor.** Foot contacts are detected (:func:`mocapcli.ops.contacts.detect`).
   Each plant of a toe touches the floor where the foot's lowest point (of its ankle,
   toe and End Site: the sole of a foot standing flat or on its toes) is lowest over
   the plant; a foot's level is the median of its plants' touches, and the clip's
   floor level is the lower foot's. The whole clip is shifted so that this level is
   the floor: ``--floor HEIGHT`` (metres, in the file's up axis) or ``--floor auto``,
   the clip's own level (no shift; only step 2). A recording that plants its two feet
   at different heights (the corpus has walks with 1 and 2 cm between them) keeps that
   difference, which only leg IK can remove; the report gives each toe's height.
2. **No penetration.** Each frame's lowest point of the body (its joints and the End
   Sites below them; not a reference root on the ground) is compared with the
   floor; where it is below, the root is lifted by the depth. The lift is spread over
   :data:`LIFT_BLEND_S` on either side with a raised-cosine bump, taking the largest of
   the bumps (a max-convolution), so that it never falls below any frame's depth and
   has no step: a foot that touches the floor in a frame comes to it smoothly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.units import body_joints
from mocapcli.core.values import number
from mocapcli.errors import MotionError, SpecError
from mocapcli.ops.clean.result import Filtered
from mocapcli.ops.contacts import detect, runs
from mocapcli.ops.params import Operation, Param, motion_param, units_param, up_param

__all__ = ["FloorHeight", "parse_floor", "place_on_floor", "lift_curve", "OPERATIONS"]

#: Half-width (seconds) over which a lift out of the floor fades in and out.
LIFT_BLEND_S = 0.1
#: The largest floor height a user may name (metres): a floor 10 km away is a typo.
MAX_FLOOR_M = 1e4


@dataclass(frozen=True)
class FloorHeight:
    """Where the floor is: ``height_m`` metres along the up axis, or None for the clip's
    own planted level (``auto``)."""

    height_m: float | None = None

    def __str__(self) -> str:
        return "auto" if self.height_m is None else f"{self.height_m:g}"


def parse_floor(value: Any) -> FloorHeight:
    """``"auto"`` or a height in metres (text or a number).

    Examples
    --------
    >>> from mocapcli.ops.clean.floor import parse_floor
    >>> parse_floor("auto"), parse_floor("0"), parse_floor(0.02)
    (FloorHeight(height_m=None), FloorHeight(height_m=0.0), FloorHeight(height_m=0.02))
    >>> parse_floor("low")
    Traceback (most recent call last):
        ...
    mocapcli.errors.SpecError: floor: expected auto or a height in metres, got 'low'
    """
    if isinstance(value, FloorHeight):
        return value
    if isinstance(value, str) and value.strip().lower() == "auto":
        return FloorHeight(None)
    try:
        h = number(value, "floor")
    except SpecError:
        raise SpecError(f"floor: expected auto or a height in metres, got {value!r}") from None
    if abs(h) > MAX_FLOOR_M:
        raise SpecError(f"floor: a height of {h:g} m is out of range (at most "
                        f"{MAX_FLOOR_M:g} m either way)")
    return FloorHeight(h)


def lift_curve(depth: NDArray, half_width: int) -> NDArray:
    """The smallest raised-cosine envelope over ``depth (T,)``: ``max_s depth[s] w(t - s)``
    with ``w`` a raised cosine of ``half_width`` frames each side and ``w(0) = 1``, so
    the result is at least ``depth`` everywhere and continuous."""
    T = depth.shape[0]
    out = depth.copy()
    if half_width < 1 or not depth.any():
        return out
    offsets = np.arange(1, half_width + 1)
    weights = 0.5 * (1.0 + np.cos(np.pi * offsets / (half_width + 1)))
    for d, w in zip(offsets, weights, strict=True):
        if d >= T:
            break
        out[d:] = np.maximum(out[d:], w * depth[:-d])
        out[:-d] = np.maximum(out[:-d], w * depth[d:])
    return out


def _foot_points(motion: Motion, found) -> list[NDArray]:
    """Per contact point, the joints of its foot: the ankle and everything below it."""
    sk = motion.skeleton
    feet = {}
    for p in found.points:
        # A toe's foot is its ankle's: walk up to the contact point that has no
        # contact point above it.
        chain = sk.chain(p.joint)
        top = next((j for j in chain if any(q.joint == j for q in found.points)), p.joint)
        feet[p.joint] = np.array(sorted({top, *sk.descendants(top)}), dtype=np.intp)
    return [feet[p.joint] for p in found.points]


def _body_points(sk) -> NDArray:
    """Points on the body: its joints and the End Sites below them (toe tips), not a
    reference root that stays on the ground while the body walks (Bandai's
    ``joint_Root``)."""
    body = set(body_joints(sk).tolist())
    ends = {j for j in range(sk.n_joints) if sk.end_sites[j] and int(sk.parents[j]) in body}
    return np.array(sorted(body | ends), dtype=np.intp)


def place_on_floor(motion: Motion, floor: FloorHeight, *, units: str | float = "auto",
                   up: str = "auto") -> Filtered:
    """Shift a clip so its planted feet stand on the floor, and lift it out of the floor
    wherever any joint would be below it.

    Parameters
    ----------
    motion : Motion
    floor : FloorHeight
        The floor's height in metres, or ``auto`` (the clip's own planted level).
    units, up : str
        The file's length unit and up axis (``"auto"`` guesses).

    Returns
    -------
    Filtered
        ``.motion`` and ``.report``: the floor (file units and metres), the shift, the
        frames that were below the floor and how deep.

    Examples
    --------
    The sample walk (centimetres, Y up) put on a floor at 10 cm:

    >>> from mocapcli.core.kinematics import world_positions
    >>> from mocapcli.ops.clean.floor import parse_floor, place_on_floor
    >>> from mocapcli.samples import walk
    >>> out = place_on_floor(walk(), parse_floor("0.1"))
    >>> out.report["floor"], bool(world_positions(out.motion)[..., 1].min() >= 10 - 1e-9)
    (10.0, True)
    """
    floor = parse_floor(floor)
    sk = motion.skeleton
    found = detect(motion, units=units, up=up)
    u = found.units
    axis = u.up_index
    root = 0
    if not sk.animated_translation[root, axis]:
        raise MotionError(f"floor: the root joint {sk.names[root]!r} has no {u.up.upper()} "
                          "position channel, so the clip cannot be moved up or down")
    pos = world_positions(motion)
    height = pos[..., axis]                                          # (T, J)
    toes = [(k, joints) for k, (p, joints) in enumerate(zip(found.points,
                                                              _foot_points(motion, found),
                                                              strict=True)) if p.role == "toe"]
    planted = found.mask
    # Each plant of a toe touches the floor once: its lowest point over the plant.
    touches = {k: np.array([height[a:b, joints].min() for a, b in runs(planted[:, k])])
               for k, joints in toes}
    levels = {k: float(np.median(t)) for k, t in touches.items() if t.size}
    if not levels:
        raise MotionError("floor: no planted toes were found (no toe is low and still), so "
                          "the clip's floor level is unknown")
    own_level = min(levels.values())
    target = own_level if floor.height_m is None else float(u.from_metres(floor.height_m))
    shift = target - own_level
    lowest = height[:, _body_points(sk)].min(axis=1) + shift         # (T,)
    depth = np.maximum(target - lowest, 0.0)
    half = max(1, int(round(LIFT_BLEND_S / motion.frame_time)))
    lift = lift_curve(depth, half)
    tr = motion.translations.copy()
    tr[:, root, axis] += shift + lift
    below = np.flatnonzero(depth > 0)
    # Where each toe's plants end up: one vertical move cannot make two feet that a
    # recording plants at different heights both touch the floor.
    toes_above = {found.points[k].name: float(u.to_metres(level + shift - target))
                  for k, level in levels.items()}
    report = {
        "floor": target, "floor_m": float(u.to_metres(target)),
        "own_level": own_level, "shift": shift, "shift_m": float(u.to_metres(shift)),
        "frames_below": int(below.size),
        "max_depth_m": float(u.to_metres(depth.max())) if depth.size else 0.0,
        "max_lift_m": float(u.to_metres(lift.max())) if lift.size else 0.0,
        "planted_toes_above_m": toes_above,
        "units": u.unit, "up": u.up,
    }
    return Filtered(Motion(sk, motion.rotations, tr, motion.frame_time), report)


OPERATIONS = (
    Operation("floor", place_on_floor, (
        motion_param(),
        Param("floor", "data", help="where the floor is: auto (the clip's own planted "
              "level) or a height along the up axis; planted feet are put on it and "
              "nothing is left below it", unit="m", parse=parse_floor, metavar="auto|HEIGHT"),
        units_param(), up_param()),
        "Put planted feet on the floor (auto: the clip's own level, or a height) and lift "
        "the clip out of it wherever a joint would be below.",
        example="mocapcli floor walk.bvh -o floored.bvh --floor 0\n"
                "mocapcli floor walk.bvh -o floored.bvh --floor auto"),
)
