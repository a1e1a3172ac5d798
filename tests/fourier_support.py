"""A synthetic walker for the fourier-style tests (ops and CLI).

A 26-joint human (Y up, centimetres, facing +Z at zero heading, left on +X) whose feet
follow planted/swing trajectories and whose legs are solved by two-link IK, so its
period is known exactly, its stance feet really are planted, and "styles" (trunk lean,
arm swing, cadence, stride) can be set. Plus the style measures the tests use.
"""

from __future__ import annotations

import numpy as np

from mocapcli.core import quat
from mocapcli.core.heading import heading_frame, to_heading_frame
from mocapcli.core.kinematics import limb_chains, world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.ops import fourier

_TWO_PI = 2 * np.pi
THIGH, SHIN = 42.0, 40.0
ANKLE_HEIGHT = 8.0


def human_skeleton() -> Skeleton:
    rows = [  # name, parent, offset, end site
        ("Hips", None, (0, 0, 0), False),
        ("Spine", "Hips", (0, 10, 0), False),
        ("Chest", "Spine", (0, 15, 0), False),
        ("Neck", "Chest", (0, 20, 0), False),
        ("Head", "Neck", (0, 8, 0), False),
        ("Head_End", "Head", (0, 15, 0), True),
    ]
    for side, sx in (("Left", 1.0), ("Right", -1.0)):
        rows += [
            (f"{side}Shoulder", "Chest", (4 * sx, 17, 0), False),
            (f"{side}Arm", f"{side}Shoulder", (14 * sx, 0, 0), False),
            (f"{side}ForeArm", f"{side}Arm", (0, -28, 0), False),
            (f"{side}Hand", f"{side}ForeArm", (0, -25, 0), False),
            (f"{side}Hand_End", f"{side}Hand", (0, -8, 0), True),
        ]
    for side, sx in (("Left", 1.0), ("Right", -1.0)):
        rows += [
            (f"{side}UpLeg", "Hips", (9 * sx, -6, 0), False),
            (f"{side}Leg", f"{side}UpLeg", (0, -THIGH, 0), False),
            (f"{side}Foot", f"{side}Leg", (0, -SHIN, 0), False),
            (f"{side}ToeBase", f"{side}Foot", (0, -6, 13), False),
            (f"{side}ToeBase_End", f"{side}ToeBase", (0, 0, 5), True),
        ]
    names = tuple(r[0] for r in rows)
    parents = [-1] + [names.index(r[1]) for r in rows[1:]]
    rot = ("Zrotation", "Xrotation", "Yrotation")
    channels = tuple(() if r[3] else ((("Xposition", "Yposition", "Zposition") + rot)
                                      if r[1] is None else rot) for r in rows)
    return Skeleton(names, parents, [r[2] for r in rows], channels, [r[3] for r in rows])


NORMAL = dict(period=1.1, stride=130.0, lean=0.05, arm=0.35, elbow=0.2, bob=1.5, twist=0.08)
TIRED = dict(period=1.32, stride=100.0, lean=0.35, arm=0.12, elbow=0.5, bob=0.8, twist=0.04)


def _rx(a):
    return quat.from_axis_angle(np.array([1.0, 0, 0]), a)


def _ry(a):
    return quat.from_axis_angle(np.array([0, 1.0, 0]), a)


def _rz(a):
    return quat.from_axis_angle(np.array([0, 0, 1.0]), a)


def gait(duration: float = 6.0, fps: float = 30.0, *, period=1.1, stride=130.0, lean=0.05,
         arm=0.35, elbow=0.2, bob=1.5, twist=0.08, duty=0.62, lift=10.0, phase0=0.0,
         heading0=0.0, start=(0.0, 0.0), curvature=0.0, spine_bounce=0.03) -> Motion:
    """A walk with period ``period`` seconds and stride ``stride`` cm on a path of
    constant ``curvature`` (1/cm, positive turns left) from ground point ``start``
    facing yaw ``heading0``; ``phase0`` is the cycle phase at the first frame."""
    sk = human_skeleton()
    idx = {n: i for i, n in enumerate(sk.names)}
    n = int(round(duration * fps)) + 1
    t = np.arange(n) / fps
    tau = phase0 + t / period
    S = stride
    h0 = heading0

    def path(z, x):
        """World point (y = 0) at arc length z and lateral offset x (left +), and yaw."""
        phi = curvature * z
        if curvature == 0:
            cz = np.stack([np.zeros_like(z), np.zeros_like(z), z], -1)
        else:
            cz = np.stack([(1 - np.cos(phi)) / curvature, np.zeros_like(z),
                           np.sin(phi) / curvature], -1)
        left = np.stack([np.cos(phi), np.zeros_like(phi), -np.sin(phi)], -1)
        p = quat.mul_vec(_ry(np.full(np.shape(z), h0)), cz + x[..., None] * left)
        return p + np.array([start[0], 0.0, start[1]]), h0 + phi

    zp = S * (tau - phase0)
    pel_pos, yaw = path(zp, 1.5 * np.sin(_TWO_PI * tau))
    pel_pos[:, 1] = ANKLE_HEIGHT + 6.0 + 66.0 + bob * np.cos(2 * _TWO_PI * tau)
    pel_rot = quat.mul(_ry(yaw), _ry(-twist * np.cos(_TWO_PI * tau)))

    rot = quat.identity((n, sk.n_joints))
    rot[:, idx["Hips"]] = pel_rot
    rot[:, idx["Spine"]] = _rx(lean / 2 + spine_bounce * np.sin(2 * _TWO_PI * tau))
    rot[:, idx["Chest"]] = _rx(np.full(n, lean / 2))
    rot[:, idx["Head"]] = _rx(np.full(n, -lean / 2))
    for side, sign, off in (("Left", 1.0, 0.0), ("Right", -1.0, 0.5)):
        rot[:, idx[f"{side}Arm"]] = _rx(sign * arm * np.cos(_TWO_PI * tau))
        rot[:, idx[f"{side}ForeArm"]] = _rx(np.full(n, -elbow))
        # Feet: planted for `duty` of the cycle, then a swing to the next plant.
        u_all = tau + off
        k = np.floor(u_all)
        u = u_all - k
        plant = S * (k + duty / 2 - phase0 - off)
        w = np.clip((u - duty) / (1 - duty), 0.0, 1.0)
        swing = u >= duty
        z_w = plant + np.where(swing, S * (w - np.sin(_TWO_PI * w) / _TWO_PI), 0.0)
        ankle, foot_yaw = path(z_w, np.full(n, 9.0 * sign))
        ankle[:, 1] = ANKLE_HEIGHT + np.where(swing, lift * np.sin(np.pi * w) ** 2, 0.0)
        hip = pel_pos + quat.mul_vec(pel_rot, sk.offsets[idx[f"{side}UpLeg"]])
        d = quat.mul_vec(quat.inv(pel_rot), ankle - hip)
        roll = np.arctan2(d[:, 0], -d[:, 1])
        d2 = quat.mul_vec(_rz(-roll), d)
        D = np.linalg.norm(d2, axis=1)
        a_t = np.arctan2(-d2[:, 2], -d2[:, 1])
        cos_knee = (THIGH ** 2 + SHIN ** 2 - D ** 2) / (2 * THIGH * SHIN)
        knee = np.pi - np.arccos(np.clip(cos_knee, -1, 1))
        a_h = a_t - np.arccos(np.clip((THIGH ** 2 + D ** 2 - SHIN ** 2) / (2 * THIGH * D), -1, 1))
        hip_q = quat.mul(_rz(roll), _rx(a_h))
        rot[:, idx[f"{side}UpLeg"]] = hip_q
        rot[:, idx[f"{side}Leg"]] = _rx(knee)
        above = quat.mul(quat.mul(pel_rot, hip_q), _rx(knee))
        rot[:, idx[f"{side}Foot"]] = quat.inv_mul(above, _ry(foot_yaw))
    return Motion.from_rotations(sk, quat.unroll(rot), 1.0 / fps, root_positions=pel_pos)


def trunk_lean_deg(m: Motion) -> float:
    """Mean forward lean of the pelvis-to-neck line in the heading frame (degrees)."""
    pos = world_positions(m)
    loc = to_heading_frame(pos, heading_frame(m, "y", world_positions=pos))
    P = fourier.channel_layout(m.skeleton, "y").pelvis
    neck = next(j for j, n in enumerate(m.skeleton.names) if "neck" in n.lower())
    trunk = loc[:, neck] - loc[:, P]
    return float(np.degrees(np.arctan2(trunk[:, 2], trunk[:, 1])).mean())


def arm_swing(m: Motion) -> float:
    """Mean fore-aft range of the hands relative to the pelvis in the heading frame."""
    pos = world_positions(m)
    loc = to_heading_frame(pos, heading_frame(m, "y", world_positions=pos))
    P = fourier.channel_layout(m.skeleton, "y").pelvis
    rel = loc[:, list(limb_chains(m.skeleton).hands), 2] - loc[:, P, 2][:, None]
    return float((rel.max(axis=0) - rel.min(axis=0)).mean())


def stance_slide(m: Motion) -> float:
    """Median ground speed (file units/s) of ankles and toes in frames where they are
    within 1 unit of their lowest height: how much planted feet slide."""
    pos = world_positions(m)
    lc = limb_chains(m.skeleton)
    speeds = []
    for j in list(lc.feet) + list(lc.toes):
        h = pos[:, j, 1]
        v = np.linalg.norm(np.diff(pos[:, j, [0, 2]], axis=0), axis=1) / m.frame_time
        speeds.append(v[(h[1:] < h.min() + 1.0) & (h[:-1] < h.min() + 1.0)])
    return float(np.median(np.concatenate(speeds)))
