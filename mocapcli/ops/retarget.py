"""Retargeting a motion onto another skeleton (or other proportions), keeping contacts.

Pipeline
--------
1. **Timing.** The source is resampled (slerp) to the target's frame time.
2. **Correspondence.** Joints are matched through humanoid roles
   (:mod:`mocapcli.ops.rigmaps`: built-in tables for the common rigs, structural
   heuristics otherwise), or through a user map ``{source joint: target joint}``.
3. **Rest-pose correction.** Both skeletons are posed in the same canonical stance
   (T-pose facing forward: spine, neck and head up, arms straight out to the sides,
   legs straight down, feet forward at the rig's own flat-foot pitch, toes forward),
   built from each rig's rest offsets by minimal rotations top-down (a degenerate rest
   pose such as Bandai's bones along local +X or CC3's legs-up zero pose is handled the
   same way). With ``S`` and ``R`` the world rotations of a mapped joint in the source
   and target stances, the target joint's world rotation is
   ``W_t = G W_s S^-1 G^-1 R`` (``G`` turns the source's up axis into the target's):
   world-space bone orientations are transferred relative to the stances, never raw
   local angles. Unmapped target joints keep their stance pose relative to their
   parent; joints above the hips (``joint_Root``, ``RL_BoneRoot``) keep the target
   file's first frame.
4. **Root.** The hips' world path is scaled by the leg-length ratio (thigh + shin,
   target over source, which also converts units) and lowered or raised so the
   target's feet stand at its own planted heights.
5. **Contacts.** Heel and toe plants are detected on the source
   (:func:`mocapcli.ops.contacts.detect`) and mapped to the target's feet. Each plant
   is held at one point: the target foot's own position at mid-stance, on the ground
   at the target's planted heights (heel and toe of one stance share the frame, so the
   two plants fit the target's foot exactly). Targets blend in and out of each plant
   with a C2 (quintic smoothstep) ramp of ``blend`` seconds, so no frame pops. Extra
   ``pins`` hold any joint over a frame range the same way.
6. **IK.** :func:`mocapcli.ops.ik.solve` places all plant and pin effectors on every
   frame at once (the legs, pinned chains and the root translation are free;
   minimum-displaced-mass weights), warm-started from the transferred pose, so the
   damped least-squares step is already the smallest change from it (no null-space
   pull).

Bone lengths of the output are the target's exactly (only the root, or the hips when
they carry position channels, is translated).
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.kinematics import forward, world_transforms
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import UP_AXES, Units, parse_unit, parse_up, resolve_units
from mocapcli.errors import MotionError
from mocapcli.ops import ik
from mocapcli.ops.contacts import (
    DEFAULT_HEIGHT,
    DEFAULT_HYSTERESIS,
    DEFAULT_MIN_DURATION,
    DEFAULT_MIN_GAP,
    DEFAULT_SPEED,
    ContactPoint,
    contact_points,
    detect,
    planted_heights,
    runs,
    skating,
)
from mocapcli.ops.curves import weight_curve
from mocapcli.ops.rigmaps import Roles, find_roles, strip_prefix
from mocapcli.ops.timing import resample

__all__ = ["JointMap", "RetargetResult", "joint_map", "stance", "retarget", "parse_pins",
           "parse_scale_bones", "scale_bones_skeleton", "angular_acceleration",
           "DEFAULT_BLEND"]

Array = NDArray[np.float64]

#: Seconds over which a plant's constraint blends in and out.
DEFAULT_BLEND = 0.2
#: Spine/neck joints are matched when their chain positions differ by at most this.
_FRACTION_MATCH = 0.25
#: Weight of a contact point's free path away from its plants (plants weigh 1).
_FREE_WEIGHT = 0.02
#: A ramping plant weighs (ramp ** this): while it blends in or out it yields to
#: points that are fully planted when the legs cannot reach both.
_WEIGHT_POWER = 8
#: Flat-foot pitch (radians, toe below heel) when neither the data nor the rest pose
#: tells (a typical ankle height over foot length).
_DEFAULT_FOOT_PITCH = np.radians(20.0)


# ---------------------------------------------------------------------------
# Correspondence
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class JointMap:
    """Source -> target joint correspondence.

    ``pairs`` are ``(source index, target index)``; ``unmapped_source`` /
    ``unmapped_target`` name the real (non End Site) joints left out; ``rigs`` the
    built-in tables used (``"user map"`` for a given mapping).
    """

    pairs: tuple[tuple[int, int], ...]
    source_roles: Roles | None
    target_roles: Roles | None
    unmapped_source: tuple[str, ...]
    unmapped_target: tuple[str, ...]
    rigs: tuple[str, str]

    def target_of(self) -> dict[int, int]:
        return {t: s for s, t in self.pairs}

    def source_to_target(self) -> dict[int, int]:
        return {s: t for s, t in self.pairs}

    def names(self, source: Skeleton, target: Skeleton) -> dict[str, str]:
        return {source.names[s]: target.names[t] for s, t in self.pairs}


def _match_fractions(src: Sequence[int], sf: Sequence[float], tgt: Sequence[int],
                     tf: Sequence[float]) -> list[tuple[int, int]]:
    """Greedy order-keeping match of chain joints by fractional position."""
    cand = sorted((abs(a - b), i, k) for i, a in enumerate(sf) for k, b in enumerate(tf)
                  if abs(a - b) <= _FRACTION_MATCH)
    used_s, used_t, out = set(), set(), []
    for _, i, k in cand:
        if i in used_s or k in used_t:
            continue
        # Keep the order along the chain.
        if any((i < i2) != (k < k2) for i2, k2 in out):
            continue
        used_s.add(i)
        used_t.add(k)
        out.append((i, k))
    return [(src[i], tgt[k]) for i, k in sorted(out)]


def _real(sk: Skeleton) -> list[int]:
    return [j for j in range(sk.n_joints) if not sk.end_sites[j]]


def joint_map(source: Skeleton, target: Skeleton,
              mapping: str | Mapping[str, str | None] = "auto") -> JointMap:
    """Match source joints to target joints.

    ``mapping``: ``"auto"`` (built-in rig tables, then structure, then identical names),
    ``"heuristic"`` (structure and names only), ``"names"`` (identical names only), or a
    mapping ``{source joint name: target joint name or None}`` (a user map: only its
    pairs are used).
    """
    if isinstance(mapping, Mapping):
        pairs, seen_t = [], {}
        for s_name, t_name in mapping.items():
            s = source.joint_index(str(s_name)) if source.has_joint(str(s_name)) else None
            if s is None:
                raise MotionError(f"joint map: source has no joint {s_name!r}")
            if t_name is None:
                continue
            if not target.has_joint(str(t_name)):
                raise MotionError(f"joint map: target has no joint {t_name!r} "
                                  f"(mapped from {s_name!r})")
            t = target.joint_index(str(t_name))
            if t in seen_t:
                raise MotionError(f"joint map: target joint {t_name!r} is mapped from both "
                                  f"{seen_t[t]!r} and {s_name!r}")
            seen_t[t] = s_name
            pairs.append((s, t))
        src_roles = _try_roles(source, "auto")
        tgt_roles = _try_roles(target, "auto")
        return _finish(source, target, pairs, src_roles, tgt_roles, ("user map", "user map"))
    mode = str(mapping)
    if mode not in ("auto", "heuristic", "names"):
        raise MotionError(f"joint map must be auto, heuristic, names or a mapping, got {mode!r}")
    pairs: list[tuple[int, int]] = []
    src_roles = tgt_roles = None
    if mode != "names":
        rig = "auto" if mode == "auto" else "heuristic"
        src_roles, tgt_roles = find_roles(source, rig), find_roles(target, rig)
        sr, tr = src_roles.all_roles(), tgt_roles.all_roles()
        for role, s in sr.items():
            if role in tr:
                pairs.append((s, tr[role]))
        pairs += _match_fractions(src_roles.spine, src_roles.spine_fraction,
                                  tgt_roles.spine, tgt_roles.spine_fraction)
        pairs += _match_fractions(src_roles.neck, src_roles.neck_fraction,
                                  tgt_roles.neck, tgt_roles.neck_fraction)
    used_s = {s for s, _ in pairs}
    used_t = {t for _, t in pairs}
    tindex = {}
    for j in _real(target):
        tindex.setdefault(strip_prefix(target.names[j]), j)
    for s in _real(source):
        if s in used_s:
            continue
        t = tindex.get(strip_prefix(source.names[s]))
        if t is not None and t not in used_t:
            pairs.append((s, t))
            used_s.add(s)
            used_t.add(t)
    rigs = (src_roles.rig if src_roles else "names", tgt_roles.rig if tgt_roles else "names")
    return _finish(source, target, pairs, src_roles, tgt_roles, rigs)


def _try_roles(sk: Skeleton, rig: str) -> Roles | None:
    try:
        return find_roles(sk, rig)
    except MotionError:
        return None


def _finish(source, target, pairs, src_roles, tgt_roles, rigs) -> JointMap:
    # Drop pairs whose target is driven twice (keep the first) and End Sites.
    seen, clean = set(), []
    for s, t in pairs:
        if t in seen or source.end_sites[s] or target.end_sites[t]:
            continue
        seen.add(t)
        clean.append((int(s), int(t)))
    clean.sort(key=lambda p: p[1])
    used_s = {s for s, _ in clean}
    used_t = {t for _, t in clean}
    return JointMap(tuple(clean), src_roles, tgt_roles,
                    tuple(source.names[j] for j in _real(source) if j not in used_s),
                    tuple(target.names[j] for j in _real(target) if j not in used_t), rigs)


# ---------------------------------------------------------------------------
# The canonical stance
# ---------------------------------------------------------------------------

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


def _offset_to(sk: Skeleton, j: int, child: int) -> Array:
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


def _foot_pitch(motion: Motion | None, sk: Skeleton, roles: Roles, units: Units) -> float:
    """Flat-foot pitch of a rig (radians, toe below heel): the median pitch of the
    heel-to-toe line on frames where both are low, else the rest pose's (if upright),
    else a default."""
    pts = contact_points(sk)
    pitches = []
    if motion is not None and motion.n_frames and pts:
        _, pos = world_transforms(motion)
        P = pos[:, [p.joint for p in pts]]
        rel, _, _ = planted_heights(P, pts, sk, units)
        low = rel < units.from_metres(0.02)
        up = units.up_index
        for side in ("left", "right"):
            heel = [k for k, p in enumerate(pts) if p.side == side and p.role == "heel"]
            toe = [k for k, p in enumerate(pts) if p.side == side and p.role == "toe"]
            if heel and toe:
                both = low[:, heel[0]] & low[:, toe[0]]
                v = P[both, toe[0]] - P[both, heel[0]]
                if len(v):
                    n = np.linalg.norm(v, axis=-1)
                    pitches.append(np.arcsin(np.clip(-v[:, up] / n, -1, 1)))
    if pitches:
        return float(np.median(np.concatenate(pitches)))
    # Rest pose: meaningful when the legs hang down in it.
    for S in ("Left", "Right"):
        foot, upper = roles.get(S + "Foot"), roles.get(S + "UpperLeg")
        toe = roles.get(S + "Toes")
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


def stance(sk: Skeleton, roles: Roles, up: str, *, foot_pitch: float,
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
    r = roles.joints
    side_dir = {"Left": L, "Right": -L}
    rules: dict[int, list[tuple[int, Array]]] = {}

    def rule(j, *targets):
        if j is not None and j not in rules:
            rules[j] = [(c, d) for c, d in targets if c is not None]

    hips = r["Hips"]
    first_spine = (roles.spine[0] if roles.spine else r.get("Chest"))
    rule(hips, (r.get("LeftUpperLeg"), None), (first_spine, U))
    chain = list(roles.spine) + ([r["Chest"]] if "Chest" in r else [])
    nxt = chain[1:] + [roles.neck[0] if roles.neck else r.get("Head")]
    for j, n in zip(chain[:-1], nxt[:-1]):
        rule(j, (n, U))
    if "Chest" in r:
        rule(r["Chest"], (r.get("LeftUpperArm"), None), (nxt[-1], U))
    neck_chain = list(roles.neck)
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
            mid = roles.fingers.get(S + "Middle1") or roles.fingers.get(S + "Index1") \
                or _longest_child(sk, hand)
            rule(hand, (mid, D), (roles.fingers.get(S + "Thumb1"), F))
            for name, j in roles.fingers.items():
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
        base = local0[j] if (j in roles.above_hips or p < 0) and j not in rules else \
            quat.identity()
        W0 = quat.mul(W[p], base) if p >= 0 else base
        spec = rules.get(j)
        if spec:
            vecs, dirs = [], []
            for child, d in spec:
                v = quat.mul_vec(W0, _offset_to(sk, j, child))
                if np.linalg.norm(v) < 1e-9:
                    continue
                if d is None:
                    # The left-right line: from the right counterpart to the left joint.
                    other = r.get(_mirror_role(roles, child))
                    if other is None:
                        continue
                    v = quat.mul_vec(W0, _offset_to(sk, j, child) - _offset_to(sk, j, other))
                    d = L
                vecs.append(v)
                dirs.append(d)
            if vecs:
                # The side line first for hips and chest: the limbs hang from it.
                W0 = quat.mul(_align(vecs, dirs), W0)
        W[j] = quat.normalize(W0)
    return W


def _mirror_role(roles: Roles, joint: int) -> str:
    """Role name of the mirror of the role held by ``joint`` (Left <-> Right)."""
    for name, j in roles.joints.items():
        if j == joint:
            if name.startswith("Left"):
                return "Right" + name[4:]
            if name.startswith("Right"):
                return "Left" + name[5:]
    return ""


# ---------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------

_PIN_RE = re.compile(r"^(?P<joint>.+?)(?::(?P<start>-?\d+)?-(?P<end>-?\d+)?)?$")


def parse_pins(pins, n_frames: int) -> list[tuple[str, int, int]]:
    """``"JOINT"`` or ``"JOINT:START-END"`` (inclusive frames, either side optional) ->
    ``(joint, start, end)``; tuples pass through."""
    out = []
    for p in pins or ():
        if isinstance(p, (tuple, list)):
            name, a, b = p
        else:
            m = _PIN_RE.match(str(p).strip())
            if not m:
                raise MotionError(f"pin {p!r} must look like JOINT or JOINT:START-END")
            name = m.group("joint")
            a = int(m.group("start")) if m.group("start") else 0
            b = int(m.group("end")) if m.group("end") else n_frames - 1
        a, b = int(a), int(b)
        if not (0 <= a <= b < n_frames):
            raise MotionError(f"pin {p!r}: frames {a}-{b} are outside 0-{n_frames - 1}")
        out.append((str(name), a, b))
    return out


def parse_scale_bones(spec) -> dict[str, float]:
    """``"A=1.3,B=1.2"`` / ``["A=1.3", ...]`` / ``{"A": 1.3}`` -> ``{pattern: factor}``."""
    if spec is None:
        return {}
    if isinstance(spec, Mapping):
        items = list(spec.items())
    else:
        if isinstance(spec, str):
            spec = [spec]
        items = []
        for s in spec:
            for part in re.split(r"[,\s]+", str(s).strip()):
                if not part:
                    continue
                if "=" not in part:
                    raise MotionError(f"scale-bones entry {part!r} must look like "
                                      "JOINT=FACTOR")
                k, v = part.rsplit("=", 1)
                items.append((k, v))
    out = {}
    for k, v in items:
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise MotionError(f"scale-bones factor for {k!r} must be a number, got {v!r}") \
                from None
        if not (np.isfinite(f) and f > 0):
            raise MotionError(f"scale-bones factor for {k!r} must be positive, got {v}")
        out[str(k)] = f
    return out


def scale_bones_skeleton(sk: Skeleton, factors: Mapping[str, float]) -> Skeleton:
    """The skeleton with the bones below the matched joints scaled.

    ``JOINT=FACTOR`` scales the bones the joint rotates: the offsets of its children
    (its End Site included). Patterns use shell wildcards (``*UpLeg``).
    """
    offsets = sk.offsets.copy()
    for pattern, f in factors.items():
        hits = [j for j, n in enumerate(sk.names) if fnmatch.fnmatchcase(n, pattern)]
        if not hits:
            raise MotionError(f"scale-bones: no joint matches {pattern!r}")
        for j in hits:
            for c in sk.children[j]:
                offsets[c] = sk.offsets[c] * f
    return sk.with_offsets(offsets)


# ---------------------------------------------------------------------------
# Retargeting
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class RetargetResult:
    """The retargeted motion (target skeleton, layout and frame time) and its report."""

    motion: Motion
    report: dict = field(default_factory=dict)
    ik: ik.IKResult | None = None
    plants: tuple = ()


def angular_acceleration(motion: Motion) -> Array:
    """(T, J) magnitude of each joint's local angular acceleration (rad/s^2), from the
    exp-map velocity ``2 log(q_t^-1 q_t+1) / dt`` differenced once more (zero at the
    clip ends)."""
    return _acceleration(motion.rotations, motion.frame_time)


def _world_up_rotation(src_up: str, tgt_up: str) -> Array:
    """G: the rotation taking the source world's (up, forward) onto the target's."""
    us, fs, _ = _frame(src_up)
    ut, ft, _ = _frame(tgt_up)
    return _align([us, fs], [ut, ft])


def _planted_level_abs(motion: Motion | None, pts, sk, units) -> Array | None:
    """Absolute planted height of each contact point in a motion (5th percentile of
    its height; the file's floor assumed at 0) or None without frames."""
    if motion is None or motion.n_frames == 0 or not pts:
        return None
    _, pos = world_transforms(motion)
    h = pos[:, [p.joint for p in pts], units.up_index]
    return np.percentile(h, 5, axis=0)


def retarget(motion: Motion, to: Motion | Skeleton | None = None, *,
             joint_map: Mapping[str, str | None] | None = None,
             match: str = "auto",
             scale_bones=None,
             contacts: bool = True,
             pins=(),
             units: str | float = "auto", up: str = "auto",
             target_units: str | float = "auto", target_up: str = "auto",
             height: float = DEFAULT_HEIGHT, speed: float = DEFAULT_SPEED,
             min_duration: float = DEFAULT_MIN_DURATION, blend: float = DEFAULT_BLEND,
             tolerance: float = 1e-4, max_iterations: int = 30,
             progress: Callable[[int, int], None] | None = None) -> RetargetResult:
    """Retarget ``motion`` onto another skeleton or onto changed proportions.

    Parameters
    ----------
    motion : Motion
        The source motion.
    to : Motion or Skeleton, optional
        The target: its skeleton, channel layout and (for a Motion) frame time are used;
        a Motion's first frame poses joints above the hips and its frames give the
        target's planted heights and flat-foot pitch. Omit it with ``scale_bones``.
    joint_map : mapping, optional
        User correspondence ``{source joint: target joint or None}``; only its pairs are
        used. Default: automatic, see ``match``.
    match : {"auto", "heuristic", "names"}
        Automatic correspondence when no ``joint_map`` is given (see :func:`joint_map`).
    scale_bones : mapping or "JOINT=FACTOR" strings, optional
        Retarget onto the source skeleton with these bones scaled (no ``to``).
    contacts : bool
        Keep detected foot plants (False: pure rotation transfer and root scaling).
    pins : sequence of "JOINT[:START-END]"
        Target joints held at one point over inclusive output frame ranges.
    units, up : source length unit and up axis; ``target_units``, ``target_up`` the
        target's (``"auto"`` guesses).
    height, speed, min_duration : contact detection thresholds (metres, m/s, seconds).
    blend : float
        Seconds over which plants and pins blend in and out.
    tolerance : float
        IK position tolerance in metres.
    max_iterations : int
        IK iteration cap.
    progress : callable(done, total), optional

    Returns
    -------
    RetargetResult
    """
    if to is None and not scale_bones:
        raise MotionError("give a target skeleton (to) or scale_bones")
    if to is not None and scale_bones:
        raise MotionError("give either a target skeleton or scale_bones, not both")
    if not (np.isfinite(blend) and blend >= 0):
        raise MotionError(f"blend must be a non-negative number of seconds, got {blend}")
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise MotionError(f"tolerance must be positive metres, got {tolerance}")
    src_units = resolve_units(motion, units, up)
    same_rig = False
    if scale_bones:
        factors = parse_scale_bones(scale_bones)
        tgt_sk = scale_bones_skeleton(motion.skeleton, factors)
        tgt_motion = None
        frame_time = motion.frame_time
        tgt_units = src_units
        same_rig = True
    else:
        if isinstance(to, Motion):
            tgt_sk, tgt_motion, frame_time = to.skeleton, to, to.frame_time
            tgt_units = resolve_units(to, target_units, target_up) if to.n_frames else None
        elif isinstance(to, Skeleton):
            tgt_sk, tgt_motion, frame_time = to, None, motion.frame_time
            tgt_units = None
        else:
            raise MotionError("the target must be a Motion or a Skeleton")
        if tgt_units is None:
            # No frames to guess from: "auto" means the source's unit and up axis.
            given_unit, given_up = parse_unit(target_units), parse_up(target_up)
            unit, mpu = given_unit or (src_units.unit, src_units.metres_per_unit)
            tgt_units = Units(unit, mpu, given_up or src_units.up, 0.0,
                              "guessed" if given_unit is None else "given",
                              "guessed" if given_up is None else "given")
        same_rig = (tgt_sk.same_topology(motion.skeleton)
                    and np.allclose(tgt_sk.offsets, motion.skeleton.offsets, rtol=0,
                                    atol=1e-9 * (1 + np.abs(motion.skeleton.offsets).max())))
    resampled = False
    src = motion
    if not np.isclose(frame_time, motion.frame_time, rtol=1e-9, atol=0):
        src = resample(motion, 1.0 / frame_time)
        src = Motion(src.skeleton, src.rotations, src.translations, frame_time)
        resampled = True
    T = src.n_frames
    if joint_map is not None and not isinstance(joint_map, Mapping):
        raise MotionError("joint_map must be a mapping {source joint: target joint}")
    jm = _joint_map(src.skeleton, tgt_sk, joint_map if joint_map is not None else match,
                    same_rig)
    s_sk = src.skeleton
    # Roles (needed for stances and the root).
    s_roles = jm.source_roles or find_roles(s_sk)
    t_roles = jm.target_roles or find_roles(tgt_sk)
    G = _world_up_rotation(src_units.up, tgt_units.up)
    first = tgt_motion.rotations[0] if (tgt_motion is not None and tgt_motion.n_frames) \
        else None
    s_pitch = _foot_pitch(src, s_sk, s_roles, src_units)
    if same_rig:
        t_pitch = s_pitch
        S = stance(s_sk, s_roles, src_units.up, foot_pitch=s_pitch, first_frame=first)
        R = stance(tgt_sk, t_roles, tgt_units.up, foot_pitch=t_pitch, first_frame=first)
    else:
        t_pitch = _foot_pitch(tgt_motion, tgt_sk, t_roles, tgt_units)
        S = stance(s_sk, s_roles, src_units.up, foot_pitch=s_pitch,
                   first_frame=src.rotations[0])
        R = stance(tgt_sk, t_roles, tgt_units.up, foot_pitch=t_pitch, first_frame=first)
    # ---- rotation transfer
    sW, sP = world_transforms(src)
    Jt = tgt_sk.n_joints
    src_of = jm.target_of()
    tW = np.empty((T, Jt, 4))
    Gq = np.broadcast_to(G, (T, 4))
    above = set(t_roles.above_hips)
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
    if same_rig and not jm.unmapped_target and len(jm.pairs) == Jt - int(tgt_sk.end_sites.sum()):
        # Same rig: the transfer is the identity; copy to avoid round-off.
        loc = np.where(tgt_sk.end_sites[None, :, None], loc, src.rotations)
    loc = quat.unroll(loc, axis=0)
    # ---- translations: target offsets; root path scaled
    trans = np.broadcast_to(tgt_sk.offsets, (T, Jt, 3)).copy()
    if tgt_motion is not None and tgt_motion.n_frames:
        for j in above:
            trans[:, j] = tgt_motion.translations[0, j]
    s_hips, t_hips = s_roles.joints["Hips"], t_roles.joints["Hips"]
    scale = _leg_length(tgt_sk, t_roles) / _leg_length(s_sk, s_roles)
    hips_path = scale * quat.mul_vec(G, sP[:, s_hips])
    tj = _translate_joint(tgt_sk, t_hips)
    trans = _place(tgt_sk, loc, trans, tj, t_hips, hips_path)
    if same_rig and abs(scale - 1.0) < 1e-12 and not jm.unmapped_target and not scale_bones \
            and len(jm.pairs) == Jt - int(tgt_sk.end_sites.sum()):
        # The same rig: keep the input's translations (position channels) as they are.
        trans = src.translations.copy()
    pre = Motion(tgt_sk, loc, trans, frame_time)
    report: dict = {
        "frames": T, "frame_time": frame_time, "resampled": resampled,
        "source_frames": motion.n_frames, "source_frame_time": motion.frame_time,
        "rigs": {"source": jm.rigs[0], "target": jm.rigs[1]},
        "mapped_joints": len(jm.pairs),
        "map": jm.names(s_sk, tgt_sk),
        "unmapped_source": list(jm.unmapped_source),
        "unmapped_target": list(jm.unmapped_target),
        "scale": scale,
        "source_units": src_units.to_dict(), "target_units": tgt_units.to_dict(),
        "foot_pitch_deg": {"source": float(np.degrees(s_pitch)),
                           "target": float(np.degrees(t_pitch))},
    }
    if tj is None:
        report["warning"] = ("the target has no position channels on or above its hips: "
                             "the root path cannot be transferred")
    pin_list = parse_pins(pins, T)
    if not contacts and not pin_list:
        report["contacts"] = {"used": False}
        report.update(_bone_report(pre, tgt_sk))
        return RetargetResult(pre, report)
    # ---- contacts
    effectors, plants, free = [], [], set()
    width = int(round(blend / frame_time))
    contact_info: dict = {"used": bool(contacts)}
    src_c = None
    if contacts:
        src_c = detect(src, units=src_units.metres_per_unit, up=src_units.up, height=height,
                       speed=speed, min_duration=min_duration, hysteresis=DEFAULT_HYSTERESIS,
                       min_gap=DEFAULT_MIN_GAP)
        pairs = _contact_pairs(src_c.points, s_sk, tgt_sk, jm, s_roles, t_roles)
        pre, levels = _ground_align(pre, src_c, pairs, tgt_motion, tgt_units, scale,
                                    t_hips, tj, G)
        pre_pos = world_transforms(pre)[1]
        contact_info["points"] = {sp.name: tp.name for sp, tp in pairs}
        contact_info["phases"] = 0
        plan = _plan_plants(src_c, pairs, pre_pos, levels, tgt_sk, tgt_units)
        own = [_blend_targets(pre_pos[:, tp.joint], plan, k, T, width)
               for k, (_, tp) in enumerate(pairs)]
        partner = _partners(pairs)
        for k, (_, tp) in enumerate(pairs):
            ph = [(a, b) for (kk, a, b, _) in plan if kk == k]
            k2 = partner.get(k)
            if not ph and (k2 is None or not any(kk == k2 for kk, *_ in plan)):
                continue
            plants += [(tp.name, a, b, pos) for kk, a, b, pos in plan if kk == k]
            path = pre_pos[:, tp.joint]
            if k2 is not None:
                # Off its own plants a heel (toe) moves with its planted toe (heel), and
                # only weakly: the foot may roll about the planted point (heel off) when
                # the leg cannot reach otherwise.
                path = path + (own[k2][0] - pre_pos[:, pairs[k2][1].joint])
            target, weight = _blend_targets(path, plan, k, T, width)
            effectors.append(ik.Effector(tp.joint, target, weight))
            free.update(_leg_joints(tgt_sk, t_hips, tp.joint, t_roles))
            contact_info["phases"] += len(ph)
        effectors = _rigid_feet(effectors, pairs, partner, pre_pos)
    for name, a, b in pin_list:
        j = tgt_sk.joint_index(_pin_joint(name, tgt_sk, src.skeleton, jm))
        pre_pos = world_transforms(pre)[1]
        pos = pre_pos[(a + b) // 2, j]
        target, weight = _blend_targets(pre_pos[:, j], [(0, a, b, pos)], 0, T, width)
        effectors.append(ik.Effector(j, target, weight))
        plants.append((tgt_sk.names[j], a, b, pos))
        free.update(_leg_joints(tgt_sk, t_hips, j))
    if not effectors:
        report["contacts"] = {**contact_info, "phases": 0}
        report.update(_bone_report(pre, tgt_sk))
        return RetargetResult(pre, report)
    translate = [tj] if tj is not None else []
    tol = tgt_units.from_metres(tolerance)
    # The warm start is the reference (the transferred pose), so the damped least-squares
    # step from it is already the minimum-displaced-mass change; no null-space pull is
    # needed, and every frame converges the same way (no frame-to-frame jitter). A tenth
    # of the tolerance keeps neighbouring frames within 0.01 mm of each other.
    res = ik.solve(pre, effectors, free=sorted(free), translate=translate,
                   tolerance=float(tol) / 10, max_iterations=max_iterations,
                   reference_gain=0.0, progress=progress)
    out = res.motion
    report["ik"] = res.report()
    report["contacts"] = contact_info
    report.update(_contact_report(src, out, src_c, pairs if contacts else [], plants,
                                  src_units, tgt_units, pin_list))
    report.update(_smoothness_report(src, out, src_c, jm, frame_time))
    report.update(_bone_report(out, tgt_sk))
    return RetargetResult(out, report, res, tuple(plants))


# ---------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------

def _joint_map(src: Skeleton, tgt: Skeleton, mapping, same_rig: bool) -> JointMap:
    if same_rig and isinstance(mapping, str) and mapping == "auto":
        # Same joints: map by name (the roles are still needed for the stance).
        pairs = [(j, j) for j in _real(src)]
        roles = find_roles(src)
        troles = find_roles(tgt)
        return _finish(src, tgt, pairs, roles, troles, (roles.rig, troles.rig))
    return joint_map(src, tgt, mapping)


def _leg_length(sk: Skeleton, roles: Roles) -> float:
    out = []
    for S in ("Left", "Right"):
        up, foot = roles.get(S + "UpperLeg"), roles.get(S + "Foot")
        if up is None or foot is None or up not in sk.chain(foot):
            continue
        out.append(sum(sk.bone_lengths[j] for j in sk.chain(foot, to=up)[1:]))
    if not out or max(out) <= 0:
        raise MotionError("cannot measure the legs (upper leg to foot) of the skeleton")
    return float(np.mean(out))


def _translate_joint(sk: Skeleton, hips: int) -> int | None:
    """The joint whose position channels move the hips: the hips, else the nearest
    ancestor with all three."""
    for j in reversed(sk.chain(hips)):
        if len(sk.position_axes(j)) == 3:
            return j
    return None


def _place(sk: Skeleton, loc: Array, trans: Array, tj: int | None, hips: int,
           path: Array) -> Array:
    """Translations with ``tj``'s channels set so the hips follow ``path`` (T, 3)."""
    if tj is None:
        return trans
    trans = trans.copy()
    trans[:, tj] = 0.0 if tj == 0 else trans[:, tj]
    gr, gp = forward(sk.parents, loc, trans)
    delta = path - gp[:, hips]
    p = sk.parents[tj]
    if p >= 0:
        delta = quat.mul_vec(quat.inv(gr[:, p]), delta)
    trans[:, tj] += delta
    return trans


def _contact_pairs(src_points, s_sk, t_sk, jm: JointMap, s_roles: Roles, t_roles: Roles,
                   ) -> list[tuple[ContactPoint, ContactPoint]]:
    """Source contact points matched to the target's (heel to heel, toe to toe by side)."""
    t_points = contact_points(t_sk)
    s2t = jm.source_to_target()
    out = []
    for sp in src_points:
        cand = None
        if sp.joint in s2t:
            cand = next((tp for tp in t_points if tp.joint == s2t[sp.joint]), None)
        if cand is None:
            cand = next((tp for tp in t_points if tp.side == sp.side and tp.role == sp.role
                         and sp.side is not None), None)
        if cand is not None and all(cand.joint != tp.joint for _, tp in out):
            out.append((sp, cand))
    return out


def _ground_align(pre: Motion, src_c, pairs, tgt_motion, tgt_units: Units, scale: float,
                  hips: int, tj: int | None, G: Array):
    """Raise or lower the target so its planted points sit at their planted heights.

    Returns the shifted motion and the planted height (file units, absolute) of each
    target contact point in ``pairs``.
    """
    sk = pre.skeleton
    t_pts = [tp for _, tp in pairs]
    if not t_pts:
        return pre, np.zeros(0)
    up = tgt_units.up_index
    abs_levels = _planted_level_abs(tgt_motion, t_pts, sk, tgt_units)
    # Source planted heights, scaled into the target's world.
    s_pos = world_transforms(src_c.motion)[1][:, [sp.joint for sp, _ in pairs]]
    s_h = quat.mul_vec(G, s_pos)[..., up] * scale
    s_levels = np.array([np.median(s_h[src_c.mask[:, src_c.points.index(sp)], k])
                         if src_c.mask[:, src_c.points.index(sp)].any()
                         else np.percentile(s_h[:, k], 5)
                         for k, (sp, _) in enumerate(pairs)])
    levels = s_levels
    if abs_levels is not None:
        lowest = float(abs_levels.min())
        # Trust the target file's own floor (at 0) when its feet stand near it.
        if -tgt_units.from_metres(0.02) <= lowest <= tgt_units.from_metres(0.15):
            levels = abs_levels
        else:
            levels = float(s_levels.min()) + (abs_levels - lowest)
    pos = world_transforms(pre)[1][:, [tp.joint for tp in t_pts]]
    diffs = []
    for k, (sp, _) in enumerate(pairs):
        m = src_c.mask[:, src_c.points.index(sp)]
        if m.any():
            diffs.append(levels[k] - pos[m, k, up])
    if not diffs or tj is None:
        return pre, levels
    delta = float(np.median(np.concatenate(diffs)))
    trans = pre.translations.copy()
    _, gp = forward(sk.parents, pre.rotations, trans)
    path = gp[:, hips].copy()
    path[:, up] += delta
    trans = _place(sk, pre.rotations, trans, tj, hips, path)
    return Motion(sk, pre.rotations, trans, pre.frame_time), levels


def _plan_plants(src_c, pairs, pre_pos: Array, levels: Array, sk: Skeleton,
                 units: Units) -> list[tuple[int, int, int, Array]]:
    """Plant positions ``(pair index, start, end, position)`` for every source phase.

    A plant is the target point's own position at mid-stance, at its planted height.
    Heel and toe phases of one foot that overlap share that frame (the middle of the
    overlap) and the toe plant is placed at the target's foot length from the heel, so
    both plants fit the foot exactly.
    """
    up = units.up_index
    horiz = [a for a in range(3) if a != up]
    phases = []   # (k, a, b)
    for k, (sp, _) in enumerate(pairs):
        for a, stop in runs(src_c.mask[:, src_c.points.index(sp)]):
            phases.append((k, a, stop - 1))
    by_k = {}
    for k, a, b in phases:
        by_k.setdefault(k, []).append((a, b))
    partner = _partners(pairs)
    plan = []
    done: dict[tuple[int, int], Array] = {}
    for k, a, b in sorted(phases, key=lambda x: (x[1], x[0])):
        if (k, a) in done:
            plan.append((k, a, b, done[(k, a)]))
            continue
        k2 = partner.get(k)
        best = None
        if k2 is not None:
            for a2, b2 in by_k.get(k2, []):
                lo, hi = max(a, a2), min(b, b2)
                if hi >= lo and (best is None or hi - lo > best[1] - best[0]):
                    best = (lo, hi, a2, b2)
        if best is None:
            f = (a + b) // 2
            pos = pre_pos[f, pairs[k][1].joint].copy()
            pos[up] = levels[k]
            done[(k, a)] = pos
            plan.append((k, a, b, pos))
            continue
        lo, hi, a2, b2 = best
        f = (lo + hi) // 2
        heel_k, toe_k = (k, k2) if pairs[k][1].role == "heel" else (k2, k)
        heel_j, toe_j = pairs[heel_k][1].joint, pairs[toe_k][1].joint
        heel = pre_pos[f, heel_j].copy()
        toe = pre_pos[f, toe_j].copy()
        foot_len = float(np.linalg.norm(toe - heel))
        heel[up] = levels[heel_k]
        dh = levels[heel_k] - levels[toe_k]
        flat = toe - heel
        flat[up] = 0.0
        n = np.linalg.norm(flat[horiz])
        if foot_len > abs(dh) and n > 1e-12:
            toe = heel + flat / n * np.sqrt(foot_len ** 2 - dh ** 2)
            toe[up] = levels[toe_k]
        else:
            toe[up] = levels[toe_k]
        pos_k = heel if k == heel_k else toe
        pos_k2 = toe if k == heel_k else heel
        done[(k, a)] = pos_k
        done[(k2, a2)] = pos_k2
        plan.append((k, a, b, pos_k))
    return plan


def _rigid_feet(effectors: list, pairs, partner: dict[int, int], pre_pos: Array) -> list:
    """Make each foot's heel and toe targets a pair the rigid foot can meet.

    A blend between two positions of a point that rotates about its planted partner
    cuts inside the circle it moves on; the two targets are moved apart (or together)
    along their line to the foot's length, the more planted one (higher weight) the
    less.
    """
    by_joint = {e.joint: i for i, e in enumerate(effectors)}
    out = list(effectors)
    done = set()
    for k, (_, tp) in enumerate(pairs):
        k2 = partner.get(k)
        if k2 is None or (k2, k) in done:
            continue
        done.add((k, k2))
        tp2 = pairs[k2][1]
        if tp.joint not in by_joint or tp2.joint not in by_joint:
            continue
        i, i2 = by_joint[tp.joint], by_joint[tp2.joint]
        a, b = out[i], out[i2]
        pa, pb = np.asarray(a.position), np.asarray(b.position)
        wa, wb = np.asarray(a.weight), np.asarray(b.weight)
        length = float(np.linalg.norm(pre_pos[0, tp2.joint] - pre_pos[0, tp.joint]))
        d = pb - pa
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        unit = d / np.maximum(n, 1e-300)
        excess = (n - length) * (n > 1e-9)
        # A planted point (weight exactly 1 on its own phase) never moves; otherwise
        # the more planted point moves (almost) not at all.
        share = wb ** 4 / (wa ** 4 + wb ** 4)
        share = np.where((wa >= 1.0) & (wb < 1.0), 0.0, np.where((wb >= 1.0) & (wa < 1.0),
                                                                 1.0, share))
        share_a = share[:, None]
        out[i] = ik.Effector(a.joint, pa + unit * excess * share_a, wa)
        out[i2] = ik.Effector(b.joint, pb - unit * excess * (1.0 - share_a), wb)
    return out


def _partners(pairs) -> dict[int, int]:
    """Index of the other contact point (heel <-> toe) of the same target foot."""
    out = {}
    for k, (_, tp) in enumerate(pairs):
        for k2, (_, tp2) in enumerate(pairs):
            if k2 != k and tp2.side == tp.side and tp2.role != tp.role:
                out[k] = k2
    return out


def _blend_targets(free_path: Array, plan, k: int, T: int, width: int
                   ) -> tuple[Array, Array]:
    """Effector path ``(T, 3)`` and weight ``(T,)`` for contact point ``k``.

    On a plant's frames the path is the plant. Around them the *offset* the plant needs
    at its first (last) frame fades in (out) over ``width`` frames with a quintic ramp,
    added to the free path, as Kovar et al. blend their adjustments: a swinging foot
    keeps its own motion plus a smoothly vanishing correction instead of being dragged
    toward the plant it left. Overlapping ramps share by weight. Away from plants the
    point only weakly keeps its free path (weight ``_FREE_WEIGHT``), so when a plant
    elsewhere needs the root to move, a swinging foot gives way instead of fighting it.
    """
    mine = [(a, b, np.asarray(pos)) for kk, a, b, pos in plan if kk == k]
    if not mine:
        return free_path.copy(), np.full(T, _FREE_WEIGHT)
    t = np.arange(T)
    offsets = np.zeros((len(mine), T, 3))
    lams = np.zeros((len(mine), T))
    for i, (a, b, pos) in enumerate(mine):
        inside = (t >= a) & (t <= b)
        offsets[i, inside] = pos - free_path[inside]
        lams[i, inside] = 1.0
        if width > 0:
            left = (t < a) & (t >= a - width)
            right = (t > b) & (t <= b + width)
            lams[i, left] = weight_curve(1.0 - (a - t[left]) / (width + 1.0), "quintic")
            lams[i, right] = weight_curve(1.0 - (t[right] - b) / (width + 1.0), "quintic")
            offsets[i, left] = lams[i, left, None] * (pos - free_path[a])
            offsets[i, right] = lams[i, right, None] * (pos - free_path[b])
    # On a plant's own frames its offset holds exactly; elsewhere ramps share by weight.
    planted = lams >= 1.0
    ramps = np.where(planted, 0.0, lams)
    total = ramps.sum(axis=0)
    offset = np.einsum("pt,pti->ti", ramps / np.maximum(total, 1.0), offsets / np.where(
        lams > 0, lams, 1.0)[:, :, None])
    hold = planted.any(axis=0)
    offset[hold] = np.einsum("pt,pti->ti", planted[:, hold].astype(float), offsets[:, hold])
    lam = lams.max(axis=0)
    return free_path + offset, _FREE_WEIGHT + (1 - _FREE_WEIGHT) * lam ** _WEIGHT_POWER


def _leg_joints(sk: Skeleton, hips: int, joint: int, roles: Roles | None = None) -> list[int]:
    """Joints with rotation channels that move ``joint``: the path from below the hips
    to its parent, starting at the upper leg for a foot point (hip helper bones such as
    CMU's ``LHipJoint`` stay as they are)."""
    chain = list(sk.chain(joint))
    if hips in chain:
        chain = chain[chain.index(hips) + 1:]
    if roles is not None:
        for S in ("Left", "Right"):
            up = roles.get(S + "UpperLeg")
            if up is not None and up in chain:
                chain = chain[chain.index(up):]
    return [j for j in chain[:-1] if sk.rotation_order(j)]


def _pin_joint(name: str, tgt: Skeleton, src: Skeleton, jm: JointMap) -> str:
    if tgt.has_joint(name):
        return name
    if src.has_joint(name):
        s = src.joint_index(name)
        t = jm.source_to_target().get(s)
        if t is not None:
            return tgt.names[t]
    raise MotionError(f"pin: no target joint {name!r} (nor a mapped source joint of that name)")


def _contact_report(src: Motion, out: Motion, src_c, pairs, plants, su: Units, tu: Units,
                    pins) -> dict:
    if src_c is None:
        return {}
    mask_cols, s_names, t_names = [], [], []
    for sp, tp in pairs:
        mask_cols.append(src_c.mask[:, src_c.points.index(sp)])
        s_names.append(sp.joint)
        t_names.append(tp.joint)
    rep: dict = {}
    if mask_cols:
        mask = np.stack(mask_cols, axis=1)
        s_sk8 = skating(src, mask, s_names, su)
        o_sk8 = skating(out, mask, t_names, tu)
        rep["foot_skating_m_s"] = {"source": s_sk8, "output": o_sk8}
    pos = world_transforms(out)[1]
    err: dict[str, float] = {}
    for name, a, b, p in plants:
        j = out.skeleton.joint_index(name)
        e = float(np.linalg.norm(pos[a:b + 1, j] - p, axis=-1).max())
        err[name] = max(err.get(name, 0.0), float(tu.to_metres(e)))
    rep["plant_error_m"] = {"max": max(err.values()) if err else 0.0, "per_joint": err}
    return rep


def _pair_rotations(world: Array, pairs, side: int) -> Array:
    """(T, P, 4) rotation of each mapped joint relative to its nearest mapped ancestor
    (in the *target* tree), so source and target compare like for like even where one
    rig has extra joints in between. ``side`` 0 reads the source joints, 1 the target's."""
    out = []
    for s_j, t_j, anc_s, anc_t in pairs:
        j, a = (s_j, anc_s) if side == 0 else (t_j, anc_t)
        out.append(world[:, j] if a is None else quat.inv_mul(world[:, a], world[:, j]))
    return np.stack(out, axis=1)


def _acceleration(rot: Array, frame_time: float) -> Array:
    """(T, K) angular acceleration magnitudes of rotations ``(T, K, 4)`` (see
    :func:`angular_acceleration`)."""
    q = quat.unroll(rot, axis=0)
    out = np.zeros(q.shape[:2])
    if q.shape[0] < 3:
        return out
    w = quat.to_rotvec(quat.inv_mul(q[:-1], q[1:])) / frame_time
    out[1:-1] = np.linalg.norm(np.diff(w, axis=0), axis=-1) / frame_time
    return out


def smoothness(src: Motion, out: Motion, jm: JointMap, switches, frame_time: float) -> dict:
    """Largest ratio, over mapped joints, of the output's angular acceleration within
    0.25 s of a contact switch to the source's largest anywhere (both measured relative
    to the nearest mapped ancestor joint; a source joint's largest is floored at 1 % of
    the largest of all joints)."""
    s_of = jm.target_of()
    quads = []
    for s_j, t_j in jm.pairs:
        a = out.skeleton.parents[t_j]
        while a >= 0 and a not in s_of:
            a = out.skeleton.parents[a]
        quads.append((s_j, t_j, s_of[a] if a >= 0 else None, a if a >= 0 else None))
    ws = world_transforms(src)[0]
    wo = world_transforms(out)[0]
    acc_s = _acceleration(_pair_rotations(ws, quads, 0), frame_time)
    acc_o = _acceleration(_pair_rotations(wo, quads, 1), frame_time)
    near = np.zeros(out.n_frames, dtype=bool)
    r = int(round(0.25 / frame_time))
    for f in switches:
        near[max(0, f - r):f + r + 1] = True
    worst, worst_joint = 0.0, None
    if near.any():
        # A joint the source never moves (CMU clavicles) is compared with 1 % of the
        # source's largest acceleration, not with zero.
        smax = np.maximum(acc_s.max(axis=0), 0.01 * acc_s.max(initial=0.0))
        omax = acc_o[near].max(axis=0)
        ratio = np.where(smax > 0, omax / np.where(smax > 0, smax, 1.0), 0.0)
        k = int(np.argmax(ratio)) if ratio.size else 0
        if ratio.size:
            worst, worst_joint = float(ratio[k]), out.skeleton.names[quads[k][1]]
    return {"acceleration_near_switches_ratio": worst, "acceleration_worst_joint": worst_joint}


def _smoothness_report(src: Motion, out: Motion, src_c, jm: JointMap, frame_time: float
                       ) -> dict:
    if src_c is None:
        return {}
    return smoothness(src, out, jm, src_c.switches(), frame_time)


def _bone_report(out: Motion, tgt: Skeleton) -> dict:
    pos = world_transforms(out)[1]
    fixed = ~tgt.animated_translation.any(axis=1)
    fixed[0] = False
    idx = np.flatnonzero(fixed)
    if idx.size == 0:
        return {"max_bone_length_change": 0.0}
    L = np.linalg.norm(pos[:, idx] - pos[:, tgt.parents[idx]], axis=-1)
    return {"max_bone_length_change": float(np.abs(L - tgt.bone_lengths[idx]).max())}
