"""Steady gaits (walking and running): the style parameters, the curves shared by every
gait, and the clip they make.

Legs are posed by analytic two-bone IK (:mod:`mocapcli.samples.body`) from designed
ankle trajectories: a planted foot rolls over its rockers (:mod:`mocapcli.samples.feet`)
on a fixed footprint, and a swing foot goes from the toe-off state to the next heel
strike, leaving and meeting the floor steeply, never skimming along it. Gait curves are
periodic in the gait phase, so cycle boundaries are seamless.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.samples.body import Leg, upper_body
from mocapcli.samples.conventions import DEG, FPS, Y, Z
from mocapcli.samples.curves import Keys, bump, hermite, quintic, smoothstep
from mocapcli.samples.feet import Foot, check_feet, foot_rotation, rot2_accel, to_world
from mocapcli.samples.rotations import rx, ry, rz
from mocapcli.samples.skeleton import human_skeleton


@dataclass(frozen=True)
class GaitStyle:
    """Parameters of a straight, steady gait. Angles in degrees, lengths in cm.

    Phases are fractions of the gait cycle, counted for each foot from its heel
    strike: ``foot_flat`` (heel rocker ends), ``heel_off`` (ball rocker starts),
    ``toe_pivot`` (the toe tip takes over) and ``duty`` (toe-off; the foot is on the
    floor for this fraction of the cycle). The right foot runs half a cycle behind the
    left. With ``duty < 0.5`` there are flight phases (running).

    Walking pelvis height: the pelvis rides on the planted legs. Each planted leg would
    hold it at the height that gives the knee the angle ``stance_knee`` prescribes for
    that moment of stance (a straight knee at heel strike, flexion in the loading
    response, extension again by heel-off), and the pelvis takes a smooth minimum of
    those heights, weighted so that support passes from the trailing to the leading leg
    during double support. Its bob then comes out of the leg geometry, as an inverted
    pendulum's does.

    Running (``duty < 0.5``, no ``stance_knee``): nothing holds the body up in flight,
    so the whole-body centre of mass is designed from the forces instead
    (:class:`mocapcli.samples.run.Bounce`) and the root is solved in every frame to put
    it there. Its bob follows from the timing; ``sway`` and ``surge`` set how hard the
    feet push sideways and fore and aft; its mean height is the one at which the most
    extended leg in the cycle is at ``reach``.
    """

    period: float                  # s per gait cycle (two steps)
    stride: float                  # cm per gait cycle
    duty: float
    foot_flat: float
    heel_off: float
    toe_pivot: float
    strike_pitch: float            # foot pitch at heel strike (toes up)
    heel_off_pitch: float          # foot pitch (heel up) when the toe tip takes over
    toe_off_pitch: float           # foot pitch at toe-off
    toe_off_toe: float             # toe segment pitch at toe-off (its back lifted)
    mid_swing_pitch: float
    clearance: float               # extra lift of the swing ankle
    clearance_peak: float          # where in the swing the lift peaks (0..1)
    set_down: float                # lift that ends quadratically: the foot comes down
                                   # steeply onto the floor instead of skimming in
    stance_knee: tuple | None      # ((s, degrees), ...): knee of a planted leg, see below
    reach: float                   # largest hip-ankle distance / leg length
    foot_lead: float               # flat ankle ahead of the pelvis at heel strike / stride
    step_width: float              # lateral distance of each ankle from the midline
    toe_out: float
    sway: float                    # pelvis (running: COM) lateral amplitude, toward the
                                   # stance foot
    surge: float                   # forward speed modulation (fraction of mean speed)
    pelvis_yaw: float
    pelvis_list: float
    pelvis_tilt: float
    trunk_flex: float
    trunk_counter: float           # thorax yaw against the pelvis
    head_pitch: float
    arm_swing: float               # amplitude, each way
    arm_mean: float
    arm_down: float                # arm angle below the T-pose
    elbow: float
    elbow_swing: float
    shoulder_forward: float
    wrist: float


#: How much of a plain cubic's push the swing foot gets at toe-off (the rest of its
#: start acceleration is the one that lifts the toe tip straight up): 1 swings the foot
#: forward promptly, 0 leaves the floor vertically; in between the toe clears the floor
#: before it moves along it and the knee still flexes right after toe-off.
LAUNCH = 0.4


def _swing_quintic(s, p0, m0, a0_lift, p1, m1, a1):
    """Quintic on [0, 1] from ``(p0, m0)`` to ``(p1, m1, a1)`` (slopes and accelerations
    per unit ``s``), starting with a :data:`LAUNCH` blend of a plain cubic's
    acceleration and ``a0_lift``."""
    a0 = LAUNCH * (6 * (p1 - p0) - 4 * m0 - 2 * m1) + (1 - LAUNCH) * a0_lift
    return quintic(s, 0.0, 1.0, (p0, m0, a0), (p1, m1, a1))


class GaitModel(ABC):
    """The gait curves of a style, as functions of the gait phase ``p`` (cycles), and
    the pose they give.

    Left heel strikes happen at integer ``p``, right ones half a cycle later. What
    carries the body differs: :class:`mocapcli.samples.walk.WalkModel` rides the pelvis
    on the planted legs, :class:`mocapcli.samples.run.RunModel` carries the centre of
    mass through flights; each supplies :meth:`forward` and :meth:`place_root`.
    """

    def __init__(self, style: GaitStyle, foot: Foot):
        st = self.style = style
        self.foot = foot
        d = DEG
        sw = st.duty + 0.45 * (1.0 - st.duty)
        # Foot pitch over one cycle. Slopes are explicit where the pivot changes, so
        # the curve arrives there at rest and never crosses zero early (that would
        # switch pivots mid-rock).
        strike_slope = -1.5 * st.strike_pitch * d / st.foot_flat
        self.pitch = Keys(
            [0.0, st.foot_flat, st.heel_off, st.toe_pivot, st.duty, sw],
            np.array([st.strike_pitch, 0.0, 0.0, -st.heel_off_pitch, -st.toe_off_pitch,
                      st.mid_swing_pitch]) * d,
            [strike_slope, 0.0, 0.0, None, None, None], period=1.0)
        # Toe segment: lifted at the back only during the toe rocker, then it comes
        # back in line with the foot during early swing.
        toe_span = st.duty - st.toe_pivot
        self.toe_push = Keys([st.toe_pivot, st.duty], [0.0, -st.toe_off_toe * d],
                             [0.0, -1.5 * st.toe_off_toe * d / toe_span])
        pitch_lo, dpitch_lo = self.pitch(np.array([st.duty]))
        bend_lo = -st.toe_off_toe * d - pitch_lo[0]
        dbend_lo = -1.5 * st.toe_off_toe * d / toe_span - dpitch_lo[0]
        self.toe_bend = Keys([st.duty, st.duty + 0.15], [bend_lo, 0.0], [dbend_lo, 0.0])

    # ---------------------------------------------------------------- pelvis
    def pelvis(self, p):
        """Root position without its height, root rotation and the pelvic list angle."""
        st = self.style
        mid = 0.5 * st.duty
        x = st.sway * np.cos(2 * np.pi * (p - mid))
        y = np.zeros_like(p)
        z = self.forward(p)[0]
        pos = np.stack([x, y, z], axis=-1)
        # The hip of the leading leg is forward at its heel strike; the pelvis drops on
        # the swing side in early stance; it tilts forward a little at each push-off.
        yaw = -st.pelvis_yaw * DEG * np.cos(2 * np.pi * p)
        side = st.pelvis_list * DEG * np.sin(2 * np.pi * (p + 0.05))
        tilt = st.pelvis_tilt * DEG * (1.0 - 0.3 * np.cos(4 * np.pi * (p - mid)))
        rot = quat.mul(quat.mul(ry(yaw), rx(tilt)), rz(side))
        return pos, rot, side

    @abstractmethod
    def forward(self, p):
        """Root forward position and its first two derivatives (per phase)."""

    # ----------------------------------------------------------------- feet
    def toe(self, s, pitch, dpitch):
        """Toe segment pitch and its derivative at cycle fraction ``s`` of one foot."""
        st = self.style
        toe, dtoe = np.zeros_like(s), np.zeros_like(s)
        heel = s < st.foot_flat
        toe[heel], dtoe[heel] = pitch[heel], dpitch[heel]
        push = (s >= st.toe_pivot) & (s < st.duty)
        toe[push], dtoe[push] = self.toe_push(s[push])
        swing = s >= st.duty
        bend, dbend = self.toe_bend(s[swing])
        toe[swing], dtoe[swing] = pitch[swing] + bend, dpitch[swing] + dbend
        return toe, dtoe

    def footprint(self, k, side):
        """Origin (floor under the flat ankle) and yaw of footprint ``k`` of a foot."""
        st = self.style
        sign = 1.0 if side == "Left" else -1.0
        shift = 0.0 if side == "Left" else 0.5
        origin = np.stack([np.full_like(k, sign * st.step_width), np.zeros_like(k),
                           st.stride * (k + shift + st.foot_lead)], axis=-1)
        return origin, np.full_like(k, sign * st.toe_out * DEG)

    def planted(self, k, s, side):
        """Ankle (3-D) and d ankle / d phase of a planted foot at fraction ``s``."""
        pitch, dpitch = self.pitch(s)
        toe, dtoe = self.toe(s, pitch, dpitch)
        ankle, vel = self.foot.planted(pitch, dpitch, toe, dtoe)
        origin, yaw = self.footprint(k, side)
        return to_world(origin, yaw, ankle), to_world(0.0, yaw, vel)

    def lift_off_acceleration(self, k, side):
        """Ankle acceleration (3-D, per phase^2) at toe-off that leaves the toe tip
        without horizontal acceleration (the vertical component is not used)."""
        st, foot = self.style, self.foot
        lo = np.full_like(k, st.duty)
        pitch, dpitch = self.pitch(lo)
        ddpitch = self.pitch.curvature(lo)
        bend, dbend = self.toe_bend(lo)
        toe, dtoe, ddtoe = pitch + bend, dpitch + dbend, ddpitch + self.toe_bend.curvature(lo)
        tip = (rot2_accel(pitch, dpitch, ddpitch, foot.ball - foot.ankle)
               + rot2_accel(toe, dtoe, ddtoe, foot.tip - foot.ball))
        _, yaw = self.footprint(k, side)
        return to_world(0.0, yaw, -tip)

    def strike_acceleration(self, k, side):
        """Ankle acceleration (3-D, per phase^2) at heel strike that leaves the heel
        without horizontal acceleration (the vertical component is not used)."""
        pitch, dpitch = self.pitch(np.ones_like(k))
        ddpitch = self.pitch.curvature(np.ones_like(k), left=True)
        heel = rot2_accel(pitch, dpitch, ddpitch, self.foot.heel - self.foot.ankle)
        _, yaw = self.footprint(k, side)
        return to_world(0.0, yaw, -heel)

    def leg(self, p, side):
        """Ankle target, foot and toe world rotations, knee pole, and foot points."""
        st = self.style
        shift = 0.0 if side == "Left" else 0.5
        u = p - shift
        k = np.floor(u)
        s = u - k
        pitch, dpitch = self.pitch(s)
        toe, _ = self.toe(s, pitch, dpitch)
        ankle, _ = self.planted(k, s, side)
        swing = s >= st.duty
        if swing.any():
            # The swing ankle goes from the toe-off state to the next heel-strike state
            # (positions and velocities, so both joins are C1). Vertically: a cubic
            # Hermite plus smooth bumps that lift the foot clear of the floor and set
            # it down. Horizontally: quintics whose end acceleration leaves the heel at
            # strike accelerating only vertically, so the foot comes straight down
            # onto the floor instead of skimming in (which would read as skating to any
            # contact detector), and whose start acceleration lifts the toe tip clear
            # before it moves on (see LAUNCH). The
            # forward coordinate is interpolated relative to the pelvis in early swing
            # (the thigh carries the foot along; interpolated in the world, a foot
            # leaving the floor at rest trails far behind) and in the world in late
            # swing (relative to the pelvis, a foot that lands at rest first overshoots
            # far forward). Both interpolants meet the same end states and the blend
            # weight is flat at both ends, so the joins keep them.
            ks, span = k[swing], 1.0 - st.duty
            p0, p1 = ks + shift + st.duty, ks + shift + 1.0
            a0, v0 = self.planted(ks, np.full_like(ks, st.duty), side)
            a1, v1 = self.planted(ks + 1, np.zeros_like(ks), side)
            c0 = self.lift_off_acceleration(ks, side) * span ** 2
            c1 = self.strike_acceleration(ks, side) * span ** 2
            sigma = (s[swing] - st.duty) / span
            path = hermite(sigma, a0, v0 * span, a1, v1 * span)
            flat = [0, 2]
            path[:, flat] = _swing_quintic(sigma, a0[:, flat], v0[:, flat] * span, c0[:, flat],
                                           a1[:, flat], v1[:, flat] * span, c1[:, flat])
            f0, f1, f = self.forward(p0), self.forward(p1), self.forward(p[swing])
            carried = f[0] + _swing_quintic(
                sigma, (a0[:, 2] - f0[0])[:, None], ((v0[:, 2] - f0[1]) * span)[:, None],
                (c0[:, 2] - f0[2] * span ** 2)[:, None],
                (a1[:, 2] - f1[0])[:, None], ((v1[:, 2] - f1[1]) * span)[:, None],
                (c1[:, 2] - f1[2] * span ** 2)[:, None])[:, 0]
            w = smoothstep(sigma)[0]
            path[:, 2] = (1 - w) * carried + w * path[:, 2]
            path += (st.clearance * bump(sigma, st.clearance_peak)
                     + st.set_down * bump(sigma, 0.6))[:, None] * Y
            ankle[swing] = path
        _, yaw = self.footprint(k, side)
        leg = Leg(side, ankle, foot_rotation(yaw, pitch), foot_rotation(yaw, toe),
                  quat.mul_vec(ry(yaw), Z))
        return leg, (pitch, toe)

    # ------------------------------------------------------------ upper body
    def upper(self, p, root_rot, side_tilt):
        st = self.style
        d = DEG
        swing = st.arm_swing * d * np.cos(2 * np.pi * (p - 0.04))  # arms lag the legs a little
        left, right = st.arm_mean * d - swing, st.arm_mean * d + swing
        amp = max(st.arm_swing * d, 1e-9)
        return upper_body(
            root_rot,
            trunk_flex=st.trunk_flex * d + 0.25 * st.pelvis_tilt * d * np.cos(4 * np.pi * p),
            trunk_yaw=st.trunk_counter * d * np.cos(2 * np.pi * p),
            trunk_side=-0.6 * side_tilt, head_pitch=np.full_like(p, st.head_pitch * d),
            arm_swing=(left, right), arm_down=st.arm_down * d,
            elbow=(st.elbow * d + st.elbow_swing * d * (left - st.arm_mean * d) / amp,
                   st.elbow * d + st.elbow_swing * d * (right - st.arm_mean * d) / amp),
            shoulder_forward=st.shoulder_forward * d, wrist=st.wrist * d)

    # ----------------------------------------------------------------- reach
    def _hip(self, skeleton, root_pos, root_rot, side):
        up = skeleton.joint_index(side + "UpLeg")
        length = skeleton.bone_lengths[up + 1] + skeleton.bone_lengths[up + 2]
        return root_pos + quat.mul_vec(root_rot, skeleton.offsets[up]), length

    def reach_limit(self, skeleton, root_pos, root_rot, leg):
        """(T,) highest root height at which ``leg`` is within ``reach`` of its length
        from its ankle target, for the root's horizontal position and rotation."""
        st = self.style
        hip, length = self._hip(skeleton, root_pos, root_rot, leg.side)
        across2 = np.sum((leg.ankle - hip)[:, [0, 2]] ** 2, axis=-1)
        if np.any(across2 >= (st.reach * length) ** 2):
            raise RuntimeError("a foot target is out of the leg's reach at any height")
        return (leg.ankle[:, 1] - (hip[:, 1] - root_pos[:, 1])
                + np.sqrt((st.reach * length) ** 2 - across2))

    @abstractmethod
    def place_root(self, skeleton, p, root_pos, root_rot, local, legs):
        """The root positions (``root_pos`` with its height set or solved), local
        rotations and leg extension ratios of the pose at gait phases ``p``."""

    # ------------------------------------------------------------------ pose
    def pose(self, skeleton, p):
        """Root positions, local rotations, leg extension ratios, leg targets and foot
        angles at gait phases ``p``."""
        root_pos, root_rot, side = self.pelvis(p)
        legs, feet = zip(*(self.leg(p, s) for s in ("Left", "Right")), strict=True)
        local = self.upper(p, root_rot, side)
        root_pos, rot, ratios = self.place_root(skeleton, p, root_pos, root_rot, local,
                                                list(legs))
        return root_pos, rot, ratios, legs, feet


def gait_clip(model_type: type[GaitModel], style: GaitStyle, phase: ArrayLike, *,
              fps: float = FPS, heading_deg: float = 0.0, name: str = "gait") -> Motion:
    """A gait clip of ``style`` posed by ``model_type``, sampled at the given gait phases
    (cycles; left heel strikes at integers), one frame per phase value at ``fps``,
    starting at the origin and turned ``heading_deg`` degrees left of +Z."""
    sk = human_skeleton()
    g = model_type(style, Foot.of(sk))
    root_pos, rot, ratios, legs, feet = g.pose(sk, np.asarray(phase, dtype=np.float64))
    if ratios.max() >= 1.0 - 1e-6:
        raise RuntimeError(f"{name}: a leg cannot reach its foot target")
    check_feet(g.foot, legs, feet, name)
    # Start at the origin, then turn the whole walk to its heading. Only the root moves:
    # every other rotation is local, and the floor is unchanged.
    root_pos = root_pos - root_pos[0] * np.array([1.0, 0.0, 1.0])
    turn = ry(np.float64(heading_deg * DEG))
    root_pos = quat.mul_vec(turn, root_pos)
    rot = rot.copy()
    rot[:, 0] = quat.mul(turn, rot[:, 0])
    return Motion.from_rotations(sk, rot, 1.0 / fps, root_positions=root_pos)


def cycles(style: GaitStyle, n: int, fps: float):
    """Phases of ``n`` whole cycles plus the closing frame; a cycle is a whole number
    of frames, so the clip is exactly periodic frame by frame."""
    per_cycle = round(style.period * fps)
    if abs(per_cycle - style.period * fps) > 1e-9:
        raise ValueError(f"a {style.period} s cycle is not a whole number of frames at {fps} fps")
    return np.arange(n * per_cycle + 1) / per_cycle
