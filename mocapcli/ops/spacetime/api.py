"""The ``spacetime-edit`` operation: simplify, fit, edit, reconstruct, report.

The Examples sections run as doctests (``tests/test_doctests.py``), on the standing
broad jump of :mod:`mocapcli.samples` (193 frames at 60 fps, one 0.37 s flight); the
edit takes about a second.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, SupportsFloat

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.kinematics import (
    DEFAULT_MASS_KG,
    MassModel,
    centre_of_mass,
    mass_model,
    world_positions,
)
from mocapcli.core.motion import Motion
from mocapcli.core.units import Units, resolve_units
from mocapcli.errors import CheckFailed, MotionError
from mocapcli.ops.spacetime.edit import EditPlan, plan_edit, resolve_contacts, solve_edit
from mocapcli.ops.spacetime.fit import (
    DEFAULT_KNOT_SPACING,
    ComSolution,
    Fit,
    angular_drift,
    com_residuals,
    fit,
    flight_parabola,
)
from mocapcli.ops.spacetime.model import (
    DEFAULT_CONTACT_HEIGHT,
    DEFAULT_CONTACT_SPEED,
    Character,
    angular_momentum,
    build_character,
    find_feet,
)
from mocapcli.ops.spacetime.reconstruct import (
    BodyResult,
    Targets,
    handle_targets,
    refine_body,
    solve_body,
)
from mocapcli.ops.spacetime.spec import EditSpec, edit_error, parse_edit

__all__ = ["SpacetimeResult", "spacetime_edit", "list_contacts", "DEFAULT_MAX_ITER",
           "COM_TOLERANCE", "FOOT_TOLERANCE"]

#: Outer (sequential linearization) iterations of the fit and of the edit.
DEFAULT_MAX_ITER = 20
#: The reconstruction has converged when the full-body COM is this close to its target
#: on every frame (m)...
COM_TOLERANCE = 0.005
#: ...and every planted foot point this close to its footprint target (m).
FOOT_TOLERANCE = 0.001
#: The whole-body IK refines a reconstruction whose errors exceed this fraction of the
#: tolerances.
REFINE_FRACTION = 0.2
#: Rounds of re-solving the edit with the posed hips' offsets (see spacetime_edit).
RECONCILE_ROUNDS = 3


@dataclass(frozen=True, eq=False)
class SpacetimeResult:
    """What :func:`spacetime_edit` returns: the edited motion and a JSON-able report.

    ``converged`` is False when the fit, the edit or the reconstruction did not meet
    its tolerances; ``problems`` says which (the CLI then exits with status 1).
    """

    motion: Motion
    converged: bool
    problems: tuple[str, ...]
    report: dict
    character: Character
    fit: Fit
    plan: EditPlan
    edited: ComSolution
    targets: Targets
    body: BodyResult


def _character(motion: Motion, units: Units, spec: EditSpec, total_mass: float,
               contact_height: float, contact_speed: float) -> Character:
    feet = find_feet(motion.skeleton, units)
    contacts = resolve_contacts(spec, feet, motion.n_frames)
    return build_character(motion, units, total_mass=total_mass, contacts=contacts,
                           contact_height=contact_height, contact_speed=contact_speed)


def list_contacts(motion: Motion, *, units: str | float = "auto", up: str = "auto",
                  mass: float = DEFAULT_MASS_KG, edit: Any = None,
                  contact_height: float = DEFAULT_CONTACT_HEIGHT,
                  contact_speed: float = DEFAULT_CONTACT_SPEED) -> dict:
    """The footprints and phases an edit can refer to (indices as edits use them).

    ``edit`` may give ``contacts`` (stance intervals) to use instead of detection.

    Examples
    --------
    The jump: both feet planted, a flight, both feet planted again.

    >>> from mocapcli.ops.spacetime import list_contacts
    >>> from mocapcli.samples import jump
    >>> contacts = list_contacts(jump())
    >>> contacts["frames"], [f["name"] for f in contacts["feet"]]
    (193, ['LeftFoot', 'RightFoot'])
    >>> [(p["index"], p["kind"], p["footprints"]) for p in contacts["phases"]]
    [(0, 'stance', [0, 1]), (1, 'flight', []), (2, 'stance', [2, 3])]
    >>> [(f["foot"], f["start_frame"], f["end_frame"]) for f in contacts["footprints"]]
    [('LeftFoot', 0, 78), ('RightFoot', 0, 78), ('LeftFoot', 101, 192), ('RightFoot', 101, 192)]
    >>> round(contacts["phases"][1]["duration_s"], 3)
    0.367
    """
    spec = edit if isinstance(edit, EditSpec) else parse_edit(edit)
    u = resolve_units(motion, units, up)
    ch = _character(motion, u, spec, mass, contact_height, contact_speed)
    out = {"units": u.to_dict(), "frames": motion.n_frames, "frame_time": motion.frame_time,
           "feet": [{"name": f.name, "side": f.side} for f in ch.feet],
           "floor_m": ch.floor}
    out.update(ch.contacts_report())
    return out


def _locked(motion: Motion, spec: EditSpec, ch: Character) -> tuple[Motion, int | None]:
    if spec.locked_joint is None:
        return motion, None
    sk = motion.skeleton
    if not sk.has_joint(spec.locked_joint):
        raise edit_error("edit.locked_joint", f"unknown joint {spec.locked_joint!r} (joints: "
                        f"{', '.join(n for n, e in zip(sk.names, sk.end_sites) if not e)})")
    j = sk.joint_index(spec.locked_joint)
    if j == 0:
        raise edit_error("edit.locked_joint", "the root cannot be locked")
    if any(j == f.hip for f in ch.feet):
        raise edit_error("edit.locked_joint", f"{spec.locked_joint!r} is a hip; a locked hip "
                        "cannot carry its foot to the footprints (lock the knee instead)")
    rot = np.array(motion.rotations)
    q = quat.average(rot[:, j]) if spec.locked_angle == "mean" else np.array([1.0, 0, 0, 0])
    rot[:, j] = q
    return motion.replace(rotations=rot), j


def _longer_legs(motion: Motion, ch: Character, scale: float) -> tuple[Motion, NDArray]:
    """The motion on a skeleton whose thighs and shanks are ``scale`` times longer,
    its root raised so the planted feet stay near the floor; and the resulting
    typical COM offset (metres)."""
    sk = motion.skeleton
    offsets = np.array(sk.offsets)
    tr = np.array(motion.translations)
    for f in ch.feet:
        for j in (f.knee, f.ankle):
            offsets[j] *= scale
            tr[:, j] *= scale
    up = ch.up
    planted = np.zeros((motion.n_frames, len(ch.feet)), dtype=bool)
    for fp in ch.footprints:
        planted[fp.start:fp.end, fp.foot] = True
    leg = ch.hips[..., up] - ch.foot_points[:, :, 0, up]
    rise = float(np.median(leg[planted])) if planted.any() else float(np.median(leg))
    tr[:, 0, up] += (scale - 1.0) * rise / ch.units.metres_per_unit
    new_sk = sk.with_offsets(offsets)
    m = Motion(new_sk, motion.rotations, tr, motion.frame_time)
    model = mass_model(new_sk, total_mass=ch.model.total_mass)
    com = centre_of_mass(world_positions(m) * ch.units.metres_per_unit, model)
    return m, np.median(com - ch.com, axis=0)


def spacetime_edit(motion: Motion, edit: Any = None, *, units: str | float = "auto",
                   up: str = "auto", mass: float = DEFAULT_MASS_KG,
                   max_iter: int = DEFAULT_MAX_ITER,
                   knot_spacing: float = DEFAULT_KNOT_SPACING,
                   contact_height: float = DEFAULT_CONTACT_HEIGHT,
                   contact_speed: float = DEFAULT_CONTACT_SPEED,
                   strict: bool = True,
                   progress: Callable[[int, int], None] | None = None) -> SpacetimeResult:
    """Physically based motion transformation (Popovic & Witkin 1999).

    Builds the centroidal character of ``motion`` (:mod:`.model`), fits the spacetime
    problem that reproduces it (:mod:`.fit`), applies the edit and re-solves
    (:mod:`.edit`), and maps the change back onto the full body (:mod:`.reconstruct`).

    Parameters
    ----------
    motion : Motion
    edit : mapping or EditSpec, optional
        The edit (see :mod:`mocapcli.ops.spacetime.spec`); None or ``{}`` reproduces the
        input.
    units, up : str
        Length unit and up axis of the file (``"auto"`` guesses).
    mass : float
        Body mass (kg): scales forces in the report, not the motion.
    max_iter : int
        Cap on the outer iterations of the fit's and the edit's solvers.
    knot_spacing : float
        Target span of the COM spline (s).
    contact_height, contact_speed : float
        Foot contact thresholds (m, m/s).
    strict : bool
        Raise :class:`~mocapcli.errors.CheckFailed` (naming the problems, the report
        attached) when a solver did not converge or a tolerance was missed; with
        False the result says so in ``converged`` and ``problems`` instead.
    progress : callable(done, total), optional

    Returns
    -------
    SpacetimeResult

    Examples
    --------
    The jump of :mod:`mocapcli.samples` on the Moon: leaving the ground as it did, the
    body flies for 1.9 s instead of 0.37 s, on a parabola under 1.62 m/s^2:

    >>> from mocapcli.ops.spacetime import spacetime_edit
    >>> from mocapcli.samples import jump
    >>> clip = jump()
    >>> result = spacetime_edit(clip, {"gravity": 1.62})
    >>> result.converged, result.problems
    (True, ())
    >>> clip.n_frames, result.motion.n_frames
    (193, 286)
    >>> flight = result.report["output"]["flights"][0]
    >>> round(flight["duration_s"], 2), [round(a, 2) + 0.0 for a in flight["acceleration_m_s2"]]
    (1.93, [0.0, -1.62, 0.0])
    >>> result.report["output"]["stance_foot_error_m"] < 1e-3     # planted feet stay put
    True
    """
    spec = edit if isinstance(edit, EditSpec) else parse_edit(edit)
    if not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
        raise MotionError(f"max_iter must be a positive integer, got {max_iter!r}")
    if not (np.isfinite(knot_spacing) and knot_spacing > 0):
        raise MotionError(f"knot spacing must be positive, got {knot_spacing}")
    u = resolve_units(motion, units, up)
    ch = _character(motion, u, spec, mass, contact_height, contact_speed)
    total = 3

    def step(k: int) -> None:
        if progress is not None:
            progress(k, total)

    step(0)
    fitted = fit(ch, gravity=spec.input_gravity, knot_spacing=knot_spacing, max_iter=max_iter)
    step(1)
    base_motion, locked = _locked(motion, spec, ch)
    offset = None
    model_out: MassModel = ch.model
    if spec.leg_scale != 1.0:
        base_motion, offset = _longer_legs(base_motion, ch, spec.leg_scale)
        model_out = mass_model(base_motion.skeleton, total_mass=ch.model.total_mass)
    plan = plan_edit(fitted, spec, base_motion=base_motion if base_motion is not motion else None,
                     kinematic_offset=offset, locked_joint=locked, leg_scale=spec.leg_scale)
    edited = solve_edit(plan, max_iter=max_iter)
    if spec.mass_scale > 1.0 and not edited.converged:
        plan = dataclasses.replace(plan, notes=plan.notes + (
            f"mass_scale {spec.mass_scale:g}: with the same strength (no stance pushing "
            "harder than the fit did there) the stances cannot carry the heavier body",))
    step(2)
    targets = handle_targets(plan, edited)
    body = solve_body(plan.base.motion, ch.feet, model_out, u.metres_per_unit, targets.com,
                      targets.feet, targets.foot_rotations, locked=locked,
                      planted=targets.planted)
    # The model carries each hip at the base pose's offset from the COM; once the legs
    # are posed, that offset is a little different. Where planted legs then keep the
    # COM from its target, solve again with the posed offsets (they settle in a round
    # or two).
    for _ in range(RECONCILE_ROUNDS if edited.converged else 0):
        if body.com_error.max() <= COM_TOLERANCE:
            break
        pos = world_positions(body.motion) * u.metres_per_unit
        offsets = pos[:, [f.hip for f in ch.feet]] - centre_of_mass(pos, model_out)[:, None]
        edited = solve_edit(plan, max_iter=max_iter, offsets=offsets)
        targets = handle_targets(plan, edited)
        retry = solve_body(plan.base.motion, ch.feet, model_out, u.metres_per_unit,
                           targets.com, targets.feet, targets.foot_rotations, locked=locked,
                           planted=targets.planted)
        if retry.com_error.max() >= body.com_error.max():
            break
        body = retry
    # What the root and the legs cannot do, the whole body may (ops.ik).
    com_tol = COM_TOLERANCE
    planted_err = body.foot_error[targets.planted].max() if targets.planted.any() else 0.0
    if edited.converged and (body.com_error.max() > com_tol * REFINE_FRACTION
                             or planted_err > FOOT_TOLERANCE * REFINE_FRACTION):
        body = refine_body(body, plan.base.motion, ch.feet, model_out, u.metres_per_unit,
                           targets.com, targets.feet, targets.foot_rotations, targets.planted,
                           locked=locked)
    step(3)
    if spec.mass_scale != 1.0:
        model_out = dataclasses.replace(model_out,
                                        total_mass=model_out.total_mass * spec.mass_scale)
    report, problems = _report(ch, fitted, plan, edited, targets, body, model_out)
    if strict and problems:
        raise CheckFailed("spacetime-edit did not converge: " + "; ".join(problems),
                          report=report)
    return SpacetimeResult(body.motion, not problems, tuple(problems), report, ch, fitted,
                           plan, edited, targets, body)


# ---------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------

def _r(x: SupportsFloat, digits: int = 9) -> float:
    return float(round(float(x), digits))


def _output_metrics(ch: Character, plan: EditPlan, targets: Targets, body: BodyResult,
                    model: MassModel) -> dict:
    out_motion = body.motion
    mpu = ch.units.metres_per_unit
    pos = world_positions(out_motion) * mpu
    com = centre_of_mass(pos, model)
    t = plan.times
    up = ch.up
    L = angular_momentum(pos, model, out_motion.frame_time)
    flights = []
    for i, p in enumerate(ch.phases):
        if p.kind != "flight":
            continue
        a, b = plan.timing.new[i], plan.timing.new[i + 1]
        sel = (t >= a - 1e-9) & (t <= b + 1e-9)
        entry: dict = {"phase": i, "start_s": _r(a, 6), "end_s": _r(b, 6),
                       "duration_s": _r(b - a, 6), "frames": int(sel.sum()),
                       "resynthesized": bool(plan.exact_flight[i])}
        if sel.sum() >= 4:
            acc, rms = flight_parabola(t[sel], com[sel])
            entry["acceleration_m_s2"] = [_r(v) for v in acc]
            entry["vertical_error"] = _r(-acc[up] / plan.gravity - 1.0)
            entry["parabola_rms_m"] = _r(rms)
            entry["apex_height_m"] = _r(com[sel, up].max() - ch.floor, 6)
            entry["angular_momentum_drift"] = _r(angular_drift(L[sel], ch))
        flights.append(entry)
    pts = np.stack([pos[:, list(f.points)] for f in ch.feet], axis=1)
    planted = targets.planted
    err = np.linalg.norm(pts - targets.feet, axis=-1)            # (N, F, 3)
    stance_err = float(err[planted].max()) if planted.any() else 0.0
    prints = []
    for k, fp in enumerate(ch.footprints):
        sel = targets.footprint[:, fp.foot] == k
        move = plan.moves[k]
        entry = {"index": k, "foot": ch.feet[fp.foot].name,
                 "target_m": [_r(v, 6) for v in move.position],
                 "moved_m": _r(np.linalg.norm(move.position - fp.position), 6)}
        if sel.any():
            plant = pts[sel, fp.foot, :2].mean(axis=(0, 1))
            want = targets.feet[sel, fp.foot, :2].mean(axis=(0, 1))
            d = plant - want
            d[up] = 0.0
            entry["error_m"] = _r(np.linalg.norm(d))
            entry["drift_m"] = _r(err[sel, fp.foot].max())
            entry["output_frames"] = [int(np.flatnonzero(sel)[0]), int(np.flatnonzero(sel)[-1])]
        prints.append(entry)
    obstacles = []
    for ob in plan.spec.obstacles:
        t0 = float(plan.timing.to_new(ob.time))
        t1 = float(plan.timing.to_new(ob.time if ob.until is None else ob.until))
        sel = (t >= t0 - 0.5 * out_motion.frame_time) & (t <= t1 + 0.5 * out_motion.frame_time)
        if ob.handle.lower() == "com":
            height = com[sel, up] - ch.floor
        else:
            f = next(i for i, ft in enumerate(ch.feet) if ob.handle.lower() in
                     (ft.name.lower(), ft.side, f"{ft.side}_foot"))
            height = pos[sel][:, list(ch.feet[f].points), up].min(axis=1) - ch.floor
        low = float(height.min()) if height.size else float("nan")
        obstacles.append({"handle": ob.handle, "input_time_s": ob.time,
                          "output_time_s": _r(t0, 6), "min_height_m": ob.min_height,
                          "lowest_m": _r(low), "cleared": bool(low >= ob.min_height - 1e-4)})
    floor = np.percentile(ch.foot_points[..., up], 5, axis=(0, 1))
    return {
        "obstacles": obstacles,
        "frames": int(out_motion.n_frames),
        "duration_s": _r(out_motion.duration, 6),
        "flights": flights,
        "stance_foot_error_m": _r(stance_err),
        "footprints": prints,
        "com_error_max_m": _r(body.com_error.max()),
        "com_error_rms_m": _r(np.sqrt(np.mean(body.com_error ** 2))),
        "swing_foot_error_max_m": _r(err[~planted].max()) if (~planted).any() else 0.0,
        "min_foot_height_m": _r((pts[..., up] - floor).min()),
        "ik_iterations": body.iterations,
        "ik_solver": body.solver,
        "ik_refine_iterations": body.ik_iterations,
    }


def _report(ch: Character, fitted: Fit, plan: EditPlan, edited: ComSolution, targets: Targets,
            body: BodyResult, model: MassModel) -> tuple[dict, list[str]]:
    sk = body.motion.skeleton
    spec = plan.spec
    mm = model.to_dict(sk)
    mm["inertia_about_com_kg_m2"] = [[_r(v, 6) for v in row] for row in ch.inertia]
    mm["note"] = ("point masses at 'com_ratio' of the way from 'from' to 'to' (joint world "
                  "positions); the COM is their mass-weighted mean")
    edit_res = com_residuals(edited, frame_time=ch.frame_time)
    output = _output_metrics(ch, plan, targets, body, model)
    problems = []
    if not fitted.solution.converged:
        problems.append(f"fit: {fitted.solution.status}")
    if not edited.converged:
        problems.append(f"edit: {edited.status}")
        problems.extend(f"edit: {n}" for n in plan.notes if n.startswith("mass_scale"))
    com_tol = COM_TOLERANCE
    output["com_tolerance_m"] = com_tol
    if output["com_error_max_m"] > com_tol:
        problems.append(f"reconstruction: COM {output['com_error_max_m'] * 100:.3g} cm from "
                        f"its target (tolerance {com_tol * 100:g} cm)")
    if output["stance_foot_error_m"] > FOOT_TOLERANCE:
        problems.append(f"reconstruction: a planted foot {output['stance_foot_error_m'] * 1000:.3g}"
                        f" mm from its footprint (tolerance {FOOT_TOLERANCE * 1000:g} mm)")
    for ob in output["obstacles"]:
        if not ob["cleared"]:
            problems.append(f"reconstruction: {ob['handle']} only {ob['lowest_m']:.3f} m high "
                            f"at {ob['input_time_s']:g} s (obstacle {ob['min_height_m']:g} m)")
    for key, tol in (("friction_cone_violation_N", 1e-3), ("unilateral_violation_N", 1e-3),
                     ("reach_violation_m", 1e-4), ("obstacle_violation_m", 1e-4)):
        if edit_res[key] > tol:
            problems.append(f"edit: {key} = {edit_res[key]:.3g}")
    report = {
        "units": ch.units.to_dict(),
        "gravity_m_s2": {"input": spec.input_gravity, "output": plan.gravity},
        "friction": plan.friction,
        "floor_m": _r(ch.floor),
        "mass_model": mm,
        "contacts": ch.contacts_report(),
        "fit": _clean(fitted.residuals),
        "edit": {
            "spec": spec.to_dict(),
            "timing": plan.timing.to_dict(),
            "solver": {"converged": edited.converged, "status": edited.status,
                       "qp_iterations": edited.qp_iterations,
                       "sqp_iterations": edited.sqp_iterations,
                       "control_points": int(edited.spline.n_coef)},
            "residuals": _clean(edit_res),
            "notes": list(plan.notes),
        },
        "output": output,
        "converged": not problems,
        "problems": problems,
    }
    return report, problems


def _clean(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _clean(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_clean(v) for v in d]
    if isinstance(d, (float, np.floating)):
        return _r(d)
    if isinstance(d, np.integer):
        return int(d)
    if isinstance(d, np.bool_):
        return bool(d)
    return d
