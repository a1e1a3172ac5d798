"""Blending motions: weighted blends, blends to a target (IDW), transitions.

* Joint rotations are blended as quaternions: hemisphere-aligned slerp for two clips,
  Markley's weighted eigenvector average for more. Euler angles are never mixed.
* The root is blended in the heading frame: each clip's body root (the pelvis; below a
  reference root such as Bandai's ``joint_Root``) is split into its height, its planar
  displacement per frame expressed in its own heading frame, its turning rate, and its
  rotation relative to the heading. Those are blended and integrated again, so two walks
  facing different ways blend into a walk in between, not a shuffle.
* Clips of different lengths are time-normalized (``align="length"``: the same phase in
  each clip, and the blend lasts the weighted mean duration) or aligned by DTW.
* Transitions play A, then B rigidly moved so that it starts where A is and faces where
  A faces at the switch, over a crossfade with a C1 or C2 weight curve, or
  inertialized (Bollo 2018): switch to B at once and decay the offset between the
  clips with a quintic that ends with zero value, velocity and acceleration.

The Examples section of :func:`blend` runs as a doctest (``tests/test_doctests.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core import quat
from mocapcli.core.heading import facing, ground_axes, heading_angles, yaw_rotation
from mocapcli.core.kinematics import forward, world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.rig import Rig
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import UP_AXES, resolve_up
from mocapcli.errors import MotionError, SpecError
from mocapcli.ops import dtw, ik
from mocapcli.ops.contacts import Contacts, detect, runs
from mocapcli.ops.curves import CURVES, weight_curve
from mocapcli.ops.framedist import best_match, point_clouds, window_distances
from mocapcli.ops.params import Operation, Param, up_param
from mocapcli.ops.timing import resample, sample

__all__ = ["blend", "BlendResult", "mix", "transition_motions", "transition_with_report",
           "entry_frame", "parse_b_start", "idw_weights", "target_weights", "inertialize_curve",
           "inertialization_polynomial", "ALIGNS", "METHODS", "B_START_AUTO",
           "MATCH_WINDOW", "ENTRY_SEARCH_FRACTION", "PLANT_BLEND", "OPERATIONS"]

ALIGNS = ("length", "dtw")
METHODS = ("crossfade", "inertialize")
#: ``b_start`` value that lets the transition choose B's entry frame.
B_START_AUTO = "auto"
#: Seconds of motion around the switch an entry frame is matched over: a few frames, so
#: the match sees which way the limbs move as well as where they are. Short, because
#: clips of different speeds (a walk and a run) drift apart over a longer window, and
#: then the speed, not the phase of the step, decides the match.
MATCH_WINDOW = 0.1
#: The entry frame is searched in this first fraction of the second clip, so a
#: transition plays most of it.
ENTRY_SEARCH_FRACTION = 0.5
#: Seconds over which a held plant's correction fades in and out (retarget-ik's
#: default plant blend).
PLANT_BLEND = 0.2
#: Shortest time (seconds) a plant of the second clip fades in after the switch: one
#: that begins sooner is held only from then.
PLANT_FADE_MIN = 0.05
#: Longest time (seconds) over which a held foot's correction fades out after its
#: plant: it is spread over the swing that follows, so a large one does not throw the
#: foot forward.
PLANT_RELEASE = 0.6
#: Weight with which a foot point keeps its own path off its plants (plants weigh 1), so
#: a swinging foot gives way where a held one needs the leg.
_FREE_WEIGHT = 0.02
#: Height above its planted level (metres) below which a foot point is leaving the floor:
#: there, a held foot rises no faster than the clips' own feet do.
LIFT_ZONE_M = 0.05
#: A ramping plant weighs (ramp ** this): while it fades in or out it yields to a point
#: that is fully planted.
_RAMP_WEIGHT_POWER = 8
#: Position tolerance of the plant IK (metres): a tenth of a millimetre.
HOLD_TOLERANCE_M = 1e-4


# ---------------------------------------------------------------------------
# Checks
# ---------------------------------------------------------------------------

def _check_same_skeletons(motions: list[Motion], names: list[str]) -> None:
    first = motions[0].skeleton
    for m, name in zip(motions[1:], names[1:], strict=True):
        sk = m.skeleton
        diff = first.differences(sk)
        if diff:
            raise MotionError(f"skeletons differ ({names[0]} vs {name}): " + "; ".join(diff))
        bad_t = [first.names[j] for j in range(first.n_joints)
                 if not np.array_equal(first.animated_translation[j], sk.animated_translation[j])]
        if bad_t:
            raise MotionError(f"skeletons differ ({names[0]} vs {name}): different position "
                              f"channels on {', '.join(bad_t)}")
        bad_r = [first.names[j] for j in range(first.n_joints)
                 if len(first.rotation_order(j)) != len(sk.rotation_order(j))]
        if bad_r:
            raise MotionError(f"skeletons differ ({names[0]} vs {name}): different rotation "
                              f"channels on {', '.join(bad_r)}")


def _same_rate(motions: list[Motion]) -> list[Motion]:
    """Every clip at the first clip's frame time (slerp resampling where needed)."""
    dt = motions[0].frame_time
    out = [motions[0]]
    for m in motions[1:]:
        out.append(m if m.frame_time == dt else resample(m, 1.0 / dt).replace(frame_time=dt))
    return out


def _names(n: int, names: list[str] | None) -> list[str]:
    return list(names) if names is not None else [f"clip {i}" for i in range(n)]


# ---------------------------------------------------------------------------
# Root in the heading frame
# ---------------------------------------------------------------------------

@dataclass
class _Root:
    """Body-root world motion split for blending: ground point, height, yaw, and the
    rotation relative to the heading (``R(yaw)^-1 Q``)."""

    ground: NDArray[np.float64]   # (T, 3), up component 0
    height: NDArray[np.float64]   # (T,)
    yaw: NDArray[np.float64]      # (T,), unwrapped
    local: NDArray[np.float64]    # (T, 4)


def _yaw_of(world_pos: NDArray, root_rot: NDArray, skeleton: Skeleton, up: str) -> NDArray:
    try:
        fwd = facing(world_pos, skeleton, up)
    except MotionError:
        # No left/right joints to read the facing from: use the root's own axis that
        # maps to the ground's forward direction at rest.
        _, b, upi = ground_axes(up)
        axis = np.zeros(3)
        axis[b] = 1.0
        fwd = quat.mul_vec(root_rot, axis)
        fwd[..., upi] = 0.0
        n = np.linalg.norm(fwd, axis=-1, keepdims=True)
        if np.any(n < 1e-9):
            raise MotionError("cannot tell which way the character faces: no left/right "
                              "joints and the root points straight up") from None
        fwd = fwd / n
    return heading_angles(fwd, up)


def _root_track(rot: NDArray, tr: NDArray, skeleton: Skeleton, b: int, up: str) -> _Root:
    g, p = forward(skeleton.parents, rot, tr)
    upi = UP_AXES[up]
    pos = p[:, b]
    ground = pos.copy()
    ground[:, upi] = 0.0
    yaw = _yaw_of(p, g[:, b], skeleton, up)
    local = quat.mul(quat.inv(yaw_rotation(yaw, up)), g[:, b])
    return _Root(ground, pos[:, upi].copy(), yaw, quat.unroll(local, axis=0))


def _blend_roots(tracks: list[_Root], w: NDArray, up: str, *, start: tuple | None = None,
                 absolute_yaw: bool = False) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """World position ``(n, 3)`` and rotation ``(n, 4)`` of the blended body root, and
    its integrated ground point ``(n, 3)`` and heading ``(n,)``.

    ``w`` is ``(N,)`` or per frame ``(n, N)``. Per-frame planar displacements (in each
    clip's heading frame), turning rates and heights are blended linearly; the
    heading-relative rotations by slerp (two clips) or Markley's average; the path is
    integrated from ``start = (ground, yaw)`` (default: the blended start). With
    ``absolute_yaw`` (clips already turned to face the same way, as in a transition) the
    headings themselves are blended instead of their rates, so the blend ends facing
    exactly as the last clip does.
    """
    n = tracks[0].yaw.shape[0]
    W = np.broadcast_to(np.asarray(w, dtype=np.float64), (n, len(tracks)))
    upi = UP_AXES[up]
    if start is None:
        g0 = sum(W[0, i] * t.ground[0] for i, t in enumerate(tracks))
        if len(tracks) == 2:
            d = tracks[1].yaw[0] - tracks[0].yaw[0]
            d = quat.wrap_angle(d)
            yaw0 = tracks[0].yaw[0] + W[0, 1] * d
        else:
            yaw0 = np.arctan2(sum(W[0, i] * np.sin(t.yaw[0]) for i, t in enumerate(tracks)),
                              sum(W[0, i] * np.cos(t.yaw[0]) for i, t in enumerate(tracks)))
    else:
        g0, yaw0 = start
    dyaw = np.zeros(max(n - 1, 0))
    step = np.zeros((max(n - 1, 0), 3))
    height = np.zeros(n)
    for i, t in enumerate(tracks):
        wi = W[:, i]
        height += wi * t.height
        if n > 1:
            # Weights of a step: those of the frame it leaves.
            dyaw += wi[:-1] * np.diff(t.yaw)
            local_step = quat.mul_vec(quat.inv(yaw_rotation(t.yaw[:-1], up)),
                                      np.diff(t.ground, axis=0))
            step += wi[:-1, None] * local_step
    if absolute_yaw:
        ref = tracks[0].yaw[0]
        yaw = sum((W[:, i] * (t.yaw + 2 * np.pi * np.round((ref - t.yaw[0]) / (2 * np.pi)))
                   for i, t in enumerate(tracks)), start=np.zeros(n))
    else:
        yaw = np.concatenate([[yaw0], yaw0 + np.cumsum(dyaw)])
    world_step = quat.mul_vec(yaw_rotation(yaw[:-1], up), step)
    ground = np.concatenate([np.asarray(g0)[None], g0 + np.cumsum(world_step, axis=0)])
    ground[:, upi] = 0.0
    pos = ground.copy()
    pos[:, upi] = height
    local = _blend_rotations([t.local for t in tracks], W)
    return pos, quat.mul(yaw_rotation(yaw, up), local), ground, yaw


def _blend_rotations(qs: list[NDArray], W: NDArray) -> NDArray:
    """Blend rotation arrays ``(n, ...)`` with weights ``W (n, N)`` (rows sum to 1)."""
    shape = qs[0].shape
    extra = (1,) * (len(shape) - 2)
    if len(qs) == 2:
        return quat.slerp(qs[0], qs[1], W[:, 1].reshape((-1,) + extra))
    stack = np.stack(qs)
    wts = np.moveaxis(W, 1, 0).reshape((len(qs), shape[0]) + extra)
    return quat.average(stack, np.broadcast_to(wts, stack.shape[:-1]), axis=0)


def _owns_placement(skeleton: Skeleton, b: int) -> bool:
    """Whether the body root's own channels can place it anywhere (below a reference root)."""
    return b != 0 and bool(skeleton.animated_translation[b].all()) \
        and len(skeleton.rotation_order(b)) == 3


def _place_body_root(skeleton: Skeleton, rot: NDArray, tr: NDArray, b: int, pos: NDArray,
                     q: NDArray) -> None:
    """Write a body-root world transform into the local channels (in place).

    The body root's own channels take it when it has three position and three rotation
    channels (the reference root above it keeps its blended values); otherwise the root
    is moved so that the body root lands there.
    """
    sk = skeleton
    if _owns_placement(sk, b):
        g, p = forward(sk.parents[:b + 1], rot[:, :b + 1], tr[:, :b + 1])
        par = sk.parents[b]
        rot[:, b] = quat.mul(quat.inv(g[:, par]), q)
        tr[:, b] = quat.mul_vec(quat.inv(g[:, par]), pos - p[:, par])
        return
    if not sk.animated_translation[0].all() or len(sk.rotation_order(0)) != 3:
        raise MotionError(f"cannot move the root {sk.names[0]!r}: it needs three position "
                          "and three rotation channels")
    if b == 0:
        rot[:, 0] = q
        tr[:, 0] = pos
        return
    # Transform of the body root relative to the root, then the root that puts it there.
    r0 = rot[:, :b + 1].copy()
    t0 = tr[:, :b + 1].copy()
    r0[:, 0] = quat.identity((rot.shape[0],))
    t0[:, 0] = 0.0
    g, p = forward(sk.parents[:b + 1], r0, t0)
    root_q = quat.mul(q, quat.inv(g[:, b]))
    rot[:, 0] = root_q
    tr[:, 0] = pos - quat.mul_vec(root_q, p[:, b])


def _body_root_world(rot: NDArray, tr: NDArray, skeleton: Skeleton, b: int,
                     ) -> tuple[NDArray, NDArray]:
    g, p = forward(skeleton.parents[:b + 1], rot[:, :b + 1], tr[:, :b + 1])
    return p[:, b], g[:, b]


# ---------------------------------------------------------------------------
# Weighted blends
# ---------------------------------------------------------------------------

def idw_weights(points: ArrayLike, target: ArrayLike, power: float = 1.0) -> NDArray[np.float64]:
    """Inverse-distance weights ``w_i = a_i / sum(a)``, ``a_i = 1 / |p_i - target|^power``.

    ``points (N, D)``, ``target (D,)``. An example at the target (within 1e-12 of the
    largest distance) gets all the weight (shared equally if several are). The weights
    are non-negative, sum to 1, and do not depend on the order of the examples.
    """
    p = np.asarray(points, dtype=np.float64)
    x = np.asarray(target, dtype=np.float64)
    power = float(power)
    if not (np.isfinite(power) and power > 0):
        raise MotionError(f"the IDW power must be a positive number, got {power:g}")
    d = np.linalg.norm(p - x, axis=-1)
    scale = float(np.max(d)) if d.size else 0.0
    hit = d <= 1e-12 * scale
    if hit.any():
        return hit / hit.sum()
    # Distances relative to the smallest keep a^power finite for any power.
    a = (d.min() / d) ** power
    return a / a.sum()


def target_weights(motions: list[Motion], joint: str, target_pos: ArrayLike, at_frame: int,
                   power: float = 1.0, names: list[str] | None = None,
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """IDW weights from each example's ``joint`` world position at ``at_frame``.

    Returns ``(weights (N,), positions (N, 3))``.
    """
    names = _names(len(motions), names)
    target = np.asarray(target_pos, dtype=np.float64).reshape(-1)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise MotionError(f"target position must be three numbers X,Y,Z, got {target_pos!r}")
    rows = []
    for m, name in zip(motions, names, strict=True):
        j = m.skeleton.joint_index(joint)
        f = int(at_frame)
        if not 0 <= f < m.n_frames:
            raise MotionError(f"frame {f} is outside {name} (0..{m.n_frames - 1})")
        _, p = forward(m.skeleton.parents, m.rotations[f], m.translations[f])
        rows.append(p[j])
    pts = np.array(rows)
    return idw_weights(pts, target, power), pts


def _frame_map(motions: list[Motion], w: NDArray, align: str) -> NDArray[np.float64]:
    """``(n_out, N)`` frame position of every output frame in every clip."""
    T = np.array([m.n_frames for m in motions])
    if align == "length":
        n_out = int(np.rint(np.sum(w * (T - 1)))) + 1
        if n_out < 1:
            raise MotionError("the weights give a blend with no frames")
        k = np.arange(n_out)
        if n_out == 1:
            return np.zeros((1, len(motions)))
        # k * (T - 1) is exact in integers, so a clip as long as the blend is read on
        # its own frames.
        return (k[:, None] * (T[None, :] - 1)) / (n_out - 1)
    if align == "dtw":
        ref = motions[0]
        cols = [np.arange(ref.n_frames, dtype=np.float64)]
        cols += [np.asarray(_dtw_frame_map(ref, m), dtype=np.float64) for m in motions[1:]]
        F = np.stack(cols, axis=1)                       # (T_ref, N)
        tau = F @ w                                      # blended time, frames
        # The reference's own column keeps tau increasing unless its weight is 0.
        tau = tau + 1e-9 * np.arange(len(tau))
        n_out = int(np.floor(tau[-1] - tau[0] + 1e-6)) + 1
        p = np.interp(tau[0] + np.arange(n_out), tau, np.arange(len(tau)))
        return np.stack([np.interp(p, np.arange(len(tau)), F[:, i]) for i in range(F.shape[1])],
                        axis=1)
    raise MotionError(f"unknown alignment {align!r}: use {' or '.join(ALIGNS)}")


#: The most two clips' durations may differ for ``align="dtw"`` to keep dtw-align's
#: default slope limit (at most one step off the diagonal in a row: between half and
#: twice the speed); clips further apart are aligned without a limit, as they must be.
_DTW_LIMITED_RATIO = 1.9


def _dtw_frame_map(reference: Motion, motion: Motion) -> NDArray[np.float64]:
    """For each frame of ``reference``, the matching (fractional, strictly increasing)
    frame position in ``motion``: the smoothed warp curve of a motion-aware DTW."""
    ratio = max(reference.duration, motion.duration) / max(
        min(reference.duration, motion.duration), 1e-12)
    if ratio <= _DTW_LIMITED_RATIO:
        return dtw.align(reference, motion).warp
    return dtw.align(reference, motion, max_slope=0).warp


def mix(motions: list[Motion], weights: ArrayLike, *, align: str = "length", up: str = "auto",
        names: list[str] | None = None) -> Motion:
    """Weighted blend of clips on the same skeleton.

    Parameters
    ----------
    motions : N clips (same joints, tree and channel kinds)
    weights : (N,) summing to 1. Two clips may extrapolate (weights outside [0, 1]);
        more than two need non-negative weights.
    align : ``"length"`` (same phase in each clip) or ``"dtw"``
    up : up axis of the clips (``"auto"``, ``"y"``, ``"z"``)

    The result has the first clip's channels, offsets and frame time blended from the
    clips' (clips at other frame rates are first resampled to the first's), and lasts
    the weighted mean of the durations. A clip with all the weight is returned as is.
    """
    names = _names(len(motions), names)
    if not motions:
        raise MotionError("nothing to blend")
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape != (len(motions),) or not np.all(np.isfinite(w)):
        raise MotionError(f"need one finite weight per clip ({len(motions)}), got {weights!r}")
    if abs(w.sum() - 1.0) > 1e-9:
        raise MotionError(f"weights must sum to 1, got {w.sum():.12g}")
    if len(motions) > 2 and np.any(w < 0):
        raise MotionError("weights of more than two clips must be non-negative")
    _check_same_skeletons(motions, names)
    hot = np.flatnonzero(w != 0)
    if len(hot) == 1 and w[hot[0]] == 1.0:
        return motions[int(hot[0])]
    motions = _same_rate(motions)
    for m, name in zip(motions, names, strict=True):
        if m.n_frames == 0:
            raise MotionError(f"{name} has no frames")
    up = resolve_up(motions[0], up)
    F = _frame_map(motions, w, align)
    sampled = [sample(m, F[:, i]) for i, m in enumerate(motions)]
    sk = motions[0].skeleton
    if all(np.array_equal(m.skeleton.offsets, sk.offsets) for m in motions[1:]):
        out_sk = sk   # the same bones: keep them exactly
    else:
        out_sk = sk.with_offsets(sum(wi * m.skeleton.offsets
                                     for wi, m in zip(w, motions, strict=True)))
    n = F.shape[0]
    W = np.broadcast_to(w, (n, len(motions)))
    rot = _blend_rotations([s[0] for s in sampled], W)
    tr = sum((wi * s[1] for wi, s in zip(w, sampled, strict=True)),
             start=np.zeros_like(sampled[0][1]))
    fixed = ~out_sk.animated_translation
    tr[:, fixed] = out_sk.offsets[fixed]
    b = sk.body_root
    tracks = [_root_track(s[0], s[1], m.skeleton, b, up)
              for s, m in zip(sampled, motions, strict=True)]
    pos, q, _, _ = _blend_roots(tracks, w, up)
    _place_body_root(out_sk, rot, tr, b, pos, q)
    return Motion(out_sk, quat.unroll(quat.normalize(rot), axis=0), tr, motions[0].frame_time)


# ---------------------------------------------------------------------------
# Transitions
# ---------------------------------------------------------------------------

def inertialize_curve(x0: ArrayLike, v0: ArrayLike, t1: float, t: ArrayLike,
                      ) -> NDArray[np.float64]:
    """Bollo's (2018) inertialization offsets ``x(t)`` for offsets ``x0`` decaying from
    velocity ``v0`` to zero at ``t1``.

    ``x0, v0 : (...)``; ``t : (n,)``; returns ``(..., n)``. ``x(0) = x0``,
    ``x'(0) = v0``; ``x``, ``x'`` and ``x''`` are zero at ``t1`` (and ``x`` is zero
    after it); the sign of ``x`` never flips (no overshoot). Per channel: the sign is
    normalized so that ``x0 >= 0``; a velocity towards zero that would overshoot
    shortens the decay to ``t1 = min(t1, -5 x0 / v0)``; the initial acceleration is
    ``a0 = max(0, (-8 v0 t1 - 20 x0) / t1^2)``; then the quintic
    ``A t^5 + B t^4 + C t^3 + a0/2 t^2 + v0 t + x0`` meets the end conditions.
    """
    sign, coef, T1 = inertialization_polynomial(x0, v0, t1)
    t = np.asarray(t, dtype=np.float64)
    tt = t.reshape((1,) * sign.ndim + (-1,))
    val = coef[..., :1]
    for i in range(1, 6):
        val = val * tt + coef[..., i:i + 1]
    val = np.where(tt < T1[..., None], val, 0.0)
    return sign[..., None] * val


def inertialization_polynomial(x0: ArrayLike, v0: ArrayLike, t1: float,
                               ) -> tuple[NDArray, NDArray, NDArray]:
    """``(sign, coefficients (..., 6), t1 (...))`` of :func:`inertialize_curve`: the offset
    is ``sign * polyval(coefficients, t)`` for ``t < t1`` (highest power first) and 0
    after; ``t1`` is the possibly shortened decay time (0: no offset to decay)."""
    x0 = np.asarray(x0, dtype=np.float64)
    v0 = np.broadcast_to(np.asarray(v0, dtype=np.float64), x0.shape)
    sign = np.where(x0 < 0, -1.0, np.where(x0 > 0, 1.0, np.where(v0 < 0, -1.0, 1.0)))
    x, v = x0 * sign, v0 * sign
    T1 = np.full(x.shape, float(t1))
    toward = v < 0
    # Moving towards zero fast enough to cross it within t1: end earlier instead.
    T1 = np.where(toward, np.minimum(T1, -5.0 * x / np.where(toward, v, -1.0)), T1)
    live = T1 > 0
    T = np.where(live, T1, 1.0)
    a = np.maximum(0.0, (-8.0 * v * T - 20.0 * x) / (T * T))
    A = -(a * T ** 2 + 6.0 * v * T + 12.0 * x) / (2.0 * T ** 5)
    B = (3.0 * a * T ** 2 + 16.0 * v * T + 30.0 * x) / (2.0 * T ** 4)
    C = -(3.0 * a * T ** 2 + 12.0 * v * T + 20.0 * x) / (2.0 * T ** 3)
    coef = np.stack([A, B, C, a / 2.0, v, x], axis=-1)
    coef = np.where(live[..., None], coef, 0.0)
    return sign, coef, np.where(live, T1, 0.0)


def _rigid_ground(rot: NDArray, tr: NDArray, yaw: float, from_pt: NDArray, to_pt: NDArray,
                  up: str, skeleton: Skeleton) -> tuple[NDArray, NDArray]:
    """Turn a clip by ``yaw`` about the vertical through ``from_pt`` and move that point to
    ``to_pt`` (applied to the root's channels)."""
    if yaw != 0 and len(skeleton.rotation_order(0)) != 3:
        raise MotionError(f"cannot turn the root {skeleton.names[0]!r}: it needs three "
                          "rotation channels")
    upi = UP_AXES[up]
    axes = [c for c in range(3) if c != upi]
    if not skeleton.animated_translation[0, axes].all():
        raise MotionError(f"cannot move the root {skeleton.names[0]!r} over the ground: it "
                          "needs position channels")
    y = yaw_rotation(np.float64(yaw), up)
    rot = rot.copy()
    tr = tr.copy()
    rot[:, 0] = quat.mul(y, rot[:, 0])
    tr[:, 0] = quat.mul_vec(y, tr[:, 0] - from_pt) + to_pt
    return rot, tr


#: Seconds of heading history a transition's alignment is fitted over (about a step
#: cycle of a walk).
HEADING_WINDOW = 1.0


def _smooth_yaw(yaw: NDArray, frame: int, frame_time: float) -> float:
    """The heading at ``frame``, smoothed over a window of :data:`HEADING_WINDOW` seconds
    around it (shifted inwards at the clip's ends): removes the pelvis swing but keeps a
    steady turn."""
    n = len(yaw)
    half = max(1, int(round(0.5 * HEADING_WINDOW / frame_time)))
    lo, hi = frame - half, frame + half + 1
    if lo < 0:
        lo, hi = 0, min(n, hi - lo)
    if hi > n:
        lo, hi = max(0, lo - (hi - n)), n
    if hi - lo < 3:
        return float(yaw[frame])
    # Mean and end-to-end slope: both cancel an oscillation whose period is the window
    # (a least-squares line would not: a sine over one period has a slope).
    slope = (yaw[hi - 1] - yaw[lo]) / (hi - 1 - lo)
    return float(np.mean(yaw[lo:hi]) + slope * (frame - 0.5 * (lo + hi - 1)))


def _rotvec_near(r: NDArray, ref: NDArray) -> NDArray:
    """The rotation vector of the same rotation as ``r`` (``r`` or the one on the other
    side of the half turn) closest to ``ref``."""
    n = np.linalg.norm(r, axis=-1, keepdims=True)
    alt = r - 2.0 * np.pi * r / np.where(n > 0, n, 1.0)
    better = np.linalg.norm(alt - ref, axis=-1) < np.linalg.norm(r - ref, axis=-1)
    return np.where((better & (n[..., 0] > 0))[..., None], alt, r)


def parse_b_start(value: Any) -> int | str:
    """A transition's entry frame as a user writes it: ``auto`` (the best-matching frame)
    or a frame number >= 0 (an int, or its digits as text)."""
    if isinstance(value, str):
        text = value.strip()
        if text.lower() == B_START_AUTO:
            return B_START_AUTO
        if text.isdigit():
            return int(text)
    elif isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 0:
        return int(value)
    raise SpecError(f"b_start: expected {B_START_AUTO!r} or a frame number >= 0, got {value!r}")


def transition_motions(a: Motion, b: Motion, at: int, frames: int, *, curve: str = "quintic",
                       method: str = "crossfade", up: str = "auto",
                       b_start: int | str = B_START_AUTO,
                       names: list[str] | None = None) -> Motion:
    """Play ``a`` up to frame ``at``, then ``b`` from its entry frame ``s``, aligned so that
    ``b[s]`` is at ``a``'s body-root ground position and heading at frame ``at``; foot
    plants are held through the transition.

    ``b_start="auto"`` (default) enters ``b`` at its frame that best matches ``a`` at
    ``at`` (:func:`entry_frame`); an int enters it there. ``method="crossfade"`` blends
    ``a[at + k]`` with ``b[s + k]`` for ``k < frames`` with the weight
    ``weight_curve((k + 1) / (frames + 1), curve)`` (root in the heading frame); ``a``
    needs ``at + frames`` frames. ``method="inertialize"`` switches at once and decays the
    pose offset (``a[at]`` minus ``b[s]``, with the velocity difference of the clips at
    the switch) to zero over ``frames`` frames with :func:`inertialize_curve`: rotations
    as rotation vectors of the offset in the parent's frame, translations per
    component, the body root in the world. Then the heel and toe plants of both clips
    (:func:`mocapcli.ops.contacts.detect`) that overlap the window are held with leg IK
    (:func:`_hold_plants`).

    The result has ``at + len(b) - s`` frames, ``a``'s channels and frame time (``b`` is
    resampled to it if needed). :func:`transition_with_report` also returns the report.
    """
    return transition_with_report(a, b, at, frames, curve=curve, method=method, up=up,
                                  b_start=b_start, names=names)[0]


def entry_frame(a: Motion, b: Motion, at: int, *, last: int | None = None,
                contacts: tuple[Contacts, Contacts] | None = None, up: str = "auto",
                ) -> tuple[int, float, int, int]:
    """The frame of ``b`` that best matches ``a`` at frame ``at``: a transition's entry.

    The distance is Kovar et al.'s point-cloud distance (:mod:`mocapcli.ops.framedist`)
    over :data:`MATCH_WINDOW` seconds centred on the two frames (three frames at 30 fps:
    the poses and their velocities, where the switch happens). The search covers the
    first :data:`ENTRY_SEARCH_FRACTION` of ``b``'s possible entries (``0 .. last``,
    default its last frame), so the transition plays most of ``b``, and, given the
    clips' ``contacts``, only the frames whose feet agree best with ``a``'s at ``at``
    (on the ground or not, per foot: heel or toe planted): where ``b`` has frames with
    the same feet down, only those (Lee et al. 2002 prune transitions between different
    contact states the same way). Both clips at the same frame time.

    Returns ``(frame, distance in metres RMS, window length, window start offset)``.
    """
    L, start = _match_window(a, b, at)
    pa, pb = point_clouds(a, up=up), point_clouds(b, up=up)
    last = b.n_frames - 1 if last is None else int(last)
    reach = int(np.floor(ENTRY_SEARCH_FRACTION * last))
    allowed = np.zeros(b.n_frames, dtype=bool)
    allowed[:reach + 1] = True
    d = window_distances(pa, at, pb, length=L, start=start)
    if not np.isfinite(d[allowed]).any():
        allowed[:last + 1] = True        # too short a clip for the rule: search it all
    if contacts is not None:
        # The frames whose feet agree best with a's at the switch (all of them, when b
        # has such frames; a run has no double support, so entering one from a walk's
        # double support takes a frame with one of those feet down, not a flight).
        agree = np.sum(_feet_down(contacts[1]) == _feet_down(contacts[0])[at], axis=1)
        fits = allowed & np.isfinite(d)
        if fits.any():
            allowed = fits & (agree == agree[fits].max())
    s, dist = best_match(pa, at, pb, length=L, start=start, candidates=allowed)
    return s, dist, L, start


def _feet_down(contacts: Contacts) -> NDArray[np.bool_]:
    """``(T, F)``: whether each foot (by side) has its heel or toe planted."""
    sides = sorted({p.side or "" for p in contacts.points})
    return np.stack([contacts.mask[:, [k for k, p in enumerate(contacts.points)
                                       if (p.side or "") == side]].any(axis=1)
                     for side in sides], axis=1)


def _match_window(a: Motion, b: Motion, at: int) -> tuple[int, int]:
    """Length and start offset of the window an entry frame is matched over: centred on
    the frame, moved inwards where ``a`` ends or begins."""
    L = max(1, int(round(MATCH_WINDOW / a.frame_time)))
    L = min(L, a.n_frames, b.n_frames)
    start = -(L // 2)
    start = min(start, a.n_frames - int(at) - L)
    return L, max(start, -int(at))


def transition_with_report(a: Motion, b: Motion, at: int, frames: int, *,
                           curve: str = "quintic", method: str = "crossfade",
                           up: str = "auto", b_start: int | str = B_START_AUTO,
                           names: list[str] | None = None,
                           contacts: tuple[Contacts, Contacts] | None = None,
                           ) -> tuple[Motion, dict]:
    """:func:`transition_motions` and its report: the entry frame (``b_start``, whether it
    was chosen, ``match_distance_m``, ``match_window_frames``) and the held plants
    (``plants_held``, ``feet_held_frames``, ``plant_error_m``).

    ``contacts`` (default: detected on ``a`` and ``b``) gives the clips' plants instead,
    for callers that know them better than two short clips show (a motion graph's joins
    take them from the whole library clips); their masks must match the clips' frames."""
    names = _names(2, names)
    _check_same_skeletons([a, b], names)
    if method not in METHODS:
        raise MotionError(f"unknown transition method {method!r}: use {' or '.join(METHODS)}")
    weight_curve(0.0, curve)  # validates the name
    auto = isinstance(b_start, str)
    if auto and b_start != B_START_AUTO:
        raise MotionError(f"b_start must be {B_START_AUTO!r} or a frame number, got {b_start!r}")
    a, b = _same_rate([a, b])
    at, frames = int(at), int(frames)
    if frames < 1:
        raise MotionError(f"a transition needs at least one frame, got {frames}")
    if not 1 <= at <= a.n_frames - 1:
        raise MotionError(f"transition frame {at} is outside {names[0]} (1..{a.n_frames - 1})")
    if method == "crossfade":
        if at + frames > a.n_frames:
            raise MotionError(f"a crossfade of {frames} frames at frame {at} needs {names[0]} to "
                              f"have {at + frames} frames, it has {a.n_frames}")
        if frames > b.n_frames:
            raise MotionError(f"a crossfade of {frames} frames needs {names[1]} to have at least "
                              f"that many, it has {b.n_frames}")
        last = b.n_frames - frames
    else:
        if b.n_frames < 2:
            raise MotionError(f"inertialization needs at least two frames of {names[1]}")
        last = b.n_frames - 2
    up = resolve_up(a, up)
    if contacts is None:
        contacts = _contacts(a, b, up)
    elif (contacts[0].mask.shape[0], contacts[1].mask.shape[0]) != (a.n_frames, b.n_frames):
        raise MotionError("the contacts given to a transition do not match its clips' frames")
    dist: float | None
    if auto:
        s, dist, L, _ = entry_frame(a, b, at, last=last, contacts=contacts, up=up)
    else:
        s = int(cast(int, b_start))
        if not 0 <= s <= last:
            need = f"{frames} frames" if method == "crossfade" else "two frames"
            raise MotionError(f"b_start {s} is outside {names[1]}: a {method} needs {need} of "
                              f"it from there (0..{last})")
        L, start = _match_window(a, b, at)
        d = window_distances(point_clouds(a, up=up), at, point_clouds(b, up=up),
                             length=L, start=start)[s]
        dist = float(d) if np.isfinite(d) else None
    sk = a.skeleton
    bj = sk.body_root
    ta = _root_track(a.rotations, a.translations, sk, bj, up)
    tb = _root_track(b.rotations, b.translations, b.skeleton, bj, up)
    # Headings are compared smoothed over about a gait cycle: the facing read from the
    # hips swings with the pelvis, and two clips at different phases of their step would
    # otherwise be turned by that swing.
    turn = _smooth_yaw(ta.yaw, at, a.frame_time) - _smooth_yaw(tb.yaw, s, b.frame_time)
    brot, btr = _rigid_ground(np.array(b.rotations[s:]), np.array(b.translations[s:]),
                              float(turn), tb.ground[s], ta.ground[at], up, b.skeleton)
    fixed = ~sk.animated_translation
    btr[:, fixed] = sk.offsets[fixed]
    if method == "crossfade":
        rot, tr, pos, q = _crossfade(a, brot, btr, at, frames, curve, up, bj)
        # A reference root above the body root (Bandai's joint_Root) follows a through
        # the blend and then stays put, so it never jumps; the body root's own channels
        # place the body.
        ref_frames = at + np.minimum(np.arange(rot.shape[0]), frames - 1)
    else:
        rot, tr, pos, q = _inertialize(a, brot, btr, at, frames, bj)
        ref_frames = np.full(rot.shape[0], at)
    if _owns_placement(sk, bj):
        rot[:, :bj] = a.rotations[ref_frames, :bj]
        tr[:, :bj] = a.translations[ref_frames, :bj]
    _place_body_root(sk, rot, tr, bj, pos, q)
    tr[:, fixed] = sk.offsets[fixed]
    # a's frames are kept as they are; the new ones continue their signs.
    rot = quat.normalize(rot)
    rot[0] = quat.align_hemisphere(rot[0], a.rotations[at - 1])
    rot = np.concatenate([a.rotations[:at], quat.unroll(rot, axis=0)])
    tr = np.concatenate([a.translations[:at], tr])
    out, held = _hold_plants(Motion(sk, rot, tr, a.frame_time), a, b, contacts, at, s,
                             frames, method)
    info = {"b_start": s, "b_start_chosen": auto, "match_distance_m": dist,
            "match_window_frames": L, **held}
    return out, info


def _contacts(a: Motion, b: Motion, up: str) -> tuple[Contacts, Contacts] | None:
    """Both clips' detected contacts (default thresholds), or None for rigs without
    feet."""
    if not Rig.from_skeleton(a.skeleton).feet:
        return None
    return detect(a, up=up), detect(b, up=up)


def _hold_plants(out: Motion, a: Motion, b: Motion,
                 contacts: tuple[Contacts, Contacts] | None, at: int, s: int, frames: int,
                 method: str) -> tuple[Motion, dict]:
    """Hold the feet through a transition's window (frames ``at`` to ``at + frames - 1``
    of ``out``) with leg IK, as ``retarget-ik`` holds plants.

    * **Which plants**: the clips' own ``contacts``, ``a``'s before ``at`` and ``b``'s
      from its entry frame ``s`` on, that overlap the window (a plant of ``b`` that
      begins right at the switch, where the clips' contacts disagree, is held only from
      :data:`PLANT_FADE_MIN` after it; one that begins within :data:`PLANT_BLEND` of it
      fades in over the frames there are).
    * **Where**: each heel or toe plant is held at one ground point: where ``out`` (that
      is, ``a``) has it on frame ``at - 1`` if it began in ``a``, so it continues
      ``a``'s plant; else where ``out`` has it on its first frame after the window (pure
      ``b``), or its last frame if it ends inside the window, moved with the other point
      of its foot when that one is held already.
    * **A foot moves as a whole**: a planted point gets the ground shift that puts it on
      its target; the other point of its foot fades from its own plant's shift to that
      one's (the foot rolls about the planted point); around the foot's plants the shift
      fades in over :data:`PLANT_BLEND` seconds and out over the swing that follows (up
      to :data:`PLANT_RELEASE`), with quintic ramps, as Kovar et al. (2002) blend their
      footskate corrections. The two targets are then put at the foot's length again
      over the ground (:func:`_fit_foot`), as ``retarget-ik`` does.
    * **Heights**: after an inertialized switch the decaying leg rotations dip a planted
      foot into the floor and then lift it faster than either clip does, so held feet
      follow ``b``'s own heights, with the difference at the switch decayed over the
      window by :func:`inertialize_curve` (C2, no overshoot). A crossfade keeps its own
      heights, a blend of both clips' feet.
    * **Lift-off**: either way, a held foot leaves the floor no faster than the clips'
      own feet do (:func:`_capped_lift`: below :data:`LIFT_ZONE_M` above the planted
      level, each point rises at most as fast as it ever does there in ``a`` or ``b``;
      the foot is held down as a whole, and rejoins its path above the floor over the
      window's length, held firmly by the IK while it is held down). A crossfade's
      heights, ``(1 - w) h_a + w h_b``, rise at ``w' (h_b - h_a)`` on top of the clips'
      own rates, so a foot going from ``a``'s stance into ``b``'s toe-off would leave
      the floor faster than in either clip (walk -> run: toes at 2.4-2.7 m/s where the
      clips' fastest is 1.4-2.0).
    * **IK**: only the legs of held feet turn (hip, knee, ankle), on frames from ``at``
      on. Where a held foot is out of the leg's reach the body root gives way: a first
      solve with it free says how far, and that shift, smoothed and faded in and out
      (:func:`_eased`), moves the body before the legs are solved again, so the body
      never jerks to meet a foot.

    Returns the motion and ``{"plants_held", "feet_held_frames" ([first, end) or None),
    "plant_error_m" (largest distance of a planted point from its target)}``.
    """
    none = {"plants_held": 0, "feet_held_frames": None, "plant_error_m": None}
    if contacts is None:
        return out, none
    ca, cb = contacts
    sk = out.skeleton
    feet = list(Rig.from_skeleton(sk).feet)
    points = [p.joint for p in ca.points]
    mask = np.concatenate([ca.mask[:at], cb.mask[s:]])             # (T, K)
    T = out.n_frames
    window_end = at + frames                                         # exclusive
    width = int(round(PLANT_BLEND / out.frame_time))
    release = int(round(PLANT_RELEASE / out.frame_time))
    shortest = max(2, int(round(PLANT_FADE_MIN / out.frame_time)))
    # Plants overlapping the window: (point, first held frame, last frame inclusive). A
    # plant of b that starts right at the switch (a's foot swings while b's is down: the
    # contacts disagree) is held only once it has had PLANT_FADE_MIN to fade in.
    phases = []
    for k in range(len(points)):
        for p0, stop in runs(mask[:, k]):
            if stop - 1 < at or p0 >= window_end:
                continue
            if at <= p0 < at + shortest:
                p0 = at + shortest
            if p0 <= stop - 1:
                phases.append((k, p0, stop - 1))
    if not phases:
        return out, none
    upi = ca.units.up_index
    pos = world_positions(out)[:, points]                            # (T, K, 3)
    partner = {}
    for foot in feet:
        if foot.toe is not None and foot.ankle in points and foot.toe in points:
            ka, kt = points.index(foot.ankle), points.index(foot.toe)
            partner[ka], partner[kt] = kt, ka

    def anchor(k: int, p0: int, p1: int) -> int:
        return at - 1 if p0 < at else max(p0, min(p1, window_end))

    # Ground targets: plants that began in a first, then by anchor frame, so a point
    # anchored later can follow its partner's correction, fixed already.
    ends = {(k, p0): p1 for k, p0, p1 in phases}
    targets: dict[tuple[int, int], NDArray] = {}
    for k, p0, p1 in sorted(phases, key=lambda ph: (ph[1] >= at, anchor(*ph), ph[0])):
        f = anchor(k, p0, p1)
        goal = pos[f, k].copy()
        if p0 >= at and k in partner:
            for (kk, q0), g2 in targets.items():
                if kk == partner[k] and q0 <= f <= ends[(kk, q0)]:
                    goal += g2 - pos[f, kk]
        goal[upi] = 0.0
        targets[(k, p0)] = goal
    ground = pos.copy()
    ground[..., upi] = 0.0
    # The ground shift of each point on every frame (see the docstring), and how firmly
    # it is held (1 on its plant; its ramps; 0 elsewhere).
    planted = np.zeros((len(points), T), dtype=bool)
    own = np.zeros((len(points), T, 3))
    for k, p0, p1 in phases:
        planted[k, p0:p1 + 1] = True
        own[k, p0:p1 + 1] = targets[(k, p0)] - ground[p0:p1 + 1, k]
    own_ramp = np.zeros((len(points), T))
    own_held = np.zeros((len(points), T, 3))
    for k in range(len(points)):
        own_ramp[k], source = _ramps(planted[k], width, at)
        own_held[k] = own[k, source]
    world_b = world_positions(b)[:, points, upi]
    if method == "inertialize":
        # Heights: b's own, from the transition's at the switch (value and rate) decayed
        # over the window.
        hb = world_b[s:]                                             # (T - at, K)
        x0 = pos[at, :, upi] - hb[0]
        v0 = (pos[at, :, upi] - pos[at - 1, :, upi]
              - (hb[1] - hb[0] if len(hb) > 1 else 0.0)) / out.frame_time
        height = hb + inertialize_curve(x0, v0, frames * out.frame_time,
                                        np.arange(T - at) * out.frame_time).T
    else:
        height = pos[at:, :, upi]
    # No held foot leaves the floor faster than the clips' own feet do.
    zone = float(ca.units.from_metres(LIFT_ZONE_M))
    cap = np.maximum(_lift_speed(world_positions(a)[:, points, upi], ca, zone),
                     _lift_speed(world_b, cb, zone))
    level = ca.ground + ca.planted_level
    feet_points = sorted({tuple(sorted((k, partner[k]))) if k in partner else (k,)
                          for k in range(len(points))})
    height, owed = _capped_lift(height, level, cap, zone, max(1, frames), feet_points)
    # Where the cap holds a foot below its own path, the IK must hold it: firmly while
    # it owes more than a tenth of the zone, easing off as it catches up.
    owed_firm = np.zeros((len(points), T))
    owed_firm[:, at:] = np.clip(owed.T / (0.1 * zone), 0.0, 1.0)
    shift = np.zeros((len(points), T, 3))
    lam = np.zeros((len(points), T))
    groups = {tuple(sorted((k, partner[k]))) if k in partner else (k,) for k, _, _ in phases}
    for group in groups:
        down: NDArray[np.bool_] = np.asarray(planted[list(group)].any(axis=0), dtype=bool)
        foot_ramp, edge = _ramps(down, width, at, release)
        on, firm = {}, {}
        for i, k in enumerate(group):
            other = group[1 - i] if len(group) == 2 else k
            rho = own_ramp[k][:, None]
            on[k] = np.where(planted[k][:, None], own[k],
                             rho * own_held[k] + (1.0 - rho) * own[other])
            # How firmly the point is held where its foot is down: planted, or fading
            # from its own plant while the other point holds the foot.
            firm[k] = np.where(planted[k], 1.0, own_ramp[k])
        if len(group) == 2:
            # A blend of two positions of a point turning about its planted partner
            # cuts inside the circle it moves on: where the foot is down the targets
            # are put at the foot's length again, over the ground (the heights are the
            # clips'), and that correction fades out with the foot's shift.
            k, k2 = group
            goal = {j: pos[:, j] + on[j] for j in group}
            for j in group:
                goal[j][at:, upi] = height[:, j]
            fit = _fit_foot(goal[k], goal[k2], firm[k], firm[k2],
                            float(np.linalg.norm(pos[at, k2] - pos[at, k])), upi)
            for j, g in zip(group, fit, strict=True):
                on[j] = on[j] + np.where(down[:, None], g - goal[j], 0.0)
        for k in group:
            shift[k] = foot_ramp[:, None] * on[k][edge]
            lam[k] = np.where(down, firm[k], foot_ramp)
    held_points = sorted({k for k, _, _ in phases}
                         | {partner[k] for k, _, _ in phases if k in partner})
    lo = at
    hi = int(min(T, max(np.flatnonzero(lam.any(axis=0))[-1] + 1, window_end)))
    goals = {}
    for k in held_points:
        goals[k] = pos[:, k] + shift[k]
        goals[k][at:, upi] = height[:, k]
    free: set[int] = set()
    weights = {}
    for k in held_points:
        weights[k] = _FREE_WEIGHT + (1.0 - _FREE_WEIGHT) * np.maximum(
            lam[k] ** _RAMP_WEIGHT_POWER, owed_firm[k])
        foot = next(f for f in feet if points[k] in (f.ankle, f.toe))
        free.update(j for j in (foot.hip, foot.knee, foot.ankle)
                    if j is not None and j != points[k] and sk.rotation_order(j))

    effectors = [ik.Effector(points[k], goals[k][lo:hi], weights[k][lo:hi])
                 for k in held_points]
    seg = out.frames(slice(lo, hi))
    tol = float(ca.units.from_metres(HOLD_TOLERANCE_M))
    tj = sk.body_root if sk.animated_translation[sk.body_root].all() else None
    if tj is not None:
        # Where a held foot is out of the leg's reach, the body gives way: the shift a
        # solve with the body root free asks for, smoothed over a third of a fade (a
        # wider window flattens the shift a short plant needs) and faded in and out.
        free_root = ik.solve(seg, effectors, free=sorted(free), translate=[tj],
                             tolerance=tol, reference_gain=0.0)
        moved = np.array(seg.translations)
        moved[:, tj] += _eased(free_root.motion.translations[:, tj] - moved[:, tj],
                               max(1, width // 3))
        seg = seg.replace(translations=moved)
    # The warm start is the pose itself, so the damped least-squares step from it is
    # already the smallest change (no null-space pull, as retarget-ik solves).
    res = ik.solve(seg, effectors, free=sorted(free), translate=[], tolerance=tol,
                   reference_gain=0.0)
    rot, tr = np.array(out.rotations), np.array(out.translations)
    # The solved frames keep the signs the transition gave them.
    rot[lo:hi] = quat.align_hemisphere(res.motion.rotations, rot[lo:hi])
    tr[lo:hi] = res.motion.translations
    planted = np.stack([lam[k, lo:hi] >= 1.0 for k in held_points], axis=1)
    err = res.position_error[planted]
    return out.replace(rotations=rot, translations=tr), {
        "plants_held": len(phases), "feet_held_frames": [lo, hi],
        "plant_error_m": float(ca.units.to_metres(np.nanmax(err))) if err.size else 0.0}


def _lift_speed(height: NDArray, contacts: Contacts, zone: float) -> NDArray:
    """Fastest rise per frame of each point of ``height (T, K)`` while it is less than
    ``zone`` above its planted level: how fast the clip's feet leave the floor."""
    near = (height[:-1] - (contacts.ground + contacts.planted_level)) < zone
    rise = np.diff(height, axis=0)
    return np.maximum(np.where(near, rise, 0.0).max(axis=0, initial=0.0), 0.0)


def _capped_lift(height: NDArray, level: NDArray, cap: NDArray, zone: float,
                 catch_up: int, feet: list[tuple[int, ...]]) -> tuple[NDArray, NDArray]:
    """``height (n, K)`` with each foot held down where one of its points, less than
    ``zone`` above its ``level (K,)``, would rise faster than ``cap (K,)`` per frame.

    A foot is held down as a whole (``feet``: the point indices of each foot), by the
    same distance for its points, so that it keeps its shape: a toe leaving the floor
    slower takes its heel down with it. What the foot is held down by is paid back at
    ``1 / catch_up`` of it per frame, as far as the cap allows, so the foot rejoins its
    own path above the floor within about ``catch_up`` frames. Returns the heights and
    how far each point is held down, ``(n, K)`` each.
    """
    height = np.asarray(height, dtype=np.float64)
    out = height.copy()
    down = np.zeros_like(out)
    for t in range(1, len(out)):
        for foot in feet:
            idx = list(foot)
            d = down[t - 1, idx[0]] * (1.0 - 1.0 / catch_up)
            near = out[t - 1, idx] - level[idx] < zone
            if near.any():
                need = height[t, idx] - out[t - 1, idx] - cap[idx]
                d = max(d, float(need[near].max()))
            d = max(d, 0.0)
            down[t, idx] = d
            out[t, idx] = height[t, idx] - d
    return out, down


def _fit_foot(a: NDArray, b: NDArray, wa: NDArray, wb: NDArray, length: float, up: int,
              ) -> tuple[NDArray, NDArray]:
    """Targets ``a, b (T, 3)`` of the two points of a rigid foot moved apart (or together)
    over the ground, heights kept, until they are ``length`` apart; the more firmly held
    one (``wa, wb (T,)`` in [0, 1]) moves the less, and a planted one (1) against one
    that is not does not move. Frames where the heights alone differ by more than
    ``length`` are left as they are."""
    d = b - a
    rise = d[:, up]
    flat = d.copy()
    flat[:, up] = 0.0
    n = np.linalg.norm(flat, axis=-1, keepdims=True)
    reach = np.sqrt(np.maximum(length ** 2 - rise ** 2, 0.0))[:, None]
    ok = (np.abs(rise) < length)[:, None] & (n > 1e-9)
    excess = np.where(ok, n - reach, 0.0)
    unit = flat / np.maximum(n, 1e-300)
    share = wb ** 4 / np.maximum(wa ** 4 + wb ** 4, 1e-300)
    share = np.where((wa >= 1.0) & (wb < 1.0), 0.0,
                     np.where((wb >= 1.0) & (wa < 1.0), 1.0, share))[:, None]
    return a + unit * excess * share, b - unit * excess * (1.0 - share)


def _ramps(mask: NDArray[np.bool_], width: int, start: int, release: int | None = None,
           ) -> tuple[NDArray, NDArray]:
    """Quintic ramps around the runs of ``mask (T,)``: ``(weight (T,), frame (T,))``.

    The weight is 1 on the runs; it rises over ``width`` frames before each (fewer where
    frame ``start`` comes first: the ramp starts there) and falls after it over the gap
    to the next run, between ``width`` and ``release`` frames (default ``width``); where
    two ramps overlap, the higher wins. ``frame`` is the frame of the run each frame
    takes its value from (itself on the runs)."""
    T = len(mask)
    t = np.arange(T)
    weight = mask.astype(np.float64)
    source = t.copy()
    found = runs(mask)
    release = width if release is None else max(int(release), width)
    for i, (f0, stop) in enumerate(found):
        gap = (found[i + 1][0] if i + 1 < len(found) else T) - stop
        after = int(np.clip(gap, width, release))
        # A plant that begins soon after ``start`` fades in over the frames there are.
        before = min(width, max(f0 - start, 0))
        for edge, side, n in ((f0, (t < f0) & (t >= f0 - before), before),
                              (stop - 1, (t >= stop) & (t < stop + after), after)):
            near = np.flatnonzero(side)
            r = weight_curve(1.0 - np.abs(near - edge) / (n + 1.0), "quintic")
            near, r = near[r > weight[near]], r[r > weight[near]]
            weight[near] = r
            source[near] = edge
    return weight, source


def _eased(x: NDArray, width: int) -> NDArray:
    """``x (n, ...)`` smoothed along axis 0 with a Hann window of ``2 width + 1`` frames
    and faded to zero at both ends with a quintic ramp of ``width`` frames."""
    n = x.shape[0]
    if width < 1 or n < 3:
        return np.zeros_like(x)
    w = np.hanning(2 * width + 3)[1:-1]
    w = w / w.sum()
    pad = np.concatenate([np.repeat(x[:1], width, axis=0), x, np.repeat(x[-1:], width, axis=0)])
    flat = pad.reshape(pad.shape[0], -1)
    smooth = np.stack([np.convolve(flat[:, c], w, mode="valid") for c in range(flat.shape[1])],
                      axis=1).reshape(x.shape)
    k = np.arange(n)
    fade = weight_curve(np.clip(np.minimum(k, n - 1 - k) / width, 0.0, 1.0), "quintic")
    return smooth * fade.reshape((n,) + (1,) * (x.ndim - 1))


def _crossfade(a: Motion, brot: NDArray, btr: NDArray, at: int, frames: int, curve: str,
               up: str, bj: int) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Local channels and body-root world transform of the frames from ``at`` on."""
    sk = a.skeleton
    N = frames
    alpha = weight_curve((np.arange(N) + 1.0) / (N + 1.0), curve)
    arot, atr = a.rotations[at:at + N], a.translations[at:at + N]
    rot = quat.slerp(arot, brot[:N], alpha[:, None])
    tr = atr + alpha[:, None, None] * (btr[:N] - atr)
    ta = _root_track(arot, atr, sk, bj, up)
    tb = _root_track(brot[:N], btr[:N], sk, bj, up)
    W = np.stack([1.0 - alpha, alpha], axis=1)
    pos, q, ground, yaw = _blend_roots([ta, tb], W, up, start=(ta.ground[0], ta.yaw[0]),
                                       absolute_yaw=True)
    if brot.shape[0] == N:
        return rot, tr, pos, q
    # The rest of b continues rigidly from the blended root's last ground point and
    # heading, so its next step is b's own step.
    trot, ttr = _rigid_ground(brot[N:], btr[N:], float(yaw[-1] - tb.yaw[-1]),
                              tb.ground[-1], ground[-1], up, sk)
    tpos, tq = _body_root_world(trot, ttr, sk, bj)
    return (np.concatenate([rot, trot]), np.concatenate([tr, ttr]),
            np.concatenate([pos, tpos]), np.concatenate([q, tq]))


def _inertialize(a: Motion, brot: NDArray, btr: NDArray, at: int, frames: int, bj: int,
                 ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Local channels and body-root world transform of the frames from ``at`` on."""
    sk = a.skeleton
    dt = a.frame_time
    n = brot.shape[0]
    t = np.arange(n) * dt
    t1 = frames * dt
    # b one frame before its start, at its initial velocity.
    b_prev_rot = quat.mul(brot[0], quat.inv_mul(brot[1], brot[0]))
    b_prev_tr = 2.0 * btr[0] - btr[1]
    # Rotation offsets in the parent's frame: q = offset * q_b.
    r0 = quat.to_rotvec(quat.mul_inv(a.rotations[at], brot[0]))
    rp = _rotvec_near(quat.to_rotvec(quat.mul_inv(a.rotations[at - 1], b_prev_rot)), r0)
    off = inertialize_curve(r0, (r0 - rp) / dt, t1, t)           # (J, 3, n)
    rot = quat.mul(quat.from_rotvec(np.moveaxis(off, -1, 0)), brot)
    x0 = a.translations[at] - btr[0]
    v0 = (a.translations[at] - a.translations[at - 1]) / dt - (btr[1] - btr[0]) / dt
    tr = btr + np.moveaxis(inertialize_curve(x0, v0, t1, t), -1, 0)
    # The body root is inertialized in the world, so the offset does not depend on what
    # the joints above it do.
    pa, qa = _body_root_world(a.rotations[at - 1:at + 1], a.translations[at - 1:at + 1], sk, bj)
    pb, qb = _body_root_world(np.stack([b_prev_rot, brot[0], brot[1]]),
                              np.stack([b_prev_tr, btr[0], btr[1]]), sk, bj)
    pall, qall = _body_root_world(brot, btr, sk, bj)
    rr0 = quat.to_rotvec(quat.mul_inv(qa[1], qb[1]))
    rrp = _rotvec_near(quat.to_rotvec(quat.mul_inv(qa[0], qb[0])), rr0)
    roff = inertialize_curve(rr0, (rr0 - rrp) / dt, t1, t)
    q = quat.mul(quat.from_rotvec(roff.T), qall)
    px0 = pa[1] - pb[1]
    pv0 = (pa[1] - pa[0]) / dt - (pb[2] - pb[1]) / dt
    pos = pall + inertialize_curve(px0, pv0, t1, t).T
    return rot, tr, pos, q


# ---------------------------------------------------------------------------
# The blend operation
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class BlendResult:
    """The blended motion and a JSON-able report (weights, mode, alignment)."""

    motion: Motion
    info: dict

    def report(self) -> dict:
        return {"frames": self.motion.n_frames, "frame_time": self.motion.frame_time,
                **self.info}


def blend(motions: list[Motion], *, weight: float | None = None,
          weights: ArrayLike | None = None, align: str = "length",
          target_joint: str | None = None, target_pos: ArrayLike | None = None,
          at_frame: int | None = None, power: float = 1.0, transition: bool = False,
          at: int | None = None, frames: int | None = None, curve: str = "quintic",
          method: str = "crossfade", b_start: int | str = B_START_AUTO, up: str = "auto",
          names: list[str] | None = None) -> BlendResult:
    """Blend clips (the ``blend`` command and pipeline step).

    Exactly one mode:

    * ``weight=W``: two clips, per-joint slerp from the first (0) to the second (1);
      values outside [0, 1] extrapolate.
    * ``weights=[w1, ..., wN]``: N clips, non-negative, normalized to sum 1; Markley
      average for N > 2.
    * ``target_joint``, ``target_pos``, ``at_frame``: weights by inverse distance
      (exponent ``power``) of each clip's joint position at that frame to the target.
    * ``transition=True`` with ``at`` and ``frames``: a transition from the first clip
      to the second, entering it at ``b_start`` (``"auto"``: its frame that best
      matches the first clip at ``at``), with its foot plants held (``method``,
      ``curve``: see :func:`transition_motions`).
    * none of these: equal weights.

    ``align`` says how clips of different lengths are put in correspondence
    (``"length"``: same phase; ``"dtw"``: dynamic time warping against the first).
    ``names`` label the clips in messages and the report.

    Examples
    --------
    Half way between the normal walk (331 frames, 7 m) and the tired walk (391 frames,
    5 m) of :mod:`mocapcli.samples`: the mean length, and a path half way between:

    >>> from mocapcli.ops.blend import blend
    >>> from mocapcli.samples import walk, walk_tired
    >>> normal, tired = walk(), walk_tired()
    >>> result = blend([normal, tired], weight=0.5, names=["normal", "tired"])
    >>> report = result.report()
    >>> report["frames"], report["mode"], report["weights"], report["clips"]
    (361, 'weight', [0.5, 0.5], ['normal', 'tired'])
    >>> path = result.motion.root_positions
    >>> print(np.round(path[-1] - path[0]) + 0.0)
    [  0.   0. 600.]

    Weight 0 gives the first clip back:

    >>> first = blend([normal, tired], weight=0.0).motion
    >>> bool(np.allclose(first.rotations, normal.rotations))
    True

    A transition: the normal walk up to frame 100, then the tired walk from the frame
    that best matches the normal walk's frame 100, crossfaded over 30 frames. Before the
    switch nothing changes; after the window the upper body moves exactly as the tired
    walk's (the legs keep their plants held through the join, and the root carries on
    from where the normal walk was):

    >>> transition = blend([normal, tired], transition=True, at=100, frames=30)
    >>> joined, entry = transition.motion, transition.report()["b_start"]
    >>> entry, joined.n_frames == 100 + tired.n_frames - entry
    (116, True)
    >>> bool(np.array_equal(joined.rotations[:100], normal.rotations[:100]))
    True
    >>> upper = [j for j, name in enumerate(joined.skeleton.names)
    ...          if any(part in name for part in ("Spine", "Neck", "Head", "Arm", "Hand"))]
    >>> bool(np.allclose(joined.rotations[130:, upper], tired.rotations[entry + 30:, upper]))
    True
    """
    motions = list(motions)
    names = _names(len(motions), names)
    if len(motions) < 2:
        raise MotionError(f"blend needs at least two clips, got {len(motions)}")
    if align not in ALIGNS:
        raise MotionError(f"unknown alignment {align!r}: use {' or '.join(ALIGNS)}")
    target_given = [x is not None for x in (target_joint, target_pos, at_frame)]
    modes = [weight is not None, weights is not None, any(target_given), bool(transition)]
    if sum(modes) > 1:
        raise MotionError("choose one of weight, weights, a target (target_joint, target_pos, "
                          "at_frame) or transition")
    if transition:
        if len(motions) != 2:
            raise MotionError(f"a transition joins two clips, got {len(motions)}")
        if at is None or frames is None:
            raise MotionError("a transition needs at (the switch frame) and frames (its length)")
        out, report = transition_with_report(motions[0], motions[1], at, frames, curve=curve,
                                 method=method, up=up, b_start=b_start, names=names)
        return BlendResult(out, {"mode": "transition", "method": method,
                                 "curve": curve if method == "crossfade" else None,
                                 "at": int(at), "frames_blended": int(frames),
                                 **report, "clips": names})
    if at is not None or frames is not None:
        raise MotionError("at and frames are for transitions (transition=true)")
    if b_start != B_START_AUTO:
        raise MotionError("b_start is for transitions (transition=true)")
    info: dict[str, Any] = {"align": align, "clips": names}
    if weight is not None:
        if len(motions) != 2:
            raise MotionError(f"weight blends two clips; for {len(motions)} give weights")
        w = float(weight)
        if not np.isfinite(w):
            raise MotionError(f"weight must be a finite number, got {weight!r}")
        wv = np.array([1.0 - w, w])
        info["mode"] = "weight"
    elif weights is not None:
        wv = np.asarray(weights, dtype=np.float64).reshape(-1)
        if wv.shape != (len(motions),):
            raise MotionError(f"got {wv.size} weights for {len(motions)} clips")
        if not np.all(np.isfinite(wv)) or np.any(wv < 0) or wv.sum() <= 0:
            raise MotionError("weights must be non-negative numbers with a positive sum")
        wv = wv / wv.sum()
        info["mode"] = "weights"
    elif any(target_given):
        if target_joint is None or target_pos is None or at_frame is None:
            missing = [n for n, g in zip(("target_joint", "target_pos", "at_frame"),
                                         target_given, strict=True) if not g]
            raise MotionError("a target blend needs target_joint, target_pos and at_frame; "
                              f"missing {', '.join(missing)}")
        wv, pts = target_weights(motions, target_joint, target_pos, at_frame, power, names)
        d = np.linalg.norm(pts - np.asarray(target_pos, dtype=np.float64), axis=-1)
        info.update(mode="target", target_joint=target_joint,
                    target_pos=np.asarray(target_pos, dtype=np.float64).tolist(),
                    at_frame=int(at_frame), power=float(power), distances=d.tolist(),
                    example_positions=pts.tolist())
    else:
        wv = np.full(len(motions), 1.0 / len(motions))
        info["mode"] = "equal"
    if len(motions) == 2:
        # Keep the two-clip weight exact (1 - w + w can differ from 1 by rounding).
        wv = np.array([1.0 - wv[1], wv[1]])
    out = mix(motions, wv, align=align, up=up, names=names)
    info["weights"] = wv.tolist()
    if target_joint is not None and target_pos is not None and at_frame is not None:
        # The target mode (the checks above allow the three only together, and alone).
        j = out.skeleton.joint_index(target_joint)
        T0 = motions[0].n_frames
        k = int(np.rint(int(at_frame) * (out.n_frames - 1) / max(T0 - 1, 1)))
        k = min(max(k, 0), out.n_frames - 1)
        _, p = forward(out.skeleton.parents, out.rotations[k], out.translations[k])
        info["blend_frame"] = k
        info["blend_position"] = p[j].tolist()
        info["blend_distance"] = float(np.linalg.norm(p[j] - np.asarray(target_pos, float)))
    return BlendResult(out, info)


OPERATIONS = (
    Operation("blend", blend, (
        Param("motions", "motions", help="the clips to blend (same skeleton)", argument=True),
        Param("weight", "float", None, "two clips: 0 gives the first, 1 the second (per-joint "
              "slerp; values outside 0..1 extrapolate)"),
        Param("weights", "floats", None, "one non-negative weight per clip, normalized to sum "
              "1 (Markley average for more than two)", metavar="W1,W2,..."),
        Param("align", "choice", "length", "put clips of different lengths in correspondence "
              "by phase (length) or by dynamic time warping against the first clip (dtw)",
              choices=ALIGNS),
        Param("target_joint", "str", None, "blend to a target: weights by inverse distance "
              "from each clip's JOINT position at at_frame to target_pos", metavar="JOINT"),
        Param("target_pos", "floats", None, "the target, world coordinates in the files' "
              "units", count=3, metavar="X,Y,Z"),
        Param("at_frame", "int", None, "frame at which each clip's joint position is "
              "measured", minimum=0),
        Param("power", "float", 1.0, "exponent of the inverse distance: w_i ~ "
              "1/|p_i - target|^POWER", minimum=0, open_minimum=True),
        Param("transition", "bool", False, "join two clips: the first up to at, then the "
              "second, moved to start where the first is and facing the same way"),
        Param("at", "int", None, "frame of the first clip where the transition starts",
              minimum=1),
        Param("frames", "int", None, "length of the transition", unit="frames", minimum=1),
        Param("curve", "choice", "quintic", "crossfade weight: smoothstep (C1) or quintic (C2)",
              choices=CURVES),
        Param("method", "choice", "crossfade", "crossfade both clips over the window, or "
              "inertialize: switch at once and decay the offset with a quintic (Bollo 2018)",
              choices=METHODS),
        Param("b_start", "data", B_START_AUTO, "frame of the second clip where the transition "
              "enters it: auto (the frame whose motion best matches the first clip's at the "
              "switch: Kovar's point-cloud distance) or a frame number", parse=parse_b_start,
              metavar="FRAME|auto"),
        up_param(of="the files (the root is blended in the ground plane)")),
        "Weighted, target (IDW) or transition blend of clips (root in the heading frame).",
        motion_param=None),
)

