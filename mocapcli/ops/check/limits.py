"""Joint limits: angles beyond the human range of motion, and hyperextension.

Angles are measured between bones, from world joint positions, so they do not depend
on a rig's local axes or rotation orders:

* **knee flexion**: the angle between thigh (hip -> knee) and shank (knee -> ankle),
  positive when the knee turns the shank the other way than the ankle turns the foot
  (the foot points forward of the shank at any knee angle), negative when the same way
  (hyperextension). Where the foot points within 30 degrees of the shank's line, and
  for knees without a toe joint, the knee is signed as elbows are;
* **elbow flexion**: the angle between upper arm and forearm. An elbow bends one way;
  which way is taken from the clip (the bend direction, in the upper arm's own frame,
  that carries most of the clip's bending), and bending the other way is
  hyperextension;
* **hip flexion**: the thigh's angle from the trunk's downward axis (chest -> hips),
  which flexion, abduction and their combination all raise;

Ankles, shoulders, wrists and the spine are not measured: their neutral angle depends on
how a rig's rest pose places the foot and hand (a Bandai rest foot is not a CMU one),
and ball joints need anatomical axes that BVH does not state.

The ranges are the American Academy of Orthopaedic Surgeons' averages (AAOS 1965,
"Joint Motion: Method of Measuring and Recording", Chicago; tabulated in Greene &
Heckman 1994, "The Clinical Measurement of Joint Motion", AAOS):
:data:`HUMAN_RANGES`. The ``joint_limits`` measure is the largest angle beyond a range
(degrees); ``hyperextension`` the largest knee or elbow extension past straight.
The threshold of each says how far beyond is tolerated: captured joint centres are
estimates, a few degrees off.

**Skeleton limits.** Given per-DOF limits (:class:`~mocapcli.core.limits.DofLimit`,
an ASF file's ``limits``), ``joint_limits`` measures those instead of the human table:
for each limited DOF, its angle (the joint's local rotation decomposed into Euler
angles in the DOF's own order and frame, which gives back an AMC's values:
:meth:`~mocapcli.core.limits.JointLimits.angles`) beyond ``[least, most]``, degrees.
The ranges still come from :func:`range_table`, the one place they are looked up.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.limits import DofLimit, JointLimits, limits_on
from mocapcli.core.rig import Rig
from mocapcli.ops.check.measure import Clip, Measurement, frame_ranges, not_applicable

__all__ = ["JointRange", "HUMAN_RANGES", "range_table", "joint_angles", "joint_limits",
           "dof_limits", "dof_key", "hyperextension"]


@dataclass(frozen=True)
class JointRange:
    """The range of one measured angle (degrees): ``least`` to ``most``."""

    angle: str
    least: float
    most: float
    source: str


#: A knee or elbow bent backwards further than this (deg) is a misread sign: the
#: largest hyperextensions measured are ~20-25 degrees (Ehlers-Danlos patients).
MOST_HYPEREXTENSION = 45.0

_AAOS = "AAOS 1965"
#: Built-in human ranges of motion (degrees), AAOS 1965 averages. Extension limits of
#: knee and elbow (0: straight) are the hyperextension measure's, not listed here.
HUMAN_RANGES = {r.angle: r for r in (
    JointRange("knee_flexion", 0.0, 135.0, _AAOS),
    JointRange("elbow_flexion", 0.0, 150.0, _AAOS),
    JointRange("hip_flexion", 0.0, 120.0, _AAOS),
)}


#: Where skeleton limits come from, as the report names it.
_SKELETON = "skeleton limits (ASF)"


def dof_key(joint: str, dof: str) -> str:
    """The name of a limited DOF's angle in the report: ``<dof>:<joint>`` (``rx:ltibia``)."""
    return f"{dof}:{joint}"


def range_table(clip: Clip, limits: Sequence[JointLimits] = ()) -> dict[str, JointRange]:
    """The ranges that apply to ``clip``: with skeleton limits, one per limited DOF
    (keyed by :func:`dof_key`, degrees, infinite where the file says ``inf``), else the
    built-in human table (keyed by angle)."""
    if not limits:
        return dict(HUMAN_RANGES)
    return {dof_key(g.joint, d): JointRange(dof_key(g.joint, d), float(np.degrees(lo)),
                                            float(np.degrees(hi)), _SKELETON)
            for g in limits for d, (lo, hi) in zip(g.dofs, g.bounds)}


#: The foot's direction signs the knee where it is at least 30 degrees off the shank's
#: line (sin 30 = 0.5); closer, the turn's sense is lost in noise.
_CLEAR_TURN = 0.5


def _unit(v: NDArray) -> NDArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _bend(a: NDArray, b: NDArray) -> NDArray:
    """(T,) angle (deg) between directions ``a`` and ``b`` (T, 3)."""
    c = np.einsum("ti,ti->t", _unit(a), _unit(b))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _sign_by_toe(thigh: NDArray, shank: NDArray, foot: NDArray) -> NDArray:
    """+1 where the knee bends the shank back: the thigh -> shank turn has the opposite
    sense of the shank -> foot turn (the foot points forward of the shank at any
    flexion); hyperextension turns the shank the foot's way."""
    knee_turn = np.cross(thigh, shank)
    ankle_turn = np.cross(shank, foot)
    return np.where(np.einsum("ti,ti->t", knee_turn, ankle_turn) > 0, -1.0, 1.0)


def _sign_by_habit(upper_rot: NDArray, upper: NDArray, lower: NDArray) -> NDArray:
    """+1 where the bend's direction, in the upper bone's frame, agrees with the
    direction that carries most of the clip's bending."""
    normal = np.cross(upper, lower)                          # length ~ sin(bend)
    local = quat.mul_vec(quat.inv(upper_rot), normal)
    habit = local.sum(axis=0)
    return np.where(local @ habit < 0, -1.0, 1.0)


def _plausible(sign: NDArray, bend: NDArray) -> NDArray:
    """The sign, except that a backward bend beyond :data:`MOST_HYPEREXTENSION` is
    taken as flexion: no knee or elbow bends that far the wrong way, so the sign was
    misread."""
    return np.where((sign < 0) & (bend > MOST_HYPEREXTENSION), 1.0, sign)


def joint_angles(clip: Clip) -> dict[str, NDArray]:
    """Signed angles (deg, ``(T,)``) named ``<angle>:<joint>`` (``knee_flexion:LeftLeg``)."""
    sk = clip.motion.skeleton
    rig = Rig.from_skeleton(sk)
    P, R = clip.positions, clip.world_rotations
    out: dict[str, NDArray] = {}
    hips, chest = rig.roles.get("Hips"), rig.roles.get("Chest")
    for foot in rig.feet:
        if foot.knee is None or foot.hip is None:
            continue
        thigh = P[:, foot.knee] - P[:, foot.hip]
        shank = P[:, foot.ankle] - P[:, foot.knee]
        bend = _bend(thigh, shank)
        sign = _sign_by_habit(R[:, foot.hip], thigh, shank)
        if foot.toe is not None:
            toe = P[:, foot.toe] - P[:, foot.ankle]
            # A foot pointed along the shank (a sprinter's swing) shows no turn.
            clear = np.linalg.norm(np.cross(_unit(shank), _unit(toe)), axis=-1) > _CLEAR_TURN
            sign = np.where(clear, _sign_by_toe(thigh, shank, toe), sign)
        out[f"knee_flexion:{sk.names[foot.knee]}"] = _plausible(sign, bend) * bend
        if hips is not None and chest is not None:
            down = P[:, hips] - P[:, chest]
            out[f"hip_flexion:{sk.names[foot.hip]}"] = _bend(down, thigh)
    for side in ("Left", "Right"):
        upper, lower, hand = (rig.roles.get(side + r) for r in ("UpperArm", "LowerArm", "Hand"))
        if upper is None or lower is None or hand is None:
            continue
        a = P[:, lower] - P[:, upper]
        b = P[:, hand] - P[:, lower]
        bend = _bend(a, b)
        out[f"elbow_flexion:{sk.names[lower]}"] = \
            _plausible(_sign_by_habit(R[:, upper], a, b), bend) * bend
    return out


def _finite(x: float) -> float | None:
    return x if np.isfinite(x) else None


def dof_limits(clip: Clip, limit: float, limits: Sequence[DofLimit]) -> Measurement:
    """``joint_limits`` against skeleton limits: the largest angle (deg) of a limited DOF
    beyond its ``[least, most]`` (see the module docstring for the angle)."""
    grouped = limits_on(clip.motion.skeleton.names, limits)
    table = range_table(clip, grouped)
    sk = clip.motion.skeleton
    T = clip.motion.n_frames
    over = np.zeros(T, dtype=bool)
    worst, where = 0.0, ""
    seen: dict[str, list[float]] = {}
    for g in grouped:
        angles = np.degrees(g.angles(clip.motion.rotations[:, sk.joint_index(g.joint)]))
        for k, dof in enumerate(g.dofs):
            key = dof_key(g.joint, dof)
            r = table[key]
            beyond = np.maximum(angles[:, k] - r.most, r.least - angles[:, k])
            over |= beyond > limit
            t = int(beyond.argmax())
            seen[key] = [float(angles[:, k].min()), float(angles[:, k].max())]
            if beyond[t] > worst:
                worst = float(beyond[t])
                where = (f"{g.joint} {dof} {angles[t, k]:.1f} deg (limits {r.least:g} to "
                         f"{r.most:g}) at frame {t}")
    ranges = {k: [_finite(r.least), _finite(r.most), r.source] for k, r in table.items()}
    return Measurement("joint_limits", worst, limit, frame_ranges(over), where,
                       {"angle_range_deg": seen, "ranges_deg": ranges})


def joint_limits(clip: Clip, limit: float, angles: dict[str, NDArray] | None = None,
                 limits: Sequence[DofLimit] = ()) -> Measurement:
    """``joint_limits``: the largest angle (deg) beyond :func:`range_table`'s ranges:
    the skeleton's ``limits`` when given (:func:`dof_limits`), else the human table."""
    if limits:
        return dof_limits(clip, limit, limits)
    angles = joint_angles(clip) if angles is None else angles
    if not angles:
        return not_applicable("joint_limits", limit, "no knees, elbows or hips found by name")
    table = range_table(clip)
    T = clip.motion.n_frames
    worst, where = 0.0, ""
    over = np.zeros(T, dtype=bool)
    largest: dict[str, list[float]] = {}
    for key, angle in angles.items():
        kind, joint = key.split(":", 1)
        r = table[kind]
        beyond = np.maximum(angle - r.most, r.least - angle)
        if kind in ("knee_flexion", "elbow_flexion"):
            beyond = angle - r.most          # below 0 is hyperextension, measured apart
        over |= beyond > limit
        t = int(beyond.argmax())
        largest[key] = [float(angle.min()), float(angle.max())]
        if beyond[t] > worst:
            worst = float(beyond[t])
            where = f"{joint} {kind.replace('_', ' ')} {angle[t]:.1f} deg at frame {t}"
    ranges = {k: [r.least, r.most, r.source] for k, r in table.items()}
    return Measurement("joint_limits", worst, limit, frame_ranges(over), where,
                       {"angle_range_deg": largest, "ranges_deg": ranges})


def hyperextension(clip: Clip, limit: float, angles: dict[str, NDArray] | None = None,
                   ) -> Measurement:
    """``hyperextension``: the largest knee or elbow extension past straight (deg)."""
    angles = joint_angles(clip) if angles is None else angles
    hinges = {k: v for k, v in angles.items()
              if k.startswith(("knee_flexion:", "elbow_flexion:"))}
    if not hinges:
        return not_applicable("hyperextension", limit, "no knees or elbows found by name")
    T = clip.motion.n_frames
    over = np.zeros(T, dtype=bool)
    worst, where = 0.0, ""
    for key, angle in hinges.items():
        back = -angle
        over |= back > limit
        t = int(back.argmax())
        if back[t] > worst:
            worst = float(back[t])
            where = f"{key.split(':', 1)[1]} at frame {t}"
    return Measurement("hyperextension", worst, limit, frame_ranges(over), where)
