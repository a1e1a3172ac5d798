"""Walking: the normal, tired and fast walks.

The pelvis rides on the planted legs: its height is the smooth minimum of the heights
at which each planted leg would give its knee the designed stance angle (and no leg
would be beyond its reach), reduced to a few even harmonics of the gait phase, so its
bob comes out of the leg geometry, as an inverted pendulum's does.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mocapcli.core.motion import Motion
from mocapcli.samples.body import solve_pose
from mocapcli.samples.conventions import DEG, FPS
from mocapcli.samples.curves import Keys, smoothstep
from mocapcli.samples.gait import GaitModel, GaitStyle, cycles, gait_clip

#: The normal walk: 1.1 s cycles (109 steps/min), 1.40 m strides.
NORMAL = GaitStyle(
    period=1.1, stride=140.0, duty=0.62, foot_flat=0.08, heel_off=0.32, toe_pivot=0.53,
    strike_pitch=20.0, heel_off_pitch=32.0, toe_off_pitch=55.0, toe_off_toe=15.0,
    mid_swing_pitch=5.0, clearance=5.0, clearance_peak=0.3, set_down=3.0,
    stance_knee=((0.0, 5.0), (0.15, 18.0), (0.40, 6.0), (0.62, 30.0)), reach=0.997,
    foot_lead=0.23, step_width=8.0, toe_out=6.0, sway=2.0, surge=0.06,
    pelvis_yaw=4.0, pelvis_list=3.0, pelvis_tilt=1.5, trunk_flex=3.0, trunk_counter=6.0,
    head_pitch=4.0, arm_swing=20.0, arm_mean=-2.0, arm_down=82.0, elbow=18.0,
    elbow_swing=10.0, shoulder_forward=0.0, wrist=5.0)

#: Slumped and slow: the spine and head flex forward, the arms hardly swing, strides
#: are short and slow, the knees stay bent and the feet barely clear the floor.
TIRED = replace(
    NORMAL, period=1.3, stride=100.0, duty=0.65, foot_flat=0.09, heel_off=0.35,
    toe_pivot=0.57, strike_pitch=12.0, heel_off_pitch=24.0, toe_off_pitch=42.0,
    toe_off_toe=10.0, clearance=5.0,
    stance_knee=((0.0, 22.0), (0.15, 34.0), (0.42, 26.0), (0.65, 42.0)), reach=0.975,
    sway=2.8, surge=0.04,
    pelvis_yaw=3.0, pelvis_list=2.0, pelvis_tilt=4.0, trunk_flex=20.0, trunk_counter=3.0,
    head_pitch=32.0, arm_swing=7.0, arm_mean=2.0, arm_down=84.0, elbow=10.0,
    elbow_swing=3.0, shoulder_forward=10.0)


class WalkModel(GaitModel):
    """A walk: the pelvis rides on the planted legs (see
    :class:`~mocapcli.samples.gait.GaitStyle`), its forward speed slowest at mid-stance."""

    def forward(self, p):
        """Root forward position and its first two derivatives (per phase): the mean
        speed, slowest at mid-stance (braking, then propulsion)."""
        st = self.style
        arg = 4 * np.pi * (p - 0.5 * st.duty)
        return (st.stride * (p - st.surge * np.sin(arg) / (4 * np.pi)),
                st.stride * (1 - st.surge * np.cos(arg)),
                st.stride * st.surge * 4 * np.pi * np.sin(arg))

    def support_height(self, skeleton, p, root_pos, root_rot, legs):
        """Root height from the legs (see :class:`~mocapcli.samples.gait.GaitStyle`).

        Candidates: each planted leg's support height, weighted by how much of the
        body it carries, and each leg's reach limit (the height at which it would be
        ``reach`` of its length from its ankle target, in stance or swing), weight 1.
        The result is the smooth minimum ``-soft * log(sum w exp(-h / soft))``: never
        above a reach limit or a fully weighted support, C-infinity in its inputs, and
        a support with weight ``w -> 0`` stops mattering smoothly.
        """
        st = self.style
        keys = np.array(st.stance_knee)
        knee = Keys(keys[:, 0], keys[:, 1] * DEG)
        ramp = st.duty - 0.5  # double support: support passes from one leg to the other
        heights, weights = [], []
        for leg in legs:
            s = np.mod(p - (0.0 if leg.side == "Left" else 0.5), 1.0)
            hip, length = self._hip(skeleton, root_pos, root_rot, leg.side)
            up = skeleton.joint_index(leg.side + "UpLeg")
            thigh, shank = skeleton.bone_lengths[up + 1], skeleton.bone_lengths[up + 2]
            across2 = np.sum((leg.ankle - hip)[:, [0, 2]] ** 2, axis=-1)
            lift = leg.ankle[:, 1] - (hip[:, 1] - root_pos[:, 1])
            limit2 = (st.reach * length) ** 2
            if np.any(across2 >= limit2):
                raise RuntimeError("a foot target is out of the leg's reach at any height")
            heights.append(lift + np.sqrt(limit2 - across2))
            weights.append(np.ones_like(p))
            reach2 = thigh ** 2 + shank ** 2 + 2 * thigh * shank * np.cos(knee(s)[0])
            planted = (s < st.duty) & (across2 < reach2)
            h = np.full_like(p, np.inf)
            h[planted] = lift[planted] + np.sqrt(reach2[planted] - across2[planted])
            heights.append(h)
            weights.append(np.where(planted, smoothstep(s / ramp)[0]
                                    * smoothstep((st.duty - s) / ramp)[0], 0.0))
        h, w = np.stack(heights), np.stack(weights)
        low = np.min(h, axis=0)
        soft = 1.0  # cm: how softly one candidate takes over from another
        terms = np.where(w > 0, w * np.exp(-(np.where(np.isfinite(h), h, low) - low) / soft), 0)
        return low - soft * np.log(terms.sum(axis=0))

    def height_curve(self, skeleton, harmonics=(2, 4)):
        """Walking root height as a function of the gait phase.

        The support model, reduced to its mean and a few even harmonics ``k`` (cycles
        per gait cycle; a steady, symmetric gait bobs twice per cycle, nearly
        sinusoidally, and this also irons out where support passes between
        candidates), then lowered just enough that no leg is ever beyond ``reach`` of
        its length.
        """
        n = 480
        p = np.arange(n) / n
        root_pos, root_rot, _ = self.pelvis(p)
        legs = [self.leg(p, side)[0] for side in ("Left", "Right")]
        spectrum = np.fft.rfft(self.support_height(skeleton, p, root_pos, root_rot, legs))
        mean = spectrum[0].real / n
        cos = np.array([2 * spectrum[k].real / n for k in harmonics])
        sin = np.array([-2 * spectrum[k].imag / n for k in harmonics])
        k = np.asarray(harmonics, dtype=np.float64)

        def curve(phase, offset):
            arg = 2 * np.pi * np.asarray(phase)[..., None] * k
            return offset + np.sum(cos * np.cos(arg) + sin * np.sin(arg), axis=-1)

        # Lower the curve to the legs' reach: the largest excess over a reach limit.
        excess = -np.inf
        for leg in legs:
            limit = self.reach_limit(skeleton, root_pos, root_rot, leg)
            excess = max(excess, float(np.max(curve(p, mean) - limit)))
        offset = mean - excess if excess > 0 else mean
        return lambda phase: curve(phase, offset)

    def place_root(self, skeleton, p, root_pos, root_rot, local, legs):
        root_pos[:, 1] = self.height_curve(skeleton)(p)
        rot, ratios = solve_pose(skeleton, root_pos, root_rot, local, legs)
        return root_pos, rot, ratios


def walk(fps: float = FPS) -> Motion:
    """Normal walk along +Z: 5 cycles of 1.1 s (109 steps/min), 1.40 m strides."""
    return gait_clip(WalkModel, NORMAL, cycles(NORMAL, 5, fps), fps=fps, name="walk")


def walk_tired(fps: float = FPS) -> Motion:
    """Tired walk: same character and heading, 5 cycles of 1.3 s, 1.00 m strides."""
    return gait_clip(WalkModel, TIRED, cycles(TIRED, 5, fps), fps=fps, name="walk_tired")


#: walk_fast: the normal style at a brisker cadence (feet on the floor a little less of
#: the cycle, as at any higher speed), with its timing wobble, starting phase and heading.
FAST = replace(NORMAL, period=0.95, stride=160.0, duty=0.6, toe_pivot=0.51, foot_lead=0.25)
FAST_WOBBLE = 0.06        # +-6 % cadence variation ...
FAST_WOBBLE_PERIOD = 2.7  # ... over 2.7 s, not a multiple of the cycle
FAST_START_PHASE = 0.3
FAST_HEADING = 20.0       # degrees, turned left of +Z
FAST_DURATION = 5.0


def walk_fast(fps: float = FPS) -> Motion:
    """The normal style faster (0.95 s cycles, 1.60 m strides), with the cadence wobbling
    by +-6 %, starting at 0.3 of a cycle, heading 20 degrees left of +Z; 5 s."""
    t = np.arange(round(FAST_DURATION * fps) + 1) / fps
    w = 2 * np.pi / FAST_WOBBLE_PERIOD
    # d phase / dt = (1 + wobble cos(w t)) / period: smooth, always forward.
    phase = FAST_START_PHASE + (t + FAST_WOBBLE * np.sin(w * t) / w) / FAST.period
    return gait_clip(WalkModel, FAST, phase, fps=fps, heading_deg=FAST_HEADING, name="walk_fast")
