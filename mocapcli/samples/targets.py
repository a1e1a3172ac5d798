"""Retarget targets: characters other than the motion samples' to retarget onto."""

from __future__ import annotations

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.samples.skeleton import tall_skeleton


def target_tall(fps: float = 30.0) -> Motion:
    """The 1.90 m ``mixamorig:`` character standing in its T-pose: 4 frames at 30 fps."""
    sk = tall_skeleton()
    rot = quat.identity((4, sk.n_joints))
    return Motion.from_rotations(sk, rot, 1.0 / fps, root_positions=sk.offsets[0])
