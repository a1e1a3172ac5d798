"""Synthetic human motion: the generator behind ``data-samples/``.

Every clip is constructed, not recorded or simulated, so each physical claim holds by
construction and can be checked exactly on the written files:

* Legs are posed by analytic two-bone IK from designed ankle trajectories, so a planted
  foot stays exactly where it was put.
* A planted foot rolls over three pivots, as real feet do (the heel, forefoot and toe
  rockers of clinical gait analysis, with the flat foot in between): a point on the
  sole under the back of the heel from heel strike to foot flat, the ball (the
  ``ToeBase`` joint) from heel-off, and the toe tip (the toe End Site) at the end of
  push-off. A pivot does not move while it carries the foot, and the pivot changes
  hands only where the rotation about it has stopped, so nothing skates and nothing
  pops. Swing feet leave and meet the floor steeply, never skimming along it.
* Designed curves are piecewise cubic or quintic Hermite through keys, so the motion is
  C1 with bounded acceleration, and gait curves are periodic in the gait phase, so
  cycle boundaries are seamless.
* In the run and the jump, the root is solved (Newton, per frame) so that the
  whole-body centre of mass of :func:`mocapcli.core.kinematics.mass_model` follows a
  designed C2 curve: an exact parabola under gravity while both feet are off the
  ground, and in stance one whose ground reaction ``M (c'' - g)`` pushes up (never
  pulls) and leans no further from the vertical than a designed friction ratio, well
  inside a friction cone of mu = 1. The run's comes from the forces (a half-sine push
  per step, :class:`_Bounce`), the jump's from key poses (:class:`_Stance`).

Lengths are centimetres, Y is up, the floor is ``y = 0``, and the rest pose is a T-pose
facing +Z with the character's left on +X. Nothing here is random and nothing reads the
machine, so the same code gives the same numbers everywhere. ``scripts/make_samples.py``
writes the clips; :data:`SAMPLES` lists them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core import quat
from mocapcli.core.kinematics import centre_of_mass, forward, mass_model
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton

__all__ = [
    "human_skeleton", "tall_skeleton", "Keys", "Foot", "GaitStyle", "NORMAL", "TIRED", "RUN",
    "gait", "walk", "walk_tired", "walk_fast", "run", "jump", "target_tall", "SAMPLES",
    "Sample", "FPS", "GRAVITY", "JumpDesign", "JUMP", "FAST", "quintic",
]

FPS = 60
#: Gravity in the clips' units (cm/s^2), pointing down -Y.
GRAVITY = np.array([0.0, -981.0, 0.0])
_DEG = np.pi / 180.0
_X, _Y, _Z = np.eye(3)

# ---------------------------------------------------------------------------
# Skeletons
# ---------------------------------------------------------------------------

_ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
_JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")

#: (name, parent, rest offset in cm) of the standard character: 1.75 m from the floor
#: to the top of the head, hip joints at 92 cm, T-pose with flat feet on the floor.
#: Left-side joints only; the right side is the mirror image (x -> -x). ``None``
#: marks an End Site (named ``<parent>_End``, as the BVH reader names them).
_HUMAN_TRUNK = (
    ("Hips", "", (0.0, 98.0, 0.0)),
    ("Spine", "Hips", (0.0, 11.0, 0.0)),
    ("Chest", "Spine", (0.0, 14.0, 0.0)),
    ("Neck", "Chest", (0.0, 24.0, 0.0)),
    ("Head", "Neck", (0.0, 10.0, 0.0)),
    (None, "Head", (0.0, 18.0, 0.0)),
)
_HUMAN_ARM = (
    ("LeftShoulder", "Chest", (3.0, 18.0, 0.0)),
    ("LeftArm", "LeftShoulder", (15.0, 0.0, 0.0)),
    ("LeftForeArm", "LeftArm", (29.0, 0.0, 0.0)),
    ("LeftHand", "LeftForeArm", (25.0, 0.0, 0.0)),
    (None, "LeftHand", (19.0, 0.0, 0.0)),
)
# The ankle sits 8 cm above the floor, the ball of the foot (ToeBase) 2 cm, and the toe
# tip (End Site) on the floor, so a flat foot touches y = 0 with its toe tip.
_HUMAN_LEG = (
    ("LeftUpLeg", "Hips", (9.0, -6.0, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -43.0, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -41.0, 0.0)),
    ("LeftToeBase", "LeftFoot", (0.0, -6.0, 14.0)),
    (None, "LeftToeBase", (0.0, -2.0, 6.5)),
)

#: The taller retarget target: 1.90 m, longer legs (hip joints at 104.5 cm, 55 % of the
#: height against 53 %), a three-bone spine, shorter neck, wider shoulders.
_TALL_TRUNK = (
    ("Hips", "", (0.0, 111.5, 0.0)),
    ("Spine", "Hips", (0.0, 9.0, 0.5)),
    ("Spine1", "Spine", (0.0, 11.0, 0.0)),
    ("Spine2", "Spine1", (0.0, 12.0, -0.5)),
    ("Neck", "Spine2", (0.0, 17.0, 0.0)),
    ("Head", "Neck", (0.0, 9.0, 1.5)),
    (None, "Head", (0.0, 20.5, 0.0)),
)
_TALL_ARM = (
    ("LeftShoulder", "Spine2", (4.0, 12.0, 0.0)),
    ("LeftArm", "LeftShoulder", (16.0, 0.0, 0.0)),
    ("LeftForeArm", "LeftArm", (31.0, 0.0, 0.0)),
    ("LeftHand", "LeftForeArm", (26.5, 0.0, 0.0)),
    (None, "LeftHand", (19.5, 0.0, 0.0)),
)
_TALL_LEG = (
    ("LeftUpLeg", "Hips", (9.5, -7.0, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -49.0, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -46.0, 0.0)),
    ("LeftToeBase", "LeftFoot", (0.0, -7.5, 15.5)),
    (None, "LeftToeBase", (0.0, -2.0, 7.0)),
)


def _mirror_table(table):
    out = []
    for name, parent, (x, y, z) in table:
        out.append((name and name.replace("Left", "Right"), parent.replace("Left", "Right"),
                    (-x, y, z)))
    return tuple(out)


def _build_skeleton(tables, root_channels, joint_channels, prefix="") -> Skeleton:
    names, parents, offsets, channels, ends = [], [], [], [], []
    for table in tables:
        for name, parent, offset in table:
            end = name is None
            full = f"{prefix}{parent}_End" if end else prefix + name
            names.append(full)
            parents.append(names.index(prefix + parent) if parent else -1)
            offsets.append(offset)
            channels.append(() if end else root_channels if not parent else joint_channels)
            ends.append(end)
    return Skeleton(tuple(names), np.array(parents), np.array(offsets), tuple(channels),
                    np.array(ends))


def human_skeleton() -> Skeleton:
    """The 21-joint, 1.75 m character of the motion samples (5 End Sites)."""
    return _build_skeleton(
        (_HUMAN_TRUNK, _HUMAN_ARM, _mirror_table(_HUMAN_ARM), _HUMAN_LEG,
         _mirror_table(_HUMAN_LEG)), _ROOT_CHANNELS, _JOINT_CHANNELS)


def tall_skeleton() -> Skeleton:
    """The 1.90 m retarget target: ``mixamorig:`` names, Z Y X rotation channels."""
    order = ("Zrotation", "Yrotation", "Xrotation")
    return _build_skeleton(
        (_TALL_TRUNK, _TALL_ARM, _mirror_table(_TALL_ARM), _TALL_LEG,
         _mirror_table(_TALL_LEG)), _ROOT_CHANNELS[:3] + order, order, prefix="mixamorig:")


# ---------------------------------------------------------------------------
# Curves
# ---------------------------------------------------------------------------

class Keys:
    """A C1 piecewise cubic Hermite curve through keys.

    Parameters
    ----------
    x : (n,) increasing key positions (times or gait phases)
    y : (n,) or (n, d) key values
    slopes : sequence of length n, optional
        dy/dx at each key; ``None`` entries are estimated from the neighbouring keys,
        monotonically (Fritsch-Carlson): 0 at a key that is a local extremum or next to
        a plateau, so held values stay held and curves never overshoot their keys. At
        the ends of a non-periodic curve they default to 0, so the curve can be held
        constant beyond its keys without a kink.
    period : float, optional
        Makes the curve periodic: keys must lie in ``[x[0], x[0] + period)``.

    Calling the curve returns ``(value, derivative)`` at any positions;
    :meth:`curvature` gives the second derivative (at a key: of the segment starting
    there, or with ``left=True`` of the one ending there).
    """

    def __init__(self, x: ArrayLike, y: ArrayLike, slopes=None, *, period: float | None = None):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        n = len(x)
        if slopes is None:
            slopes = [None] * n
        if period is not None:
            xs = np.concatenate([x[-1:] - period, x, x[:1] + period])
            ys = np.concatenate([y[-1:], y, y[:1]])
        else:
            xs, ys = x, y
        m = []
        for i, s in enumerate(slopes):
            if s is not None:
                m.append(np.broadcast_to(np.asarray(s, dtype=np.float64), y.shape[1:]))
            elif period is None and (i == 0 or i == n - 1):
                m.append(np.zeros(y.shape[1:]))
            else:
                k = i + 1 if period is not None else i
                left = (ys[k] - ys[k - 1]) / (xs[k] - xs[k - 1])
                right = (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k])
                central = (ys[k + 1] - ys[k - 1]) / (xs[k + 1] - xs[k - 1])
                limit = 3.0 * np.minimum(np.abs(left), np.abs(right))
                m.append(np.where(left * right > 0, np.clip(central, -limit, limit), 0.0))
        m = np.array(m)
        if period is not None:
            x = np.concatenate([x, x[:1] + period])
            y = np.concatenate([y, y[:1]])
            m = np.concatenate([m, m[:1]])
        self.x, self.y, self.m, self.period = x, y, m, period

    def _segment(self, at, left=False):
        at = np.asarray(at, dtype=np.float64)
        x = self.x
        if self.period is not None:
            at = x[0] + np.mod(at - x[0], self.period)
            if left:
                at = np.where(at == x[0], x[-1], at)
        inside = (at >= x[0]) & (at <= x[-1])
        at = np.clip(at, x[0], x[-1])
        i = np.searchsorted(x, at, side="left" if left else "right") - 1
        i = np.clip(i, 0, len(x) - 2)
        h = x[i + 1] - x[i]
        t = (at - x[i]) / h
        extra = (slice(None),) + (None,) * (self.y.ndim - 1)
        return inside[extra], t[extra], h[extra], self.y[i], self.y[i + 1], \
            self.m[i] * h[extra], self.m[i + 1] * h[extra]

    def curvature(self, at: ArrayLike, *, left: bool = False) -> NDArray[np.float64]:
        inside, t, h, ya, yb, ma, mb = self._segment(at, left)
        out = ((12 * t - 6) * ya + (6 * t - 4) * ma + (-12 * t + 6) * yb
               + (6 * t - 2) * mb) / h ** 2
        return out if self.period is not None else np.where(inside, out, 0.0)

    def __call__(self, at: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        inside, t, h, ya, yb, ma, mb = self._segment(at)
        t2, t3 = t * t, t * t * t
        value = ((2 * t3 - 3 * t2 + 1) * ya + (t3 - 2 * t2 + t) * ma
                 + (-2 * t3 + 3 * t2) * yb + (t3 - t2) * mb)
        slope = ((6 * t2 - 6 * t) * ya + (3 * t2 - 4 * t + 1) * ma
                 + (-6 * t2 + 6 * t) * yb + (3 * t2 - 2 * t) * mb) / h
        if self.period is None:
            slope = np.where(inside, slope, 0.0)
        return value, slope


def quintic(t: ArrayLike, t0: float, t1: float, start, end) -> NDArray[np.float64]:
    """C2 segment: positions on ``[t0, t1]`` matching ``(p, v, a)`` at both ends.

    ``start`` and ``end`` are ``(position, velocity, acceleration)`` triples of
    ``(d,)`` arrays; returns ``(len(t), d)``.
    """
    h = t1 - t0
    s = ((np.asarray(t, dtype=np.float64) - t0) / h)[:, None]
    s2, s3, s4, s5 = s ** 2, s ** 3, s ** 4, s ** 5
    (p0, v0, a0), (p1, v1, a1) = start, end
    return ((1 - 10 * s3 + 15 * s4 - 6 * s5) * p0
            + (s - 6 * s3 + 8 * s4 - 3 * s5) * h * np.asarray(v0)
            + (0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5) * h * h * np.asarray(a0)
            + (0.5 * s3 - s4 + 0.5 * s5) * h * h * np.asarray(a1)
            + (-4 * s3 + 7 * s4 - 3 * s5) * h * np.asarray(v1)
            + (10 * s3 - 15 * s4 + 6 * s5) * p1)


def _hermite(s, p0, m0, p1, m1):
    """Cubic Hermite between two states, vectorized; ``s`` in [0, 1], (N,) -> (N, d)."""
    s = s[:, None]
    s2, s3 = s * s, s * s * s
    return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 \
        + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1


def _smoothstep(s):
    """C1 ramp from 0 to 1 on [0, 1] and its derivative."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3 - 2 * s), 6 * s * (1 - s)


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


def _bump(s, peak_at: float = 0.5):
    """A smooth bump on [0, 1]: zero value and slope at both ends, maximum 1 at
    ``peak_at``: ``s^a (1-s)^b`` with ``a / (a + b) = peak_at`` and ``a, b >= 2``, so its
    second derivative stays bounded (the motion's acceleration is finite)."""
    n = max(5.0, 2.0 / peak_at, 2.0 / (1.0 - peak_at))
    a, b = n * peak_at, n * (1.0 - peak_at)
    top = peak_at ** a * (1 - peak_at) ** b
    s = np.clip(s, 0.0, 1.0)
    return s ** a * (1 - s) ** b / top


_QUINTIC_BASIS = np.array([   # monomial coefficients (s^0..s^5) of the quintic's basis
    [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],     # p0
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],       # v0 h
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],       # a0 h^2
    [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],        # a1 h^2
    [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],       # v1 h
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],      # p1
])


class _Stance:
    """Centre of mass on ``[t0, t1]`` while the feet push, under a bounded friction ratio.

    Vertically, the C2 quintic between the end states (position, velocity and
    acceleration), which fixes the vertical ground force per unit mass
    ``f(t) = c_y'' + g`` (a cubic). Horizontally, the acceleration is that force times a
    polynomial ratio, ``c_h'' = r(t) f(t)``, with ``r`` fixed at either end if given and
    its remaining coefficients solved (a small linear system) so that the curve meets
    the end positions and velocities. The ground reaction ``M (c'' - g)`` is then
    ``M f (r, 1)``: where ``f >= 0`` it pushes, never pulls, and its friction ratio is
    ``|r|`` exactly, so designing ``r`` designs the friction demand; and where ``f``
    vanishes (take-off, touch-down) the horizontal force vanishes with it, so the joins
    with the ballistic flight stay C2.

    ``start`` and ``end`` are ``(position (3,), velocity (3,), vertical acceleration)``;
    ``ratio_start`` / ``ratio_end`` are ``(2,)`` (x, z) ratios or ``None`` (free).
    """

    def __init__(self, t0: float, t1: float, start, end, ratio_start=None, ratio_end=None):
        P = np.polynomial.polynomial
        self.t0, self.t1 = t0, t1
        h = self.h = t1 - t0
        (p0, v0, a0), (p1, v1, a1) = start, end
        p0, v0, p1, v1 = (np.asarray(x, dtype=np.float64) for x in (p0, v0, p1, v1))
        vertical = _QUINTIC_BASIS.T @ np.array([p0[1], v0[1] * h, a0 * h * h, a1 * h * h,
                                                v1[1] * h, p1[1]])
        force = P.polyder(vertical, 2) / (h * h)
        force[0] -= GRAVITY[1]
        self.force = force  # per unit mass, in s = (t - t0) / h
        fixed = [(x, r) for x, r in ((0.0, ratio_start), (1.0, ratio_end)) if r is not None]
        n = 2 + len(fixed)
        pushed = [P.polymul(np.eye(n)[k], force) for k in range(n)]  # s^k f(s)
        system = np.array([[P.polyval(1.0, P.polyint(q)) * h for q in pushed],
                           [P.polyval(1.0, P.polyint(q, 2)) * h * h for q in pushed]]
                          + [[x ** k for k in range(n)] for x, _ in fixed])
        coef = np.zeros((len(vertical) + n + 1, 3))
        coef[:len(vertical), 1] = vertical
        self.ratio = np.zeros((n, 3))
        for axis, k in ((0, 0), (2, 1)):
            wanted = [v1[axis] - v0[axis], p1[axis] - p0[axis] - v0[axis] * h]
            wanted += [float(np.asarray(r)[k]) for _, r in fixed]
            r = np.linalg.solve(system, np.array(wanted))
            self.ratio[:, axis] = r
            path = P.polyint(P.polymul(r, force), 2) * h * h
            coef[:len(path), axis] = path
            coef[0, axis] += p0[axis]
            coef[1, axis] += v0[axis] * h
        self.coef = coef

    def __call__(self, t, nu: int = 0) -> NDArray[np.float64]:
        """Position (``nu = 0``) or its ``nu``-th time derivative ``(len(t), 3)``."""
        P = np.polynomial.polynomial
        s = (np.asarray(t, dtype=np.float64) - self.t0) / self.h
        c = P.polyder(self.coef, nu) / self.h ** nu if nu else self.coef
        return P.polyval(s, c).T

    def demand(self, n: int = 2001) -> tuple[float, float]:
        """Smallest vertical ground force per unit mass and largest friction ratio
        ``|F_h| / F_v`` over the segment (sampled densely)."""
        P = np.polynomial.polynomial
        s = np.linspace(0.0, 1.0, n)
        ratio = P.polyval(s, self.ratio[:, [0, 2]]).T
        return float(P.polyval(s, self.force).min()), float(np.linalg.norm(ratio, axis=-1).max())


# ---------------------------------------------------------------------------
# Rotations
# ---------------------------------------------------------------------------

def _rot(axis, angle):
    return quat.from_axis_angle(np.broadcast_to(axis, np.shape(angle) + (3,)), angle)


def _rx(a):
    return _rot(_X, a)


def _ry(a):
    return _rot(_Y, a)


def _rz(a):
    return _rot(_Z, a)


def _mirror(q):
    """The mirror image of a rotation through the YZ plane (left <-> right)."""
    return q * np.array([1.0, 1.0, -1.0, -1.0])


def _power(q, fraction):
    """``q ** fraction`` along the shorter arc."""
    q = np.where(q[..., :1] < 0, -q, q)
    return quat.exp(fraction * quat.log(q))


# ---------------------------------------------------------------------------
# Feet: the rocker model, planar in each foot's vertical plane
# ---------------------------------------------------------------------------

def _rot2(theta, v):
    """2-D vectors ``v (2,)`` turned by ``theta (N,)`` counter-clockwise -> (N, 2).

    Foot coordinates are (forward, up), so a positive angle lifts the toes."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)


@dataclass(frozen=True)
class Foot:
    """Rest geometry of a flat foot in its own (forward, up) plane.

    The origin is the floor point under the ankle. ``heel`` is the floor point under
    the back of the heel (not a skeleton joint), ``ball`` the ToeBase joint and ``tip``
    the toe End Site. Pitch angles are measured from this flat pose: the foot's
    ``pitch`` is positive with the toes up, the toe segment's ``toe`` likewise.
    """

    ankle: NDArray[np.float64]
    heel: NDArray[np.float64]
    ball: NDArray[np.float64]
    tip: NDArray[np.float64]

    @classmethod
    def of(cls, skeleton: Skeleton, side: str = "Left", heel_back: float = 5.0) -> Foot:
        toe = skeleton.offsets[skeleton.joint_index(f"{side}ToeBase")]
        end = skeleton.offsets[skeleton.joint_index(f"{side}ToeBase_End")]
        height = -(toe[1] + end[1])  # the toe tip touches the floor when the foot is flat
        return cls(ankle=np.array([0.0, height]), heel=np.array([-heel_back, 0.0]),
                   ball=np.array([toe[2], height + toe[1]]),
                   tip=np.array([toe[2] + end[2], 0.0]))

    def planted(self, pitch, dpitch, toe, dtoe):
        """Ankle position and its derivative ``(N, 2)`` for a foot on the floor.

        The pivot follows from the angles: the heel while the toes are up
        (``pitch > 0``), the toe tip while the toe segment is lifted at the back
        (``toe < 0``), the ball otherwise (this includes the flat foot). The formulas
        agree where the mode changes (the angle there is 0), and the curves reach those
        points with zero angular velocity, so position and velocity are continuous.
        """
        pitch, dpitch = np.asarray(pitch), np.asarray(dpitch)
        quarter = 0.5 * np.pi
        lever = self.ankle - self.ball
        ankle = self.ball + _rot2(pitch, lever)
        vel = dpitch[:, None] * _rot2(pitch + quarter, lever)
        heel = pitch > 0
        if heel.any():
            lever_h = self.ankle - self.heel
            ankle = np.where(heel[:, None], self.heel + _rot2(pitch, lever_h), ankle)
            vel = np.where(heel[:, None], dpitch[:, None] * _rot2(pitch + quarter, lever_h), vel)
        tip = toe < 0
        if tip.any():
            lever_t = self.ball - self.tip
            ball = self.tip + _rot2(toe, lever_t)
            ankle = np.where(tip[:, None], ball + _rot2(pitch, lever), ankle)
            vel = np.where(tip[:, None], dtoe[:, None] * _rot2(toe + quarter, lever_t)
                           + dpitch[:, None] * _rot2(pitch + quarter, lever), vel)
        return ankle, vel

    def points(self, ankle, pitch, toe):
        """Heel, ball and tip ``(N, 2)`` of a foot posed by its ankle and angles."""
        ball = ankle + _rot2(pitch, self.ball - self.ankle)
        return (ankle + _rot2(pitch, self.heel - self.ankle), ball,
                ball + _rot2(toe, self.tip - self.ball))


def _rot_accel(theta, dtheta, ddtheta, v):
    """Second derivative of ``_rot2(theta(t), v)``: ``theta'' J R v - theta'^2 R v``."""
    return (ddtheta[:, None] * _rot2(theta + 0.5 * np.pi, v)
            - (dtheta ** 2)[:, None] * _rot2(theta, v))


def _to_world(origin, yaw, planar):
    """Planar foot coordinates (forward, up) -> 3-D points of a footprint."""
    fwd = np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], axis=-1)
    return origin + planar[..., :1] * fwd + planar[..., 1:] * _Y


def _foot_rotation(yaw, pitch):
    """World rotation of a foot segment turned ``yaw`` about Y, toes up by ``pitch``."""
    return quat.mul(_ry(yaw), _rx(-pitch))


# ---------------------------------------------------------------------------
# Legs: analytic two-bone IK
# ---------------------------------------------------------------------------

def _two_bone_ik(hip, ankle, pole, thigh, shank):
    """World rotations of thigh and shank putting the ankle on its target.

    The knee lies in the plane of the hip-ankle line and ``pole`` (the direction the
    knee points), on the pole's side. Bones point down their joint's local -Y at rest
    and the knee hinges about local +X, as in the skeleton's T-pose.

    Returns thigh and shank rotations ``(N, 4)`` and the extension ratio
    ``|ankle - hip| / (thigh + shank)`` (1 is a straight leg).
    """
    d_vec = ankle - hip
    d = np.linalg.norm(d_vec, axis=-1)
    ratio = d / (thigh + shank)
    d = np.minimum(d, (thigh + shank) * (1 - 1e-12))  # only reached by bad designs
    u = d_vec / np.linalg.norm(d_vec, axis=-1, keepdims=True)
    along = (thigh ** 2 - shank ** 2 + d ** 2) / (2 * d)
    across = np.sqrt(np.maximum(thigh ** 2 - along ** 2, 0.0))
    p = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    knee = hip + along[:, None] * u + across[:, None] * p
    hinge = np.cross(p, u)
    hinge /= np.linalg.norm(hinge, axis=-1, keepdims=True)

    def frame(direction):
        y = -direction / np.linalg.norm(direction, axis=-1, keepdims=True)
        return quat.from_matrix(np.stack([hinge, y, np.cross(hinge, y)], axis=-1))

    return frame(knee - hip), frame(ankle - knee), ratio


@dataclass
class _Leg:
    """What a leg must do in every frame (world / heading-frame quantities)."""

    side: str                       # "Left" or "Right"
    ankle: NDArray[np.float64]      # (T, 3) ankle joint target
    foot: NDArray[np.float64]       # (T, 4) world rotation of the foot segment
    toe: NDArray[np.float64]        # (T, 4) world rotation of the toe segment
    pole: NDArray[np.float64]       # (T, 3) where the knee points


def _pose(skeleton: Skeleton, root_pos, root_rot, local: dict, legs: list[_Leg]):
    """Local rotations ``(T, J, 4)`` of a full pose, and leg extension ratios ``(T, 2)``."""
    T = len(root_pos)
    rot = quat.identity((T, skeleton.n_joints))
    rot[:, 0] = root_rot
    for name, q in local.items():
        rot[:, skeleton.joint_index(name)] = q
    ratios = []
    for leg in legs:
        up, knee, ankle, toe = (skeleton.joint_index(leg.side + n)
                                for n in ("UpLeg", "Leg", "Foot", "ToeBase"))
        hip = root_pos + quat.mul_vec(root_rot, skeleton.offsets[up])
        thigh_q, shank_q, ratio = _two_bone_ik(hip, leg.ankle, leg.pole,
                                               skeleton.bone_lengths[knee],
                                               skeleton.bone_lengths[ankle])
        rot[:, up] = quat.inv_mul(root_rot, thigh_q)
        rot[:, knee] = quat.inv_mul(thigh_q, shank_q)
        rot[:, ankle] = quat.inv_mul(shank_q, leg.foot)
        rot[:, toe] = quat.inv_mul(leg.foot, leg.toe)
        ratios.append(ratio)
    return quat.unroll(rot, axis=0), np.stack(ratios, axis=-1)


def _upper_body(root_rot, *, trunk_flex, trunk_yaw, trunk_side, head_pitch, arm_swing,
                arm_down, elbow, shoulder_forward, wrist) -> dict:
    """Local rotations of spine, neck, head and arms from a few designed angles.

    Angles are ``(T,)`` radians; ``arm_swing``, ``elbow`` are ``(left, right)`` pairs.
    The trunk bends 40 % at Spine and 60 % at Chest. The head is stabilised in the
    world: Neck and Head share the rotation that makes the head face forward (+Z
    before the clip is turned to its heading), pitched down by ``head_pitch``. Arm swing
    is measured from the vertical (arms hang with gravity however the trunk leans),
    positive forward.
    """
    def trunk(share):
        return quat.mul(quat.mul(_ry(share * trunk_yaw), _rx(share * trunk_flex)),
                        _rz(share * trunk_side))

    spine, chest = trunk(0.4), trunk(0.6)
    chest_world = quat.mul(quat.mul(root_rot, spine), chest)
    half = _power(quat.inv_mul(chest_world, _rx(head_pitch)), 0.5)
    # How far the shoulder frame is pitched forward: arms fixed to a trunk that leans
    # forward would point back, so they turn forward by as much to hang vertically.
    # (A positive turn about +X swings a hanging arm backward.)
    chest_fwd = quat.mul_vec(chest_world, _Z)
    lean = np.arctan2(-chest_fwd[:, 1], np.hypot(chest_fwd[:, 0], chest_fwd[:, 2]))
    out = {"Spine": spine, "Chest": chest, "Neck": half, "Head": half}
    for k, side in enumerate(("Left", "Right")):
        shoulder = _ry(-shoulder_forward)
        arm = quat.mul(_rx(-lean - arm_swing[k]), _rz(-arm_down))
        fore = _rot(-_Y, elbow[k])
        hand = _rot(-_Y, wrist)
        if side == "Right":
            shoulder, arm, fore, hand = map(_mirror, (shoulder, arm, fore, hand))
        out.update({f"{side}Shoulder": shoulder, f"{side}Arm": arm,
                    f"{side}ForeArm": fore, f"{side}Hand": hand})
    return out


# ---------------------------------------------------------------------------
# Walking and running
# ---------------------------------------------------------------------------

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
    (:class:`_Bounce`) and the root is solved in every frame to put it there. Its bob
    follows from the timing; ``sway`` and ``surge`` set how hard the feet push
    sideways and fore and aft; its mean height is the one at which the most extended
    leg in the cycle is at ``reach``.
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

RUN = replace(
    NORMAL, period=0.7, stride=238.0, duty=0.36, foot_flat=0.05, heel_off=0.15,
    toe_pivot=0.29, strike_pitch=8.0, heel_off_pitch=35.0, toe_off_pitch=70.0,
    toe_off_toe=25.0, mid_swing_pitch=-10.0, clearance=30.0, clearance_peak=0.35,
    stance_knee=None, reach=0.985, foot_lead=0.09, step_width=6.0, toe_out=4.0,
    sway=1.5, surge=0.04, pelvis_yaw=6.0, pelvis_list=4.0, pelvis_tilt=4.0, trunk_flex=7.0,
    trunk_counter=10.0, head_pitch=3.0, arm_swing=35.0, arm_mean=-5.0, arm_down=80.0,
    elbow=85.0, elbow_swing=15.0, wrist=10.0)


class _Bounce:
    """The centre of mass of a steady run, from the ground forces that move it.

    Every step (half a cycle) is one stance on one foot, ``duty * period`` long, then a
    flight. In stance the floor pushes up with a half sine, ``A sin(pi s)`` per unit mass
    (``s`` from 0 at heel strike to 1 at toe-off; the spring-mass runner's profile),
    and its horizontal parts are that force times a ratio: ``-mu cos(pi s)`` fore and
    aft (braking, then propulsion, with no net impulse) and ``lam`` toward the midline.
    So the force rises from and falls back to zero at the contact's ends, the centre
    of mass is C2, and the friction ratio is at most ``hypot(mu, lam)``. In flight it
    is zero: the centre of mass follows an exact parabola under :data:`GRAVITY`.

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


class _Gait:
    """The gait curves of a style, as functions of the gait phase ``p`` (cycles).

    Left heel strikes happen at integer ``p``, right ones half a cycle later.
    """

    def __init__(self, style: GaitStyle, foot: Foot):
        st = self.style = style
        self.foot = foot
        d = _DEG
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
        self.bounce = _Bounce(st) if st.stance_knee is None else None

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
        yaw = -st.pelvis_yaw * _DEG * np.cos(2 * np.pi * p)
        side = st.pelvis_list * _DEG * np.sin(2 * np.pi * (p + 0.05))
        tilt = st.pelvis_tilt * _DEG * (1.0 - 0.3 * np.cos(4 * np.pi * (p - mid)))
        rot = quat.mul(quat.mul(_ry(yaw), _rx(tilt)), _rz(side))
        return pos, rot, side

    def forward(self, p):
        """Root forward position and its first two derivatives (per phase): the mean
        speed, slowest at mid-stance (braking, then propulsion). Running: the centre of
        mass's (the root is solved to carry it; see :meth:`pose`)."""
        st = self.style
        if self.bounce is not None:
            pos, vel, acc = self.bounce(p)
            return pos[..., 2], vel[..., 2] * st.period, acc[..., 2] * st.period ** 2
        arg = 4 * np.pi * (p - 0.5 * st.duty)
        return (st.stride * (p - st.surge * np.sin(arg) / (4 * np.pi)),
                st.stride * (1 - st.surge * np.cos(arg)),
                st.stride * st.surge * 4 * np.pi * np.sin(arg))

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
        return origin, np.full_like(k, sign * st.toe_out * _DEG)

    def planted(self, k, s, side):
        """Ankle (3-D) and d ankle / d phase of a planted foot at fraction ``s``."""
        pitch, dpitch = self.pitch(s)
        toe, dtoe = self.toe(s, pitch, dpitch)
        ankle, vel = self.foot.planted(pitch, dpitch, toe, dtoe)
        origin, yaw = self.footprint(k, side)
        return _to_world(origin, yaw, ankle), _to_world(0.0, yaw, vel)

    def lift_off_acceleration(self, k, side):
        """Ankle acceleration (3-D, per phase^2) at toe-off that leaves the toe tip
        without horizontal acceleration (the vertical component is not used)."""
        st, foot = self.style, self.foot
        lo = np.full_like(k, st.duty)
        pitch, dpitch = self.pitch(lo)
        ddpitch = self.pitch.curvature(lo)
        bend, dbend = self.toe_bend(lo)
        toe, dtoe, ddtoe = pitch + bend, dpitch + dbend, ddpitch + self.toe_bend.curvature(lo)
        tip = (_rot_accel(pitch, dpitch, ddpitch, foot.ball - foot.ankle)
               + _rot_accel(toe, dtoe, ddtoe, foot.tip - foot.ball))
        _, yaw = self.footprint(k, side)
        return _to_world(0.0, yaw, -tip)

    def strike_acceleration(self, k, side):
        """Ankle acceleration (3-D, per phase^2) at heel strike that leaves the heel
        without horizontal acceleration (the vertical component is not used)."""
        pitch, dpitch = self.pitch(np.ones_like(k))
        ddpitch = self.pitch.curvature(np.ones_like(k), left=True)
        heel = _rot_accel(pitch, dpitch, ddpitch, self.foot.heel - self.foot.ankle)
        _, yaw = self.footprint(k, side)
        return _to_world(0.0, yaw, -heel)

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
            path = _hermite(sigma, a0, v0 * span, a1, v1 * span)
            flat = [0, 2]
            path[:, flat] = _swing_quintic(sigma, a0[:, flat], v0[:, flat] * span, c0[:, flat],
                                           a1[:, flat], v1[:, flat] * span, c1[:, flat])
            f0, f1, f = self.forward(p0), self.forward(p1), self.forward(p[swing])
            carried = f[0] + _swing_quintic(
                sigma, (a0[:, 2] - f0[0])[:, None], ((v0[:, 2] - f0[1]) * span)[:, None],
                (c0[:, 2] - f0[2] * span ** 2)[:, None],
                (a1[:, 2] - f1[0])[:, None], ((v1[:, 2] - f1[1]) * span)[:, None],
                (c1[:, 2] - f1[2] * span ** 2)[:, None])[:, 0]
            w = _smoothstep(sigma)[0]
            path[:, 2] = (1 - w) * carried + w * path[:, 2]
            path += (st.clearance * _bump(sigma, st.clearance_peak)
                     + st.set_down * _bump(sigma, 0.6))[:, None] * _Y
            ankle[swing] = path
        _, yaw = self.footprint(k, side)
        leg = _Leg(side, ankle, _foot_rotation(yaw, pitch), _foot_rotation(yaw, toe),
                   quat.mul_vec(_ry(yaw), _Z))
        return leg, (pitch, toe)

    # ------------------------------------------------------------ upper body
    def upper(self, p, root_rot, side_tilt):
        st = self.style
        d = _DEG
        swing = st.arm_swing * d * np.cos(2 * np.pi * (p - 0.04))  # arms lag the legs a little
        left, right = st.arm_mean * d - swing, st.arm_mean * d + swing
        amp = max(st.arm_swing * d, 1e-9)
        return _upper_body(
            root_rot,
            trunk_flex=st.trunk_flex * d + 0.25 * st.pelvis_tilt * d * np.cos(4 * np.pi * p),
            trunk_yaw=st.trunk_counter * d * np.cos(2 * np.pi * p),
            trunk_side=-0.6 * side_tilt, head_pitch=np.full_like(p, st.head_pitch * d),
            arm_swing=(left, right), arm_down=st.arm_down * d,
            elbow=(st.elbow * d + st.elbow_swing * d * (left - st.arm_mean * d) / amp,
                   st.elbow * d + st.elbow_swing * d * (right - st.arm_mean * d) / amp),
            shoulder_forward=st.shoulder_forward * d, wrist=st.wrist * d)

    # ---------------------------------------------------------------- height
    def _hip(self, skeleton, root_pos, root_rot, side):
        up = skeleton.joint_index(side + "UpLeg")
        length = skeleton.bone_lengths[up + 1] + skeleton.bone_lengths[up + 2]
        return root_pos + quat.mul_vec(root_rot, skeleton.offsets[up]), length

    def support_height(self, skeleton, p, root_pos, root_rot, legs):
        """Root height from the legs (see :class:`GaitStyle`).

        Candidates: each planted leg's support height, weighted by how much of the
        body it carries, and each leg's reach limit (the height at which it would be
        ``reach`` of its length from its ankle target, in stance or swing), weight 1.
        The result is the smooth minimum ``-soft * log(sum w exp(-h / soft))``: never
        above a reach limit or a fully weighted support, C-infinity in its inputs, and
        a support with weight ``w -> 0`` stops mattering smoothly.
        """
        st = self.style
        keys = np.array(st.stance_knee)
        knee = Keys(keys[:, 0], keys[:, 1] * _DEG)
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
            weights.append(np.where(planted, _smoothstep(s / ramp)[0]
                                    * _smoothstep((st.duty - s) / ramp)[0], 0.0))
        h, w = np.stack(heights), np.stack(weights)
        low = np.min(h, axis=0)
        soft = 1.0  # cm: how softly one candidate takes over from another
        terms = np.where(w > 0, w * np.exp(-(np.where(np.isfinite(h), h, low) - low) / soft), 0)
        return low - soft * np.log(terms.sum(axis=0))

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

    def com_offset(self, skeleton, model):
        """Running: where the designed centre of mass sits, ``(3,)`` added to
        :class:`_Bounce`'s path, and the mean offset of the centre of mass from the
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
            return _posed_com(skeleton, model, root, root_rot, local, legs)

        offset = np.mean(com_of(root_pos)[0] - root_pos, axis=0)
        offset[0] = 0.0  # left and right are mirror images half a cycle apart

        def excess(shift):
            root = _solve_root(com_of, path + shift, path + shift - offset, "run")[0]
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

    # ------------------------------------------------------------------ pose
    def pose(self, skeleton, p):
        root_pos, root_rot, side = self.pelvis(p)
        legs, feet = zip(*(self.leg(p, s) for s in ("Left", "Right")), strict=True)
        local = self.upper(p, root_rot, side)
        if self.bounce is None:
            root_pos[:, 1] = self.height_curve(skeleton)(p)
            rot, ratios = _pose(skeleton, root_pos, root_rot, local, list(legs))
        else:
            # Running: the root is solved so that the whole pose's centre of mass is on
            # the designed path.
            model = mass_model(skeleton)
            shift, offset = self.com_offset(skeleton, model)
            target = self.bounce(p)[0] + shift
            root_pos, rot, ratios = _solve_root(
                lambda root: _posed_com(skeleton, model, root, root_rot, local, list(legs)),
                target, target - offset, "run")
        return root_pos, rot, ratios, legs, feet


def _posed_com(skeleton: Skeleton, model, root_pos, root_rot, local: dict, legs: list[_Leg]):
    """Centre of mass ``(T, 3)``, local rotations and leg extension ratios of the pose
    of :func:`_pose` with its root at ``root_pos``."""
    rot, ratios = _pose(skeleton, root_pos, root_rot, local, legs)
    tr = np.broadcast_to(skeleton.offsets, rot.shape[:2] + (3,)).copy()
    tr[:, 0] = root_pos
    return centre_of_mass(forward(skeleton.parents, rot, tr)[1], model), rot, ratios


def _solve_root(com_of, target, root_pos, name: str):
    """Root positions ``(T, 3)`` that put the centre of mass on ``target (T, 3)``.

    ``com_of(root_pos)`` poses the body on a root path and returns its centre of mass
    ``(T, 3)`` followed by anything else of that pose; the solve is Newton's, per frame,
    from ``root_pos``, with a finite-difference Jacobian (the legs are re-solved for every
    root, so the map is close to, but not exactly, a translation). Returns the root and
    the rest of ``com_of``'s answer for it.
    """
    step = 1e-4  # cm, for the finite-difference Jacobian (it only steers the iteration)
    for _ in range(50):
        g, *rest = com_of(root_pos)
        residual = g - target
        # Converged to machine precision, so the result does not depend on the path
        # the iteration took (and the written digits not on the platform).
        if np.abs(residual).max() < 1e-12:
            return (root_pos, *rest)
        jac = np.stack([(com_of(root_pos + step * e)[0] - g) / step for e in np.eye(3)],
                       axis=-1)
        root_pos = root_pos - np.linalg.solve(jac, residual[..., None])[..., 0]
    raise RuntimeError(f"{name}: the root solve did not converge")


def _check_feet(foot: Foot, legs, feet, name: str, *, tol: float = 1e-9) -> None:
    """Raise if a designed foot point (including the virtual heel) goes below the floor."""
    for leg, (pitch, toe) in zip(legs, feet, strict=True):
        # Heights do not depend on the foot's place or heading, only on the ankle height.
        ankle = np.stack([np.zeros(len(pitch)), leg.ankle[:, 1]], axis=-1)
        lowest = min(float(np.min(pt[:, 1])) for pt in foot.points(ankle, pitch, toe))
        if lowest < -tol:
            raise RuntimeError(f"{name}: the {leg.side.lower()} foot goes {-lowest:.3g} cm "
                               "below the floor; adjust the design")


def gait(style: GaitStyle, phase: ArrayLike, *, fps: float = FPS, heading_deg: float = 0.0,
         name: str = "gait") -> Motion:
    """A gait clip sampled at the given gait phases (cycles; left heel strikes at
    integers), one frame per phase value at ``fps``, starting at the origin and turned
    ``heading_deg`` degrees left of +Z."""
    sk = human_skeleton()
    g = _Gait(style, Foot.of(sk))
    root_pos, rot, ratios, legs, feet = g.pose(sk, np.asarray(phase, dtype=np.float64))
    if ratios.max() >= 1.0 - 1e-6:
        raise RuntimeError(f"{name}: a leg cannot reach its foot target")
    _check_feet(g.foot, legs, feet, name)
    # Start at the origin, then turn the whole walk to its heading. Only the root moves:
    # every other rotation is local, and the floor is unchanged.
    root_pos = root_pos - root_pos[0] * np.array([1.0, 0.0, 1.0])
    turn = _ry(np.float64(heading_deg * _DEG))
    root_pos = quat.mul_vec(turn, root_pos)
    rot = rot.copy()
    rot[:, 0] = quat.mul(turn, rot[:, 0])
    return Motion.from_rotations(sk, rot, 1.0 / fps, root_positions=root_pos)


def _cycles(style: GaitStyle, n: int, fps: float):
    """Phases of ``n`` whole cycles plus the closing frame; a cycle is a whole number
    of frames, so the clip is exactly periodic frame by frame."""
    per_cycle = round(style.period * fps)
    if abs(per_cycle - style.period * fps) > 1e-9:
        raise ValueError(f"a {style.period} s cycle is not a whole number of frames at {fps} fps")
    return np.arange(n * per_cycle + 1) / per_cycle


def walk(fps: float = FPS) -> Motion:
    """Normal walk along +Z: 5 cycles of 1.1 s (109 steps/min), 1.40 m strides."""
    return gait(NORMAL, _cycles(NORMAL, 5, fps), fps=fps, name="walk")


def walk_tired(fps: float = FPS) -> Motion:
    """Tired walk: same character and heading, 5 cycles of 1.3 s, 1.00 m strides."""
    return gait(TIRED, _cycles(TIRED, 5, fps), fps=fps, name="walk_tired")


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
    return gait(FAST, phase, fps=fps, heading_deg=FAST_HEADING, name="walk_fast")


def run(fps: float = FPS) -> Motion:
    """Run along +Z: 5 cycles of 0.7 s (171 steps/min), 2.38 m strides (3.4 m/s), with a
    ballistic flight of 0.098 s after every toe-off (see :class:`_Bounce`)."""
    return gait(RUN, _cycles(RUN, 5, fps), fps=fps, name="run")


# ---------------------------------------------------------------------------
# Standing broad jump
# ---------------------------------------------------------------------------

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
        d = _DEG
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
        return origin, sign * self.d.toe_out * _DEG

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
        return _to_world(origin, yaw, ankle), _to_world(0.0, yaw, vel)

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
            out.append(_Leg(side, ankle, _foot_rotation(yaw, pitch), _foot_rotation(yaw, toe),
                            quat.mul_vec(_ry(yaw), _Z)))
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
        rel = _hermite(s, a0 - h0, (v0 - dh0) * span, a1 - h1, -dh1 * span)
        rel += self.d.tuck * _bump(s, 0.45)[:, None] * _Y
        return hip + rel

    # ------------------------------------------------------------ upper body
    def root_rotation(self, t):
        return _rx(self.tilt(t)[0])

    def upper(self, t, root_rot):
        arms = self.arms(t)[0]
        elbows = self.elbows(t)[0]
        zero = np.zeros_like(t)
        return _upper_body(root_rot, trunk_flex=self.flex(t)[0], trunk_yaw=zero,
                           trunk_side=zero, head_pitch=self.head(t)[0], arm_swing=(arms, arms),
                           arm_down=82.0 * _DEG, elbow=(elbows, elbows), shoulder_forward=0.0,
                           wrist=5.0 * _DEG)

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
        return _posed_com(self.sk, self.model, root_pos, root_rot, local, legs)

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
        lean = lean_deg * _DEG
        hip = np.array([offset[0], ankle[1] + sagittal * np.cos(lean),
                        ankle[2] + sagittal * np.sin(lean)])
        return hip - offset


def jump(design: JumpDesign = JUMP, fps: float = FPS) -> Motion:
    """Standing broad jump along +Z: stand, countermovement, take-off, 0.4 s of ballistic
    flight over 1.5 m (ankle to ankle), landing, recovery to standing; 3.2 s.

    The centre of mass is designed first, as C2 stance segments between key poses
    (:class:`_Stance`: vertically quintic, horizontally pushed by the designed fraction
    of the vertical ground force, at most ``max_ratio``) and an exact parabola (gravity
    9.81 m/s^2) in flight; the take-off velocity is the one that carries it from the
    take-off pose to the landing pose in the flight time. The root is then solved in
    every frame so that the mass model's centre of mass of the whole pose is exactly
    on that curve.
    """
    sol = _jump_solution(design, fps)
    if sol["ratios"].max() >= 1.0 - 1e-6:
        raise RuntimeError("jump: a leg cannot reach its foot target")
    _check_feet(sol["foot"], sol["legs"], sol["feet"], "jump")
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
        _Stance(d.crouch_start, d.crouch_bottom, (com["stand"], zero, 0.0),
                (com["crouch"], forward_at_crouch, d.crouch_lift),
                (0.0, 0.0), (0.0, d.crouch_ratio)),
        _Stance(d.crouch_bottom, t0, (com["crouch"], forward_at_crouch, d.crouch_lift),
                (com["take_off"], v0, g), (0.0, d.crouch_ratio), (0.0, d.take_off_ratio)),
        _Stance(t1, d.landing_bottom, (com["landing"], v1, g),
                (com["landing_low"], zero, d.landing_lift), None, (0.0, 0.0)),
        _Stance(d.landing_bottom, d.standing, (com["landing_low"], zero, d.landing_lift),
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
        w, dw = _smoothstep((time - t0) / flight)
        a = hip_keys["take_off"][side] - com["take_off"]
        b = hip_keys["landing"][side] - com["landing"]
        return p + a + w[:, None] * (b - a), v + (dw / flight)[:, None] * (b - a)

    t = np.arange(round(d.end * fps) + 1) / fps
    target = com_path(t)
    posed = jm.posed(t, hips_air)
    root_pos, rot, ratios = _solve_root(lambda r: jm.com(posed, r), target,
                                        target + (roots["stand"] - com["stand"]), "jump")
    _, _, legs, feet = posed
    return {"skeleton": sk, "foot": jm.foot, "t": t, "root": root_pos, "rotations": rot,
            "ratios": ratios, "legs": legs, "feet": feet, "com": target,
            "take_off_velocity": v0, "stances": stances}


# ---------------------------------------------------------------------------
# Retarget target and the list of samples
# ---------------------------------------------------------------------------

def target_tall(fps: float = 30.0) -> Motion:
    """The 1.90 m ``mixamorig:`` character standing in its T-pose: 4 frames at 30 fps."""
    sk = tall_skeleton()
    rot = quat.identity((4, sk.n_joints))
    return Motion.from_rotations(sk, rot, 1.0 / fps, root_positions=sk.offsets[0])


@dataclass(frozen=True)
class Sample:
    make: Callable[[], Motion]
    summary: str


#: File name -> generator and one-line summary, in the order they are written.
SAMPLES = {
    "walk.bvh": Sample(walk, "normal walk, 5 cycles of 1.1 s, 1.40 m strides"),
    "walk_tired.bvh": Sample(walk_tired, "tired walk, 5 cycles of 1.3 s, 1.00 m strides"),
    "walk_fast.bvh": Sample(walk_fast, "faster walk, 0.95 s cycles +-6 %, heading 20 deg"),
    "run.bvh": Sample(run, "run, 5 cycles of 0.7 s, 2.38 m strides, ballistic flights"),
    "jump.bvh": Sample(jump, "standing broad jump, 0.4 s ballistic flight"),
    "target_tall.bvh": Sample(target_tall, "1.90 m mixamorig: character, T-pose"),
}
