"""The sample rigs: the 1.75 m character of the motion clips and the 1.90 m target.

Both are built from tables of (name, parent, rest offset) for the trunk and the left
arm and leg; the right side is the mirror image (x -> -x). Offsets are in centimetres
and the rest pose is a T-pose with flat feet on the floor (see
:mod:`mocapcli.samples.conventions`).
"""

from __future__ import annotations

import numpy as np

from mocapcli.core.skeleton import Skeleton

_ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
_JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")

#: (name, parent, rest offset in cm) of the standard character: 1.75 m from the floor
#: to the top of the head, hip joints at 92 cm, T-pose with flat feet on the floor.
#: Left-side joints only; the right side is the mirror image (x -> -x). ``None``
#: marks an End Site (named ``<parent>_End``, as the BVH reader names them).
_HUMAN_TRUNK = (
    ("Hips", "", (0.0, 98.0, 0.0)),
    ("Spine", "Hips", (0.0, 11.0, 0.0)),
    ("Chest", "Spine", (0.0, 14.0, 0.0)),
    ("Neck", "Chest", (0.0, 24.0, 0.0)),
    ("Head", "Neck", (0.0, 10.0, 0.0)),
    (None, "Head", (0.0, 18.0, 0.0)),
)
_HUMAN_ARM = (
    ("LeftShoulder", "Chest", (3.0, 18.0, 0.0)),
    ("LeftArm", "LeftShoulder", (15.0, 0.0, 0.0)),
    ("LeftForeArm", "LeftArm", (29.0, 0.0, 0.0)),
    ("LeftHand", "LeftForeArm", (25.0, 0.0, 0.0)),
    (None, "LeftHand", (19.0, 0.0, 0.0)),
)
# The ankle sits 8 cm above the floor, the ball of the foot (ToeBase) 2 cm, and the toe
# tip (End Site) on the floor, so a flat foot touches y = 0 with its toe tip.
_HUMAN_LEG = (
    ("LeftUpLeg", "Hips", (9.0, -6.0, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -43.0, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -41.0, 0.0)),
    ("LeftToeBase", "LeftFoot", (0.0, -6.0, 14.0)),
    (None, "LeftToeBase", (0.0, -2.0, 6.5)),
)

#: The taller retarget target: 1.90 m, longer legs (hip joints at 104.5 cm, 55 % of the
#: height against 53 %), a three-bone spine, shorter neck, wider shoulders.
_TALL_TRUNK = (
    ("Hips", "", (0.0, 111.5, 0.0)),
    ("Spine", "Hips", (0.0, 9.0, 0.5)),
    ("Spine1", "Spine", (0.0, 11.0, 0.0)),
    ("Spine2", "Spine1", (0.0, 12.0, -0.5)),
    ("Neck", "Spine2", (0.0, 17.0, 0.0)),
    ("Head", "Neck", (0.0, 9.0, 1.5)),
    (None, "Head", (0.0, 20.5, 0.0)),
)
_TALL_ARM = (
    ("LeftShoulder", "Spine2", (4.0, 12.0, 0.0)),
    ("LeftArm", "LeftShoulder", (16.0, 0.0, 0.0)),
    ("LeftForeArm", "LeftArm", (31.0, 0.0, 0.0)),
    ("LeftHand", "LeftForeArm", (26.5, 0.0, 0.0)),
    (None, "LeftHand", (19.5, 0.0, 0.0)),
)
_TALL_LEG = (
    ("LeftUpLeg", "Hips", (9.5, -7.0, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -49.0, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -46.0, 0.0)),
    ("LeftToeBase", "LeftFoot", (0.0, -7.5, 15.5)),
    (None, "LeftToeBase", (0.0, -2.0, 7.0)),
)


def _mirror_table(table):
    out = []
    for name, parent, (x, y, z) in table:
        out.append((name and name.replace("Left", "Right"), parent.replace("Left", "Right"),
                    (-x, y, z)))
    return tuple(out)


def _build_skeleton(tables, root_channels, joint_channels, prefix="") -> Skeleton:
    names, parents, offsets, channels, ends = [], [], [], [], []
    for table in tables:
        for name, parent, offset in table:
            end = name is None
            full = f"{prefix}{parent}_End" if end else prefix + name
            names.append(full)
            parents.append(names.index(prefix + parent) if parent else -1)
            offsets.append(offset)
            channels.append(() if end else root_channels if not parent else joint_channels)
            ends.append(end)
    return Skeleton(tuple(names), np.array(parents), np.array(offsets), tuple(channels),
                    np.array(ends))


def human_skeleton() -> Skeleton:
    """The 21-joint, 1.75 m character of the motion samples (5 End Sites)."""
    return _build_skeleton(
        (_HUMAN_TRUNK, _HUMAN_ARM, _mirror_table(_HUMAN_ARM), _HUMAN_LEG,
         _mirror_table(_HUMAN_LEG)), _ROOT_CHANNELS, _JOINT_CHANNELS)


def tall_skeleton() -> Skeleton:
    """The 1.90 m retarget target: ``mixamorig:`` names, Z Y X rotation channels."""
    order = ("Zrotation", "Yrotation", "Xrotation")
    return _build_skeleton(
        (_TALL_TRUNK, _TALL_ARM, _mirror_table(_TALL_ARM), _TALL_LEG,
         _mirror_table(_TALL_LEG)), _ROOT_CHANNELS[:3] + order, order, prefix="mixamorig:")
