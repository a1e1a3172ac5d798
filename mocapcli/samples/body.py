"""The posed body: legs by analytic two-bone IK, and the upper body from a few angles.

Legs are posed from designed ankle trajectories, so a planted foot stays exactly where
it was put; the trunk, head and arms follow designed angles (see :func:`upper_body`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.skeleton import Skeleton
from mocapcli.samples.conventions import Y, Z
from mocapcli.samples.rotations import about_axis, mirror_rotation, power, rx, ry, rz


def two_bone_ik(hip, ankle, pole, thigh, shank):
    """World rotations of thigh and shank putting the ankle on its target.

    The knee lies in the plane of the hip-ankle line and ``pole`` (the direction the
    knee points), on the pole's side. Bones point down their joint's local -Y at rest
    and the knee hinges about local +X, as in the skeleton's T-pose.

    Returns thigh and shank rotations ``(N, 4)`` and the extension ratio
    ``|ankle - hip| / (thigh + shank)`` (1 is a straight leg).
    """
    d_vec = ankle - hip
    d = np.linalg.norm(d_vec, axis=-1)
    ratio = d / (thigh + shank)
    d = np.minimum(d, (thigh + shank) * (1 - 1e-12))  # only reached by bad designs
    u = d_vec / np.linalg.norm(d_vec, axis=-1, keepdims=True)
    along = (thigh ** 2 - shank ** 2 + d ** 2) / (2 * d)
    across = np.sqrt(np.maximum(thigh ** 2 - along ** 2, 0.0))
    p = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    knee = hip + along[:, None] * u + across[:, None] * p
    hinge = np.cross(p, u)
    hinge /= np.linalg.norm(hinge, axis=-1, keepdims=True)

    def frame(direction):
        y = -direction / np.linalg.norm(direction, axis=-1, keepdims=True)
        return quat.from_matrix(np.stack([hinge, y, np.cross(hinge, y)], axis=-1))

    return frame(knee - hip), frame(ankle - knee), ratio


@dataclass
class Leg:
    """What a leg must do in every frame (world / heading-frame quantities)."""

    side: str                       # "Left" or "Right"
    ankle: NDArray[np.float64]      # (T, 3) ankle joint target
    foot: NDArray[np.float64]       # (T, 4) world rotation of the foot segment
    toe: NDArray[np.float64]        # (T, 4) world rotation of the toe segment
    pole: NDArray[np.float64]       # (T, 3) where the knee points


def solve_pose(skeleton: Skeleton, root_pos, root_rot, local: dict, legs: list[Leg]):
    """Local rotations ``(T, J, 4)`` of a full pose, and leg extension ratios ``(T, 2)``."""
    T = len(root_pos)
    rot = quat.identity((T, skeleton.n_joints))
    rot[:, 0] = root_rot
    for name, q in local.items():
        rot[:, skeleton.joint_index(name)] = q
    ratios = []
    for leg in legs:
        up, knee, ankle, toe = (skeleton.joint_index(leg.side + n)
                                for n in ("UpLeg", "Leg", "Foot", "ToeBase"))
        hip = root_pos + quat.mul_vec(root_rot, skeleton.offsets[up])
        thigh_q, shank_q, ratio = two_bone_ik(hip, leg.ankle, leg.pole,
                                              skeleton.bone_lengths[knee],
                                              skeleton.bone_lengths[ankle])
        rot[:, up] = quat.inv_mul(root_rot, thigh_q)
        rot[:, knee] = quat.inv_mul(thigh_q, shank_q)
        rot[:, ankle] = quat.inv_mul(shank_q, leg.foot)
        rot[:, toe] = quat.inv_mul(leg.foot, leg.toe)
        ratios.append(ratio)
    return quat.unroll(rot, axis=0), np.stack(ratios, axis=-1)


def upper_body(root_rot, *, trunk_flex, trunk_yaw, trunk_side, head_pitch, arm_swing,
               arm_down, elbow, shoulder_forward, wrist) -> dict:
    """Local rotations of spine, neck, head and arms from a few designed angles.

    Angles are ``(T,)`` radians; ``arm_swing``, ``elbow`` are ``(left, right)`` pairs.
    The trunk bends 40 % at Spine and 60 % at Chest. The head is stabilised in the
    world: Neck and Head share the rotation that makes the head face forward (+Z
    before the clip is turned to its heading), pitched down by ``head_pitch``. Arm swing
    is measured from the vertical (arms hang with gravity however the trunk leans),
    positive forward.
    """
    def trunk(share):
        return quat.mul(quat.mul(ry(share * trunk_yaw), rx(share * trunk_flex)),
                        rz(share * trunk_side))

    spine, chest = trunk(0.4), trunk(0.6)
    chest_world = quat.mul(quat.mul(root_rot, spine), chest)
    half = power(quat.inv_mul(chest_world, rx(head_pitch)), 0.5)
    # How far the shoulder frame is pitched forward: arms fixed to a trunk that leans
    # forward would point back, so they turn forward by as much to hang vertically.
    # (A positive turn about +X swings a hanging arm backward.)
    chest_fwd = quat.mul_vec(chest_world, Z)
    lean = np.arctan2(-chest_fwd[:, 1], np.hypot(chest_fwd[:, 0], chest_fwd[:, 2]))
    out = {"Spine": spine, "Chest": chest, "Neck": half, "Head": half}
    for k, side in enumerate(("Left", "Right")):
        shoulder = ry(-shoulder_forward)
        arm = quat.mul(rx(-lean - arm_swing[k]), rz(-arm_down))
        fore = about_axis(-Y, elbow[k])
        hand = about_axis(-Y, wrist)
        if side == "Right":
            shoulder, arm, fore, hand = map(mirror_rotation, (shoulder, arm, fore, hand))
        out.update({f"{side}Shoulder": shoulder, f"{side}Arm": arm,
                    f"{side}ForeArm": fore, f"{side}Hand": hand})
    return out
