"""Bone-length drift, for files whose non-root joints have position channels.

A skeleton's bones are rigid, but a BVH joint with position channels sets its own
translation from its parent on every frame (solvers and some exporters write them), so
its bone length can change. A joint's drift on a frame is ``| |t| - median |t| |``, the
change of its translation's length from its median over the clip, in metres; the
measure is the largest over joints and frames. The root and a reference root's child
(the body root, whose translation is where the body is) are not bones and are left out.
"""

from __future__ import annotations

import numpy as np

from mocapcli.ops.check.measure import Clip, Measurement, frame_ranges, not_applicable

__all__ = ["position_bones", "bone_drift"]


def position_bones(clip: Clip) -> list[int]:
    """Joints whose translation (bone) is driven by position channels."""
    sk = clip.motion.skeleton
    return [j for j in range(1, sk.n_joints)
            if j != sk.body_root and not sk.end_sites[j] and sk.position_axes(j)]


def bone_drift(clip: Clip, limit: float) -> Measurement:
    """``bone_drift``: the largest change (m) of a bone's length from its median."""
    joints = position_bones(clip)
    if not joints:
        return not_applicable("bone_drift", limit, "no non-root joint has position channels")
    length = clip.units.to_metres(np.linalg.norm(clip.motion.translations[:, joints], axis=-1))
    drift = np.abs(length - np.median(length, axis=0))                     # (T, K)
    t, k = np.unravel_index(int(np.argmax(drift)), drift.shape)
    per_joint = {clip.name(j): float(d) for j, d in zip(joints, drift.max(axis=0))}
    return Measurement("bone_drift", float(drift[t, k]), limit,
                       frame_ranges(np.any(drift > limit, axis=1)),
                       f"{clip.name(joints[k])} at frame {t}", {"max_drift_m": per_joint})
