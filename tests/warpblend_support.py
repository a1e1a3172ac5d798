"""A small humanoid and smooth synthetic walks for the warp and blend tests.

Y up, centimetres, facing +Z at zero heading (left side on +X), names as in
data-samples. ``walk`` makes a gait-like clip: legs and arms swing with the phase, the
root bobs and travels along its heading, which may turn at a constant rate.
"""

from __future__ import annotations

import numpy as np

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.io import bvh

ROT = ("Zrotation", "Xrotation", "Yrotation")
POS = ("Xposition", "Yposition", "Zposition")

_BODY = [  # name, parent, offset
    ("Hips", None, (0, 0, 0)),
    ("Spine", "Hips", (0, 10, 0)),
    ("Chest", "Spine", (0, 15, 0)),
    ("Neck", "Chest", (0, 20, 0)),
    ("Head", "Neck", (0, 10, 0)),
    ("Head_End", "Head", (0, 15, 0)),
    ("LeftShoulder", "Chest", (4, 17, 0)),
    ("LeftArm", "LeftShoulder", (12, 0, 0)),
    ("LeftForeArm", "LeftArm", (0, -28, 0)),
    ("LeftHand", "LeftForeArm", (0, -25, 0)),
    ("LeftHand_End", "LeftHand", (0, -8, 0)),
    ("RightShoulder", "Chest", (-4, 17, 0)),
    ("RightArm", "RightShoulder", (-12, 0, 0)),
    ("RightForeArm", "RightArm", (0, -28, 0)),
    ("RightHand", "RightForeArm", (0, -25, 0)),
    ("RightHand_End", "RightHand", (0, -8, 0)),
    ("LeftUpLeg", "Hips", (9, -5, 0)),
    ("LeftLeg", "LeftUpLeg", (0, -42, 0)),
    ("LeftFoot", "LeftLeg", (0, -40, 0)),
    ("LeftToeBase", "LeftFoot", (0, -5, 12)),
    ("LeftToeBase_End", "LeftToeBase", (0, 0, 5)),
    ("RightUpLeg", "Hips", (-9, -5, 0)),
    ("RightLeg", "RightUpLeg", (0, -42, 0)),
    ("RightFoot", "RightLeg", (0, -40, 0)),
    ("RightToeBase", "RightFoot", (0, -5, 12)),
    ("RightToeBase_End", "RightToeBase", (0, 0, 5)),
]


def human_skeleton(*, reference_root: bool = False) -> Skeleton:
    """The humanoid; with ``reference_root`` a Bandai-like ``joint_Root`` sits above the
    hips and every joint has six channels."""
    body = list(_BODY)
    if reference_root:
        body = [("joint_Root", None, (0, 0, 0))] + [
            (n, p if p is not None else "joint_Root", o) for n, p, o in body]
    names = tuple(n for n, _, _ in body)
    index = {n: i for i, n in enumerate(names)}
    parents = np.array([-1 if p is None else index[p] for _, p, _ in body])
    offsets = np.array([o for _, _, o in body], dtype=np.float64)
    end = np.array([n.endswith("_End") for n in names])
    channels = []
    for n, p, _ in body:
        if n.endswith("_End"):
            channels.append(())
        elif p is None or reference_root:
            channels.append(POS + ROT)
        else:
            channels.append(ROT)
    return Skeleton(names, parents, offsets, tuple(channels), end)


def walk(n_frames: int = 90, *, frame_time: float = 1 / 30, heading_deg: float = 0.0,
         turn_deg_per_s: float = 0.0, speed: float = 120.0, period: float = 1.0,
         amplitude: float = 1.0, phase: float = 0.0, start=(0.0, 0.0), lean_deg: float = 0.0,
         skeleton: Skeleton | None = None) -> Motion:
    """A smooth walk-like clip (see the module docstring)."""
    sk = skeleton or human_skeleton()
    t = np.arange(n_frames) * frame_time
    w = 2 * np.pi / period
    s = np.sin(w * t + phase)
    c = np.cos(w * t + phase)
    J = sk.n_joints
    euler = np.zeros((n_frames, J, 3))  # Z, X, Y (the channel order) in degrees

    def setj(name, z=0.0, x=0.0, y=0.0):
        j = sk.joint_index(name)
        euler[:, j, 0] = z
        euler[:, j, 1] = x
        euler[:, j, 2] = y

    a = amplitude
    setj("Spine", x=lean_deg + 2 * a * c, y=4 * a * s)
    setj("Chest", x=lean_deg / 2 + a * c, y=-6 * a * s)
    setj("Neck", x=-lean_deg / 2, y=2 * a * s)
    setj("Head", x=-3 * a * c)
    setj("LeftUpLeg", x=-25 * a * s, z=2 * a * c)
    setj("RightUpLeg", x=25 * a * s, z=-2 * a * c)
    setj("LeftLeg", x=30 * a * (1 + np.cos(w * t + phase + 0.8)) / 2 + 5)
    setj("RightLeg", x=30 * a * (1 - np.cos(w * t + phase + 0.8)) / 2 + 5)
    setj("LeftFoot", x=10 * a * c)
    setj("RightFoot", x=-10 * a * c)
    setj("LeftArm", x=20 * a * s, z=8)
    setj("RightArm", x=-20 * a * s, z=-8)
    setj("LeftForeArm", x=-20 - 10 * a * (1 + s))
    setj("RightForeArm", x=-20 - 10 * a * (1 - s))
    setj("LeftShoulder", z=3 * a * c)
    setj("RightShoulder", z=-3 * a * c)
    rot = quat.from_euler(np.radians(euler), "ZXY")
    for j in np.flatnonzero(sk.end_sites):
        rot[:, j] = quat.identity()
    yaw = np.radians(heading_deg + turn_deg_per_s * t)
    up = np.array([0.0, 1.0, 0.0])
    hips = sk.joint_index("Hips")
    bob = quat.from_euler(np.radians(np.stack([2 * a * s, 3 * a * np.sin(2 * w * t), 5 * a * s],
                                              -1)), "ZXY")
    rot[:, hips] = quat.mul(quat.from_axis_angle(up, yaw), bob)
    # Root travels along its heading: integrate the velocity in closed form per frame
    # (cumulative sum of per-frame steps keeps it exact for any turn rate).
    fwd = np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], -1)
    steps = speed * frame_time * fwd
    pos = np.concatenate([[np.zeros(3)], np.cumsum(steps[:-1], axis=0)])
    pos[:, 0] += start[0]
    pos[:, 2] += start[1]
    pos[:, 1] = 90.0 + 2.0 * a * np.cos(2 * w * t)
    tr = np.broadcast_to(sk.offsets, (n_frames, J, 3)).copy()
    tr[:, hips] = pos
    return Motion(sk, quat.unroll(rot, axis=0), tr, frame_time)


def write(motion: Motion, path) -> str:
    bvh.write_bvh(motion, str(path), precision=9)
    return str(path)
