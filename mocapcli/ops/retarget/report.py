"""The result of a retarget and its report.

The report gives the correspondence (rigs, map, unmapped joints), the scale, units
and flat-foot pitches, and, when plants or pins were held, the IK residuals, the
planted-foot skating of the source and the output, the largest plant error, the
smoothness near contact switches and the largest bone length change.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.kinematics import world_transforms
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import Units
from mocapcli.ops import ik
from mocapcli.ops.contacts import skating
from mocapcli.ops.retarget.correspondence import JointMap
from mocapcli.ops.retarget.options import Target
from mocapcli.ops.retarget.plants import Held
from mocapcli.ops.retarget.root import Placed
from mocapcli.ops.retarget.stance import Transfer

__all__ = ["RetargetResult", "angular_acceleration", "smoothness", "base_report", "unsolved",
           "solved"]

Array = NDArray[np.float64]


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


def base_report(motion: Motion, src: Motion, target: Target, jm: JointMap, pose: Transfer,
                placed: Placed, src_units: Units) -> dict:
    """What every retarget reports: timing, correspondence, scale, units, pitches."""
    s_pitch, t_pitch = pose.foot_pitch
    report: dict = {
        "frames": src.n_frames, "frame_time": target.frame_time,
        "resampled": src is not motion,
        "source_frames": motion.n_frames, "source_frame_time": motion.frame_time,
        "rigs": {"source": jm.rigs[0], "target": jm.rigs[1]},
        "mapped_joints": len(jm.pairs),
        "map": jm.names(src.skeleton, target.skeleton),
        "unmapped_source": list(jm.unmapped_source),
        "unmapped_target": list(jm.unmapped_target),
        "scale": placed.scale,
        "source_units": src_units.to_dict(), "target_units": target.units.to_dict(),
        "foot_pitch_deg": {"source": float(np.degrees(s_pitch)),
                           "target": float(np.degrees(t_pitch))},
    }
    if placed.translate is None:
        report["warning"] = ("the target has no position channels on or above its hips: "
                             "the root path cannot be transferred")
    return report


def unsolved(motion: Motion, report: dict, contacts: dict) -> RetargetResult:
    """The result when nothing is held by IK: ``motion`` as it is."""
    report["contacts"] = contacts
    report.update(_bone_report(motion, motion.skeleton))
    return RetargetResult(motion, report)


def solved(src: Motion, res: ik.IKResult, held: Held, jm: JointMap, target: Target,
           report: dict, src_units: Units, pins, lifted: Motion | None = None
           ) -> RetargetResult:
    """The result of the IK solve, with its contact, smoothness and bone reports.

    ``lifted`` is the output: the IK's motion with the feet lifted off the floor
    (:func:`~mocapcli.ops.retarget.plants.lift_feet`); contacts, skating and bones are
    reported on it. The smoothness ratio is the IK's (its motion, before the lift): it
    looks for pops of the solve, and a toe kept flat on the floor while the foot rolls
    over it bends as fast as the foot rolls, which a source with stiff toes (CMU) never
    does. The lift is reported on its own (``floor_lift``).
    """
    out = res.motion if lifted is None else lifted
    report["ik"] = res.report()
    report["contacts"] = held.info
    report.update(_contact_report(src, out, held.contacts, list(held.pairs), held.plants,
                                  src_units, target.units, pins))
    report.update(_smoothness_report(src, res.motion, held.contacts, jm, target.frame_time))
    report.update(_bone_report(out, target.skeleton))
    report["floor_lift"] = _lift_report(res.motion, out, held.floor, target.units)
    return RetargetResult(out, report, res, tuple(held.plants))


def _lift_report(before: Motion, after: Motion, floor: float | None, units: Units) -> dict:
    """The floor (metres, None without target frames), and how far and on how many frames
    :func:`~mocapcli.ops.retarget.plants.lift_feet` turned joints."""
    turn = quat.angle(after.rotations, before.rotations)
    return {"floor_m": None if floor is None else float(units.to_metres(floor)),
            "max_deg": float(np.degrees(turn.max(initial=0.0))),
            "frames": int(np.count_nonzero(turn.max(axis=1, initial=0.0) > 1e-9))}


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
    fixed = ~np.asarray(tgt.animated_translation.any(axis=1), dtype=bool)
    fixed[0] = False
    idx = np.flatnonzero(fixed)
    if idx.size == 0:
        return {"max_bone_length_change": 0.0}
    L = np.linalg.norm(pos[:, idx] - pos[:, tgt.parents[idx]], axis=-1)
    return {"max_bone_length_change": float(np.abs(L - tgt.bone_lengths[idx]).max())}
