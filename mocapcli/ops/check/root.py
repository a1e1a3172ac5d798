"""Root drift of in-place clips.

An in-place clip (a treadmill walk, an idle, a game's in-place locomotion cycle) keeps
its body where it started; the drift on a frame is the horizontal distance (m) of the
body root (the root, or a reference root's child) from where it is on the first frame.
Vertical motion (a bob, a crouch) is not drift. Checked only for clips said to be in
place (``--in-place``): a travelling clip drifts by design.
"""

from __future__ import annotations

import numpy as np

from mocapcli.ops.check.measure import Clip, Measurement, frame_ranges, not_applicable

__all__ = ["root_drift"]


def root_drift(clip: Clip, limit: float, in_place: bool) -> Measurement:
    """``root_drift``: the farthest horizontal distance (m) of the root from its start."""
    if not in_place:
        return not_applicable("root_drift", limit, "not an in-place clip (--in-place)")
    root = clip.motion.skeleton.body_root
    track = clip.positions[:, root][:, clip.horizontal]
    away = np.linalg.norm(track - track[0], axis=-1)
    t = int(away.argmax())
    return Measurement("root_drift", float(away[t]), limit, frame_ranges(away > limit),
                       f"{clip.name(root)} at frame {t}",
                       {"end_drift_m": float(away[-1])})
