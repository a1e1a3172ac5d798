"""Fourier style interpolation and extrapolation of cyclic motions (Unuma et al. 1995).

A cyclic motion (a walk, a run) is cut to one cycle, resampled to ``M`` (odd) samples,
and every degree of freedom becomes a Fourier series in the cycle's phase ``tau``
(measured in cycles, ``0 <= tau < 1``)::

    x(tau) = Re sum_{n=0..N} X_n exp(2 pi i n tau)        (X_0 real: the mean)

so ``|X_n|`` is the amplitude and ``arg X_n`` the phase of harmonic ``n``. With all
``(M - 1) / 2`` harmonics the series passes exactly through the samples; with ``N`` the
dropped harmonics are the residual (reported, and non-increasing in ``N``).

Degrees of freedom are never Euler angles:

* each joint's local rotation is an exponential map about that joint's Markley mean over
  the cycle, ``r = log(q_mean^-1 q)`` (a rotation vector in radians; small, continuous
  and free of wraps), so ``q = q_mean exp(r)`` is a unit quaternion for any ``r``;
* the trajectory joint (the pelvis) is its height, its ground velocity in the heading
  frame (lateral, forward), the heading's yaw rate, and its rotation relative to the
  heading frame (an exponential map like the joints). Global ground positions drift and
  are not periodic; they are integrated back from the velocities on synthesis. The mean
  yaw rate (how fast the path turns) is the clip's, measured from the direction of
  travel over whole cycles, not from the swaying hip line at the cycle's two ends;
* animated local translations of other joints are used as they are.

Style operations act per channel and harmonic: amplitudes are interpolated linearly,
phases along the shortest arc, means linearly (rotation means by slerp) and the period
linearly. A style *difference* ``B - A`` added to a base ``C`` with weight ``beta`` uses
the same terms (``|X_C| + beta (|X_B| - |X_A|)``, ``arg X_C + beta wrap(arg X_B - arg X_A)``,
``q_C exp(beta log(q_A^-1 q_B))``); interpolation is the case ``C = A``, ``beta = s``,
and ``s`` outside ``[0, 1]`` extrapolates. An amplitude that extrapolation would make
negative stops at zero (a negative amplitude would reverse the harmonic's phase).

Before mixing, the other cycles are phase-aligned to ``A``: by default by maximizing the
multi-channel cross-correlation over a continuous phase shift (evaluated exactly from
the coefficients), or by a reference joint's first harmonic, or by heel strikes.

Blending joint angles is not linear in foot positions, so a blend's stance feet slide
(0.2-0.4 m/s half way between recorded walks). ``plant_feet`` re-derives the root's
heading-frame velocity from the stance feet where the source cycles have them planted;
joint rotations are untouched.

References: M. Unuma, K. Anjyo, R. Takeuchi, "Fourier principles for emotion-based
human figure animation", SIGGRAPH 1995.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core import quat
from mocapcli.core.heading import facing, ground_axes, heading_angles, side_joints, yaw_rotation
from mocapcli.core.kinematics import forward, limb_chains, world_transforms
from mocapcli.core.motion import Motion
from mocapcli.core.naming import side_of
from mocapcli.core.quat import wrap_angle
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import UP_AXES, Units, resolve_units, up_vector
from mocapcli.errors import MotionError
from mocapcli.ops import contacts as contacts_op

__all__ = [
    "ChannelLayout", "PeriodEstimate", "CycleAnalysis", "StyleResult", "channel_layout",
    "detect_period", "analyze", "align_phase", "synthesize", "evaluate", "style",
    "interpolate_phase", "match_skeleton", "ALIGN_METHODS", "DEFAULT_HARMONICS",
    "DEFAULT_MIN_PERIOD",
]

Array = NDArray[np.float64]

_TWO_PI = 2.0 * np.pi
#: Harmonics kept by default: Unuma's judgement; walks keep > 99% of their energy.
DEFAULT_HARMONICS = 8
#: Shortest cycle the detector considers (seconds): a fast run's stride is ~0.6 s, and
#: this keeps the lag-0 lobe of the autocorrelation out.
DEFAULT_MIN_PERIOD = 0.4
#: The first autocorrelation peak at least this fraction of the strongest one is the
#: period (later strong peaks are its multiples; a gait's step peak is much lower than
#: its stride peak because left and right legs are in antiphase).
PEAK_FRACTION = 0.85
#: Autocorrelation a period must reach: recorded walks and runs score 0.65-0.97, noise
#: and random drifts below 0.1.
MIN_CORRELATION = 0.3
#: Longest lag tried, as a fraction of the clip: at least 30% of the frames overlap.
MAX_LAG_FRACTION = 0.7
#: A cycle more than this many times the median distance from the median cycle is an
#: outlier when several cycles are averaged.
OUTLIER_FACTOR = 2.5
#: Relative disagreement between the autocorrelation period and the foot-contact
#: stride period above which the contact period picks another autocorrelation peak.
CONTACT_TOLERANCE = 0.12
#: Foot contacts (ops.contacts with looser limits): within this height of the point's
#: planted level (metres) ...
CONTACT_HEIGHT_M = 0.04
#: ... moving slower than this over the ground (metres per second) ...
CONTACT_SPEED_M_S = 0.6
#: ... for at least this long (seconds); shorter gaps are closed first.
CONTACT_MIN_S = 0.08
#: A contact joint counts as fully planted below the first speed (m/s) and height above
#: its floor (m), and not at all above the second (for ``plant_feet``).
PLANT_SPEED_M_S = (0.1, 0.3)
PLANT_HEIGHT_M = (0.01, 0.03)
#: Root integration sub-steps per output frame (trapezoid rule on a fine grid).
ROOT_SUBSTEPS = 16
#: Frames per block when a ramp needs coefficients per frame.
_BLOCK = 2048
#: A velocity-like feature is multiplied by this time (seconds, a 1 s cycle over 2 pi)
#: to make it commensurate with angles and lengths in period detection.
_RATE_SCALE_S = 1.0 / _TWO_PI
#: Alignment methods besides a joint name.
ALIGN_METHODS = ("correlation", "contacts", "none")


def interpolate_phase(phase_a: ArrayLike, phase_b: ArrayLike, s: ArrayLike) -> Array:
    """Phases (radians) from ``phase_a`` (``s = 0``) to ``phase_b`` (``s = 1``) along
    the shorter arc, wrapped to ``(-pi, pi]``; ``s`` outside ``[0, 1]`` extrapolates.

    ``interpolate_phase(3.0, -3.0, 0.5)`` is ``pi`` (the arc through pi is 0.28 rad
    long), not ``0`` (the naive average).
    """
    a = np.asarray(phase_a, dtype=np.float64)
    return wrap_angle(a + np.asarray(s, dtype=np.float64) * wrap_angle(np.asarray(phase_b) - a))


# ---------------------------------------------------------------------------
# Channel layout
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ChannelLayout:
    """Which degrees of freedom a cycle has, in a fixed order.

    Channel order: ``3 R`` exponential-map components of the rotating joints
    (``rot_joints``), 3 of the trajectory joint's rotation relative to the heading
    frame, ``K`` animated local translation components (``trans_joints``,
    ``trans_axes``), then height, lateral and forward ground velocity in the heading
    frame, and yaw rate.
    """

    skeleton: Skeleton
    up: str
    pelvis: int
    ancestors: tuple[int, ...]
    rot_joints: NDArray[np.intp]
    trans_joints: NDArray[np.intp]
    trans_axes: NDArray[np.intp]
    heading_joints: tuple[int, int] | None

    @property
    def n_rot(self) -> int:
        return int(self.rot_joints.size)

    @property
    def rot(self) -> slice:
        return slice(0, 3 * self.n_rot)

    @property
    def rel(self) -> slice:
        return slice(3 * self.n_rot, 3 * self.n_rot + 3)

    @property
    def trans(self) -> slice:
        k = 3 * self.n_rot + 3
        return slice(k, k + self.trans_joints.size)

    @property
    def height(self) -> int:
        return self.trans.stop

    @property
    def velocity(self) -> slice:
        return slice(self.height + 1, self.height + 3)

    @property
    def yaw_rate(self) -> int:
        return self.height + 3

    @property
    def n_channels(self) -> int:
        return self.height + 4

    @property
    def heading_source(self) -> str:
        if self.heading_joints is None:
            return f"twist of {self.skeleton.names[self.pelvis]} about the up axis"
        l, r = self.heading_joints
        return f"{self.skeleton.names[l]}-{self.skeleton.names[r]} line"

    def channel_names(self) -> list[str]:
        names = self.skeleton.names
        out = [f"{names[j]}.r{a}" for j in self.rot_joints for a in "xyz"]
        out += [f"{names[self.pelvis]}.r{a}" for a in "xyz"]
        out += [f"{names[j]}.t{'xyz'[a]}"
                for j, a in zip(self.trans_joints, self.trans_axes, strict=True)]
        return out + ["root.height", "root.velocity_lateral", "root.velocity_forward",
                      "root.yaw_rate"]

    def joint_channels(self, name: str) -> slice:
        """The three exponential-map channels of a joint (the pelvis: relative to heading)."""
        j = self.skeleton.joint_index(name)
        if j == self.pelvis:
            return self.rel
        hit = np.flatnonzero(self.rot_joints == j)
        if not hit.size:
            raise MotionError(f"joint {name!r} has no rotation channels to align by")
        return slice(3 * int(hit[0]), 3 * int(hit[0]) + 3)


def _trajectory_joint(skeleton: Skeleton) -> int:
    """The joint whose world motion is the character's trajectory: the root, or its
    only child when the root is a reference joint carrying a body root that has its own
    position channels (Bandai's ``joint_Root`` -> ``Hips``, CC3's ``RL_BoneRoot``)."""
    kids = skeleton.children[0]
    if skeleton.n_joints > 2 and len(kids) == 1:
        c = kids[0]
        if skeleton.position_axes(c) and skeleton.rotation_order(c):
            return c
    return 0


def channel_layout(skeleton: Skeleton, up: str) -> ChannelLayout:
    """The channel layout of a skeleton (see :class:`ChannelLayout`)."""
    if up not in UP_AXES:
        raise MotionError(f"unknown up axis {up!r}: use y or z")
    pelvis = _trajectory_joint(skeleton)
    ancestors = skeleton.chain(pelvis)[:-1]
    skip = set(ancestors) | {pelvis}
    rot = [j for j in range(skeleton.n_joints) if skeleton.rotation_order(j) and j not in skip]
    mask = skeleton.animated_translation.copy()
    mask[list(skip)] = False
    tj, ta = np.nonzero(mask)
    try:
        heading_joints: tuple[int, int] | None = side_joints(skeleton)
    except MotionError:
        heading_joints = None
    return ChannelLayout(skeleton, up, pelvis, tuple(ancestors), np.asarray(rot, dtype=np.intp),
                         tj.astype(np.intp), ta.astype(np.intp), heading_joints)


# ---------------------------------------------------------------------------
# Per-frame data
# ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class _Frames:
    """Per-frame degrees of freedom of a clip (before cutting a cycle).

    ``rot (T, R, 4)`` and ``rel (T, 4)`` are sign-continuous quaternions; ``lin (T, K+4)``
    holds the translation components, height, lateral/forward velocity and yaw rate.
    """

    rot: Array
    rel: Array
    lin: Array
    yaw: Array
    ground: Array
    world_positions: Array


def _frames(motion: Motion, layout: ChannelLayout) -> _Frames:
    if motion.n_frames < 3:
        raise MotionError(f"a cycle needs a clip of at least 3 frames, got {motion.n_frames}")
    grot, gpos = world_transforms(motion)
    P, up = layout.pelvis, layout.up
    iu = UP_AXES[up]
    a, b, _ = ground_axes(up)
    if layout.heading_joints is not None:
        yaw = heading_angles(facing(gpos, layout.skeleton, up), up)
    else:
        _, twist = quat.swing_twist(grot[:, P], up_vector(up))
        yaw = np.unwrap(2.0 * np.arctan2(twist[:, 1 + iu], twist[:, 0]))
    yrot = yaw_rotation(yaw, up)
    rel = quat.unroll(quat.inv_mul(yrot, grot[:, P]))
    pos = gpos[:, P]
    ground = pos.copy()
    ground[:, iu] = 0.0
    dt = motion.frame_time
    vel = quat.mul_vec(quat.inv(yrot), np.gradient(ground, dt, axis=0, edge_order=2))
    lin = np.concatenate([
        motion.translations[:, layout.trans_joints, layout.trans_axes],
        pos[:, iu:iu + 1],
        vel[:, [a, b]],
        np.gradient(yaw, dt, edge_order=2)[:, None],
    ], axis=1)
    rot = quat.unroll(motion.rotations[:, layout.rot_joints], axis=0)
    return _Frames(rot, rel, lin, yaw, ground, gpos)


def _interp_rows(x: Array, positions: Array) -> Array:
    """Linear interpolation of rows of ``x (T, ...)`` at fractional frame positions."""
    T = x.shape[0]
    f = np.clip(positions, 0.0, T - 1.0)
    i0 = np.minimum(np.floor(f).astype(np.intp), T - 2)
    u = (f - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return x[i0] * (1.0 - u) + x[i0 + 1] * u


def _sample(fr: _Frames, positions: Array) -> tuple[Array, Array, Array]:
    """Rotations (slerp), relative pelvis rotations (slerp) and linear channels at
    fractional frame positions (the same interpolation as ``ops.timing.sample``)."""
    T = fr.rot.shape[0]
    f = np.clip(positions, 0.0, T - 1.0)
    i0 = np.minimum(np.floor(f).astype(np.intp), T - 2)
    u = f - i0
    u_rot = np.broadcast_to(u[:, None], (u.size, fr.rot.shape[1]))
    rot = quat.slerp(fr.rot[i0], fr.rot[i0 + 1], u_rot)
    rel = quat.slerp(fr.rel[i0], fr.rel[i0 + 1], u)
    return rot, rel, _interp_rows(fr.lin, f)


def _tangent(q: Array, mean: Array) -> Array:
    """Exponential map (rotation vector, radians) of ``q`` about ``mean``."""
    return quat.to_rotvec(quat.inv_mul(mean, q))


def _from_tangent(r: Array, mean: Array) -> Array:
    return quat.normalize(quat.mul(mean, quat.from_rotvec(r)))


def _lin_scales(layout: ChannelLayout, body_height: float, rate_scale: float) -> Array:
    """Scale of the linear channels (translations, height, velocities, yaw rate) that
    makes them commensurate with radians."""
    k = layout.trans_joints.size
    h = body_height if body_height > 0 else 1.0
    return np.concatenate([np.full(k + 1, 1.0 / h), np.full(2, rate_scale / h), [rate_scale]])


def _detection_features(fr: _Frames, layout: ChannelLayout, body_height: float) -> Array:
    T = fr.rot.shape[0]
    rot = _tangent(fr.rot, quat.average(fr.rot, axis=0)).reshape(T, -1)
    rel = _tangent(fr.rel, quat.average(fr.rel, axis=0))
    lin = fr.lin * _lin_scales(layout, body_height, _RATE_SCALE_S)
    return np.concatenate([rot, rel, lin], axis=1)


# ---------------------------------------------------------------------------
# Period detection
# ---------------------------------------------------------------------------

def _autocorrelation(x: Array, max_lag: int) -> Array:
    """Multi-channel normalized autocorrelation ``r[L]``, ``L = 0..max_lag``.

    ``r[L]`` is the Pearson correlation of the overlapping parts ``x[:T-L]`` and
    ``x[L:]``, each centred on its own mean (so slow drifts do not count), with all
    channels pooled. The lagged products come from one FFT; the segment means and
    energies from cumulative sums.
    """
    T = x.shape[0]
    x = x - x.mean(axis=0)
    n = 1 << int(np.ceil(np.log2(2 * T)))
    spec = np.fft.rfft(x, n, axis=0)
    prod = np.fft.irfft((spec.real ** 2 + spec.imag ** 2).sum(axis=1), n)[:max_lag + 1]
    lags = np.arange(max_lag + 1)
    count = (T - lags).astype(np.float64)
    c1 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    c2 = np.concatenate([[0.0], np.cumsum((x * x).sum(axis=1))])
    head = c1[T - lags]
    tail = c1[T] - c1[lags]
    num = prod - (head * tail).sum(axis=1) / count
    e_head = c2[T - lags] - (head * head).sum(axis=1) / count
    e_tail = c2[T] - c2[lags] - (tail * tail).sum(axis=1) / count
    den = np.sqrt(np.maximum(e_head * e_tail, 0.0))
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)


def _peaks(r: Array, lo: int, hi: int) -> list[tuple[float, float]]:
    """Local maxima of ``r`` in ``[lo, hi]`` refined by a parabola through three
    samples: ``(lag, value)`` pairs."""
    out = []
    for L in range(max(lo, 1), min(hi, r.size - 2) + 1):
        if r[L] >= r[L - 1] and r[L] > r[L + 1] and r[L] > 0:
            a, b, c = r[L - 1], r[L], r[L + 1]
            den = a - 2 * b + c
            d = 0.5 * (a - c) / den if den < 0 else 0.0
            out.append((L + d, b - 0.25 * (a - c) * d))
    return out


@dataclass(frozen=True, eq=False)
class _Contacts:
    """Foot contacts of a clip: per contact joint (ankles and toes) a ``(T,)`` mask,
    and per foot the contact onsets (frames)."""

    joints: tuple[int, ...]
    masks: NDArray[np.bool_]
    strikes: dict
    weights: Array


def _foot_contacts(motion: Motion, world_positions: Array, units: Units) -> _Contacts:
    """Foot contacts from :func:`mocapcli.ops.contacts.detect` (heel and toe of each
    foot), with this module's looser thresholds (``CONTACT_*``) and no hysteresis:
    period detection wants every stride, even a shuffle's low lifts, not only clean
    plants. Also the contact onsets of each foot (a contact
    running from the first frame has no known onset), and how firmly each point is
    planted (for ``plant_feet``)."""
    T = world_positions.shape[0]
    if not limb_chains(motion.skeleton).feet or T < 2:
        return _Contacts((), np.zeros((T, 0), dtype=bool), {}, np.zeros((T, 0)))
    found = contacts_op.detect(motion, units=units.metres_per_unit, up=units.up,
                               height=CONTACT_HEIGHT_M, speed=CONTACT_SPEED_M_S,
                               min_duration=CONTACT_MIN_S, hysteresis=1.0)
    iu, mpu, dt = units.up_index, units.metres_per_unit, motion.frame_time
    feet: dict[str, NDArray[np.bool_]] = {}
    heel_of = {p.side: p.name for p in found.points if p.role == "heel"}
    weights = []
    for k, point in enumerate(found.points):
        mask = found.mask[:, k]
        foot = heel_of.get(point.side, point.name)
        feet[foot] = feet.get(foot, np.zeros(T, dtype=bool)) | mask
        pos = world_positions[:, point.joint]
        ground = pos.copy()
        ground[:, iu] = 0.0
        speed = np.linalg.norm(np.gradient(ground, dt, axis=0), axis=1) * mpu
        lift = (pos[:, iu] - found.ground - found.planted_level[k]) * mpu
        # Fully planted when still and on the floor, fading out well before the
        # detector's looser limits.
        still = np.clip((PLANT_SPEED_M_S[1] - speed) / np.diff(PLANT_SPEED_M_S)[0], 0, 1)
        low = np.clip((PLANT_HEIGHT_M[1] - lift) / np.diff(PLANT_HEIGHT_M)[0], 0, 1)
        weights.append(mask * still * low)
    strikes = {foot: np.asarray([a for a, _ in contacts_op.runs(m) if a > 0], dtype=np.float64)
               for foot, m in feet.items()}
    return _Contacts(tuple(p.joint for p in found.points), found.mask, strikes,
                     np.stack(weights, axis=1))


@dataclass(frozen=True)
class PeriodEstimate:
    """A cycle period and how it was found.

    ``source`` is ``"given"``, ``"autocorrelation"`` or ``"autocorrelation, corrected
    by foot contacts"``; ``score`` the autocorrelation at the chosen lag;
    ``candidates`` the first autocorrelation peaks ``(seconds, correlation)``;
    ``contact_period`` the median same-foot interval between contact onsets (seconds)
    and ``contact_intervals`` how many intervals it came from.
    """

    period: float
    frame_time: float
    source: str
    score: float | None = None
    candidates: tuple[tuple[float, float], ...] = ()
    contact_period: float | None = None
    contact_intervals: int = 0
    note: str = ""

    @property
    def frames(self) -> float:
        return self.period / self.frame_time

    def to_dict(self) -> dict:
        return {
            "period_s": self.period, "period_frames": self.frames, "source": self.source,
            "score": self.score,
            "candidates": [{"period_s": p, "correlation": c} for p, c in self.candidates],
            "contact_period_s": self.contact_period,
            "contact_intervals": self.contact_intervals, "note": self.note,
        }


def _parse_period(value, label: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, str):
        if value.strip().lower() == "auto":
            return None
        try:
            value = float(value)
        except ValueError:
            raise MotionError(f"period of {label} must be 'auto' or seconds, "
                              f"got {value!r}") from None
    p = float(value)
    if not (np.isfinite(p) and p > 0):
        raise MotionError(f"period of {label} must be a positive number of seconds, got {p}")
    return p


def _estimate_period(features: Array, strikes: dict[str, Array], dt: float, given: float | None,
                     min_period: float, max_period: float | None, label: str) -> PeriodEstimate:
    intervals = np.concatenate([np.diff(s) for s in strikes.values()] or [np.zeros(0)]) * dt
    intervals = intervals[intervals >= min_period]
    contact = float(np.median(intervals)) if intervals.size else None
    if given is not None:
        return PeriodEstimate(given, dt, "given", contact_period=contact,
                              contact_intervals=int(intervals.size))
    T = features.shape[0]
    lo = max(2, int(np.floor(min_period / dt)))
    hi = int(np.floor(MAX_LAG_FRACTION * (T - 1)))
    if max_period is not None:
        hi = min(hi, int(np.ceil(max_period / dt)) + 1)
    if hi < lo + 2:
        raise MotionError(
            f"{label} is too short to find a cycle ({T} frames, {(T - 1) * dt:.3g} s, with "
            f"cycles of at least {min_period:g} s): give --period")
    r = _autocorrelation(features, hi + 1)
    found = _peaks(r, lo, hi)
    peaks = [(lag, min(v, 1.0)) for lag, v in found if v >= MIN_CORRELATION]
    if not peaks:
        best_raw = max(found, key=lambda p: p[1], default=None)
        hint = (f" (best: correlation {best_raw[1]:.2f} at {best_raw[0] * dt:.3g} s)"
                if best_raw else "")
        raise MotionError(f"no repeating cycle found in {label} between {lo * dt:.3g} and "
                          f"{hi * dt:.3g} s{hint} (a cycle must repeat at least once and a "
                          f"half in the clip): give --period")
    best = max(v for _, v in peaks)
    lag, score = next(p for p in peaks if p[1] >= PEAK_FRACTION * best)
    source, note = "autocorrelation", ""
    if contact is not None and abs(lag * dt / contact - 1.0) > CONTACT_TOLERANCE:
        near = [p for p in peaks if abs(p[0] * dt / contact - 1.0) <= CONTACT_TOLERANCE
                and p[1] >= 0.5 * best]
        if near:
            lag, score = max(near, key=lambda p: p[1])
            source = "autocorrelation, corrected by foot contacts"
            note = (f"the first strong autocorrelation peak was not a stride; foot contacts "
                    f"repeat every {contact:.4g} s")
        else:
            note = (f"foot contacts repeat every {contact:.4g} s, but no autocorrelation peak "
                    f"is near it; kept {lag * dt:.4g} s")
    cands = tuple((p * dt, v) for p, v in peaks[:6])
    return PeriodEstimate(lag * dt, dt, source, float(score), cands, contact,
                          int(intervals.size), note)


def detect_period(motion: Motion, *, min_period: float = DEFAULT_MIN_PERIOD,
                  max_period: float | None = None, units: str | float = "auto",
                  up: str = "auto") -> PeriodEstimate:
    """Find the period of a cyclic motion.

    The features are every rotating joint's exponential map about its clip mean, the
    trajectory joint's rotation relative to the heading frame, its height and heading-
    frame velocity and the yaw rate (lengths divided by the body height). The period
    is the first peak of their pooled normalized autocorrelation after ``min_period``
    that reaches ``PEAK_FRACTION`` of the strongest, refined to a sub-frame lag by a
    parabola. Where the skeleton has feet, the stride period from foot-contact onsets
    cross-checks it and picks another peak if the first one is not a stride (a step,
    or two strides).
    """
    u = resolve_units(motion, units, up)
    layout = channel_layout(motion.skeleton, u.up)
    fr = _frames(motion, layout)
    strikes = _foot_contacts(motion, fr.world_positions, u).strikes
    return _estimate_period(_detection_features(fr, layout, u.height), strikes,
                            motion.frame_time, None, float(min_period), max_period, "the motion")


# ---------------------------------------------------------------------------
# Analysis
# ---------------------------------------------------------------------------

def _choose_start(features: Array, period_frames: float, cycles: int, label: str, dt: float,
                  ) -> tuple[float, float]:
    """First frame of ``cycles`` consecutive cycles that close best: the smallest mean
    mismatch of value and velocity (scaled by ``period / 2 pi``) between each cycle's
    start and end. Returns ``(start frame, closure error)``."""
    T = features.shape[0]
    last = T - 1 - cycles * period_frames
    if last < 0:
        have = (T - 1) / period_frames
        raise MotionError(
            f"{label} ({(T - 1) * dt:.4g} s) holds {have:.2f} cycles of "
            f"{period_frames * dt:.4g} s; {cycles} cycle{'s' if cycles > 1 else ''} requested")
    starts = np.arange(int(np.floor(last + 1e-9)) + 1, dtype=np.float64)
    vel = np.gradient(features, axis=0) * (period_frames / _TWO_PI)
    score = np.zeros(starts.size)
    for k in range(cycles):
        a = starts + k * period_frames
        b = a + period_frames
        score += ((_interp_rows(features, b) - _interp_rows(features, a)) ** 2).sum(axis=1)
        score += ((_interp_rows(vel, b) - _interp_rows(vel, a)) ** 2).sum(axis=1)
    i = int(np.argmin(score))
    return float(starts[i]), float(np.sqrt(score[i] / cycles))


def _turning_rate(fr: _Frames, Pf: float, dt: float, up: str, body_height: float,
                  ) -> float | None:
    """Mean turning rate (radians per second) of the clip, from the direction of travel
    over whole cycles (chords ``g(c + P/2) - g(c - P/2)``, a least-squares slope over
    all centres ``c``), rather than from the hip line at one cycle's two ends: that sways
    by several degrees, and so does a walker's path from cycle to cycle, which would
    make the loop of a straight walk walk in circles. ``None`` (keep the cycle's own
    mean yaw rate) when the clip is too short or moves in place."""
    T = fr.ground.shape[0]
    half = 0.5 * Pf
    lo, hi = half, T - 1 - half
    if hi - lo < half:
        return None
    centres = np.linspace(lo, hi, max(3, int(np.ceil(hi - lo)) + 1))
    chords = _interp_rows(fr.ground, centres + half) - _interp_rows(fr.ground, centres - half)
    a, b, _ = ground_axes(up)
    if np.hypot(chords[:, a], chords[:, b]).min() < 0.05 * body_height:
        return None
    theta = np.unwrap(np.arctan2(chords[:, a], chords[:, b]))
    return float(np.polyfit(centres * dt, theta, 1)[0])


@dataclass(frozen=True, eq=False)
class CycleAnalysis:
    """One motion's cycle as Fourier coefficients (see the module docstring).

    Attributes
    ----------
    layout : ChannelLayout
    label : str
        Name used in messages and reports (``"A"``, ``"B"``, ...).
    frame_time : float
        The source clip's seconds per frame.
    detection : PeriodEstimate
    period : float
        Seconds per cycle.
    start_frame : float
        Frame position in the source clip where the (first) analysed cycle starts.
    cycles : int
        Cycles requested; ``cycles_used`` / ``cycles_rejected`` list which ones were
        averaged and which were outliers, ``cycle_distances`` their RMS distance from
        the median cycle (scaled units), ``closure`` the start/end mismatch.
    samples : (M, C) ndarray
        The resampled (averaged) cycle's channels, ``M`` odd (the yaw rate's mean is
        the clip's turning rate, see ``_turning_rate``).
    spectrum : (C, (M - 1) / 2 + 1) complex ndarray
        All coefficients ``X_n`` of each channel.
    harmonics : int
        ``N``, the harmonics used for synthesis.
    rot_mean : (R, 4) ndarray
        Mean rotation of each joint in ``layout.rot_joints``; ``rel_mean (4,)`` that of
        the trajectory joint relative to the heading frame.
    start_phase : float
        The cycle phase (cycles) of the source clip's first frame.
    start_ground, start_yaw :
        Ground point (3,) and heading yaw (radians) of the source clip's first frame.
    start_chord : (3,) ndarray
        Ground displacement over the source clip's first cycle (its direction of travel).
    stride : float
        Ground distance covered per analysed cycle (file units).
    fixed_rotations, fixed_translations : (J, 4), (J, 3) ndarray
        The source clip's first frame: used for joints that are not synthesized.
    scales : (C,) ndarray
        Per-channel scales that make channels commensurate for alignment.
    strike_phases : dict
        Foot name -> contact-onset phases (cycles) within the analysed cycles.
    contact_joints, contact_profile : tuple, (F, M) ndarray
        Ankles and toes, and how firmly each is planted at each sample phase (0 to 1:
        in contact, still and on its floor; averaged over the analysed cycles).
    """

    layout: ChannelLayout
    label: str
    frame_time: float
    detection: PeriodEstimate
    start_frame: float
    cycles: int
    cycles_used: tuple[int, ...]
    cycles_rejected: tuple[int, ...]
    cycle_distances: tuple[float, ...]
    closure: float
    samples: Array
    spectrum: NDArray[np.complex128]
    harmonics: int
    rot_mean: Array
    rel_mean: Array
    start_phase: float
    start_ground: Array
    start_yaw: float
    start_chord: Array
    stride: float
    fixed_rotations: Array
    fixed_translations: Array
    scales: Array
    body_height: float
    units: Units
    strike_phases: dict = field(default_factory=dict)
    contact_joints: tuple[int, ...] = ()
    contact_profile: Array = field(default_factory=lambda: np.zeros((0, 1)))
    shift: float = 0.0

    @property
    def period(self) -> float:
        return self.detection.period

    @property
    def period_frames(self) -> float:
        return self.detection.frames

    @property
    def samples_per_cycle(self) -> int:
        return int(self.samples.shape[0])

    @property
    def max_harmonics(self) -> int:
        return int(self.spectrum.shape[1] - 1)

    def coefficients(self, harmonics: int | None = None) -> NDArray[np.complex128]:
        """``(C, N + 1)`` coefficients ``X_0..X_N``; harmonics this cycle does not hold
        (a shorter cycle) are zero."""
        n = self.harmonics if harmonics is None else int(harmonics)
        X = self.spectrum[:, :n + 1]
        if X.shape[1] < n + 1:
            X = np.concatenate([X, np.zeros((X.shape[0], n + 1 - X.shape[1]), complex)], axis=1)
        return X

    def residuals(self, harmonics: int | None = None) -> Array:
        """(C,) RMS over the cycle of each channel's dropped harmonics (Parseval)."""
        n = self.harmonics if harmonics is None else int(harmonics)
        tail = self.spectrum[:, n + 1:]
        return np.sqrt(0.5 * (tail.real ** 2 + tail.imag ** 2).sum(axis=1))

    def shifted(self, delta: float) -> CycleAnalysis:
        """The same cycle with phase ``tau`` now meaning the old ``tau + delta``."""
        n = np.arange(self.spectrum.shape[1])
        spec = self.spectrum * np.exp(1j * _TWO_PI * n * delta)
        strikes = {k: np.mod(v - delta, 1.0) for k, v in self.strike_phases.items()}
        M = self.samples_per_cycle
        return dataclasses.replace(
            self, spectrum=spec, start_phase=float(np.mod(self.start_phase - delta, 1.0)),
            strike_phases=strikes, shift=self.shift + delta,
            contact_profile=self.contacts_at(np.arange(M) / M + delta))

    def contacts_at(self, phases: ArrayLike) -> Array:
        """(F, n) planting weights of ``contact_joints`` at phases (cycles)."""
        M = self.contact_profile.shape[1]
        grid = np.arange(M) / M
        phases = np.asarray(phases, dtype=np.float64)
        return np.array([np.interp(phases, grid, row, period=1.0)
                         for row in self.contact_profile]).reshape(-1, phases.size)

    # -------------------------------------------------------------- reporting
    def residual_summary(self, harmonics: int | None = None) -> dict:
        L = self.layout
        res = self.residuals(harmonics)
        per_joint = np.sqrt((res[L.rot].reshape(-1, 3) ** 2).sum(axis=1))
        per_joint = np.append(per_joint, np.sqrt((res[L.rel] ** 2).sum()))
        names = [L.skeleton.names[j] for j in L.rot_joints] + [L.skeleton.names[L.pelvis]]
        worst = int(np.argmax(per_joint))
        return {
            "rotation_rms_deg": float(np.degrees(np.sqrt(np.mean(per_joint ** 2)))),
            "rotation_max_deg": float(np.degrees(per_joint[worst])),
            "worst_joint": names[worst],
            "translation_rms": (float(np.sqrt(np.mean(res[L.trans] ** 2)))
                                if L.trans_joints.size else 0.0),
            "height_rms": float(res[L.height]),
            "velocity_rms": float(np.sqrt(np.sum(res[L.velocity] ** 2))),
            "yaw_rate_rms_deg_s": float(np.degrees(res[L.yaw_rate])),
        }

    def joint_energies(self) -> list[dict]:
        """Per joint: RMS amplitude and the energy of each harmonic (degrees squared:
        the mean square its harmonic adds over the cycle), most energetic first."""
        L = self.layout
        X = self.coefficients()
        e = 0.5 * np.degrees(1.0) ** 2 * (X.real ** 2 + X.imag ** 2)[:, 1:]
        names = [L.skeleton.names[j] for j in L.rot_joints] + [L.skeleton.names[L.pelvis]]
        per = np.concatenate([e[L.rot].reshape(-1, 3, e.shape[1]).sum(axis=1),
                              e[L.rel].sum(axis=0, keepdims=True)])
        res = self.residuals()
        rj = np.concatenate([(res[L.rot].reshape(-1, 3) ** 2).sum(axis=1),
                             [(res[L.rel] ** 2).sum()]])
        out = []
        for k in np.argsort(-per.sum(axis=1), kind="stable"):
            total = float(per[k].sum())
            out.append({
                "joint": names[k],
                "rms_deg": float(np.sqrt(total)),
                "harmonic_energy_deg2": per[k].tolist(),
                "energy_fraction": (per[k] / total).tolist() if total > 0 else [0.0] * per.shape[1],
                "residual_deg": float(np.degrees(np.sqrt(rj[k]))),
            })
        return out

    def root_summary(self) -> dict:
        L = self.layout
        X = self.coefficients()
        e = 0.5 * (X.real ** 2 + X.imag ** 2)[:, 1:]
        return {
            "trajectory_joint": L.skeleton.names[L.pelvis],
            "heading": L.heading_source,
            "mean_height": float(X[L.height, 0].real),
            "speed": self.stride / self.period,
            "stride_length": self.stride,
            "mean_forward_velocity": float(X[L.velocity.start + 1, 0].real),
            "mean_lateral_velocity": float(X[L.velocity.start, 0].real),
            "mean_yaw_rate_deg_s": float(np.degrees(X[L.yaw_rate, 0].real)),
            "height_harmonic_energy": e[L.height].tolist(),
            "velocity_harmonic_energy": e[L.velocity].sum(axis=0).tolist(),
            "yaw_rate_harmonic_energy_deg2": (np.degrees(1.0) ** 2 * e[L.yaw_rate]).tolist(),
        }

    def report(self, *, joints: bool = True) -> dict:
        out = {
            "label": self.label,
            "period_s": self.period,
            "period_frames": self.period_frames,
            "frequency_hz": 1.0 / self.period,
            "detection": self.detection.to_dict(),
            "cycle": {
                "start_frame": self.start_frame,
                "end_frame": self.start_frame + self.cycles * self.period_frames,
                "cycles": self.cycles,
                "cycles_used": list(self.cycles_used),
                "cycles_rejected": list(self.cycles_rejected),
                "cycle_distances": list(self.cycle_distances),
                "closure": self.closure,
            },
            "samples_per_cycle": self.samples_per_cycle,
            "harmonics": self.harmonics,
            "max_harmonics": self.max_harmonics,
            "residual": self.residual_summary(),
            "root": self.root_summary(),
            "units": self.units.describe(),
        }
        if self.shift:
            out["phase_shift_cycles"] = self.shift
        if joints:
            out["joints"] = self.joint_energies()
        return out


def _analyze(motion: Motion, layout: ChannelLayout, units: Units, *, label: str,
             period: float | None, min_period: float, max_period: float | None,
             cycles: int, harmonics: int) -> CycleAnalysis:
    cycles = int(cycles)
    if cycles < 1:
        raise MotionError(f"cycles must be at least 1, got {cycles}")
    harmonics = int(harmonics)
    if harmonics < 0:
        raise MotionError(f"harmonics must be 0 (all) or more, got {harmonics}")
    dt = motion.frame_time
    fr = _frames(motion, layout)
    contacts = _foot_contacts(motion, fr.world_positions, units)
    strikes = contacts.strikes
    features = _detection_features(fr, layout, units.height)
    det = _estimate_period(features, strikes, dt, period, min_period, max_period, label)
    Pf = det.frames
    start, closure = _choose_start(features, Pf, cycles, label, dt)

    # M odd samples: at least one per frame of the cycle, and enough for N harmonics
    # (a cycle of few frames is upsampled rather than refused).
    M = max(int(np.ceil(Pf - 1e-9)), 2 * harmonics + 1, 3)
    M += 1 - M % 2
    N = harmonics or (M - 1) // 2

    pos = start + Pf * (np.arange(cycles)[:, None] + np.arange(M)[None, :] / M)
    rot, rel, lin = _sample(fr, pos.ravel())
    R = layout.n_rot
    rot_m0 = quat.average(rot, axis=0)
    rel_m0 = quat.average(rel, axis=0)
    chans = np.concatenate([_tangent(rot, rot_m0).reshape(-1, 3 * R), _tangent(rel, rel_m0), lin],
                           axis=1).reshape(cycles, M, -1)

    scales = np.concatenate([np.ones(3 * R + 3),
                             _lin_scales(layout, units.height, Pf * dt / _TWO_PI)])
    scaled = chans * scales
    med = np.median(scaled, axis=0)
    dist = np.sqrt(np.mean((scaled - med) ** 2, axis=(1, 2)))
    keep = np.ones(cycles, dtype=bool)
    if cycles >= 3:
        # Cycles within 1% of the motion's RMS amplitude of the median cycle are never
        # outliers (identical cycles differ only by rounding).
        floor = 0.01 * np.sqrt(np.mean((med - med.mean(axis=0)) ** 2))
        keep = (dist <= OUTLIER_FACTOR * np.median(dist)) | (dist <= floor)
    avg = chans[keep].mean(axis=0)

    # Re-express the averaged rotations about the mean of the cycle itself.
    rq = _from_tangent(avg[:, layout.rot].reshape(M, R, 3), rot_m0)
    relq = _from_tangent(avg[:, layout.rel], rel_m0)
    rot_mean = quat.average(rq, axis=0)
    rel_mean = quat.average(relq, axis=0)
    samples = avg.copy()
    samples[:, layout.rot] = _tangent(rq, rot_mean).reshape(M, 3 * R)
    samples[:, layout.rel] = _tangent(relq, rel_mean)

    turning = _turning_rate(fr, Pf, dt, layout.up, units.height)
    if turning is not None:
        samples[:, layout.yaw_rate] += turning - samples[:, layout.yaw_rate].mean()

    F = np.fft.rfft(samples, axis=0).T
    spectrum = F * (2.0 / M)
    spectrum[:, 0] = F[:, 0].real / M

    # Contact profile: how firmly each contact joint is planted at each sample phase,
    # averaged over the kept cycles.
    profile = _interp_rows(contacts.weights, pos.ravel()).reshape(cycles, M, -1)[keep]
    profile = profile.mean(axis=0).T

    end = start + cycles * Pf
    strike_phases = {}
    for name, onsets in strikes.items():
        inside = onsets[(onsets >= start) & (onsets < end)]
        strike_phases[name] = np.mod((inside - start) / Pf, 1.0)
    return CycleAnalysis(
        layout=layout, label=label, frame_time=dt, detection=det, start_frame=start,
        cycles=cycles, cycles_used=tuple(np.flatnonzero(keep).tolist()),
        cycles_rejected=tuple(np.flatnonzero(~keep).tolist()),
        cycle_distances=tuple(float(d) for d in dist), closure=closure,
        samples=samples, spectrum=spectrum, harmonics=N, rot_mean=rot_mean, rel_mean=rel_mean,
        start_phase=float(np.mod(-start / Pf, 1.0)), start_ground=fr.ground[0].copy(),
        start_yaw=float(fr.yaw[0]),
        stride=float(np.linalg.norm(np.diff(_interp_rows(fr.ground, np.array([start, end])),
                                            axis=0)) / cycles),
        start_chord=(_interp_rows(fr.ground, np.array([min(Pf, motion.n_frames - 1.0)]))[0]
                     - fr.ground[0]),
        fixed_rotations=np.array(motion.rotations[0]),
        fixed_translations=np.array(motion.translations[0]), scales=scales,
        body_height=units.height, units=units, strike_phases=strike_phases,
        contact_joints=contacts.joints, contact_profile=profile)


def analyze(motion: Motion, *, period: float | str | None = "auto",
            min_period: float = DEFAULT_MIN_PERIOD, max_period: float | None = None,
            cycles: int = 1, harmonics: int = DEFAULT_HARMONICS, units: str | float = "auto",
            up: str = "auto", label: str = "the motion") -> CycleAnalysis:
    """Fourier analysis of a cyclic motion.

    Parameters
    ----------
    motion : Motion
    period : "auto" or float
        Seconds per cycle, or ``"auto"`` to detect it (:func:`detect_period`).
    min_period, max_period : float
        Range of periods the detector considers (seconds).
    cycles : int
        Consecutive cycles to average (outliers rejected when 3 or more); the cycles
        chosen are those whose ends match their starts best in value and velocity.
    harmonics : int
        Harmonics ``N`` used for synthesis; 0 keeps all ``(M - 1) / 2``. The cycle is
        resampled to ``M`` (odd) samples, one per frame or more, and at least ``2 N + 1``.
    units, up :
        Length unit and up axis (``"auto"`` guesses); used for the heading frame and
        the foot-contact detector.
    """
    u = resolve_units(motion, units, up)
    return _analyze(motion, channel_layout(motion.skeleton, u.up), u, label=label,
                    period=_parse_period(period, label), min_period=float(min_period),
                    max_period=max_period, cycles=cycles, harmonics=harmonics)


# ---------------------------------------------------------------------------
# Alignment
# ---------------------------------------------------------------------------

def _correlation_shift(ref: CycleAnalysis, other: CycleAnalysis) -> float:
    """The shift ``delta`` (cycles) maximizing ``sum_c w_c^2 <ref_c(tau), other_c(tau +
    delta)>``, from the coefficients: a trigonometric polynomial in ``delta``, maximized
    on a grid and polished by Newton steps."""
    N = min(ref.harmonics, other.harmonics)
    if N < 1:
        return 0.0
    w = ref.scales ** 2
    G = (w[:, None] * ref.coefficients(N)[:, 1:]
         * np.conj(other.coefficients(N)[:, 1:])).sum(axis=0)
    n = np.arange(1, N + 1)

    def derivs(d):
        e = G * np.exp(-1j * _TWO_PI * n * d)
        return (e.real.sum(), (e * (-1j * _TWO_PI * n)).real.sum(),
                (e * -(_TWO_PI * n) ** 2).real.sum())

    grid = np.arange(64 * N) / (64 * N)
    vals = (G[None, :] * np.exp(-1j * _TWO_PI * np.outer(grid, n))).real.sum(axis=1)
    d = float(grid[int(np.argmax(vals))])
    step_max = 1.0 / (64 * N)
    for _ in range(8):
        _, f1, f2 = derivs(d)
        if f2 >= 0:
            break
        step = float(np.clip(-f1 / f2, -step_max, step_max))
        d += step
        if abs(step) < 1e-14:
            break
    return float(wrap_angle(_TWO_PI * d) / _TWO_PI)


def _circular_mean(phases: Array) -> float:
    z = np.exp(1j * _TWO_PI * phases).mean()
    return float(np.angle(z) / _TWO_PI)


def _contact_shift(ref: CycleAnalysis, other: CycleAnalysis) -> float:
    names = sorted(ref.strike_phases, key=lambda k: (side_of(k) != "left", k))
    for name in names:
        a, b = ref.strike_phases.get(name), other.strike_phases.get(name)
        if a is not None and b is not None and a.size and b.size:
            return float(wrap_angle(_TWO_PI * (_circular_mean(b) - _circular_mean(a))) / _TWO_PI)
    raise MotionError(f"cannot align {other.label} to {ref.label} by heel strikes: no foot "
                      "contact found inside both cycles; use --align correlation or a joint")


def _joint_shift(ref: CycleAnalysis, other: CycleAnalysis, joint: str) -> float:
    sl = ref.layout.joint_channels(joint)
    A1 = ref.spectrum[sl, 1]
    B1 = other.spectrum[sl, 1]
    k = int(np.argmax(np.abs(A1)))
    if abs(A1[k]) == 0 or abs(B1[k]) == 0:
        raise MotionError(f"joint {joint!r} does not move in both cycles: cannot align by it")
    return float(wrap_angle(np.angle(A1[k]) - np.angle(B1[k])) / _TWO_PI)


def align_phase(reference: CycleAnalysis, other: CycleAnalysis, method: str = "correlation",
          ) -> CycleAnalysis:
    """``other`` shifted in phase to match ``reference`` (its ``shift`` says by how much).

    ``method``: ``"correlation"`` (all channels, the shift maximizing their
    cross-correlation), ``"contacts"`` (the first left foot's contact onsets at the
    same phase), ``"none"``, or a joint name (that joint's strongest first harmonic at
    the same phase, e.g. a hip's flexion).
    """
    if not reference.layout.skeleton.same_topology(other.layout.skeleton):
        raise MotionError(f"{other.label} and {reference.label} have different skeletons")
    if method == "none":
        delta = 0.0
    elif method == "correlation":
        delta = _correlation_shift(reference, other)
    elif method == "contacts":
        delta = _contact_shift(reference, other)
    else:
        delta = _joint_shift(reference, other, method)
    return other.shifted(delta)


# ---------------------------------------------------------------------------
# Mixing and synthesis
# ---------------------------------------------------------------------------

def _mixed_coefficients(base: CycleAnalysis, style: tuple[CycleAnalysis, CycleAnalysis] | None,
                        beta: Array, channels: slice | NDArray | None = None,
                        ) -> NDArray[np.complex128]:
    """``(len(beta), C', N + 1)`` coefficients of ``base + beta (B - A)``."""
    sel = slice(None) if channels is None else channels
    N = _mixed_harmonics(base, style)
    Xc = base.coefficients(N)[sel]
    if style is None:
        return np.broadcast_to(Xc, (beta.size,) + Xc.shape)
    a, b = style
    Xa, Xb = a.coefficients(N)[sel], b.coefficients(N)[sel]
    amp_a, amp_b, amp_c = np.abs(Xa), np.abs(Xb), np.abs(Xc)
    ph_a, ph_b, ph_c = np.angle(Xa), np.angle(Xb), np.angle(Xc)
    # A harmonic a cycle does not have (zero amplitude) has no phase: borrow the other's.
    ph_a = np.where(amp_a == 0, ph_b, ph_a)
    ph_b = np.where(amp_b == 0, ph_a, ph_b)
    ph_c = np.where(amp_c == 0, ph_a, ph_c)
    bb = beta[:, None, None]
    # Extrapolation stops a harmonic at zero amplitude: a negative amplitude would
    # reverse it (arms swinging in antiphase) rather than make it smaller.
    amp = np.maximum(amp_c + bb * (amp_b - amp_a), 0.0)
    phase = ph_c + bb * wrap_angle(ph_b - ph_a)
    X = amp * np.exp(1j * phase)
    X[..., 0] = (Xc[:, 0].real + bb[..., 0] * (Xb[:, 0].real - Xa[:, 0].real))
    return X


def _mixed_harmonics(base: CycleAnalysis, style) -> int:
    """Harmonics of a mix: the most any of its cycles uses (the others' are zero)."""
    return max([base.harmonics] + ([c.harmonics for c in style] if style is not None else []))


def _mixed_series(base: CycleAnalysis, style, beta: Array, phases: Array,
                  channels: slice | NDArray | None = None) -> Array:
    """Channels ``(n, C')`` of the mix at ``phases (n,)`` with weights ``beta`` (one, or
    one per phase), evaluated in blocks so that per-frame coefficients of a ramp stay
    small in memory."""
    if beta.size == 1:
        return _series(_mixed_coefficients(base, style, beta, channels), phases)
    out = []
    for i in range(0, phases.size, _BLOCK):
        sl = slice(i, i + _BLOCK)
        out.append(_series(_mixed_coefficients(base, style, beta[sl], channels), phases[sl]))
    return np.concatenate(out)


def _mixed_means(base: CycleAnalysis, style, beta: Array) -> tuple[Array, Array]:
    if style is None:
        return base.rot_mean[None], base.rel_mean[None]
    a, b = style
    d_rot = quat.to_rotvec(quat.inv_mul(a.rot_mean, b.rot_mean))
    d_rel = quat.to_rotvec(quat.inv_mul(a.rel_mean, b.rel_mean))
    rot = quat.normalize(quat.mul(base.rot_mean, quat.from_rotvec(beta[:, None, None] * d_rot)))
    rel = quat.normalize(quat.mul(base.rel_mean, quat.from_rotvec(beta[:, None] * d_rel)))
    return rot, rel


def _mixed_period(base: CycleAnalysis, style, beta: float) -> float:
    if style is None:
        return base.period
    a, b = style
    return base.period + beta * (b.period - a.period)


def _series(X: NDArray[np.complex128], phases: Array) -> Array:
    """Channels ``(n, C)`` of coefficients ``X`` (``(C, N+1)`` or ``(n, C, N+1)``) at
    ``phases (n,)`` in cycles."""
    E = np.exp(1j * _TWO_PI * np.outer(phases, np.arange(X.shape[-1])))
    if X.ndim == 2 or X.shape[0] == 1:
        return np.einsum("cn,tn->tc", X.reshape(X.shape[-2:]), E).real
    return np.einsum("tcn,tn->tc", X, E).real


def _check_style(base: CycleAnalysis, style) -> None:
    if style is None:
        return
    for c in style:
        if not base.layout.skeleton.same_topology(c.layout.skeleton):
            raise MotionError(f"{c.label} and {base.label} have different skeletons")


def evaluate(base: CycleAnalysis, phases: ArrayLike, *,
             style: tuple[CycleAnalysis, CycleAnalysis] | None = None, s: float = 0.0,
             ) -> Array:
    """Channels ``(n, C)`` of ``base + s (B - A)`` at phases (cycles), with
    ``style = (A, B)``; without ``style`` the base cycle itself. Rotation channels are
    exponential maps about the (mixed) means."""
    _check_style(base, style)
    beta = np.array([float(s)])
    return _mixed_series(base, style, beta, np.asarray(phases, dtype=np.float64))


def synthesize(base: CycleAnalysis, n_frames: int, *,
               style: tuple[CycleAnalysis, CycleAnalysis] | None = None, s: float = 0.0,
               s_end: float | None = None, frame_time: float | None = None,
               start_phase: float | None = None) -> Motion:
    """A motion from Fourier cycles: ``base + s (B - A)`` with ``style = (A, B)``.

    The series is evaluated at the phase ``psi(t)``, the integral of one over the
    (mixed) period from ``start_phase`` (default: the base clip's first frame), so the
    output is a smooth loop with no seam. ``s_end`` ramps ``s`` linearly to that value
    over the clip (phase and coefficients stay continuous). The trajectory is integrated
    from the heading-frame velocity and yaw rate, starting at the base clip's first
    ground point and heading; joints above the trajectory joint keep the base clip's
    first frame.

    Parameters
    ----------
    base : CycleAnalysis
        The cycle the output is built on (``A`` to interpolate ``A`` and ``B``, ``C`` to
        transfer the style difference ``B - A`` to ``C``). Its skeleton is the output's.
    n_frames : int
    style : (CycleAnalysis, CycleAnalysis), optional
        ``(A, B)``, both phase-aligned to ``base`` (see :func:`align_phase`).
    s, s_end : float
        Style weight at the first and last frame.
    frame_time : float, optional
        Output seconds per frame (default: the base clip's).
    """
    _check_style(base, style)
    n = int(n_frames)
    if n < 1:
        raise MotionError(f"the output needs at least one frame, got {n}")
    dt = float(base.frame_time if frame_time is None else frame_time)
    if not (np.isfinite(dt) and dt > 0):
        raise MotionError(f"frame time must be positive, got {dt}")
    s0 = float(s)
    s1 = s0 if s_end is None or style is None else float(s_end)
    p0, p1 = _mixed_period(base, style, s0), _mixed_period(base, style, s1)
    for sv, pv in ((s0, p0), (s1, p1)):
        if not pv > 0:
            raise MotionError(f"at s = {sv:g} the period extrapolates to {pv:.4g} s: "
                              "use an s closer to [0, 1]")
    span = (n - 1) * dt
    ramp = s1 != s0 and span > 0
    psi0 = base.start_phase if start_phase is None else float(start_phase)
    slope = (p1 - p0) / span if ramp else 0.0

    def beta_at(t):
        return s0 + (s1 - s0) * t / span if ramp else np.full(np.shape(t), s0)

    def phase_at(t):
        # psi(t) = psi0 + integral of 1 / (p0 + slope u) du, never omega(t) * t; past the
        # last frame (the root's look-ahead) the last period continues.
        if slope == 0.0:
            return psi0 + t / p0
        inside = np.minimum(t, span)
        return (psi0 + np.log1p(slope * inside / p0) / slope
                + np.maximum(t - span, 0.0) / p1)

    L = base.layout
    sk = L.skeleton
    t = np.arange(n) * dt
    beta = beta_at(t) if ramp else np.array([s0])
    ch = _mixed_series(base, style, beta, phase_at(t))
    rot_mean, rel_mean = _mixed_means(base, style, beta)

    # Trajectory: trapezoid integration of yaw rate and velocity on a fine grid that
    # covers at least one cycle (to compare the direction of travel with the base's).
    F = ROOT_SUBSTEPS
    h = dt / F
    n_cycle = int(np.ceil(p0 / h)) + 1
    tf = np.arange(max((n - 1) * F + 1, n_cycle)) * h
    root_ch = np.r_[L.velocity.start, L.velocity.start + 1, L.yaw_rate]
    bf = beta_at(np.minimum(tf, span)) if ramp else np.array([s0])
    rc = _mixed_series(base, style, bf, phase_at(tf), root_ch)
    yaw_f = base.start_yaw + _cumtrapz(rc[:, 2], h)
    a_ax, b_ax, iu = ground_axes(L.up)
    v = np.zeros((tf.size, 3))
    v[:, a_ax], v[:, b_ax] = rc[:, 0], rc[:, 1]
    travel = _cumtrapz(quat.mul_vec(yaw_rotation(yaw_f, L.up), v), h)
    # The heading at the first frame carries that frame's sway, which a clip that is not
    # yet in its steady cycle does not share with the cycle: turn the trajectory so that
    # its first cycle travels in the direction the base clip's first cycle travels.
    turn = _chord_turn(base.start_chord, _interp_rows(travel, np.array([p0 / h]))[0],
                       base.body_height, L.up)
    yaw_f = yaw_f + turn
    ground_f = base.start_ground + quat.mul_vec(yaw_rotation(turn, L.up), travel)
    yaw, ground = yaw_f[:(n - 1) * F + 1:F], ground_f[:(n - 1) * F + 1:F]

    rel_q = _from_tangent(ch[:, L.rel], rel_mean)
    pel_rot = quat.mul(yaw_rotation(yaw, L.up), rel_q)
    pel_pos = ground.copy()
    pel_pos[:, iu] = ch[:, L.height]

    rot = np.broadcast_to(base.fixed_rotations, (n,) + base.fixed_rotations.shape).copy()
    tr = np.broadcast_to(base.fixed_translations, (n,) + base.fixed_translations.shape).copy()
    R = L.n_rot
    rot[:, L.rot_joints] = _from_tangent(ch[:, L.rot].reshape(n, R, 3), rot_mean)
    tr[:, L.trans_joints, L.trans_axes] = ch[:, L.trans]
    _place_trajectory(L, base, rot, tr, pel_rot, pel_pos)
    rot = quat.unroll(rot / np.linalg.norm(rot, axis=-1, keepdims=True), axis=0)
    return Motion(sk, rot, tr, dt)


def _chord_turn(reference: Array, chord: Array, body_height: float, up: str) -> float:
    """Yaw (radians) turning ground vector ``chord`` onto ``reference``'s direction; 0 if
    either is too short to have a direction (motion in place)."""
    a, b, _ = ground_axes(up)
    short = 0.05 * body_height
    if np.hypot(reference[a], reference[b]) < short or np.hypot(chord[a], chord[b]) < short:
        return 0.0
    turn = np.arctan2(reference[a], reference[b]) - np.arctan2(chord[a], chord[b])
    return float(wrap_angle(turn))


def _cumtrapz(y: Array, h: float) -> Array:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * h * (y[1:] + y[:-1]), axis=0)
    return out


def _place_trajectory(L: ChannelLayout, base: CycleAnalysis, rot: Array, tr: Array,
                      pel_rot: Array, pel_pos: Array) -> None:
    """Write the trajectory joint's world rotation and position into local channels."""
    sk, P = L.skeleton, L.pelvis
    if P == 0:
        par_rot, par_pos = quat.identity(), np.zeros(3)
    else:
        grot, gpos = forward(sk.parents, base.fixed_rotations[None], base.fixed_translations[None])
        par = sk.parents[P]
        par_rot, par_pos = grot[0, par], gpos[0, par]
    rot[:, P] = quat.inv_mul(par_rot, pel_rot)
    local = quat.mul_vec(quat.inv(par_rot), pel_pos - par_pos)
    axes = list(sk.position_axes(P))
    if len(axes) == 3 or P == 0:
        tr[:, P, axes] = local[:, axes]
    elif len(sk.position_axes(0)) == 3:
        # The body root has no position channels: move the reference root instead
        # (joints in between keep their first-frame transforms, so the offset is fixed).
        offset = quat.mul_vec(par_rot, tr[0, P]) + par_pos - base.fixed_translations[0]
        tr[:, 0] = pel_pos - offset
    else:
        tr[:, P, axes] = local[:, axes]


# ---------------------------------------------------------------------------
# Planted feet
# ---------------------------------------------------------------------------

def _mixed_cycle(base: CycleAnalysis, style, s: float) -> CycleAnalysis:
    """The mix ``base + s (B - A)`` as one cycle (its coefficients, means and period)."""
    if style is None:
        return base
    beta = np.array([float(s)])
    rot_mean, rel_mean = _mixed_means(base, style, beta)
    P = _mixed_period(base, style, float(s))
    if not P > 0:
        raise MotionError(f"at s = {float(s):g} the period extrapolates to {P:.4g} s: "
                          "use an s closer to [0, 1]")
    N = _mixed_harmonics(base, style)
    profile = base.contact_profile
    if base is style[0] and base.contact_profile.size:
        # Interpolation: contacts move from A's timing to B's (kept within [0, 1]).
        w = float(np.clip(s, 0.0, 1.0))
        M = base.samples_per_cycle
        profile = (1 - w) * base.contact_profile + w * style[1].contacts_at(np.arange(M) / M)
    return dataclasses.replace(
        base, spectrum=_mixed_coefficients(base, style, beta)[0], harmonics=N,
        rot_mean=rot_mean[0], rel_mean=rel_mean[0], contact_profile=profile,
        detection=PeriodEstimate(P, base.frame_time, "mixed"))


def _heading_frame_pose(c: CycleAnalysis, phases: Array) -> tuple[Array, Array]:
    """Channels ``(n, C)`` and joint positions ``(n, J, 3)`` in the heading frame (the
    pelvis's ground point at the origin, its heading along zero yaw) at ``phases``."""
    L = c.layout
    ch = _series(c.coefficients(), phases)
    n = phases.size
    rot = np.broadcast_to(c.fixed_rotations, (n,) + c.fixed_rotations.shape).copy()
    tr = np.broadcast_to(c.fixed_translations, (n,) + c.fixed_translations.shape).copy()
    rot[:, L.rot_joints] = _from_tangent(ch[:, L.rot].reshape(n, L.n_rot, 3), c.rot_mean)
    tr[:, L.trans_joints, L.trans_axes] = ch[:, L.trans]
    for j in L.ancestors:
        rot[:, j] = quat.identity()
        tr[:, j] = 0.0
    rot[:, L.pelvis] = _from_tangent(ch[:, L.rel], c.rel_mean)
    tr[:, L.pelvis] = 0.0
    tr[:, L.pelvis, UP_AXES[L.up]] = ch[:, L.height]
    return ch, forward(L.skeleton.parents, rot, tr)[1]


def _foot_slide(c: CycleAnalysis, *, plant: bool) -> tuple[CycleAnalysis, dict]:
    """How fast stance feet slide in a cycle (median over planted samples, m/s) and,
    with ``plant``, the cycle with its root velocity taken from the planted feet.

    A contact joint at heading-frame position ``p`` stays put in the world when the root
    moves at ``v = -(dp/dt + omega up x p)`` (heading-frame ground components); where
    joints are planted the root velocity becomes their weighted mean of that, elsewhere
    it keeps the mixed value. The new velocity is a Fourier series like the others.
    """
    L = c.layout
    if not c.contact_joints:
        return c, {"foot_slide_m_s": None, "note": "no feet found by name"}
    N = max(c.harmonics, 8)
    Mf = 8 * (2 * N + 1) + 1
    phases = np.arange(Mf) / Mf
    ch, pos = _heading_frame_pose(c, phases)
    p = pos[:, list(c.contact_joints)]
    spec = np.fft.rfft(p, axis=0)
    k = np.arange(spec.shape[0]).reshape(-1, 1, 1)
    dp = np.fft.irfft(spec * (1j * _TWO_PI * k), n=Mf, axis=0) / c.period
    omega = ch[:, L.yaw_rate]
    spin = np.cross(omega[:, None, None] * up_vector(L.up), p)
    a, b, _ = ground_axes(L.up)
    implied = -(dp + spin)[..., [a, b]]                       # (Mf, F, 2)
    w = c.contacts_at(phases).T                               # (Mf, F)
    v_mixed = ch[:, L.velocity]
    mpu = c.units.metres_per_unit

    def slide(v):
        down = w > 0.5
        if not down.any():
            return None
        speed = np.linalg.norm(v[:, None, :] - implied, axis=-1)
        return float(np.median(speed[down]) * mpu)

    before = slide(v_mixed)
    if not plant:
        return c, {"foot_slide_m_s": before}
    total = w.sum(axis=1)
    W = np.minimum(total, 1.0)[:, None]
    v_feet = (w[..., None] * implied).sum(axis=1) / np.maximum(total, 1e-12)[:, None]
    v_new = W * v_feet + (1 - W) * v_mixed
    F = np.fft.rfft(v_new, axis=0).T
    vel = F * (2.0 / Mf)
    vel[:, 0] = F[:, 0].real / Mf
    H = (Mf - 1) // 2
    spectrum = c.coefficients(H).copy()
    spectrum[:, c.harmonics + 1:] = 0.0
    spectrum[L.velocity] = vel
    planted = dataclasses.replace(c, spectrum=spectrum, harmonics=H)
    return planted, {"foot_slide_m_s": slide(v_new), "foot_slide_unplanted_m_s": before}


# ---------------------------------------------------------------------------
# The fourier-style operation
# ---------------------------------------------------------------------------

def match_skeleton(base: Motion, other: Motion, base_label: str = "A",
                   other_label: str = "B") -> Motion:
    """``other`` with its joints in ``base``'s order, matched by name.

    Raises a :class:`MotionError` listing the differences if the names or the parent
    of any joint differ. Offsets and channel layouts may differ.
    """
    bs, os_ = base.skeleton, other.skeleton
    if bs.names == os_.names and np.array_equal(bs.parents, os_.parents):
        return other
    def listed(names: list[str]) -> str:
        more = f", ... ({len(names) - 8} more)" if len(names) > 8 else ""
        return ", ".join(names[:8]) + more

    problems = []
    mine, theirs = set(bs.names), set(os_.names)
    if mine - theirs:
        problems.append(f"only in {base_label}: "
                        + listed([n for n in bs.names if n not in theirs]))
    if theirs - mine:
        problems.append(f"only in {other_label}: "
                        + listed([n for n in os_.names if n not in mine]))
    if not problems:
        bad = []
        for j, name in enumerate(bs.names):
            pa = bs.names[bs.parents[j]] if bs.parents[j] >= 0 else None
            k = os_.joint_index(name)
            pb = os_.names[os_.parents[k]] if os_.parents[k] >= 0 else None
            if pa != pb:
                bad.append(f"{name} (parent {pa} in {base_label}, {pb} in {other_label})")
        if bad:
            problems.append("different parents: " + listed(bad))
    if problems:
        raise MotionError(f"skeletons of {base_label} and {other_label} differ: "
                          + "; ".join(problems))
    idx = np.array([os_.joint_index(n) for n in bs.names])
    sk = Skeleton(bs.names, bs.parents, os_.offsets[idx], tuple(os_.channels[i] for i in idx),
                  os_.end_sites[idx])
    return Motion(sk, other.rotations[:, idx], other.translations[:, idx], other.frame_time)


@dataclass(frozen=True, eq=False)
class StyleResult:
    """The output motion of :func:`style` and a JSON-able report."""

    motion: Motion
    report: dict
    analyses: dict = field(default_factory=dict)


def style(a: Motion, b: Motion, s: float = 0.5, *, s_end: float | None = None,
          transfer: Motion | None = None, period: float | str | None = "auto",
          period_a: float | str | None = None, period_b: float | str | None = None,
          period_c: float | str | None = None, min_period: float = DEFAULT_MIN_PERIOD,
          cycles: int = 1, harmonics: int = DEFAULT_HARMONICS, duration: float | None = None,
          loop: bool = False, plant_feet: bool = False, align: str = "correlation",
          units: str | float = "auto", up: str = "auto") -> StyleResult:
    """Interpolate or extrapolate the style of two cyclic motions (``fourier-style``).

    Without ``transfer``: ``A + s (B - A)`` per Fourier coefficient (``s = 0`` is A's
    cycle, ``s = 1`` B's, ``s = 1.5`` "more B than B"). With ``transfer = C``:
    ``C + s (B - A)``, A's-to-B's style change applied to C. Each motion's cycle is found
    (``period``, or ``period_a`` / ``period_b`` / ``period_c`` per motion), decomposed
    into ``harmonics`` harmonics (averaging ``cycles`` cycles), phase-aligned to A
    (``align``: ``correlation``, ``contacts``, ``none`` or a joint name), mixed, and
    synthesized as a seamless loop of ``duration`` seconds (default: the base clip's
    length) on the base clip's skeleton (A's, or C's with ``transfer``). ``s_end`` ramps
    the weight from ``s`` to ``s_end`` over the output.

    ``loop`` writes the whole number of cycles nearest ``duration`` (at least one) with
    a whole number of frames per cycle, so that the file itself loops: the frame after
    the last would be the first, moved on by one stride. The cycle is retimed by less
    than half a frame for that (``report["loop"]["time_scale"]``); strides keep their
    length.

    ``plant_feet`` takes the root's velocity from the stance feet where they are planted
    (see ``_foot_slide``): blending joint angles is not linear in foot positions, so a
    plain blend slides its feet. The report gives the median stance-foot slide in m/s
    (``report["feet"]``) either way.

    Skeletons must have the same joint names and tree (offsets may differ); their
    body heights must agree to within a factor 1.5 (the same length unit).
    """
    for name, value in (("s", s), ("s_end", s_end)):
        if value is not None and not np.isfinite(float(value)):
            raise MotionError(f"{name} must be a finite number, got {value}")
    base_motion = a if transfer is None else transfer
    base_label = "A" if transfer is None else "C"
    a_m = a if transfer is None else match_skeleton(base_motion, a, base_label, "A")
    b_m = match_skeleton(base_motion, b, base_label, "B")
    u = resolve_units(base_motion, units, up)
    if align not in ALIGN_METHODS:
        base_motion.skeleton.joint_index(align)
    opts = dict(min_period=float(min_period), max_period=None, cycles=cycles, harmonics=harmonics)
    layout = channel_layout(base_motion.skeleton, u.up)
    default = _parse_period(period, "the motions")
    analyses = {}
    todo = [("A", a_m, period_a)] + [("B", b_m, period_b)]
    if transfer is not None:
        todo.append(("C", base_motion, period_c))
    for label, m, p in todo:
        mu = u if m is base_motion else resolve_units(m, u.metres_per_unit, u.up)
        ratio = mu.height / u.height if u.height > 0 else 1.0
        if not (1 / 1.5 <= ratio <= 1.5):
            raise MotionError(
                f"{label} is {mu.height:.4g} units tall and {base_label} {u.height:.4g}: are "
                "they in the same length unit? Scale one first (convert --scale)")
        given = _parse_period(p, label) if p is not None else default
        analyses[label] = _analyze(m, layout, mu, label=label, period=given, **opts)
    ca = analyses["A"]
    cb = align_phase(ca, analyses["B"], align)
    analyses["B"] = cb
    base = ca
    if transfer is not None:
        base = align_phase(ca, analyses["C"], align)
        analyses["C"] = base
    dt = base_motion.frame_time
    if duration is None:
        d = base_motion.duration
    else:
        d = float(duration)
        if not (np.isfinite(d) and d >= 0):
            raise MotionError(f"duration must be a non-negative number of seconds, got {duration}")
    s0 = float(s)
    s1 = s0 if s_end is None else float(s_end)
    if loop and s1 != s0:
        raise MotionError("a looping output has one style: drop s_end (--s-end) or loop")
    mix0, feet = _foot_slide(_mixed_cycle(base, (ca, cb), s0), plant=plant_feet)
    feet = {"planted": bool(plant_feet), **feet}
    if s1 != s0:
        mix1, feet_end = _foot_slide(_mixed_cycle(base, (ca, cb), s1), plant=plant_feet)
        feet["at_s_end"] = feet_end
    # With planted feet the mixed cycle(s) replace the three analyses.
    if plant_feet:
        src, mix, w0, w1 = mix0, ((mix0, mix1) if s1 != s0 else None), 0.0, 1.0
    else:
        src, mix, w0, w1 = base, (ca, cb), s0, s1
    loop_report = None
    if loop:
        P = _mixed_period(src, mix, w0)
        m = max(2, int(round(P / dt)))
        k = max(1, int(round(d / P)))
        out = synthesize(src, k * m, style=mix, s=w0, frame_time=P / m).replace(frame_time=dt)
        loop_report = {"cycles": k, "frames_per_cycle": m, "time_scale": m * dt / P}
    else:
        n = base_motion.n_frames if duration is None else int(np.floor(d / dt + 1e-9)) + 1
        out = synthesize(src, n, style=mix, s=w0, s_end=w1 if s1 != s0 else None)
    report = {
        "mode": "interpolate" if transfer is None else "transfer",
        "s": s0,
        "s_end": s1,
        "align": align,
        "harmonics": _mixed_harmonics(base, (ca, cb)),
        "period_s": _mixed_period(base, (ca, cb), s0),
        "period_end_s": _mixed_period(base, (ca, cb), s1),
        "frames": out.n_frames,
        "frame_time": out.frame_time,
        "duration_s": out.duration,
        "units": u.describe(),
        "loop": loop_report,
        "feet": feet,
        "motions": {k: v.report(joints=False) for k, v in analyses.items()},
    }
    return StyleResult(out, report, analyses)
