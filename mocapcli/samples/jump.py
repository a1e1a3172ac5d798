"""The standing broad jump: countermovement, take-off, ballistic flight, landing.

The centre of mass is designed first, as C2 stance segments between key poses
(:class:`mocapcli.samples.physics.Stance`) and an exact parabola under gravity in
flight, and the root is then solved in every frame so that the mass model's centre of
mass of the whole pose is exactly on that curve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocapcli.core import quat
from mocapcli.core.kinematics import mass_model
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.samples.body import Leg, upper_body
from mocapcli.samples.conventions import DEG, FPS, GRAVITY, Y, Z
from mocapcli.samples.curves import Keys, bump, hermite, smoothstep
from mocapcli.samples.feet import Foot, check_feet, foot_rotation, to_world
from mocapcli.samples.physics import Stance, posed_com, solve_root
from mocapcli.samples.rotations import rx, ry
from mocapcli.samples.skeleton import human_skeleton


@dataclass(frozen=True)
class JumpDesign:
    """Timing (s) and geometry (cm, degrees) of the standing broad jump."""

    crouch_start: float = 0.4
    crouch_bottom: float = 0.95
    take_off: float = 1.3          # toe tips leave the floor
    flight: float = 0.4            # both feet in the air for this long
    landing_bottom: float = 1.9
    standing: float = 2.8
    end: float = 3.2
    distance: float = 150.0        # between the flat-ankle positions of take-off and landing
    stance_width: float = 10.0
    toe_out: float = 7.0
    heel_off: float = 0.16         # s before take-off
    toe_pivot: float = 0.05        # s before take-off
    heel_off_pitch: float = 30.0
    take_off_pitch: float = 60.0
    take_off_toe: float = 15.0
    tuck: float = 28.0             # how far the feet are pulled up in flight
    # Root positions (y, z) of the key poses, z relative to the take-off ankles.
    stand_root: tuple[float, float] = (97.4, 3.0)
    crouch_root: tuple[float, float] = (70.0, -4.0)
    take_off_lean: float = 35.0    # leg (ankle to hip) from the vertical at take-off
    take_off_reach: float = 0.95
    landing_lean: float = -28.0
    landing_reach: float = 0.86
    landing_low_root: tuple[float, float] = (60.0, -18.0)
    # The centre of mass at the key times (cm/s, cm/s^2): already moving forward at the
    # bottom of the countermovement (the body tips forward over the feet as it sinks,
    # so the push-off need not build all of the take-off speed on its own), and pushed
    # upward at both bottoms.
    crouch_speed: float = 80.0
    crouch_lift: float = 900.0
    landing_lift: float = 300.0
    # Friction ratios |F_h| / F_v of the ground reaction, forward, at the bottom of the
    # countermovement and at take-off (the ground force then points from the toes
    # toward the body); at the bottoms of the landing and at rest it is 0.
    crouch_ratio: float = 0.2
    take_off_ratio: float = 0.3
    max_ratio: float = 0.8         # the most friction the design may ask for anywhere


JUMP = JumpDesign()
_OFF_GRID = 1.0 / 180.0  # s: a third of a 60 fps frame


class _Jump:
    """The jump's designed curves (functions of time) and its pose for any root path."""

    def __init__(self, design: JumpDesign, skeleton: Skeleton, fps: float = FPS):
        self.d = dsg = design
        self.sk = skeleton
        self.foot = Foot.of(skeleton)
        self.model = mass_model(skeleton)
        d = DEG
        # Take-off and landing fall on frames, so flight frames are unambiguous.
        t0 = round(dsg.take_off * fps) / fps
        t1 = round((dsg.take_off + dsg.flight) * fps) / fps
        self.t0, self.t1 = t0, t1
        tb, tc, td = dsg.crouch_bottom, dsg.landing_bottom, dsg.standing
        # Feet: heel raise, ball then toe rocker, lift-off; in the air the foot comes
        # back to flat and lands flat and at rest.
        self.pitch = Keys(
            [0.0, t0 - dsg.heel_off, t0 - dsg.toe_pivot, t0, t0 + 0.15, t1 - 0.08, dsg.end],
            np.array([0.0, 0.0, -dsg.heel_off_pitch, -dsg.take_off_pitch, -25.0, 0.0, 0.0]) * d,
            [0.0, 0.0, None, None, None, 0.0, 0.0])
        toe_slope = -1.5 * dsg.take_off_toe * d / dsg.toe_pivot
        self.toe_push = Keys([t0 - dsg.toe_pivot, t0], [0.0, -dsg.take_off_toe * d],
                             [0.0, toe_slope])
        pitch0, dpitch0 = self.pitch(np.array([t0]))
        self.toe_bend = Keys([t0, t0 + 0.12], [-dsg.take_off_toe * d - pitch0[0], 0.0],
                             [toe_slope - dpitch0[0], 0.0])
        # Upper body (degrees): countermovement with the arms swung back, extension with
        # the arms thrown forward and up, a forward lean for the landing, recovery.
        # These angles reach the channels unchanged, so their keys sit a third of a
        # frame off the frame grid: sampled at a simple fraction of a segment (1/2,
        # 1/4), whole-degree keys would give values exactly halfway between two written
        # decimals, where the last bit of the platform's sin/cos would pick the digit.
        def keys(times, degrees):
            times = np.array(times, dtype=np.float64)
            times[1:-1] += _OFF_GRID
            return Keys(times, np.array(degrees, dtype=np.float64) * d)

        self.tilt = keys([0, dsg.crouch_start, tb, t0, t1, tc, td, dsg.end],
                         [2, 2, 22, 8, 18, 28, 2, 2])
        self.flex = keys([0, dsg.crouch_start, tb, t0, t0 + 0.2, t1, tc, td, dsg.end],
                         [3, 3, 30, 6, 18, 25, 35, 3, 3])
        self.arms = keys([0, dsg.crouch_start, tb - 0.05, t0, t0 + 0.2, t1, tc, td, dsg.end],
                         [0, 0, -55, 130, 110, 60, 35, 0, 0])
        self.elbows = keys([0, dsg.crouch_start, tb - 0.05, t0, t1, tc, td, dsg.end],
                           [12, 12, 30, 15, 25, 35, 12, 12])
        self.head = keys([0, dsg.crouch_start, tb, t0, t1, tc, td, dsg.end],
                         [5, 5, 25, 0, 15, 25, 5, 5])

    # ------------------------------------------------------------------ feet
    def footprint(self, side, landed):
        sign = 1.0 if side == "Left" else -1.0
        origin = np.array([sign * self.d.stance_width, 0.0, self.d.distance if landed else 0.0])
        return origin, sign * self.d.toe_out * DEG

    def toe(self, t, pitch, dpitch):
        toe, dtoe = self.toe_push(t)
        air = t > self.t0
        bend, dbend = self.toe_bend(t[air])
        toe[air], dtoe[air] = pitch[air] + bend, dpitch[air] + dbend
        return toe, dtoe

    def planted(self, t, side, landed):
        pitch, dpitch = self.pitch(t)
        toe, dtoe = self.toe(t, pitch, dpitch)
        ankle, vel = self.foot.planted(pitch, dpitch, toe, dtoe)
        origin, yaw = self.footprint(side, landed)
        yaw = np.full_like(t, yaw)
        return to_world(origin, yaw, ankle), to_world(0.0, yaw, vel)

    def legs(self, t, hips_air=None):
        """Leg targets. ``hips_air(side, t) -> (position, velocity)`` is the designed hip
        path in flight (see :meth:`flight_ankle`)."""
        pitch, dpitch = self.pitch(t)
        toe, _ = self.toe(t, pitch, dpitch)
        out, feet = [], []
        for side in ("Left", "Right"):
            before, _ = self.planted(t, side, landed=False)
            after, _ = self.planted(t, side, landed=True)
            ankle = np.where((t >= self.t1)[:, None], after, before)
            air = (t > self.t0) & (t < self.t1)
            if air.any() and hips_air is not None:
                ankle[air] = self.flight_ankle(t[air], side, hips_air)
            _, yaw = self.footprint(side, False)
            yaw = np.full_like(t, yaw)
            out.append(Leg(side, ankle, foot_rotation(yaw, pitch), foot_rotation(yaw, toe),
                           quat.mul_vec(ry(yaw), Z)))
            feet.append((pitch, toe))
        return out, feet

    def flight_ankle(self, t, side, hips_air):
        """In the air the ankle is placed relative to a designed hip path, by a Hermite
        from the lift-off state (toe tip at rest on the floor) to the landing state
        (flat foot at rest on its footprint), plus a tuck. The designed hip path is close
        to the solved one, so the legs stay within reach."""
        t0, t1 = self.t0, self.t1
        a0, v0 = self.planted(np.array([t0]), side, landed=False)
        a1, _ = self.planted(np.array([t1]), side, landed=True)
        h0, dh0 = hips_air(side, np.array([t0]))
        h1, dh1 = hips_air(side, np.array([t1]))
        hip, _ = hips_air(side, t)
        span = t1 - t0
        s = (t - t0) / span
        rel = hermite(s, a0 - h0, (v0 - dh0) * span, a1 - h1, -dh1 * span)
        rel += self.d.tuck * bump(s, 0.45)[:, None] * Y
        return hip + rel

    # ------------------------------------------------------------ upper body
    def root_rotation(self, t):
        return rx(self.tilt(t)[0])

    def upper(self, t, root_rot):
        arms = self.arms(t)[0]
        elbows = self.elbows(t)[0]
        zero = np.zeros_like(t)
        return upper_body(root_rot, trunk_flex=self.flex(t)[0], trunk_yaw=zero,
                          trunk_side=zero, head_pitch=self.head(t)[0], arm_swing=(arms, arms),
                          arm_down=82.0 * DEG, elbow=(elbows, elbows), shoulder_forward=0.0,
                          wrist=5.0 * DEG)

    def posed(self, t, hips_air=None):
        """Everything of the pose at times ``t`` except the root position (the legs are
        solved for a root by :meth:`com`)."""
        root_rot = self.root_rotation(t)
        legs, feet = self.legs(t, hips_air)
        return root_rot, self.upper(t, root_rot), legs, feet

    def com(self, posed, root_pos):
        """Centre of mass ``(T, 3)`` and the local rotations of the pose with its root at
        ``root_pos``."""
        root_rot, local, legs, _ = posed
        return posed_com(self.sk, self.model, root_pos, root_rot, local, legs)

    def hips(self, t, root_pos):
        root_rot = self.root_rotation(t)
        return {side: root_pos + quat.mul_vec(root_rot, self.sk.offsets[
            self.sk.joint_index(side + "UpLeg")]) for side in ("Left", "Right")}

    def root_on_leg(self, t, lean_deg, reach, landed):
        """Root position at time ``t`` whose hip joints are ``reach`` leg lengths from
        the ankles, the legs leaning ``lean_deg`` forward of the vertical (seen from the
        side; the ankles are wider apart than the hips)."""
        tt = np.array([t])
        ankle = self.planted(tt, "Left", landed)[0][0]
        up = self.sk.joint_index("LeftUpLeg")
        length = self.sk.bone_lengths[up + 1] + self.sk.bone_lengths[up + 2]
        offset = quat.mul_vec(self.root_rotation(tt)[0], self.sk.offsets[up])
        lateral = ankle[0] - offset[0]          # the root stays on the midline x = 0
        sagittal = np.sqrt((reach * length) ** 2 - lateral ** 2)
        lean = lean_deg * DEG
        hip = np.array([offset[0], ankle[1] + sagittal * np.cos(lean),
                        ankle[2] + sagittal * np.sin(lean)])
        return hip - offset


def jump(design: JumpDesign = JUMP, fps: float = FPS) -> Motion:
    """Standing broad jump along +Z: stand, countermovement, take-off, 0.4 s of ballistic
    flight over 1.5 m (ankle to ankle), landing, recovery to standing; 3.2 s.

    The centre of mass is designed first, as C2 stance segments between key poses
    (:class:`~mocapcli.samples.physics.Stance`: vertically quintic, horizontally pushed
    by the designed fraction of the vertical ground force, at most ``max_ratio``) and an
    exact parabola (gravity 9.81 m/s^2) in flight; the take-off velocity is the one that
    carries it from the take-off pose to the landing pose in the flight time. The root
    is then solved in every frame so that the mass model's centre of mass of the whole
    pose is exactly on that curve.
    """
    sol = _jump_solution(design, fps)
    if sol["ratios"].max() >= 1.0 - 1e-6:
        raise RuntimeError("jump: a leg cannot reach its foot target")
    check_feet(sol["foot"], sol["legs"], sol["feet"], "jump")
    return Motion.from_rotations(sol["skeleton"], sol["rotations"], 1.0 / fps,
                                 root_positions=sol["root"])


def _jump_solution(design: JumpDesign, fps: float = FPS) -> dict:
    """The solved jump: times, root path, rotations, leg ratios, foot targets, COM."""
    sk = human_skeleton()
    jm = _Jump(design, sk, fps)
    d = design
    t0, t1 = jm.t0, jm.t1
    flight = t1 - t0

    def root(y_z):
        return np.array([0.0, y_z[0], y_z[1]])

    def com_at(time, root_pos):
        return jm.com(jm.posed(np.array([time])), root_pos[None])[0][0]

    land = np.array([0.0, 0.0, d.distance])
    roots = {
        "stand": root(d.stand_root),
        "crouch": root(d.crouch_root),
        "take_off": jm.root_on_leg(t0, d.take_off_lean, d.take_off_reach, landed=False),
        "landing": jm.root_on_leg(t1, d.landing_lean, d.landing_reach, landed=True),
        "landing_low": root(d.landing_low_root) + land,
        "standing": root(d.stand_root) + land,
    }
    times = {"stand": 0.0, "crouch": d.crouch_bottom, "take_off": t0, "landing": t1,
             "landing_low": d.landing_bottom, "standing": d.standing}
    com = {k: com_at(times[k], roots[k]) for k in roots}
    v0 = (com["landing"] - com["take_off"] - 0.5 * GRAVITY * flight ** 2) / flight
    v1 = v0 + GRAVITY * flight
    g = GRAVITY[1]
    zero, forward_at_crouch = np.zeros(3), np.array([0.0, 0.0, d.crouch_speed])
    stances = [
        Stance(d.crouch_start, d.crouch_bottom, (com["stand"], zero, 0.0),
               (com["crouch"], forward_at_crouch, d.crouch_lift),
               (0.0, 0.0), (0.0, d.crouch_ratio)),
        Stance(d.crouch_bottom, t0, (com["crouch"], forward_at_crouch, d.crouch_lift),
               (com["take_off"], v0, g), (0.0, d.crouch_ratio), (0.0, d.take_off_ratio)),
        Stance(t1, d.landing_bottom, (com["landing"], v1, g),
               (com["landing_low"], zero, d.landing_lift), None, (0.0, 0.0)),
        Stance(d.landing_bottom, d.standing, (com["landing_low"], zero, d.landing_lift),
               (com["standing"], zero, 0.0), (0.0, 0.0), (0.0, 0.0)),
    ]
    for stance in stances:
        lowest, ratio = stance.demand()
        if lowest < -1e-9 or ratio > d.max_ratio:
            raise RuntimeError(
                f"jump: the stance from {stance.t0:g} s to {stance.t1:g} s needs a vertical "
                f"ground force of {lowest:.3g} cm/s^2 per unit mass and a friction ratio of "
                f"{ratio:.3g}; adjust the design")

    def parabola(time):
        s = (time - t0)[:, None]
        return com["take_off"] + v0 * s + 0.5 * GRAVITY * s * s, v0 + GRAVITY * s

    def com_path(time):
        out = np.where((time < d.standing)[:, None], com["stand"], com["standing"])
        for stance in stances:
            inside = (time > stance.t0) & (time <= stance.t1)
            out[inside] = stance(time[inside])
        air = (time >= t0) & (time <= t1)  # both ends are also ends of stances
        out[air] = parabola(time[air])[0]
        return out

    hip_keys = {k: jm.hips(np.array([times[k]]), roots[k][None]) for k in ("take_off", "landing")}

    def hips_air(side, time):
        # Hip path in flight: the parabola carrying the hip's offset from the centre of
        # mass at take-off over to its offset at landing.
        p, v = parabola(time)
        w, dw = smoothstep((time - t0) / flight)
        a = hip_keys["take_off"][side] - com["take_off"]
        b = hip_keys["landing"][side] - com["landing"]
        return p + a + w[:, None] * (b - a), v + (dw / flight)[:, None] * (b - a)

    t = np.arange(round(d.end * fps) + 1) / fps
    target = com_path(t)
    posed = jm.posed(t, hips_air)
    root_pos, rot, ratios = solve_root(lambda r: jm.com(posed, r), target,
                                       target + (roots["stand"] - com["stand"]), "jump")
    _, _, legs, feet = posed
    return {"skeleton": sk, "foot": jm.foot, "t": t, "root": root_pos, "rotations": rot,
            "ratios": ratios, "legs": legs, "feet": feet, "com": target,
            "take_off_velocity": v0, "stances": stances}
