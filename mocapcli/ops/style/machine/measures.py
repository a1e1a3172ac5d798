"""Measures of a walk's style and timing, to compare synthesized and recorded walks.

* **Arm swing**: how far the hands swing fore and aft relative to the pelvis, in the
  heading frame: the 5th-95th percentile range of each hand's forward offset, averaged
  over the two hands (metres).
* **Trunk lean**: the mean forward tilt of the pelvis-to-head line from the up axis
  (degrees; positive leans forward).
* **Cycle period**: the median time between successive frames where the left ankle
  passes ahead of the right (:func:`.learn.gait_phase`'s crossings), seconds.
"""

from __future__ import annotations

import numpy as np

from mocapcli.core.heading import heading_frame, to_heading_frame
from mocapcli.core.kinematics import world_transforms
from mocapcli.core.motion import Motion
from mocapcli.core.rig import Rig
from mocapcli.core.units import UP_AXES
from mocapcli.errors import MotionError

__all__ = ["style_measures", "cycle_period", "SWING_PERCENTILES"]

#: The hands' forward range is taken between these percentiles (robust to one odd frame).
SWING_PERCENTILES = (5.0, 95.0)


def style_measures(motion: Motion, up: str, metres_per_unit: float) -> dict[str, float]:
    """``{"arm_swing_m": ..., "trunk_lean_deg": ...}`` of a walk (module docstring)."""
    rig = Rig.from_skeleton(motion.skeleton)
    hands = [rig.get("LeftHand"), rig.get("RightHand")]
    hips, head = rig.get("Hips"), rig.get("Head")
    if None in hands or hips is None or head is None:
        raise MotionError("style measures need hands, hips and head (found by name)")
    _, pos = world_transforms(motion)
    frame = heading_frame(motion, up, world_positions=pos)
    local = to_heading_frame(pos, frame)                  # (T, J, 3), forward = axis b
    from mocapcli.core.heading import ground_axes

    a, b, u = ground_axes(up)
    swing = []
    for h in hands:
        fwd = (local[:, h, b] - local[:, hips, b]) * metres_per_unit
        lo, hi = np.percentile(fwd, SWING_PERCENTILES)
        swing.append(hi - lo)
    trunk = local[:, head] - local[:, hips]
    lean = np.degrees(np.arctan2(trunk[:, b], trunk[:, UP_AXES[up]]))
    return {"arm_swing_m": float(np.mean(swing)), "trunk_lean_deg": float(np.mean(lean))}


def cycle_period(motion: Motion, up: str) -> float:
    """Median gait cycle (seconds) of a walk; MotionError with fewer than two cycles."""
    from mocapcli.ops.style.machine.learn import crossings

    cross = crossings(motion, up)
    if len(cross) < 2:
        raise MotionError("no whole gait cycle to measure")
    return float(np.median(np.diff(cross)) * motion.frame_time)
