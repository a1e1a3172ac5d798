"""The options of :func:`~mocapcli.ops.retarget.retarget` turned into what it works on.

The target is another skeleton (``to``: a Motion or a Skeleton) or the source's own
skeleton with some bones scaled (``scale_bones``: :class:`~mocapcli.core.values.BoneScale`
values); :func:`resolve_target` returns it with its frame time and units, and
:func:`resolve_pins` puts the pins' frames in the clip.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import Units, parse_unit, parse_up, resolve_units
from mocapcli.core.values import BoneScale, Pin
from mocapcli.errors import MotionError

__all__ = ["Target", "check_options", "resolve_target", "resolve_pins", "scale_bones_skeleton"]


@dataclass(frozen=True, eq=False)
class Target:
    """What a retarget produces motion for.

    ``skeleton`` and its channel layout are the output's; ``motion`` is the target file's
    motion when one was given (its first frame poses joints above the hips, its frames
    give planted heights and the flat-foot pitch); ``frame_time`` the output's frame
    time; ``units`` the target's length unit and up axis. ``same_rig`` is True when the
    target has the source's joints (and offsets, unless ``scaled``: built from
    ``scale_bones``).
    """

    skeleton: Skeleton
    motion: Motion | None
    frame_time: float
    units: Units
    same_rig: bool
    scaled: bool


def check_options(to, scale_bones, blend: float, tolerance: float) -> None:
    """Raise :class:`MotionError` for a missing or doubled target or bad numbers."""
    if to is None and not scale_bones:
        raise MotionError("give a target skeleton (to) or scale_bones")
    if to is not None and scale_bones:
        raise MotionError("give either a target skeleton or scale_bones, not both")
    if not (np.isfinite(blend) and blend >= 0):
        raise MotionError(f"blend must be a non-negative number of seconds, got {blend}")
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise MotionError(f"tolerance must be positive metres, got {tolerance}")


def resolve_pins(pins: Sequence[Pin], n_frames: int) -> list[tuple[str, int, int]]:
    """``(joint, first, last)`` output frames of each pin (inclusive)."""
    return [pin.resolve(n_frames) for pin in pins]


def resolve_target(motion: Motion, to: Motion | Skeleton | None,
                   scale_bones: Sequence[BoneScale] | None, src_units: Units,
                   target_units: str | float, target_up: str) -> Target:
    """The target of a retarget of ``motion`` (units ``src_units``) from its options."""
    if scale_bones:
        factors = {b.pattern: b.factor for b in scale_bones}
        return Target(scale_bones_skeleton(motion.skeleton, factors), None, motion.frame_time,
                      src_units, True, True)
    tgt_units: Units | None
    if isinstance(to, Motion):
        tgt_sk, tgt_motion, frame_time = to.skeleton, to, to.frame_time
        tgt_units = resolve_units(to, target_units, target_up) if to.n_frames else None
    elif isinstance(to, Skeleton):
        tgt_sk, tgt_motion, frame_time = to, None, motion.frame_time
        tgt_units = None
    else:
        raise MotionError("the target must be a Motion or a Skeleton")
    if tgt_units is None:
        # No frames to guess from: "auto" means the source's unit and up axis.
        given_unit, given_up = parse_unit(target_units), parse_up(target_up)
        unit, mpu = given_unit or (src_units.unit, src_units.metres_per_unit)
        tgt_units = Units(unit, mpu, given_up or src_units.up, 0.0,
                          "guessed" if given_unit is None else "given",
                          "guessed" if given_up is None else "given")
    same_rig = (tgt_sk.same_topology(motion.skeleton)
                and np.allclose(tgt_sk.offsets, motion.skeleton.offsets, rtol=0,
                                atol=1e-9 * (1 + np.abs(motion.skeleton.offsets).max())))
    return Target(tgt_sk, tgt_motion, frame_time, tgt_units, bool(same_rig), False)


def scale_bones_skeleton(sk: Skeleton, factors: Mapping[str, float]) -> Skeleton:
    """The skeleton with the bones below the matched joints scaled.

    ``JOINT=FACTOR`` scales the bones the joint rotates: the offsets of its children
    (its End Site included). Patterns use shell wildcards (``*UpLeg``).
    """
    offsets = sk.offsets.copy()
    for pattern, f in factors.items():
        hits = [j for j, n in enumerate(sk.names) if fnmatch.fnmatchcase(n, pattern)]
        if not hits:
            raise MotionError(f"scale-bones: no joint matches {pattern!r}")
        for j in hits:
            for c in sk.children[j]:
                offsets[c] = sk.offsets[c] * f
    return sk.with_offsets(offsets)

