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

from collections.abc import Mapping
from dataclasses import dataclass, field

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

__all__ = ["Transfer", "FlatFeet", "stance", "transfer", "offset_to", "foot_pitch",
           "flat_feet", "side_line"]

Array = NDArray[np.float64]

#: Flat-foot pitch (radians, toe below heel) when neither the data nor the rest pose
#: tells (a typical ankle height over foot length).
_DEFAULT_FOOT_PITCH = np.radians(20.0)
#: The reference world: up and forward of a Y-up skeleton.
_Y_UP = np.array([0.0, 1.0, 0.0])
_Y_FORWARD = np.array([0.0, 0.0, 1.0])
#: Offsets of the two sides below a joint shorter than this fraction of their widest
#: separation are taken as coincident (CMU's zero-offset ``LHipJoint``/``RHipJoint``,
#: ``LeftShoulder``/``RightShoulder``): they define no left-right line.
_COINCIDENT = 0.1


def _frame(up: str) -> tuple[Array, Array, Array]:
    """(up, forward, left) unit vectors of a skeleton world with this up axis.

    Forward is +Z in a Y-up world, and its image under the smallest rotation taking +Y
    onto the up axis otherwise (-Y in a Z-up world: the +90 degree turn about X that
    makes a Z-up copy of a Y-up clip, as Blender's BVH import does). So ``G`` between
    two worlds is that smallest rotation, and a clip comes out facing the way it
    faced before its up axis was changed (a forward of +X here turned such a copy by
    -90 degrees).
    """
    u = np.zeros(3)
    u[UP_AXES[up]] = 1.0
    f = quat.mul_vec(quat.between(_Y_UP, u), _Y_FORWARD)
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


def _bone(sk: Skeleton, j: int) -> Array | None:
    """Direction of joint ``j``'s own bone in its frame at rest: to its longest child
    with length; else (its children, such as Bandai's ``Toes_L`` and ``Hand_L`` End
    Sites, have no length and define no direction) its parent's bone carried on, which
    is where the rig's convention puts a bone (Bandai: along the joint's local +-X like
    every other bone); None if that has no length either."""
    child = _longest_child(sk, j)
    if child is not None:
        return offset_to(sk, j, child)
    if sk.parents[j] >= 0 and sk.bone_lengths[j] > 1e-9:
        return np.array(sk.offsets[j], dtype=float)
    return None


def side_line(sk: Skeleton, j: int, left: int, right: int) -> Array | None:
    """The left-right line of joint ``j`` in its frame at rest: from the right
    descendant ``right`` to the left one ``left``, measured at the first joints of the
    two chains that stand apart.

    The joints nearest ``j`` are placed by its offsets alone; deeper ones also by the
    rest rotations of the joints between, which need not be a pose of the body (Bandai's
    arms rest along the spine, the left one up and the right one down, so the
    upper-arm joints at rest tilt the chest's line by 47 degrees). Levels whose two
    sides nearly coincide (less than :data:`_COINCIDENT` of the widest) are skipped.
    None when the two sides never stand apart.
    """
    cl, cr = sk.chain(left, to=j), sk.chain(right, to=j)
    n = min(len(cl), len(cr))
    lines = [offset_to(sk, j, cl[d]) - offset_to(sk, j, cr[d]) for d in range(1, n)]
    lines.append(offset_to(sk, j, left) - offset_to(sk, j, right))
    lengths = [float(np.linalg.norm(v)) for v in lines]
    if not lengths or max(lengths) < 1e-9:
        return None
    widest = max(lengths)
    return next(v for v, n_ in zip(lines, lengths) if n_ >= _COINCIDENT * widest)


@dataclass(frozen=True, eq=False)
class FlatFeet:
    """How a clip holds its feet flat on the floor.

    ``pitch`` is the flat-foot pitch (radians, toe below heel); ``lateral`` maps a
    foot joint to its left axis ``(3,)`` in its own frame (the horizontal left of its
    heel-to-toe line); ``toes`` maps a toe joint whose bone has no direction (its End
    Site has no length) to its local rotation ``(4,)``. Both are means over the
    flat-foot frames (heel and toe low), empty without frames.
    """

    pitch: float
    lateral: Mapping[int, Array] = field(default_factory=dict)
    toes: Mapping[int, Array] = field(default_factory=dict)


def flat_feet(motion: Motion | None, sk: Skeleton, rig: Rig, units: Units) -> FlatFeet:
    """The flat feet of a rig: on frames where a foot's heel and toe are both low, the
    median pitch of its bone (to its toe role, else its longest child: the bone the
    stance points), the foot's left axis in its own frame and the
    local rotation of a toe without a direction; else (no such frames) the rest pose's
    pitch if upright, else a default, and nothing else.

    The left axis fixes the foot's roll in the stance. A minimal rotation from the rest
    pose cannot: Bandai's left leg rests along the spine, so turning it down is a half
    turn about an arbitrary axis, and the roll of the two feet came out half a turn
    apart; the difference of two rigs' flat-foot pitches was then added on one side and
    taken off on the other (a retargeted foot 58 degrees steeper on one side).
    """
    pts = contact_points(sk)
    pitches: list[Array] = []
    lateral: dict[int, Array] = {}
    toes: dict[int, Array] = {}
    if motion is not None and motion.n_frames and pts:
        Wr, pos = world_transforms(motion)
        P = pos[:, [p.joint for p in pts]]
        rel, _, _ = planted_heights(P, pts, sk, units)
        low = rel < units.from_metres(0.02)
        up = units.up_index
        u = np.zeros(3)
        u[up] = 1.0
        for side in ("left", "right"):
            heels = [k for k, p in enumerate(pts) if p.side == side and p.role == "heel"]
            toe_pts = [k for k, p in enumerate(pts) if p.side == side and p.role == "toe"]
            if not (heels and toe_pts):
                continue
            both = low[:, heels[0]] & low[:, toe_pts[0]]
            foot, toe = pts[heels[0]].joint, pts[toe_pts[0]].joint
            # Measured along the bone the stance points (to the toe role, else the
            # foot's longest child), which need not end at the toe contact point
            # (H-Anim's contact toe is l_ankle_End under the heel).
            role = next((rig.get(S + "Toes") for S in ("Left", "Right")
                         if rig.get(S + "Foot") == foot), None)
            bone_end = role if role is not None else _longest_child(sk, foot)
            if bone_end is None or not both.any():
                continue
            v = pos[both, bone_end] - pos[both, foot]
            n = np.linalg.norm(v, axis=-1)
            pitches.append(np.arcsin(np.clip(-v[:, up] / n, -1, 1)))
            left = np.cross(u, v - (v @ u)[:, None] * u)
            keep = np.linalg.norm(left, axis=-1) > 1e-9 * n
            if keep.any():
                local = quat.mul_vec(quat.inv(Wr[both, foot][keep]), left[keep])
                local = local / np.linalg.norm(local, axis=-1, keepdims=True)
                lateral[foot] = local.mean(axis=0)
            if not sk.end_sites[toe] and _longest_child(sk, toe) is None:
                toes[toe] = _mean_rotation(motion.rotations[both, toe])
    if pitches:
        return FlatFeet(float(np.median(np.concatenate(pitches))), lateral, toes)
    return FlatFeet(_rest_foot_pitch(sk, rig, units))


def _mean_rotation(q: Array) -> Array:
    """Normalized mean ``(4,)`` of unit quaternions ``(N, 4)`` on one hemisphere."""
    q = np.where((q @ q[0])[:, None] < 0, -q, q)
    return quat.normalize(q.mean(axis=0))


def foot_pitch(motion: Motion | None, sk: Skeleton, rig: Rig, units: Units) -> float:
    """Flat-foot pitch of a rig (radians, toe below heel): :attr:`FlatFeet.pitch` of
    :func:`flat_feet`."""
    return flat_feet(motion, sk, rig, units).pitch


def _rest_foot_pitch(sk: Skeleton, rig: Rig, units: Units) -> float:
    """The rest pose's flat-foot pitch if its legs hang down, else a default."""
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
           first_frame: NDArray | None = None, flat: FlatFeet | None = None) -> Array:
    """World rotations ``(J, 4)`` of the skeleton in the canonical stance.

    Joints above the hips keep ``first_frame`` local rotations (``(J, 4)``, default
    identity). Each role joint is turned, top down and by the smallest rotation, so its
    bone points the canonical way; the hips and chest also align their left-right line
    (:func:`side_line`); feet in ``flat`` (:func:`flat_feet`) also align their left axis
    with the body's left, and toes without a direction in it take its flat-foot local
    rotation; other joints keep their rest rotation relative to their parent. A joint
    whose children have no length points its parent's bone carried on (:func:`_bone`).
    """
    U, F, L = _frame(up)
    J = sk.n_joints
    W = np.empty((J, 4))
    local0 = quat.identity((J,)) if first_frame is None else np.asarray(first_frame)
    lateral = flat.lateral if flat is not None else {}
    flat_toes = flat.toes if flat is not None else {}
    r = rig.roles
    side_dir = {"Left": L, "Right": -L}
    # Each rule: (bone direction in the joint's frame at rest, where it must point).
    rules: dict[int, list[tuple[Array, Array]]] = {}

    def rule(j, *targets):
        if j is not None and j not in rules:
            rules[j] = [(v, d) for v, d in targets if v is not None]

    def to(j, child):
        """Rest vector from ``j`` to ``child`` (None without a child)."""
        return None if child is None or j is None else offset_to(sk, j, child)

    def line(j, left_role):
        """The left-right line below ``j`` through ``left_role`` and its mirror."""
        left = r.get(left_role)
        if left is None:
            return None
        right = r.get(rig.mirror_role(left))
        return None if right is None else side_line(sk, j, left, right)

    hips = r["Hips"]
    first_spine = (rig.spine[0] if rig.spine else r.get("Chest"))
    # The side line first for hips and chest: the limbs hang from it.
    rule(hips, (line(hips, "LeftUpperLeg"), L), (to(hips, first_spine), U))
    chain = list(rig.spine) + ([r["Chest"]] if "Chest" in r else [])
    nxt = chain[1:] + [rig.neck[0] if rig.neck else r.get("Head")]
    for j, n in zip(chain[:-1], nxt[:-1]):
        rule(j, (to(j, n), U))
    if "Chest" in r:
        rule(r["Chest"], (line(r["Chest"], "LeftUpperArm"), L), (to(r["Chest"], nxt[-1]), U))
    neck_chain = list(rig.neck)
    for j, n in zip(neck_chain, neck_chain[1:] + [r.get("Head")]):
        rule(j, (to(j, n), U))
    if "Head" in r:
        rule(r["Head"], (_bone(sk, r["Head"]), U))
    pitch_dir = np.cos(foot_pitch) * F - np.sin(foot_pitch) * U
    for S in ("Left", "Right"):
        D = side_dir[S]
        rule(r.get(S + "Shoulder"), (to(r.get(S + "Shoulder"), r.get(S + "UpperArm")), D))
        rule(r.get(S + "UpperArm"), (to(r.get(S + "UpperArm"), r.get(S + "LowerArm")), D))
        rule(r.get(S + "LowerArm"), (to(r.get(S + "LowerArm"), r.get(S + "Hand")), D))
        hand = r.get(S + "Hand")
        if hand is not None:
            mid = rig.fingers.get(S + "Middle1") or rig.fingers.get(S + "Index1")
            rule(hand, (to(hand, mid) if mid is not None else _bone(sk, hand), D),
                 (to(hand, rig.fingers.get(S + "Thumb1")), F))
            for name, j in rig.fingers.items():
                if name.startswith(S) and "Thumb" not in name:
                    rule(j, (_bone(sk, j), D))
        rule(r.get(S + "UpperLeg"), (to(r.get(S + "UpperLeg"), r.get(S + "LowerLeg")), -U))
        rule(r.get(S + "LowerLeg"), (to(r.get(S + "LowerLeg"), r.get(S + "Foot")), -U))
        foot = r.get(S + "Foot")
        if foot is not None:
            toe = r.get(S + "Toes")
            if toe is None:
                toe = _longest_child(sk, foot)
            rule(foot, (to(foot, toe), pitch_dir), (lateral.get(foot), L))
            toe = r.get(S + "Toes")
            if toe is not None and toe not in flat_toes:
                rule(toe, (_bone(sk, toe), F))
    for j in range(J):
        p = sk.parents[j]
        if j in flat_toes:
            base = flat_toes[j]
        elif (j in rig.above_hips or p < 0) and j not in rules:
            base = local0[j]
        else:
            base = quat.identity()
        W0 = quat.mul(W[p], base) if p >= 0 else base
        vecs, dirs = [], []
        for v, d in rules.get(j, ()):
            v = quat.mul_vec(W0, v)
            if np.linalg.norm(v) >= 1e-9:
                vecs.append(v)
                dirs.append(d)
        if vecs:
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
    s_flat = flat_feet(src, s_sk, s_rig, src_units)
    s_pitch = s_flat.pitch
    if target.same_rig:
        t_flat = s_flat
        S = stance(s_sk, s_rig, src_units.up, foot_pitch=s_pitch, first_frame=first,
                   flat=s_flat)
        R = stance(tgt_sk, t_rig, target.units.up, foot_pitch=s_pitch, first_frame=first,
                   flat=t_flat)
    else:
        t_flat = flat_feet(tgt_motion, tgt_sk, t_rig, target.units)
        S = stance(s_sk, s_rig, src_units.up, foot_pitch=s_pitch,
                   first_frame=src.rotations[0], flat=s_flat)
        R = stance(tgt_sk, t_rig, target.units.up, foot_pitch=t_flat.pitch,
                   first_frame=first, flat=t_flat)
    t_pitch = t_flat.pitch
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
