"""What every check measure gives back, and the clip data the measures share.

A measure turns a clip into one number in physical units (its *value*: the worst case
over the clip, joints, plants or flights), compares it with a threshold, and names the
frames where the threshold is exceeded. :class:`Clip` holds what several measures need
(world positions, units, foot contacts), computed once per clip so that a check of a
long clip stays a few forward-kinematics passes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.kinematics import world_transforms
from mocapcli.core.motion import Motion
from mocapcli.core.rig import Rig
from mocapcli.core.units import Units, body_joints, resolve_units
from mocapcli.ops.contacts import Contacts, detect, runs

__all__ = ["Clip", "Measurement", "MeasureInfo", "MEASURES", "frame_ranges", "not_applicable"]


@dataclass(frozen=True)
class MeasureInfo:
    """A measure's name (the key of ``--max NAME=VALUE``), its unit and what it is."""

    name: str
    unit: str
    help: str


#: Every measure, in report order. The units are the report's and ``--max``'s.
MEASURES = {m.name: m for m in (
    MeasureInfo("skate_speed", "m/s", "mean horizontal speed of a planted heel or toe over "
                "one plant (path length sampled at 30 Hz, over the plant's duration)"),
    MeasureInfo("skate_distance", "m", "horizontal slide of a planted heel or toe: its "
                "farthest distance from where it landed, within one plant"),
    MeasureInfo("penetration", "m", "depth of the lowest body point (joints and End Sites) "
                "below the floor"),
    MeasureInfo("jerk", "m/s^3", "RMS jerk (third derivative) of a joint's world position "
                "over the clip, largest joint"),
    MeasureInfo("jitter", "m", "high-frequency energy: RMS of a joint's world position "
                "above 10 Hz, largest joint"),
    MeasureInfo("pop", "deg", "largest frame-to-frame rotation of a joint in excess of its "
                "own frame-to-frame rotation in the frames around it"),
    MeasureInfo("bone_drift", "m", "largest change of a bone's length from its median, for "
                "joints with position channels"),
    MeasureInfo("joint_limits", "deg", "largest angle beyond the human range of motion "
                "(knee, elbow and hip flexion; AAOS 1965), or with skeleton limits (an "
                "ASF's) a limited DOF's angle beyond its range"),
    MeasureInfo("hyperextension", "deg", "largest knee or elbow hyperextension (bending the "
                "wrong way past straight)"),
    MeasureInfo("ballistic", "m/s^2", "flight phases: distance of the centre of mass's "
                "fitted acceleration from gravity (0, -9.81 m/s^2 along up)"),
    MeasureInfo("root_drift", "m", "in-place clips (--in-place): farthest horizontal "
                "distance of the root from where it starts"),
    MeasureInfo("loop_seam", "deg", "loops (--loop): largest joint rotation from the last "
                "frame to the first in excess of the joint's median frame-to-frame rotation"),
)}


@dataclass(frozen=True)
class Measurement:
    """One measure of one clip.

    ``value`` is in the unit of :data:`MEASURES` (None: the measure does not apply to
    this clip, ``why`` says so); ``frames`` are inclusive ``(first, last)`` ranges of
    the frames over ``threshold``; ``where`` names the joint, plant or flight of the
    worst case; ``detail`` holds per-joint or per-plant figures.
    """

    name: str
    value: float | None
    threshold: float
    frames: tuple[tuple[int, int], ...] = ()
    where: str = ""
    detail: dict = field(default_factory=dict)
    why: str = ""

    @property
    def applies(self) -> bool:
        return self.value is not None

    @property
    def passed(self) -> bool:
        return self.value is None or self.value <= self.threshold

    def to_dict(self) -> dict:
        info = MEASURES[self.name]
        out: dict = {"unit": info.unit, "threshold": self.threshold, "passed": self.passed}
        if self.value is None:
            out.update(applies=False, why=self.why)
            return out
        out.update(applies=True, value=self.value, where=self.where,
                   frames=[list(r) for r in self.frames])
        if self.detail:
            out["detail"] = self.detail
        return out


def not_applicable(name: str, threshold: float, why: str) -> Measurement:
    return Measurement(name, None, threshold, why=why)


def frame_ranges(mask: NDArray[np.bool_]) -> tuple[tuple[int, int], ...]:
    """Inclusive ``(first, last)`` frame ranges of the True runs of a ``(T,)`` mask."""
    return tuple((a, b - 1) for a, b in runs(mask))


@dataclass(frozen=True, eq=False)
class Clip:
    """A clip and what the measures share: its units, the floor, world positions
    ``(T, J, 3)`` in metres with up along ``units.up_index``, and its foot contacts."""

    motion: Motion
    units: Units
    #: Floor height along up, metres.
    floor: float
    world_rotations: NDArray[np.float64]   # (T, J, 4)
    positions: NDArray[np.float64]         # (T, J, 3), metres

    @classmethod
    def of(cls, motion: Motion, *, units: str | float = "auto", up: str = "auto",
           floor: float = 0.0) -> Clip:
        u = resolve_units(motion, units, up)
        rot, pos = world_transforms(motion)
        return cls(motion, u, float(floor), rot, u.to_metres(pos))

    @property
    def frame_time(self) -> float:
        return self.motion.frame_time

    @property
    def up(self) -> int:
        return self.units.up_index

    @property
    def horizontal(self) -> list[int]:
        return [a for a in range(3) if a != self.units.up_index]

    @cached_property
    def body(self) -> NDArray[np.intp]:
        """Joints that are points on the body (no End Sites, no reference root)."""
        return body_joints(self.motion.skeleton)

    @cached_property
    def contacts(self) -> Contacts | None:
        """Heel and toe plants (:func:`mocapcli.ops.contacts.detect` with its default
        thresholds), None when the skeleton has no feet found by name."""
        if not Rig.from_skeleton(self.motion.skeleton).feet:
            return None
        return detect(self.motion, units=self.units.metres_per_unit, up=self.units.up)

    def name(self, joint: int) -> str:
        return self.motion.skeleton.names[joint]

