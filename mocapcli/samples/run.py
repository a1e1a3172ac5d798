"""Running: a steady run with a ballistic flight after every step.

Nothing holds the body up in flight, so the whole-body centre of mass is designed from
the ground forces (:class:`Bounce`: a half-sine push per step, the profile of the
spring-mass runner of R. Blickhan, "The spring-mass model for running and hopping",
J. Biomech. 22(11-12), 1989; an exact parabola under gravity in flight), and the root
is solved in every frame to put it there (:func:`mocapcli.samples.physics.solve_root`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core.kinematics import mass_model
from mocapcli.core.motion import Motion
from mocapcli.samples.conventions import FPS, GRAVITY
from mocapcli.samples.feet import Foot
from mocapcli.samples.gait import GaitModel, GaitStyle, cycles, gait_clip
from mocapcli.samples.physics import posed_com, solve_root
from mocapcli.samples.walk import NORMAL

#: The run: the normal style's character at 0.7 s cycles and 2.38 m strides, with a
#: flight after every step (``duty < 0.5``, so :class:`RunModel`).
RUN = replace(
    NORMAL, period=0.7, stride=238.0, duty=0.36, foot_flat=0.05, heel_off=0.15,
    toe_pivot=0.29, strike_pitch=8.0, heel_off_pitch=35.0, toe_off_pitch=70.0,
    toe_off_toe=25.0, mid_swing_pitch=-10.0, clearance=30.0, clearance_peak=0.35,
    stance_knee=None, reach=0.985, foot_lead=0.09, step_width=6.0, toe_out=4.0,
    sway=1.5, surge=0.04, pelvis_yaw=6.0, pelvis_list=4.0, pelvis_tilt=4.0, trunk_flex=7.0,
    trunk_counter=10.0, head_pitch=3.0, arm_swing=35.0, arm_mean=-5.0, arm_down=80.0,
    elbow=85.0, elbow_swing=15.0, wrist=10.0)


class Bounce:
    """The centre of mass of a steady run, from the ground forces that move it.

    Every step (half a cycle) is one stance on one foot, ``duty * period`` long, then a
    flight. In stance the floor pushes up with a half sine, ``A sin(pi s)`` per unit mass
    (``s`` from 0 at heel strike to 1 at toe-off; the spring-mass runner's profile),
    and its horizontal parts are that force times a ratio: ``-mu cos(pi s)`` fore and
    aft (braking, then propulsion, with no net impulse) and ``lam`` toward the midline.
    So the force rises from and falls back to zero at the contact's ends, the centre
    of mass is C2, and the friction ratio is at most ``hypot(mu, lam)``. In flight it
    is zero: the centre of mass follows an exact parabola under
    :data:`~mocapcli.samples.conventions.GRAVITY`.

    Periodicity fixes the rest: ``A`` carries the body weight over the step
    (``A = pi g T / (2 T_s)``, ``T`` the step, ``T_s`` the stance), ``mu`` gives the
    forward speed its ``surge`` (it drops by ``2 surge`` times the mean from the
    flights to mid-stance), and ``lam`` sways the body ``sway`` toward the stance foot.

    Calling it at gait phases ``p`` gives position, velocity and acceleration
    ``(N, 3)`` in cm and seconds: ``x`` the sway, ``y`` the height above the mid-stance
    low point, ``z`` the mean progression ``stride * p`` plus a zero-mean surge.
    """

    def __init__(self, style: GaitStyle):
        st = style
        g = -GRAVITY[1]
        self.g, self.period, self.stride = g, st.period, st.stride
        step = 0.5 * st.period
        self.stance = ts = st.duty * st.period
        self.flight = tf = step - ts
        if tf <= 0:
            raise ValueError("a run needs duty < 0.5 (a flight after every step)")
        self.peak = a = np.pi * g * step / (2 * ts)
        speed = st.stride / st.period
        # Forward: the stance changes the speed by -(mu a ts / (4 pi)) (1 - cos 2 pi s);
        # ``brake`` is that amplitude, ``spare`` the flight speed over the mean.
        self.brake = brake = st.surge * speed
        self.mu = 4 * np.pi * brake / (a * ts)
        self.spare = spare = brake * ts / step
        drift = (spare - brake) * (ts * ts / 2 + ts * tf) + spare * tf * tf / 2
        self.surge0 = -drift / step   # zero-mean surge
        # Sideways: +-w at touch-down and take-off, turned round in every stance.
        self.lam = st.sway / (a * ts * (tf / (2 * np.pi) + ts / np.pi ** 2))
        self.side_speed = self.lam * a * ts / np.pi
        if self.friction() >= 1.0:
            raise ValueError(f"this run needs a friction ratio of {self.friction():.3g}; "
                             "lower its surge or sway")

    def __call__(self, p: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        g, a, ts, tf = self.g, self.peak, self.stance, self.flight
        p = np.asarray(p, dtype=np.float64)
        steps = 2.0 * p
        k = np.floor(steps)
        tau = (steps - k) * 0.5 * self.period          # time since this step's heel strike
        sigma = np.where(np.mod(k, 2.0) == 0.0, 1.0, -1.0)  # left foot (+x) or right
        on = tau < ts
        s = np.minimum(tau / ts, 1.0)
        u = np.maximum(tau - ts, 0.0)                     # time since take-off
        sin1, cos1 = np.sin(np.pi * s), np.cos(np.pi * s)
        sin2, cos2 = np.sin(2 * np.pi * s), np.cos(2 * np.pi * s)
        sag = a * ts * ts / np.pi ** 2
        # Height above the lowest point (mid-stance).
        mid = tau - 0.5 * ts
        top = sag - g * ts * ts / 8                       # at touch-down and take-off
        up = 0.5 * g * tf
        y = np.where(on, sag * (1 - sin1) - 0.5 * g * mid * mid, top + up * u - 0.5 * g * u * u)
        vy = np.where(on, -(a * ts / np.pi) * cos1 - g * mid, up - g * u)
        ay = np.where(on, a * sin1 - g, -g)
        # Forward surge about the mean progression.
        brake, spare = self.brake, self.spare
        at_take_off = self.surge0 + (spare - brake) * ts
        e = np.where(on, self.surge0 + spare * tau + brake * (ts * sin2 / (2 * np.pi) - tau),
                     at_take_off + spare * u)
        ve = np.where(on, spare + brake * (cos2 - 1), spare)
        ae = np.where(on, -(2 * np.pi * brake / ts) * sin2, 0.0)
        # Sway.
        w = self.side_speed
        x = sigma * np.where(on, 0.5 * w * tf + (self.lam * sag) * sin1, 0.5 * w * tf - w * u)
        vx = sigma * np.where(on, w * cos1, -w)
        ax = sigma * np.where(on, -self.lam * a * sin1, 0.0)
        return (np.stack([x, y, self.stride * p + e], axis=-1),
                np.stack([vx, vy, self.stride / self.period + ve], axis=-1),
                np.stack([ax, ay, ae], axis=-1))

    def friction(self) -> float:
        """The largest friction ratio ``|F_h| / F_v`` of the stance forces."""
        return float(np.hypot(self.mu, self.lam))


class RunModel(GaitModel):
    """A run: the root is solved so that the whole pose's centre of mass is on the
    designed path of :class:`Bounce`."""

    def __init__(self, style: GaitStyle, foot: Foot):
        super().__init__(style, foot)
        self.bounce = Bounce(style)

    def forward(self, p):
        """Forward position of the centre of mass and its first two derivatives (per
        phase); the root is solved to carry it (see :meth:`place_root`)."""
        st = self.style
        pos, vel, acc = self.bounce(p)
        return pos[..., 2], vel[..., 2] * st.period, acc[..., 2] * st.period ** 2

    def com_offset(self, skeleton, model):
        """Running: where the designed centre of mass sits, ``(3,)`` added to
        :class:`Bounce`'s path, and the mean offset of the centre of mass from the
        root ``(3,)`` (for a first guess of the root).

        Forward, the centre of mass is kept where the designed root path (the
        :meth:`forward` path, and footprints placed from it) puts it on average. Its
        height is the highest at which no leg of the solved poses is ever beyond
        ``reach`` of its length: found by the secant method on the largest excess over
        the legs' reach limits, to machine precision, on one cycle sampled finely
        (not on the clip's frames, so every frame rate gives the same curve).
        """
        n = 480
        p = np.arange(n) / n
        root_pos, root_rot, side = self.pelvis(p)
        legs = [self.leg(p, s)[0] for s in ("Left", "Right")]
        local = self.upper(p, root_rot, side)
        path = self.bounce(p)[0]
        root_pos[:, 0] = path[:, 0]
        limits = np.stack([self.reach_limit(skeleton, root_pos, root_rot, leg) for leg in legs])
        height = np.min(limits - path[:, 1])  # the designed root path at the legs' reach
        root_pos[:, 1] = path[:, 1] + height

        def com_of(root):
            return posed_com(skeleton, model, root, root_rot, local, legs)

        offset = np.mean(com_of(root_pos)[0] - root_pos, axis=0)
        offset[0] = 0.0  # left and right are mirror images half a cycle apart

        def excess(shift):
            root = solve_root(com_of, path + shift, path + shift - offset, "run")[0]
            return max(float(np.max(root[:, 1] - self.reach_limit(skeleton, root, root_rot, leg)))
                       for leg in legs)

        shift = offset + np.array([0.0, height, 0.0])
        a, fa = shift[1], excess(shift)
        b = a - fa
        for _ in range(30):
            shift[1] = b
            fb = excess(shift)
            # The excess is known to ~1e-12 cm (the root solve's precision), and the
            # secant converges superlinearly, so its last step lands on that floor.
            if abs(fb) < 1e-11:
                return shift, offset
            if fb == fa:
                break
            a, fa, b = b, fb, b - fb * (b - a) / (fb - fa)
        raise RuntimeError("run: the height at the legs' reach was not found")

    def place_root(self, skeleton, p, root_pos, root_rot, local, legs):
        model = mass_model(skeleton)
        shift, offset = self.com_offset(skeleton, model)
        target = self.bounce(p)[0] + shift
        return solve_root(
            lambda root: posed_com(skeleton, model, root, root_rot, local, legs),
            target, target - offset, "run")


def run(fps: float = FPS) -> Motion:
    """Run along +Z: 5 cycles of 0.7 s (171 steps/min), 2.38 m strides (3.4 m/s), with a
    ballistic flight of 0.098 s after every toe-off (see :class:`Bounce`)."""
    return gait_clip(RunModel, RUN, cycles(RUN, 5, fps), fps=fps, name="run")
