"""Loop seams: a looping clip must pass from its last frame to its first as it passes
from any frame to the next.

For each joint the seam step is the rotation from the last frame to the first (the
geodesic angle of its local rotations, degrees, as in :mod:`.pops`); what is expected is
the joint's median frame-to-frame rotation over the clip. The measure is the largest
excess of a seam step over its joint's median, in degrees. Root translation is not
compared along the floor (a walk cycle travels), but its vertical jump across the seam
is reported beside it. Checked only for clips said to loop (``--loop``). A clip whose
last frame repeats its first (a closed loop) shows a zero step, a hold of one frame.
"""

from __future__ import annotations

import numpy as np

from mocapcli.core import quat
from mocapcli.ops.check.measure import Clip, Measurement, not_applicable
from mocapcli.ops.check.pops import rotation_steps

__all__ = ["loop_seam"]


def loop_seam(clip: Clip, limit: float, loop: bool) -> Measurement:
    """``loop_seam``: the largest excess (deg) of a joint's last-to-first rotation over
    its median frame-to-frame rotation."""
    if not loop:
        return not_applicable("loop_seam", limit, "not a loop (--loop)")
    m = clip.motion
    sk = m.skeleton
    if m.n_frames < 3:
        return not_applicable("loop_seam", limit, "a loop needs at least 3 frames")
    joints = [j for j in range(sk.n_joints) if not sk.end_sites[j] and sk.rotation_order(j)]
    q = m.rotations[:, joints]
    typical = np.median(rotation_steps(q), axis=0)
    seam = np.degrees(quat.angle(q[-1], q[0]))
    excess = seam - typical
    k = int(excess.argmax())
    root = clip.positions[:, sk.body_root, clip.up]
    value = max(float(excess[k]), 0.0)
    frames = ((0, 0), (m.n_frames - 1, m.n_frames - 1)) if value > limit else ()
    return Measurement("loop_seam", value, limit, frames, sk.names[joints[k]],
                       {"seam_step_deg": float(seam[k]),
                        "median_step_deg": float(typical[k]),
                        "root_height_jump_m": float(abs(root[0] - root[-1])),
                        "median_root_height_step_m": float(np.median(np.abs(np.diff(root))))})
