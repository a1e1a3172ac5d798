"""Rest-pose correction: both skeletons in one canonical stance, rotations transferred.

Both skeletons are posed in the same canonical stance (T-pose facing forward: spine,
neck and head up, arms straight out to the sides, legs straight down, feet forward at
the rig's own flat-foot pitch, toes forward), built from each rig's rest offsets by
minimal rotations top-down (a degenerate rest pose such as Bandai's bones along local
+X or CC3's legs-up zero pose is handled the same way). With ``S`` and ``R`` the world
rotations of a mapped joint in the source and target stances, the target joint's world
rotation is ``W_t = G W_s S^-1 G^-1 R`` (``G`` turns the source's up axis into the
target's): world-space bone orientations are transferred relative to the stances,
never raw local angles.
Unmapped target joints keep their stance pose relative to their parent; joints above
the hips (``joint_Root``, ``RL_BoneRoot``) keep the target file's first frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.kinematics import forward, world_transforms
from mocapcli.core.motion import Motion
from mocapcli.core.rig import Rig
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import UP_AXES, Units
from mocapcli.ops.contacts import contact_points, planted_heights
from mocapcli.ops.retarget.correspondence import JointMap, complete
from mocapcli.ops.retarget.options import Target

__all__ = ["Transfer", "stance", "transfer", "offset_to", "foot_pitch"]

Array = NDArray[np.float64]

#: Flat-foot pitch (radians, toe below heel) when neither the data nor the rest pose
#: tells (a typical ankle height over foot length).
_DEFAULT_FOOT_PITCH = np.radians(20.0)


def _frame(up: str) -> tuple[Array, Array, Array]:
    """(up, forward, left) unit vectors of a skeleton world with this up axis."""
    u = np.zeros(3)
    u[UP_AXES[up]] = 1.0
    f = np.zeros(3)
    f[2 if up == "y" else 0] = 1.0
    return u, f, np.cross(u, f)


def _align(vecs: list[Array], dirs: list[Array]) -> Array:
    """Rotation taking ``vecs[0]`` exactly onto ``dirs[0]`` and then twisting about it
    so ``vecs[1]`` (if given) lies as close to ``dirs[1]`` as possible."""
    v0 = vecs[0] / np.linalg.norm(vecs[0])
    q = quat.between(v0, dirs[0])
    if len(vecs) > 1:
        d0 = dirs[0] / np.linalg.norm(dirs[0])
        a = quat.mul_vec(q, vecs[1])
        a = a - np.dot(a, d0) * d0
        b = dirs[1] - np.dot(dirs[1], d0) * d0
        if np.linalg.norm(a) > 1e-9 and np.linalg.norm(b) > 1e-9:
            a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
            ang = np.arctan2(np.dot(np.cross(a, b), d0), np.dot(a, b))
            q = quat.mul(quat.from_axis_angle(d0, ang), q)
    return quat.normalize(q)


def offset_to(sk: Skeleton, j: int, child: int) -> Array:
    """Vector from joint ``j`` to a descendant ``child`` in ``j``'s frame at rest,
    through intermediate joints at zero rotation."""
    chain = sk.chain(child, to=j)
    v = np.zeros(3)
    for c in chain[1:]:
        v = v + sk.offsets[c]
    return v


def _longest_child(sk: Skeleton, j: int) -> int | None:
    kids = [k for k in sk.children[j] if sk.bone_lengths[k] > 1e-9]
    if not kids:
        return None
    return max(kids, key=lambda k: (len(sk.descendants(k)), sk.bone_lengths[k]))


def foot_pitch(motion: Motion | None, sk: Skeleton, rig: Rig, units: Units) -> float:
    """Flat-foot pitch of a rig (radians, toe below heel): the median pitch of the
    heel-to-toe line on frames where both are low, else the rest pose's (if upright),
    else a default."""
    pts = contact_points(sk)
    pitches: list[Array] = []
    if motion is not None and motion.n_frames and pts:
        _, pos = world_transforms(motion)
        P = pos[:, [p.joint for p in pts]]
        rel, _, _ = planted_heights(P, pts, sk, units)
        low = rel < units.from_metres(0.02)
        up = units.up_index
        for side in ("left", "right"):
            heels = [k for k, p in enumerate(pts) if p.side == side and p.role == "heel"]
            toes = [k for k, p in enumerate(pts) if p.side == side and p.role == "toe"]
            if heels and toes:
                both = low[:, heels[0]] & low[:, toes[0]]
                v = P[both, toes[0]] - P[both, heels[0]]
                if len(v):
                    n = np.linalg.norm(v, axis=-1)
                    pitches.append(np.arcsin(np.clip(-v[:, up] / n, -1, 1)))
    if pitches:
        return float(np.median(np.concatenate(pitches)))
    # Rest pose: meaningful when the legs hang down in it.
    for S in ("Left", "Right"):
        foot, upper = rig.get(S + "Foot"), rig.get(S + "UpperLeg")
        toe = rig.get(S + "Toes")
        if foot is None or upper is None:
            continue
        if toe is None:
            toe = _longest_child(sk, foot)
        if toe is None:
            continue
        _, zp = forward(sk.parents, quat.identity((1, sk.n_joints)), sk.offsets[None])
        leg = zp[0, foot] - zp[0, upper]
        u = np.zeros(3)
        u[units.up_index] = 1.0
        if np.dot(leg, -u) > 0.85 * np.linalg.norm(leg):
            v = zp[0, toe] - zp[0, foot]
            return float(np.arcsin(np.clip(-v[units.up_index] / np.linalg.norm(v), -1, 1)))
    return float(_DEFAULT_FOOT_PITCH)


def stance(sk: Skeleton, rig: Rig, up: str, *, foot_pitch: float,
           first_frame: NDArray | None = None) -> Array:
    """World rotations ``(J, 4)`` of the skeleton in the canonical stance.

    Joints above the hips keep ``first_frame`` local rotations (``(J, 4)``, default
    identity). Each role joint is turned, top down and by the smallest rotation, so its
    bone points the canonical way; the hips and chest also align their left-right line;
    other joints keep their rest rotation relative to their parent.
    """
    U, F, L = _frame(up)
    J = sk.n_joints
    W = np.empty((J, 4))
    local0 = quat.identity((J,)) if first_frame is None else np.asarray(first_frame)
    r = rig.roles
    side_dir = {"Left": L, "Right": -L}
    rules: dict[int, list[tuple[int, Array]]] = {}

    def rule(j, *targets):
        if j is not None and j not in rules:
            rules[j] = [(c, d) for c, d in targets if c is not None]

    hips = r["Hips"]
    first_spine = (rig.spine[0] if rig.spine else r.get("Chest"))
    rule(hips, (r.get("LeftUpperLeg"), None), (first_spine, U))
    chain = list(rig.spine) + ([r["Chest"]] if "Chest" in r else [])
    nxt = chain[1:] + [rig.neck[0] if rig.neck else r.get("Head")]
    for j, n in zip(chain[:-1], nxt[:-1]):
        rule(j, (n, U))
    if "Chest" in r:
        rule(r["Chest"], (r.get("LeftUpperArm"), None), (nxt[-1], U))
    neck_chain = list(rig.neck)
    for j, n in zip(neck_chain, neck_chain[1:] + [r.get("Head")]):
        rule(j, (n, U))
    if "Head" in r:
        rule(r["Head"], (_longest_child(sk, r["Head"]), U))
    pitch_dir = np.cos(foot_pitch) * F - np.sin(foot_pitch) * U
    for S in ("Left", "Right"):
        D = side_dir[S]
        rule(r.get(S + "Shoulder"), (r.get(S + "UpperArm"), D))
        rule(r.get(S + "UpperArm"), (r.get(S + "LowerArm"), D))
        rule(r.get(S + "LowerArm"), (r.get(S + "Hand"), D))
        hand = r.get(S + "Hand")
        if hand is not None:
            mid = rig.fingers.get(S + "Middle1") or rig.fingers.get(S + "Index1") \
                or _longest_child(sk, hand)
            rule(hand, (mid, D), (rig.fingers.get(S + "Thumb1"), F))
            for name, j in rig.fingers.items():
                if name.startswith(S) and "Thumb" not in name:
                    rule(j, (_longest_child(sk, j), D))
        rule(r.get(S + "UpperLeg"), (r.get(S + "LowerLeg"), -U))
        rule(r.get(S + "LowerLeg"), (r.get(S + "Foot"), -U))
        foot = r.get(S + "Foot")
        if foot is not None:
            toe = r.get(S + "Toes")
            if toe is None:
                toe = _longest_child(sk, foot)
            rule(foot, (toe, pitch_dir))
            if r.get(S + "Toes") is not None:
                rule(r[S + "Toes"], (_longest_child(sk, r[S + "Toes"]), F))
    for j in range(J):
        p = sk.parents[j]
        base = local0[j] if (j in rig.above_hips or p < 0) and j not in rules else \
            quat.identity()
        W0 = quat.mul(W[p], base) if p >= 0 else base
        spec = rules.get(j)
        if spec:
            vecs, dirs = [], []
            for child, d in spec:
                v = quat.mul_vec(W0, offset_to(sk, j, child))
                if np.linalg.norm(v) < 1e-9:
                    continue
                if d is None:
                    # The left-right line: from the right counterpart to the left joint.
                    other = r.get(rig.mirror_role(child))
                    if other is None:
                        continue
                    v = quat.mul_vec(W0, offset_to(sk, j, child) - offset_to(sk, j, other))
                    d = L
                vecs.append(v)
                dirs.append(d)
            if vecs:
                # The side line first for hips and chest: the limbs hang from it.
                W0 = quat.mul(_align(vecs, dirs), W0)
        W[j] = quat.normalize(W0)
    return W


def _world_up_rotation(src_up: str, tgt_up: str) -> Array:
    """G: the rotation taking the source world's (up, forward) onto the target's."""
    us, fs, _ = _frame(src_up)
    ut, ft, _ = _frame(tgt_up)
    return _align([us, fs], [ut, ft])



@dataclass(frozen=True, eq=False)
class Transfer:
    """Source rotations carried onto the target.

    ``rotations (T, J, 4)`` are the target's local rotations; ``up_rotation`` is ``G``;
    ``foot_pitch`` the (source, target) flat-foot pitch in radians.
    """

    rotations: Array
    up_rotation: Array
    foot_pitch: tuple[float, float]


def transfer(src: Motion, target: Target, jm: JointMap, s_rig: Rig, t_rig: Rig,
             src_units: Units) -> Transfer:
    """Target local rotations ``W_t = G W_s S^-1 G^-1 R`` of every frame of ``src``."""
    s_sk, tgt_sk, tgt_motion = src.skeleton, target.skeleton, target.motion
    G = _world_up_rotation(src_units.up, target.units.up)
    first = tgt_motion.rotations[0] if (tgt_motion is not None and tgt_motion.n_frames) \
        else None
    s_pitch = foot_pitch(src, s_sk, s_rig, src_units)
    if target.same_rig:
        t_pitch = s_pitch
        S = stance(s_sk, s_rig, src_units.up, foot_pitch=s_pitch, first_frame=first)
        R = stance(tgt_sk, t_rig, target.units.up, foot_pitch=t_pitch, first_frame=first)
    else:
        t_pitch = foot_pitch(tgt_motion, tgt_sk, t_rig, target.units)
        S = stance(s_sk, s_rig, src_units.up, foot_pitch=s_pitch,
                   first_frame=src.rotations[0])
        R = stance(tgt_sk, t_rig, target.units.up, foot_pitch=t_pitch, first_frame=first)
    T = src.n_frames
    sW = world_transforms(src)[0]
    Jt = tgt_sk.n_joints
    src_of = jm.target_of()
    tW = np.empty((T, Jt, 4))
    Gq = np.broadcast_to(G, (T, 4))
    above = set(t_rig.above_hips)
    for j in range(Jt):
        p = tgt_sk.parents[j]
        if j in src_of:
            k = src_of[j]
            C = quat.mul(quat.inv_mul(S[k], quat.inv(G)), R[j])   # S^-1 G^-1 R
            tW[:, j] = quat.mul(quat.mul(Gq, sW[:, k]), C)
        else:
            if j in above or p < 0:
                loc = first[j] if first is not None else quat.identity()
            else:
                loc = quat.inv_mul(R[p], R[j])
            tW[:, j] = quat.mul(tW[:, p], loc) if p >= 0 else np.broadcast_to(loc, (T, 4))
    tW = tW / np.linalg.norm(tW, axis=-1, keepdims=True)
    loc = tW.copy()
    par = tgt_sk.parents
    loc[:, 1:] = quat.inv_mul(tW[:, par[1:]], tW[:, 1:])
    if target.same_rig and complete(jm, tgt_sk):
        # Same rig: the transfer is the identity; copy to avoid round-off.
        loc = np.where(tgt_sk.end_sites[None, :, None], loc, src.rotations)
    return Transfer(quat.unroll(loc, axis=0), G, (s_pitch, t_pitch))
