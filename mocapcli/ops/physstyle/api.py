"""``learn_style`` and ``synthesize``: the physics-based style model's two entry points
(Liu, Hertzmann & Popovic 2005).

``learn_style`` takes one cycle of a clip (:mod:`.cycle`), projects it onto the
constraints (the nearest cycle that obeys the dynamics with pushing, non-slipping feet:
recorded mocap never does exactly, and ``G`` is defined for a feasible target), and
learns ``theta`` by inverse optimization (:mod:`.learn`). ``synthesize`` takes a style
and a clip whose cycle gives the constraints (footprints, timing, the starting guess),
applies an edit, and solves the forward problem (:mod:`.problem`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.kinematics import DEFAULT_MASS_KG, forward
from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError
from mocapcli.ops.physstyle.body import Body, quat_from_cayley, reference_quaternions
from mocapcli.ops.physstyle.cycle import CycleData, extract_cycle, footprint_targets, planted_runs
from mocapcli.ops.physstyle.learn import STIFFNESS_STARTS, inverse_optimize
from mocapcli.ops.physstyle.problem import Cycle, Theta, evaluate, solve_forward
from mocapcli.ops.physstyle.style import (
    DEFAULT_CURVATURE,
    DEFAULT_FORWARD_ITERATIONS,
    DEFAULT_LEARN_ITERATIONS,
    DEFAULT_SYNTH_ITERATIONS,
    LearnResult,
    PhysicsEdit,
    PhysicsStyle,
    SynthResult,
)
from mocapcli.ops.spacetime.model import STANDARD_GRAVITY

__all__ = ["learn_style", "synthesize", "default_theta", "cycle_motion", "prepare_target",
           "DEFAULT_SHOE_STIFFNESS", "DEFAULT_SHOE_DAMPING", "DEFAULT_SAMPLES",
           "DEFAULT_COEFFICIENTS"]

#: Shoe sole along the ground normal, per contact point (four per foot): a body
#: weight on one foot sinks it ~2 mm, a running shoe's order of magnitude.
DEFAULT_SHOE_STIFFNESS = 1.0e5
DEFAULT_SHOE_DAMPING = 1.0e3
#: Samples of the effort and control points per coordinate on a cycle: ~35 ms and
#: ~70 ms apart on a 1.1 s walk.
DEFAULT_SAMPLES = 32
DEFAULT_COEFFICIENTS = 16
#: Weight of the tracking term when projecting a recorded cycle onto the constraints
#: (per squared coefficient, against the dimensionless effort ~1e-3).
TRACK_WEIGHT = 10.0
#: The learning's starting style: weak springs about the reference, light damping,
#: uniform preferences.
INITIAL_STIFFNESS = 10.0
INITIAL_DAMPING = 1.0


def default_theta(n_dofs: int) -> Theta:
    return Theta(np.full(n_dofs, INITIAL_STIFFNESS), np.full(n_dofs, INITIAL_STIFFNESS),
                 np.zeros(n_dofs), np.full(n_dofs, INITIAL_DAMPING), np.full(n_dofs, 1.0 / n_dofs))


def theta_of(style: PhysicsStyle) -> Theta:
    return Theta(style.stiffness_low.copy(), style.stiffness_high.copy(),
                 style.rest_angle.copy(), style.damping.copy(), style.muscle_weight.copy())


def initial_z(cd: CycleData) -> np.ndarray:
    """Variables of the recorded cycle: its spline fit, forces zero."""
    cyc = cd.cycle
    spl = cyc.spline
    values = cd.coords.copy()
    values[:, 0:3] -= cyc.drift * cyc.times[:, None]
    coef = spl.fit(cyc.times, values)
    z = np.zeros(cyc.n_vars)
    z[:cyc.n_coef_vars] = coef.ravel()
    # share body weight over the planted points as a start
    ts, cs = cyc.force_index
    counts = np.bincount(ts, minlength=cyc.n_samples)
    f = z[cyc.n_coef_vars:].reshape(-1, 3)
    f[:, cyc.body.up] = 1.0 / np.maximum(counts[ts], 1)
    return z


def with_own_targets(cyc: Cycle, theta: Theta, z: np.ndarray) -> Cycle:
    """The cycle with its footprint targets taken from the points of ``z``."""
    ev = evaluate(cyc, theta, z, jacobian=False)
    pts = ev.ps.points[0, 0]
    return replace(cyc, targets=footprint_targets(cyc, pts))


def prepare_target(motion: Motion, *, units="auto", up="auto", mass_kg=DEFAULT_MASS_KG,
                   gravity=STANDARD_GRAVITY, n_samples=DEFAULT_SAMPLES,
                   n_coef=DEFAULT_COEFFICIENTS, shoe_stiffness=DEFAULT_SHOE_STIFFNESS,
                   shoe_damping=DEFAULT_SHOE_DAMPING, project: bool = True,
                   max_iter: int = 30, curvature: str = DEFAULT_CURVATURE):
    """The recorded cycle of ``motion`` as a feasible target: ``(CycleData, cycle with
    footprints, z_target, projection result or None)``."""
    u = resolve_units(motion, units, up)
    cd = extract_cycle(motion, u, mass_kg=float(mass_kg), gravity=float(gravity),
                       n_samples=n_samples, n_coef=n_coef, shoe_stiffness=shoe_stiffness,
                       shoe_damping=shoe_damping)
    theta0 = default_theta(cd.body.n_dofs)
    z = initial_z(cd)
    cyc = with_own_targets(cd.cycle, theta0, z)
    proj = None
    if project:
        proj = solve_forward(cyc, theta0, z, max_iter=max_iter, track=(z, TRACK_WEIGHT),
                             curvature=curvature)
        z = proj.z
    return cd, cyc, z, proj


def _check_skeleton(style: PhysicsStyle, body: Body, motion: Motion) -> None:
    names = tuple(motion.skeleton.names)
    if names != style.skeleton_joints:
        missing = [n for n in style.skeleton_joints if n not in names]
        extra = [n for n in names if n not in style.skeleton_joints]
        what = (f"missing {', '.join(missing[:4])}" if missing else
                f"extra {', '.join(extra[:4])}" if extra else "another joint order")
        n_style = len(style.skeleton_joints)
        raise MotionError(f"the style was learned on another skeleton ({n_style} joints: "
                          f"{', '.join(style.skeleton_joints[:4])}, ...); this clip's has "
                          f"{len(names)} ({what})")
    if body.skeleton_id != style.skeleton_id:
        raise MotionError(f"the style was learned on another skeleton: same joint names but "
                          f"other bone lengths (fingerprint {style.skeleton_id}, this clip's "
                          f"{body.skeleton_id})")
    if tuple(body.dof_names) != style.dof_names:
        raise MotionError("the style's DOFs do not match this skeleton's rotating joints")


def cycle_motion(body: Body, cyc: Cycle, z: np.ndarray, like: Motion, start_frame: float,
                 n_frames: int | None = None) -> Motion:
    """The cycle of ``z`` repeated over ``n_frames`` frames of ``like``'s rate (default
    ``like``'s length), in phase with ``like`` (frame ``f`` of the result is at the
    cycle phase of frame ``f`` of ``like``, the cycle starting at ``start_frame``)."""
    sk = like.skeleton
    T = like.n_frames if n_frames is None else int(n_frames)
    dt = like.frame_time
    coef = z[:cyc.n_coef_vars].reshape(cyc.n_coef, body.n_coords)
    t = np.arange(T) * dt - start_frame * dt
    c = cyc.coords(coef, np.mod(t, cyc.period))[0]
    cycles = np.floor(t / cyc.period)
    c[:, 0:3] += (cycles * cyc.period)[:, None] * cyc.drift
    rot = np.array(np.broadcast_to(like.rotations[0], (T,) + like.rotations.shape[1:]))
    tr = np.array(np.broadcast_to(like.translations[0], (T,) + like.translations.shape[1:]))
    ref_q = quat.from_matrix(body.reference)
    root = int(body.joints[0])
    for k, link in enumerate(body.actuated):
        j = int(body.joints[link])
        rot[:, j] = quat.mul(ref_q[link], quat_from_cayley(c[:, 6 + 3 * k:9 + 3 * k]))
    # the root's world transform under its (fixed) ancestors
    world_root = quat.mul(ref_q[0], quat_from_cayley(c[:, 3:6]))
    p = int(sk.parents[root])
    pos_file = c[:, 0:3] / body.units.metres_per_unit
    if p >= 0:
        wr, wp = forward(sk.parents, rot, tr)
        rot[:, root] = quat.inv_mul(wr[:, p], world_root)
        tr[:, root] = quat.mul_vec(quat.inv(wr[:, p]), pos_file - wp[:, p])
    else:
        rot[:, root] = world_root
        tr[:, root] = pos_file
    fixed = ~sk.animated_translation
    tr[:, fixed] = sk.offsets[fixed]
    return Motion(sk, quat.unroll(quat.normalize(rot), axis=0), tr, dt)


def _style_from(theta: Theta, body: Body, shoe_stiffness: float, shoe_damping: float,
                mass_kg: float) -> PhysicsStyle:
    return PhysicsStyle(body.dof_names, theta.stiffness_low, theta.stiffness_high,
                        theta.rest_angle, theta.damping, theta.muscle_weight,
                        float(shoe_stiffness), float(shoe_damping), float(mass_kg),
                        body.skeleton_id, body.skeleton_names, reference_quaternions(body))


def _r(x, digits: int = 9) -> float:
    return float(f"{float(x):.{digits}g}")


def learn_style(motion: Motion, *, units: str | float = "auto", up: str = "auto",
                mass_kg: float = DEFAULT_MASS_KG, max_iter: int = DEFAULT_LEARN_ITERATIONS,
                progress: Callable[[dict], None] | None = None,
                n_samples: int = DEFAULT_SAMPLES, n_coef: int = DEFAULT_COEFFICIENTS,
                shoe_stiffness: float = DEFAULT_SHOE_STIFFNESS,
                shoe_damping: float = DEFAULT_SHOE_DAMPING,
                gravity: float = STANDARD_GRAVITY,
                forward_iterations: int = DEFAULT_FORWARD_ITERATIONS,
                curvature: str = DEFAULT_CURVATURE,
                stiffness_starts: tuple[float, ...] = STIFFNESS_STARTS) -> LearnResult:
    """Learn a physics-based style from one cycle of ``motion``.

    Parameters
    ----------
    motion : Motion
        A cyclic clip with foot contacts (a walk or run of at least
        :data:`~.cycle.MIN_CYCLES` periods).
    units, up : str
        Length unit and up axis (``"auto"`` guesses).
    mass_kg : float
    max_iter : int
        Inverse-optimization iterations.
    progress : callable, optional
        Called with each iteration's ``{"iteration", "G", "step", ...}``.
    n_samples, n_coef : int
        Samples and control points per coordinate of the cycle.
    shoe_stiffness, shoe_damping : float
        The shoe of the model (N/m, N s/m per contact point): a constraint parameter,
        which ``G`` does not see (the effort does not depend on it), so it is given,
        not learned.
    forward_iterations : int
        Iteration cap of each forward solve (the projection of the recorded cycle and
        every ``X_S``).
    curvature : str
        The forward solves' model (:func:`.problem.solve_forward`).
    stiffness_starts : tuple of float
        Multiples of the default style's springs the stationarity fit starts from
        (:func:`.learn.initial_style`).

    Returns
    -------
    LearnResult
    """
    if not (np.isfinite(mass_kg) and mass_kg > 0):
        raise MotionError(f"body mass must be positive, got {mass_kg}")
    cd, cyc, z_target, proj = prepare_target(
        motion, units=units, up=up, mass_kg=mass_kg, gravity=gravity, n_samples=n_samples,
        n_coef=n_coef, shoe_stiffness=shoe_stiffness, shoe_damping=shoe_damping,
        max_iter=forward_iterations, curvature=curvature)
    body = cd.body
    inv = inverse_optimize(cyc, z_target, default_theta(body.n_dofs), max_iter=max_iter,
                           max_forward=forward_iterations, progress=progress,
                           curvature=curvature, starts=stiffness_starts)
    style = _style_from(inv.theta, body, shoe_stiffness, shoe_damping, mass_kg)
    out = cycle_motion(body, cyc, inv.forward.z, motion, cd.start_frame)
    target = cycle_motion(body, cyc, z_target, motion, cd.start_frame)
    rms = angle_rms_deg(out, target, body)
    report = {
        "method": "Liu, Hertzmann & Popovic 2005: nonlinear inverse optimization",
        "period_s": _r(cyc.period), "period": cd.period_note,
        "cycle_start_frame": _r(cd.start_frame), "samples": cyc.n_samples,
        "control_points": cyc.n_coef, "dofs": body.n_dofs,
        "parameters": 5 * body.n_dofs,
        "projection": None if proj is None else {
            "converged": proj.converged, "iterations": proj.iterations,
            "status": proj.status,
            "joint_angle_change_deg": _r(angle_rms_deg(
                cycle_motion(body, cyc, initial_z(cd), motion, cd.start_frame), target, body))},
        "G": _r(inv.G), "effort_target": _r(inv.effort_target),
        "effort_synthesized": _r(inv.forward.evaluation.effort),
        "G_relative": _r(inv.G / max(inv.effort_target, 1e-300)),
        "iterations": len(inv.history) - 1,
        "converged": inv.converged,
        "forward_converged": inv.forward.converged,
        "joint_angle_rms_deg": _r(rms),
    }
    return LearnResult(style, float(inv.G), bool(inv.converged), inv.history, out, report)


def angle_rms_deg(a: Motion, b: Motion, body: Body) -> float:
    """RMS over frames and actuated joints of the angle between two motions' local
    rotations, degrees."""
    joints = [int(body.joints[k]) for k in body.actuated]
    ang = quat.angle(a.rotations[:, joints], b.rotations[:, joints])
    return float(np.degrees(np.sqrt(np.mean(ang ** 2))))


def apply_edit(cyc: Cycle, edit: PhysicsEdit | None, body: Body) -> Cycle:
    """The constraints of ``cyc`` changed by ``edit`` (footprints, stride, slope,
    timing, shoe)."""
    if edit is None:
        return cyc
    up = body.up
    targets = cyc.targets.copy()
    drift = cyc.drift.copy()
    period = cyc.period
    horizontal = drift.copy()
    horizontal[up] = 0.0
    speed = float(np.linalg.norm(horizontal))
    direction = horizontal / speed if speed > 0 else np.eye(3)[(up + 1) % 3]
    centre = (targets[cyc.planted]).mean(axis=0) if cyc.planted.any() else np.zeros(3)
    if edit.stride is not None:
        s = float(edit.stride)
        along = (targets - centre) @ direction
        targets = targets + ((s - 1.0) * along)[..., None] * direction
        drift = drift + (s - 1.0) * horizontal
    if edit.slope_deg is not None:
        tan = np.tan(np.radians(edit.slope_deg))
        along = (targets - centre) @ direction
        targets[..., up] += tan * along
        drift[up] += tan * float(horizontal @ direction)
    if edit.footprints:
        for fp in edit.footprints:
            if fp.foot not in body.feet:
                raise MotionError(f"edit footprint foot {fp.foot!r} is not one of "
                                  f"{', '.join(body.feet)}")
            fi = body.feet.index(fp.foot)
            pts = [c for c, cp in enumerate(body.contacts) if cp.foot == fi]
            # np.any, not the method: ndarray.any's stub cannot tell a reduction of a
            # 2-D array along one axis (an array) from a scalar
            mask: NDArray[np.bool_] = np.any(cyc.planted[:, pts], axis=1)
            runs = planted_runs(mask)
            if not 0 <= fp.step < len(runs):
                raise MotionError(f"edit footprint step {fp.step} of foot {fp.foot!r}: the "
                                  f"cycle has {len(runs)} steps of that foot")
            run = runs[fp.step]
            sel = np.zeros(cyc.n_samples, dtype=bool)
            sel[run] = True
            wrapped = np.zeros(cyc.n_samples, dtype=bool)
            wrapped[run[run < run[0]]] = True
            cur = targets[sel][:, pts][cyc.planted[sel][:, pts]]
            old = cur.mean(axis=0) if cur.size else np.zeros(3)
            old_ground = cur[:, up].min() if cur.size else 0.0
            new = np.asarray(fp.position, dtype=np.float64)
            shift = new - old
            shift[up] = new[up] - old_ground
            for c in pts:
                targets[sel, c] += shift
    times = cyc.times
    if edit.timing is not None:
        period = period * float(edit.timing)
        drift = drift / float(edit.timing)
        times = times * float(edit.timing)
    return replace(cyc, targets=targets, drift=drift, period=period, times=times,
                   shoe_stiffness=float(edit.shoe_stiffness or cyc.shoe_stiffness))


def synthesize(style: PhysicsStyle, like: Motion, *, edit: PhysicsEdit | None = None,
               units: str | float = "auto", up: str = "auto",
               max_iter: int = DEFAULT_SYNTH_ITERATIONS, n_samples: int = DEFAULT_SAMPLES,
               n_coef: int = DEFAULT_COEFFICIENTS,
               gravity: float = STANDARD_GRAVITY,
               curvature: str = DEFAULT_CURVATURE) -> SynthResult:
    """A motion of ``style`` under ``like``'s constraints changed by ``edit``.

    Parameters
    ----------
    style : PhysicsStyle
    like : Motion
        Gives the skeleton (it must be the style's), the footprints, the timing, the
        cycle and the starting guess.
    edit : PhysicsEdit, optional
    units, up : str
    max_iter : int
        Forward (SQP) iterations.
    curvature : str
        The forward solve's model (:func:`.problem.solve_forward`).

    Returns
    -------
    SynthResult
        ``converged`` False when the forward optimization did not converge (the report
        says how far it got).
    """
    mass = float(edit.mass_kg) if edit is not None and edit.mass_kg else style.mass_kg
    u = resolve_units(like, units, up)
    names = tuple(like.skeleton.names)
    if names != style.skeleton_joints:
        # before any cycle work: the skeleton alone decides this
        from mocapcli.ops.physstyle.body import build_body
        _check_skeleton(style, build_body(like, u, mass_kg=mass, gravity=gravity), like)
    cd = extract_cycle(like, u, mass_kg=mass, gravity=float(gravity), n_samples=n_samples,
                       n_coef=n_coef, shoe_stiffness=style.shoe_stiffness,
                       shoe_damping=style.shoe_damping)
    from mocapcli.ops.physstyle.body import build_body
    frames = slice(int(cd.start_frame), int(np.ceil(cd.start_frame + cd.cycle.period
                                                      / like.frame_time)) + 1)
    body = build_body(like, u, mass_kg=mass, gravity=float(gravity), reference_frames=frames,
                      reference=style.reference or None)
    _check_skeleton(style, body, like)
    cyc0 = replace(cd.cycle, body=body)
    cd = replace(cd, body=body, cycle=cyc0,
                 coords=_recoordinate(cd, body, like))
    theta = theta_of(style)
    z0 = initial_z(cd)
    cyc = with_own_targets(cyc0, theta, z0)
    # a timing edit stretches the period: the same control points then describe the
    # same poses at the stretched times
    cyc = apply_edit(cyc, edit, body)
    fw = solve_forward(cyc, theta, z0, max_iter=max_iter, curvature=curvature)
    out = cycle_motion(body, cyc, fw.z, like, cd.start_frame,
                       n_frames=None if edit is None or edit.timing is None
                       else int(round(like.n_frames * float(edit.timing))))
    ev = fw.evaluation
    report = {
        "method": "Liu, Hertzmann & Popovic 2005: forward spacetime optimization",
        "converged": fw.converged, "status": fw.status, "iterations": fw.iterations,
        "effort": _r(ev.effort), "period_s": _r(cyc.period), "period": cd.period_note,
        "mass_kg": _r(mass), "shoe_stiffness": _r(cyc.shoe_stiffness),
        "residuals": {"max_scaled_equality": _r(float(np.abs(ev.eq).max(initial=0.0)))},
        "history": [dict(h) for h in fw.history],
    }
    return SynthResult(out, bool(fw.converged), report)


def _recoordinate(cd: CycleData, body: Body, like: Motion) -> np.ndarray:
    """The cycle's target coordinates about ``body``'s reference."""
    from mocapcli.ops.physstyle.cycle import cycle_coordinates
    from mocapcli.ops.timing import sample
    cyc = cd.cycle
    positions = cd.start_frame + cyc.times / like.frame_time
    rot, tr = sample(like, positions)
    return cycle_coordinates(body, like, rot, tr)
