"""Measures of a retargeted motion against its source, at the same times.

The checks of issue 14 item 1 (a toe bent through the floor, a shoulder dropped onto
the spine, a Z-up source turned by 90 degrees) need numbers that can be compared
between a source and its retarget although the two skeletons differ:

* **Toe inclination** (degrees below horizontal) of each foot's toe segment
  (:attr:`mocapcli.core.rig.Foot.toe_segment`: toe to tip, or the toe's own bone when
  the tip has no length), read on the frames where the *source's* toe of that side is
  planted. The asymmetry is ``|median left - median right|``: a rig-independent
  number (a flat toe and a pitched foot bone both come out the same on both sides).
* **Floor penetration** (metres): how far the lowest point of either foot (the ankle
  and every joint and End Site below it) goes below a floor height: the source's own
  floor for the source, the target file's for the output (where a retarget puts the
  feet), each the 5th percentile of the clip's lowest foot point.
* **Shoulder-line tilt** (degrees, positive when the left shoulder is higher) of the
  line from the right to the left upper-arm joint.
* **Arm ratio**: the right upper-arm joint's distance from the chest joint over the
  left one's (1 for a symmetric pose).
* **Facing** (radians about the up axis) of the hips: the horizontal direction
  ``left x up``, where ``left`` runs from the right to the left upper leg.

Every measure takes world positions from FK, so it does not depend on how a rig
stores its rotations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.rig import Rig
from mocapcli.core.units import UP_AXES
from mocapcli.ops.contacts import Contacts

Array = NDArray[np.float64]
_SIDES = ("left", "right")
#: The floor is this percentile of a clip's lowest foot point over its frames.
FLOOR_PERCENTILE = 5.0


def _up_vector(up: str) -> Array:
    u = np.zeros(3)
    u[UP_AXES[up]] = 1.0
    return u


def _elevation(v: Array, up: str) -> Array:
    """Angle (degrees) of vectors ``(..., 3)`` above the plane normal to ``up``."""
    n = np.linalg.norm(v, axis=-1)
    return np.degrees(np.arcsin(np.clip(v[..., UP_AXES[up]] / n, -1.0, 1.0)))


def _foot_by_side(rig: Rig, side: str):
    foot = next((f for f in rig.feet if f.side == side), None)
    if foot is None:
        raise ValueError(f"the rig has no {side} foot")
    return foot


def toe_inclination(motion: Motion, up: str) -> Array:
    """(T, 2) inclination (degrees below horizontal) of the left and right toe segment."""
    rig = Rig.from_skeleton(motion.skeleton)
    pos = world_positions(motion)
    out = np.empty((motion.n_frames, 2))
    for k, side in enumerate(_SIDES):
        seg = _foot_by_side(rig, side).toe_segment
        if seg is None:
            raise ValueError(f"the {side} foot has no toe segment")
        out[:, k] = -_elevation(pos[:, seg[1]] - pos[:, seg[0]], up)
    return out


def toe_plants(contacts: Contacts) -> NDArray[np.bool_]:
    """(T, 2) frames where the left and right toe points are planted (the heel where a
    foot has no toe point)."""
    out = np.zeros((contacts.motion.n_frames, 2), dtype=bool)
    for k, side in enumerate(_SIDES):
        cols = [i for i, p in enumerate(contacts.points) if p.side == side]
        toes = [i for i in cols if contacts.points[i].role == "toe"] or cols
        if toes:
            out[:, k] = contacts.mask[:, toes[0]]
    return out


def toe_asymmetry(inclination: Array, plants: NDArray[np.bool_]) -> float:
    """``|median left - median right|`` (degrees) of ``inclination (T, 2)`` over each
    side's planted frames ``plants (T, 2)``; 0 when a side is never planted."""
    if not plants[:, 0].any() or not plants[:, 1].any():
        return 0.0
    return float(abs(np.median(inclination[plants[:, 0], 0])
                     - np.median(inclination[plants[:, 1], 1])))


def foot_points(motion: Motion) -> list[int]:
    """Every joint (End Sites included) at or below either ankle of the rig."""
    sk = motion.skeleton
    out: list[int] = []
    for foot in Rig.from_skeleton(sk).feet:
        out += [int(j) for j in sk.descendants(foot.ankle)]
    return sorted(set(out))


def lowest_foot_point(motion: Motion, up: str) -> Array:
    """(T,) height of the lowest foot point on each frame (file units)."""
    return world_positions(motion)[:, foot_points(motion), UP_AXES[up]].min(axis=1)


def floor_height(motion: Motion, up: str) -> float:
    """The floor a clip stands on (file units): the 5th percentile over frames of its
    lowest foot point, so a few frames through the floor do not lower it."""
    return float(np.percentile(lowest_foot_point(motion, up), FLOOR_PERCENTILE))


def penetration(motion: Motion, up: str, floor: float, metres_per_unit: float) -> float:
    """Depth (metres, >= 0) of the lowest foot point below ``floor`` (file units) over
    the clip."""
    return float(max(0.0, (floor - lowest_foot_point(motion, up).min()) * metres_per_unit))


def shoulder_tilt(motion: Motion, up: str) -> Array:
    """(T,) tilt (degrees) of the right-to-left upper-arm line; positive: left higher."""
    r = Rig.from_skeleton(motion.skeleton).roles
    pos = world_positions(motion)
    return _elevation(pos[:, r["LeftUpperArm"]] - pos[:, r["RightUpperArm"]], up)


def arm_ratio(motion: Motion) -> Array:
    """(T,) distance of the right upper-arm joint from the chest joint over the left's."""
    r = Rig.from_skeleton(motion.skeleton).roles
    pos = world_positions(motion)
    chest = pos[:, r["Chest"]]
    right = np.linalg.norm(pos[:, r["RightUpperArm"]] - chest, axis=-1)
    left = np.linalg.norm(pos[:, r["LeftUpperArm"]] - chest, axis=-1)
    return right / left


def facing(motion: Motion, up: str) -> Array:
    """(T,) facing angle (radians, about ``up``, counter-clockwise seen from above) of
    the horizontal ``left x up`` direction of the hips."""
    r = Rig.from_skeleton(motion.skeleton).roles
    pos = world_positions(motion)
    u = _up_vector(up)
    fwd = np.cross(pos[:, r["LeftUpperLeg"]] - pos[:, r["RightUpperLeg"]], u)
    # Two horizontal axes in a right-handed order about up: a, then b = up x a.
    a = np.roll(u, 1)
    b = np.cross(u, a)
    return np.arctan2(fwd @ b, fwd @ a)


def angle_difference(a: Array, b: Array) -> Array:
    """``a - b`` wrapped to ``(-pi, pi]``."""
    return np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))


@dataclass(frozen=True)
class Comparison:
    """The measures of one retarget next to its source's.

    ``toe_asymmetry_deg``, ``penetration_m`` and ``arm_ratio`` are (source, output);
    ``tilt_difference_deg`` is ``|mean output tilt - mean source tilt|``.
    """

    toe_asymmetry_deg: tuple[float, float]
    penetration_m: tuple[float, float]
    tilt_deg: tuple[float, float]
    arm_ratio: tuple[float, float]

    @property
    def tilt_difference_deg(self) -> float:
        return abs(self.tilt_deg[1] - self.tilt_deg[0])

    @property
    def arm_ratio_change(self) -> float:
        """``|output ratio / source ratio - 1|``."""
        return abs(self.arm_ratio[1] / self.arm_ratio[0] - 1.0)


def compare(source: Motion, source_up: str, source_floor: float, source_mpu: float,
            output: Motion, output_up: str, output_floor: float, output_mpu: float,
            plants: NDArray[np.bool_]) -> Comparison:
    """Measure ``output`` against ``source`` (the same frames: the source at the
    output's frame time); ``plants (T, 2)`` are the source's toe plants."""
    if source.n_frames != output.n_frames:
        raise ValueError("compare the source at the output's frame times")
    return Comparison(
        (toe_asymmetry(toe_inclination(source, source_up), plants),
         toe_asymmetry(toe_inclination(output, output_up), plants)),
        (penetration(source, source_up, source_floor, source_mpu),
         penetration(output, output_up, output_floor, output_mpu)),
        (float(np.mean(shoulder_tilt(source, source_up))),
         float(np.mean(shoulder_tilt(output, output_up)))),
        (float(np.mean(arm_ratio(source))), float(np.mean(arm_ratio(output)))))
