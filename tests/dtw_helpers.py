"""Builders shared by the DTW tests: a small humanoid, time warps, vertical turns."""

from __future__ import annotations

import numpy as np

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.ops.timing import sample

_JOINTS = [  # name, parent, offset (cm, Y up, facing +Z)
    ("Hips", None, (0, 95, 0)),
    ("LeftUpLeg", "Hips", (9, -5, 0)), ("LeftLeg", "LeftUpLeg", (0, -42, 0)),
    ("LeftFoot", "LeftLeg", (0, -40, 0)), ("LeftToeBase", "LeftFoot", (0, -6, 12)),
    ("RightUpLeg", "Hips", (-9, -5, 0)), ("RightLeg", "RightUpLeg", (0, -42, 0)),
    ("RightFoot", "RightLeg", (0, -40, 0)), ("RightToeBase", "RightFoot", (0, -6, 12)),
    ("Spine", "Hips", (0, 12, 0)), ("Chest", "Spine", (0, 18, 0)),
    ("Neck", "Chest", (0, 20, 0)), ("Head", "Neck", (0, 10, 0)),
    ("LeftShoulder", "Chest", (5, 15, 0)), ("LeftArm", "LeftShoulder", (12, 0, 0)),
    ("LeftForeArm", "LeftArm", (27, 0, 0)), ("LeftHand", "LeftForeArm", (25, 0, 0)),
    ("RightShoulder", "Chest", (-5, 15, 0)), ("RightArm", "RightShoulder", (-12, 0, 0)),
    ("RightForeArm", "RightArm", (-27, 0, 0)), ("RightHand", "RightForeArm", (-25, 0, 0)),
]


def humanoid(prefix: str = "") -> Skeleton:
    names = tuple(prefix + n for n, _, _ in _JOINTS)
    index = {n: k for k, (n, _, _) in enumerate(_JOINTS)}
    parents = [-1 if p is None else index[p] for _, p, _ in _JOINTS]
    rot = ("Zrotation", "Xrotation", "Yrotation")
    channels = tuple((("Xposition", "Yposition", "Zposition") + rot) if p is None else rot
                     for _, p, _ in _JOINTS)
    return Skeleton(names, parents, np.array([o for _, _, o in _JOINTS], float), channels)


def walk(n_frames: int = 120, *, cycle_s: float = 1.1, frame_time: float = 1 / 30,
         seed: int = 0, prefix: str = "", irregular: float = 0.0) -> Motion:
    """A procedural walk: swinging legs and arms, bobbing, moving forward along +Z.
    The phase speed wanders a little (seeded) so the clip is not exactly periodic;
    ``irregular`` > 0 also varies the stride amplitude slowly (0.3: by about 30 %), so
    that no two cycles look alike."""
    rng = np.random.default_rng(seed)
    sk = humanoid(prefix)
    t = np.arange(n_frames) * frame_time
    wobble = np.cumsum(rng.normal(0, 0.02, n_frames))
    phase = 2 * np.pi * t / cycle_s + wobble
    drift = np.cumsum(rng.normal(0, 1, n_frames))
    drift = np.convolve(drift - drift.mean(), np.ones(15) / 15, mode="same")
    amp = 1 + irregular * drift / max(np.abs(drift).max(), 1e-12)
    rot = np.zeros((n_frames, sk.n_joints, 3))
    names = [n for n, _, _ in _JOINTS]

    def set_(name, axis, values):
        rot[:, names.index(name), axis] = values

    set_("LeftUpLeg", 0, 0.5 * amp * np.sin(phase))
    set_("RightUpLeg", 0, -0.5 * amp * np.sin(phase))
    set_("LeftLeg", 0, 0.6 * amp * np.maximum(0, np.sin(phase + 1.2)))
    set_("RightLeg", 0, 0.6 * amp * np.maximum(0, np.sin(phase + 1.2 + np.pi)))
    set_("LeftArm", 0, -0.4 * amp * np.sin(phase))
    set_("RightArm", 0, 0.4 * amp * np.sin(phase))
    set_("LeftForeArm", 1, 0.3 + 0.2 * np.sin(phase))
    set_("RightForeArm", 1, -0.3 + 0.2 * np.sin(phase))
    set_("Spine", 1, 0.1 * np.sin(phase))
    set_("Hips", 1, 0.15 * np.sin(phase))
    q = quat.from_rotvec(rot)
    root = np.stack([2 * np.sin(phase / 2), 95 + 2 * np.cos(2 * phase),
                     130 * t + 3 * np.sin(phase)], axis=1)
    return Motion.from_rotations(sk, q, frame_time, root_positions=root)


def time_warped(motion: Motion, positions) -> Motion:
    """``motion`` sampled (slerp) at fractional source frames ``positions``."""
    rot, tr = sample(motion, positions)
    return Motion(motion.skeleton, rot, tr, motion.frame_time)


def sine_warp(n_source: int, n_out: int, amount: float = 0.08) -> np.ndarray:
    """Source positions ``tau(s) = (s + amount sin(2 pi s)) (n_source - 1)``, s in [0, 1]:
    a smooth strictly increasing warp (slope between 1 - 2 pi amount and 1 + 2 pi amount)."""
    s = np.linspace(0.0, 1.0, n_out)
    return (s + amount * np.sin(2 * np.pi * s)) * (n_source - 1)


def turned(motion: Motion, angle: float, shift=(0.0, 0.0)) -> Motion:
    """The clip turned by ``angle`` about the vertical (Y) axis through the origin and
    moved by ``shift`` (x, z) on the ground: the root's rotation and position change."""
    yaw = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), angle)
    rot = np.array(motion.rotations)
    tr = np.array(motion.translations)
    rot[:, 0] = quat.mul(yaw, rot[:, 0])
    tr[:, 0] = quat.mul_vec(yaw, tr[:, 0]) + np.array([shift[0], 0.0, shift[1]])
    return Motion(motion.skeleton, rot, tr, motion.frame_time)
