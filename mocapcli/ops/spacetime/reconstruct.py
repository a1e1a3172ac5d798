"""Stage 4 (reconstruct): map the edited handles back onto the full body.

The handles of the output are the input's, displaced by the difference between the
edited and the fitted solutions (Popovic & Witkin 1999):
``h_f = h_o + (h_t - h_s)``, all at the mapped times. For the COM that is
``c_o(tau) + c_t(t) - c_s(tau)``. The input's departure from the model's physics,
``c_o - c_s``, is kept where the edit leaves a flight's gravity and duration alone (so
an empty edit returns the input), and faded out of flights whose gravity or duration
change, which then follow the edited parabola exactly.

The feet: a planted foot's ankle, toe and tip follow the input's own planted
trajectory carried to the edited footprint (moved and turned with it); a swinging
foot moves with the body (the COM displacement) plus a correction that blends from
the lift-off footprint's mismatch to the touch-down footprint's, and never dips below
the floor level of its points. Foot obstacles lift a swing smoothly.

The full-body poses are then solved for every frame at once (inverse kinematics with
the COM and the feet as targets): see :func:`solve_body`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.kinematics import centre_of_mass, forward
from mocapcli.core.motion import Motion
from mocapcli.errors import MotionError
from mocapcli.ops import ik
from mocapcli.ops.curves import weight_curve
from mocapcli.ops.spacetime.edit import EditPlan
from mocapcli.ops.spacetime.fit import ComSolution
from mocapcli.ops.spacetime.spec import edit_error

__all__ = ["Targets", "handle_targets", "solve_body", "refine_body", "BodyResult",
           "RESIDUAL_RAMP"]

#: The input's non-ballistic residual fades in and out of a resynthesized flight
#: over this long (s) of the neighbouring stance.
RESIDUAL_RAMP = 0.1
#: Lifted swings clear their obstacle by this much (m).
FOOT_OBSTACLE_MARGIN = 0.005
#: Outer iterations of the COM/legs loop of :func:`solve_body`; each shrinks the COM
#: error by about the legs' share of the body mass.
BODY_ITERATIONS = 12


@dataclass(frozen=True, eq=False)
class Targets:
    """Handle targets of the output frames (metres).

    ``com (N, 3)``; ``feet (N, F, 3, 3)`` ankle, toe, tip of every foot; ``planted
    (N, F)`` which feet are on a footprint; ``footprint (N, F)`` its index (-1 in
    swing); ``residual_weight (N,)`` how much of the input's non-ballistic residual
    was removed (1 in resynthesized flights).
    """

    com: NDArray[np.float64]
    feet: NDArray[np.float64]
    foot_rotations: NDArray[np.float64]   # (N, F, 4) world rotation of each ankle
    planted: NDArray[np.bool_]
    footprint: NDArray[np.intp]
    residual_weight: NDArray[np.float64]
    displacement: NDArray[np.float64]   # (N, 3) h_t - h_s


def _residual_weight(plan: EditPlan) -> NDArray:
    """1 inside resynthesized flights, fading to 0 over :data:`RESIDUAL_RAMP` on each
    side (at most half-way to the next resynthesized flight)."""
    t = plan.times
    rho = np.zeros(t.size)
    new = plan.timing.new
    exact = [(new[i], new[i + 1]) for i, p in enumerate(plan.character.phases)
             if p.kind == "flight" and plan.exact_flight[i]]
    for n, (a, b) in enumerate(exact):
        gap_before = a - exact[n - 1][1] if n > 0 else np.inf
        gap_after = exact[n + 1][0] - b if n + 1 < len(exact) else np.inf
        ra = max(min(RESIDUAL_RAMP, 0.5 * gap_before), 1e-9)
        rb = max(min(RESIDUAL_RAMP, 0.5 * gap_after), 1e-9)
        w = np.where((t >= a) & (t <= b), 1.0, 0.0)
        w = np.maximum(w, np.where(t < a, weight_curve((t - (a - ra)) / ra, "smoothstep"), 0.0))
        w = np.maximum(w, np.where(t > b, 1.0 - weight_curve((t - b) / rb, "smoothstep"), 0.0))
        rho = np.maximum(rho, w)
    return rho


def handle_targets(plan: EditPlan, edited: ComSolution) -> Targets:
    """The output's COM and foot targets (see the module docstring)."""
    ch = plan.character
    base = plan.base
    t = plan.times
    N = t.size
    F = len(ch.feet)
    up = ch.up
    tau = plan.timing.tau(t)
    h_s = plan.fit.solution(tau) + plan.kinematic_offset
    disp = edited(t) - h_s
    rho = _residual_weight(plan)
    com = base.com + disp - rho[:, None] * (base.com - h_s)

    ph = plan.timing.phase_of(t)
    planted = np.zeros((N, F), dtype=bool)
    footprint = np.full((N, F), -1, dtype=np.intp)
    feet = base.swing_points.copy()
    rots = base.swing_rotations.copy()
    for j, i in enumerate(ph):
        for k in ch.phases[i].footprints:
            f = ch.footprints[k].foot
            planted[j, f] = True
            footprint[j, f] = k
            move = plan.moves[k]
            feet[j, f] = move.apply(base.foot_points[j, f])
            rots[j, f] = quat.mul(move.rotation, base.foot_rotations[j, f]) if move.yaw \
                else base.foot_rotations[j, f]
    # Swing: move with the body, blend the footprints' mismatches.
    body = com - base.com                                  # (N, 3)
    floor = np.percentile(ch.foot_points[..., up], 5, axis=(0, 1))   # per point kind
    for f in range(F):
        carried = base.swing_points[:, f] + body[:, None]  # (N, 3, 3)
        mismatch = np.where(planted[:, f, None, None], feet[:, f] - carried, np.nan)
        swing = ~planted[:, f]
        if not swing.any():
            continue
        idx = np.flatnonzero(swing)
        runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
        for run in runs:
            a, b = run[0] - 1, run[-1] + 1
            da = mismatch[a] if a >= 0 else None
            db = mismatch[b] if b < N else None
            # A swing at an end of the clip keeps the one mismatch it has (none: zero).
            if da is None:
                da = db if db is not None else np.zeros((3, 3))
            if db is None:
                db = da
            s = weight_curve((t[run] - t[max(a, 0)]) / max(t[min(b, N - 1)] - t[max(a, 0)], 1e-9),
                             "smoothstep")
            feet[run, f] = carried[run] + da + s[:, None, None] * (db - da)
            low = np.minimum(base.swing_points[run, f, :, up], floor)
            feet[run, f, :, up] = np.maximum(feet[run, f, :, up], low)
    for f, t0, t1, height in plan.foot_obstacles:
        a, b = plan.timing.to_new(t0), plan.timing.to_new(t1)
        inside = (t >= a - 1e-9) & (t <= b + 1e-9)
        if not inside.any():
            inside[np.argmin(np.abs(t - a))] = True
        if planted[inside, f].any():
            raise edit_error("edit.obstacle", f"foot {ch.feet[f].name!r} is planted at "
                            f"{t0:g} s, so it cannot be lifted over an obstacle there")
        swing = ~planted[:, f]
        idx = np.flatnonzero(inside)
        lo = idx[0]
        while lo > 0 and swing[lo - 1]:
            lo -= 1
        hi = idx[-1]
        while hi < N - 1 and swing[hi + 1]:
            hi += 1
        need = ch.floor + height + FOOT_OBSTACLE_MARGIN
        lift = max(0.0, float(need - feet[inside, f, :, up].min()))
        if lift == 0.0:
            continue
        tt = t[lo:hi + 1]
        ta, tb = t[idx[0]], t[idx[-1]]
        t_lo, t_hi = t[max(lo - 1, 0)], t[min(hi + 1, N - 1)]
        bump = np.ones(tt.size)
        rise = tt < ta
        bump[rise] = weight_curve((tt[rise] - t_lo) / max(ta - t_lo, 1e-9), "smoothstep")
        fall = tt > tb
        bump[fall] = 1.0 - weight_curve((tt[fall] - tb) / max(t_hi - tb, 1e-9), "smoothstep")
        feet[lo:hi + 1, f, :, up] += lift * bump[:, None]
    return Targets(com, feet, quat.normalize(rots), planted, footprint, rho, disp)


# ---------------------------------------------------------------------------
# Full-body IK
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class BodyResult:
    """Solved poses and how far they are from their targets.

    ``solver`` is ``"analytic legs"`` (root and legs only) or ``"analytic legs + ops.ik"``
    when the whole-body IK refined frames the legs alone could not satisfy.
    """

    motion: Motion
    com_error: NDArray[np.float64]       # (N,) metres
    foot_error: NDArray[np.float64]      # (N, F, 3) metres
    iterations: int
    solver: str = "analytic legs"
    ik_iterations: int = 0


def _two_bone(GR: NDArray, GP: NDArray, hip: int, knee: int, ankle: int, target: NDArray,
              bend_axis: NDArray) -> None:
    """Analytic leg IK in place: bend the knee so the hip-ankle distance matches the
    target's (clamped to the reachable range), then swing the thigh onto it.
    ``GR``/``GP`` are world rotations/positions (N, J, ...) of every joint; only the
    hip, knee and ankle entries (and the knee/ankle positions) are changed."""
    H, K, A = GP[:, hip], GP[:, knee], GP[:, ankle]
    a = np.linalg.norm(K - H, axis=-1)
    b = np.linalg.norm(A - K, axis=-1)
    d_now = np.linalg.norm(A - H, axis=-1)
    d_want = np.linalg.norm(target - H, axis=-1)
    lo = np.abs(a - b) + 1e-6 * (a + b)
    hi = (a + b) * (1.0 - 1e-6)
    d_want = np.clip(d_want, lo, hi)
    d_now = np.clip(d_now, lo, hi)
    cos_now = np.clip((a * a + b * b - d_now * d_now) / (2 * a * b), -1, 1)
    cos_want = np.clip((a * a + b * b - d_want * d_want) / (2 * a * b), -1, 1)
    delta = np.arccos(cos_now) - np.arccos(cos_want)          # interior angle change
    n = np.cross(K - H, A - K)
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    axis = np.where(nn > 1e-9 * (a * b)[:, None], n / np.maximum(nn, 1e-300), bend_axis)
    R1 = quat.from_axis_angle(axis, delta)
    A1 = K + quat.mul_vec(R1, A - K)
    R2 = quat.between(A1 - H, target - H)
    # Where the target coincides with the hip no swing is defined: keep the pose.
    bad = np.linalg.norm(target - H, axis=-1) < 1e-9
    R2[bad] = np.array([1.0, 0, 0, 0])
    GR[:, hip] = quat.mul(R2, GR[:, hip])
    GR[:, knee] = quat.mul(R2, quat.mul(R1, GR[:, knee]))
    GR[:, ankle] = quat.mul(R2, quat.mul(R1, GR[:, ankle]))
    GP[:, knee] = H + quat.mul_vec(R2, K - H)
    GP[:, ankle] = H + quat.mul_vec(R2, A1 - H)


def _bend_axes(motion: Motion, feet, GR: NDArray, GP: NDArray) -> list[NDArray]:
    """Each knee's mean bend axis in its thigh's frame, as a fallback for straight legs."""
    out = []
    for f in feet:
        H, K, A = GP[:, f.hip], GP[:, f.knee], GP[:, f.ankle]
        n = np.cross(K - H, A - K)
        nn = np.linalg.norm(n, axis=-1)
        local = quat.mul_vec(quat.inv(GR[:, f.hip]), n)
        ok = nn > 1e-6 * np.maximum(nn.max(), 1e-300)
        if ok.any():
            m = local[ok].sum(axis=0)
        else:
            m = np.array([1.0, 0.0, 0.0])
        out.append(m / max(np.linalg.norm(m), 1e-300))
    return out


def solve_body(base: Motion, feet, model, metres_per_unit: float, com_target: NDArray,
               foot_targets: NDArray, foot_rotations: NDArray | None = None, *,
               locked: int | None = None,
               planted: NDArray | None = None, iterations: int = BODY_ITERATIONS,
               progress: Callable[[int, int], None] | None = None) -> BodyResult:
    """Full-body poses meeting COM and foot targets on every frame (batched).

    The solver moves the root by the remaining COM error, then poses each leg
    analytically (knee bend and thigh swing for the ankle, then the foot turned so the
    toe points at its target), and repeats; the legs carry a small share of the mass,
    so the COM error shrinks geometrically. Only the root translation and the hip,
    knee and ankle rotations change, so bone lengths stay exact; the rest of the body
    keeps the input's pose. A locked knee (``locked``) keeps its angle: that leg only
    swings at the hip to point at its target, and while it is planted (``planted
    (N, F)``) the root also moves along it so the stiff leg reaches its footprint,
    taking the COM target only across the leg.

    Parameters
    ----------
    base : Motion
        Starting poses (file units), one per output frame.
    feet : sequence of FootHandle
    model : MassModel
    metres_per_unit : float
    com_target : (N, 3) metres
    foot_targets : (N, F, 3, 3) metres, ankle / toe / tip per foot
    foot_rotations : (N, F, 4), optional
        World rotation targets of the ankles (the foot's orientation).
    """
    sk = base.skeleton
    if not np.all(sk.animated_translation[0]):
        raise MotionError(f"the root {sk.names[0]!r} needs X, Y and Z position channels for "
                          "a spacetime edit to move the body")
    for f in feet:
        for j in (f.hip, f.knee, f.ankle):
            if len(sk.rotation_order(j)) < 3:
                raise MotionError(f"joint {sk.names[j]!r} has {len(sk.rotation_order(j))} "
                                  "rotation channels; the reconstruction poses legs with three")
    parents = sk.parents
    rot = np.array(base.rotations)
    trans = np.array(base.translations)
    com_t = np.asarray(com_target) / metres_per_unit
    feet_t = np.asarray(foot_targets) / metres_per_unit
    GR, GP = forward(parents, rot, trans)
    axes = _bend_axes(base, feet, GR, GP)
    stiff = next((i for i, f in enumerate(feet) if locked is not None and locked == f.knee), None)
    stiff_length = 0.0
    if stiff is not None:
        f = feet[stiff]
        stiff_length = np.linalg.norm(GP[:1, f.ankle] - GP[:1, f.hip], axis=-1)[0]
    planted_mask = None if planted is None else np.asarray(planted, dtype=bool)
    # Longest reach of each leg (file units), a hair short of straight.
    reach = [(np.linalg.norm(GP[0, f.knee] - GP[0, f.hip])
              + np.linalg.norm(GP[0, f.ankle] - GP[0, f.knee])) * (1.0 - 1e-5) for f in feet]
    leg_joints: set[int] = set()
    for f in feet:
        leg_joints.update(sk.descendants(f.hip))
    done = 0
    for it in range(iterations):
        GR, GP = forward(parents, rot, trans)
        c = centre_of_mass(GP, model)
        move = com_t - c
        # Planted feet come first: a planted leg that cannot reach its target (or a
        # stiff one at the wrong distance) moves the root along the leg by the
        # shortfall (once the hip has moved with the COM), and the COM is then met
        # only across that leg.
        hips_moved = GP[:, [f.hip for f in feet]] + move[:, None]
        worst = np.zeros(rot.shape[0])
        fix = np.zeros_like(move)
        for fi in range(len(feet)):
            if planted_mask is None or not planted_mask[:, fi].any():
                continue
            leg = feet_t[:, fi, 0] - hips_moved[:, fi]
            dist = np.linalg.norm(leg, axis=-1)
            u = leg / np.maximum(dist, 1e-12)[:, None]
            short = dist - stiff_length if fi == stiff else np.maximum(dist - reach[fi], 0.0)
            short = np.where(planted_mask[:, fi], short, 0.0)
            bigger = np.abs(short) > np.abs(worst)
            worst = np.where(bigger, short, worst)
            fix = np.where(bigger[:, None], short[:, None] * u, fix)
        trans[:, 0] += move + fix
        GR, GP = forward(parents, rot, trans)
        for fi, f in enumerate(feet):
            target = feet_t[:, fi]
            if locked is not None and locked == f.knee:
                # Stiff leg: only swing the thigh so the ankle points at its target.
                R2 = quat.between(GP[:, f.ankle] - GP[:, f.hip], target[:, 0] - GP[:, f.hip])
                GR[:, f.hip] = quat.mul(R2, GR[:, f.hip])
                GR[:, f.knee] = quat.mul(R2, GR[:, f.knee])
                GR[:, f.ankle] = quat.mul(R2, GR[:, f.ankle])
                H = GP[:, f.hip]
                GP[:, f.knee] = H + quat.mul_vec(R2, GP[:, f.knee] - H)
                GP[:, f.ankle] = H + quat.mul_vec(R2, GP[:, f.ankle] - H)
            else:
                _two_bone(GR, GP, f.hip, f.knee, f.ankle, target[:, 0],
                          quat.mul_vec(GR[:, f.hip], axes[fi]))
            # Foot: take the target orientation, then turn about the ankle so the toe
            # points at its target (a no-op when the targets are consistent).
            if foot_rotations is not None:
                GR[:, f.ankle] = foot_rotations[:, fi]
            toe_now = _point_after(GR, GP, sk, f.ankle, f.toe, rot, trans)
            R3 = quat.between(toe_now - GP[:, f.ankle], target[:, 1] - GP[:, f.ankle])
            GR[:, f.ankle] = quat.mul(R3, GR[:, f.ankle])
            # Back to local rotations for the three joints.
            ph = parents[f.hip]
            rot[:, f.hip] = quat.normalize(quat.inv_mul(GR[:, ph], GR[:, f.hip]))
            rot[:, f.knee] = quat.normalize(quat.inv_mul(GR[:, f.hip], GR[:, f.knee]))
            rot[:, f.ankle] = quat.normalize(quat.inv_mul(GR[:, f.knee], GR[:, f.ankle]))
        done = it + 1
        if progress is not None:
            progress(done, iterations)
    GR, GP = forward(parents, rot, trans)
    com_err = np.linalg.norm(centre_of_mass(GP, model) - com_t, axis=-1) * metres_per_unit
    pts = np.stack([GP[:, list(f.points)] for f in feet], axis=1)
    foot_err = np.linalg.norm(pts - feet_t, axis=-1) * metres_per_unit
    out = Motion(sk, quat.unroll(rot, axis=0), trans, base.frame_time)
    return BodyResult(out, com_err, foot_err, done)


def _point_after(GR: NDArray, GP: NDArray, sk, ankle: int, point: int, rot: NDArray,
                 trans: NDArray) -> NDArray:
    """World position of ``point`` (a descendant of ``ankle``) from the ankle's current
    world rotation and position and the local rotations below it."""
    chain = sk.chain(point, to=ankle)
    pos = GP[:, ankle].copy()
    R = GR[:, ankle].copy()
    for j in chain[1:]:
        pos = pos + quat.mul_vec(R, trans[:, j])
        R = quat.mul(R, rot[:, j])
    return pos


#: Task weights of the whole-body refinement: planted feet first, then the COM; swing
#: targets are wishes.
PLANTED_WEIGHT = 10.0
SWING_WEIGHT = 0.05


def refine_body(body: BodyResult, base: Motion, feet, model, metres_per_unit: float,
                com_target: NDArray, foot_targets: NDArray, foot_rotations: NDArray,
                planted: NDArray, *, locked: int | None = None,
                max_iterations: int = ik.DEFAULT_MAX_ITERATIONS,
                ) -> BodyResult:
    """Refine an analytic solution with whole-body IK (:func:`mocapcli.ops.ik.solve`).

    Where moving the root and posing the legs cannot meet the targets (a stiff leg, a
    leg that cannot stretch far enough), every joint may help, weighted by the mass it
    moves (minimum displaced mass): the pelvis tilts, the spine and the other leg
    bend. The analytic poses are both the warm start and the reference the solver
    stays near, so frames that already met their targets are left as they are.
    The refinement is kept only if it lowers the worst COM and planted-foot errors.
    """
    sk = base.skeleton
    mpu = metres_per_unit
    planted = np.asarray(planted, dtype=bool)
    effectors = []
    for fi, f in enumerate(feet):
        w = np.where(planted[:, fi], PLANTED_WEIGHT, SWING_WEIGHT)
        effectors.append(ik.Effector(f.ankle, position=foot_targets[:, fi, 0] / mpu, weight=w,
                                     orientation=foot_rotations[:, fi], orientation_weight=w))
        effectors.append(ik.Effector(f.toe, position=foot_targets[:, fi, 1] / mpu, weight=w))
    free = None
    translate = None
    if locked is not None:
        free = [j for j in range(sk.n_joints) if sk.rotation_order(j) and j != locked]
        translate = [0]
    res = ik.solve(base, effectors, com=ik.ComTarget(np.asarray(com_target) / mpu, 1.0,
                                                     model=model),
                   reference=body.motion, init=body.motion, free=free, translate=translate,
                   max_iterations=max_iterations)
    GR, GP = forward(sk.parents, res.motion.rotations, res.motion.translations)
    com_err = np.linalg.norm(centre_of_mass(GP, model) - np.asarray(com_target) / mpu,
                             axis=-1) * mpu
    pts = np.stack([GP[:, list(f.points)] for f in feet], axis=1)
    foot_err = np.linalg.norm(pts - np.asarray(foot_targets) / mpu, axis=-1) * mpu

    # Planted feet count ten times the COM (their tolerance is a fifth of the COM's).
    def worst(c, f):
        return max(float(c.max()), 5.0 * float(f[planted].max()) if planted.any() else 0.0)

    if worst(com_err, foot_err) >= worst(body.com_error, body.foot_error):
        return body
    return BodyResult(res.motion, com_err, foot_err, body.iterations,
                      "analytic legs + ops.ik", int(res.iterations.max()))
