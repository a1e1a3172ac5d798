"""Pops: a joint's rotation jumping between two frames.

A joint's *step* on frame pair ``(t, t+1)`` is the geodesic angle between its local
rotations on the two frames (degrees; :func:`mocapcli.core.quat.angle`), so its angular
speed is ``step / dt``. What a step should be is taken from the clip itself: the median
of the joint's steps within :data:`POP_WINDOW_S` around it (at least
:data:`POP_MIN_NEIGHBOURS` steps on each side), which a one- or two-frame jump cannot
move. A pop's size is the step's excess over that median, in degrees: a 20 degree
glitch on a joint turning 1 degree per frame is a pop of 20 degrees, and a fast swing
that turns 8 degrees per frame for many frames is no pop at all.

Only the steps over the threshold and the largest steps need their median: a median is
never negative, so a step no larger than the largest excess found cannot be larger.

A pop is reported on the frame it lands on (the later frame of the step). A one-frame
spike (the joint jumps away and straight back) makes two large steps; it is reported
on the one frame that is out, when the frames either side of it are within the
threshold of each other. The report gives the worst step's angular speed beside the
joint's median angular speed over the whole clip (its own distribution) and the excess
in robust standard deviations (MAD x 1.4826) of the joint's steps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.ops.check.measure import Clip, Measurement, frame_ranges, not_applicable

__all__ = ["POP_WINDOW_S", "POP_MIN_NEIGHBOURS", "rotation_steps", "local_median", "pops"]

#: Half-width of the neighbourhood whose median step is the expected step (s): 50 ms is
#: shorter than any voluntary change of angular speed (a fast swing takes 100-200 ms).
POP_WINDOW_S = 0.05
#: ... but at least this many steps each side, so that two large steps of a spike
#: remain a minority of the window at low frame rates.
POP_MIN_NEIGHBOURS = 3
#: MAD to standard deviation of a normal distribution.
_MAD_TO_SIGMA = 1.4826


def rotation_steps(rotations: NDArray) -> NDArray:
    """``(T - 1, J)`` angle (degrees) between consecutive frames' rotations ``(T, J, 4)``."""
    return np.degrees(quat.angle(rotations[:-1], rotations[1:]))


def local_median(steps: NDArray, half_width: int, rows: NDArray, cols: NDArray) -> NDArray:
    """Median of ``steps (N, J)`` over the ``2 half_width + 1`` rows around each
    ``(rows[i], cols[i])`` (the clip's ends repeat their last value)."""
    padded = np.pad(steps, ((half_width, half_width), (0, 0)), mode="edge")
    window = rows[:, None] + np.arange(2 * half_width + 1)[None, :]
    return np.median(padded[window, cols[:, None]], axis=-1)


#: Largest steps whose local median is computed first (more, eight times as many, until
#: the rest cannot matter).
_FIRST = 512


def _excess(steps: NDArray, half: int, limit: float) -> tuple[NDArray, NDArray, NDArray]:
    """``(rows, cols, excess)`` of every step that could be over ``limit`` or be the
    largest excess: every step over ``limit``, and the largest steps until the smallest
    of them is no larger than the largest excess found (a median is never negative, so
    no smaller step can exceed it)."""
    flat = steps.ravel()
    over = np.flatnonzero(flat > limit)
    k = _FIRST
    while True:
        k = min(k, flat.size)
        top = np.argpartition(flat, flat.size - k)[flat.size - k:]
        idx = np.union1d(top, over)
        r, c = np.unravel_index(idx, steps.shape)
        e = steps[r, c] - local_median(steps, half, r, c)
        smallest = flat[top].min()
        if k == flat.size or smallest <= max(float(e.max()), limit):
            return r, c, e
        k *= 8


def pops(clip: Clip, limit: float) -> Measurement:
    """``pop``: the largest excess (degrees) of a joint's step over its local median."""
    m = clip.motion
    sk = m.skeleton
    joints = np.array([j for j in range(sk.n_joints)
                       if not sk.end_sites[j] and sk.rotation_order(j)], dtype=np.intp)
    if m.n_frames < 3 or joints.size == 0:
        return not_applicable("pop", limit, "needs 3 frames and a rotating joint")
    q = m.rotations[:, joints]
    steps = rotation_steps(q)                                           # (T-1, K)
    half = max(POP_MIN_NEIGHBOURS, int(round(POP_WINDOW_S / m.frame_time)))
    rows, cols, excess = _excess(steps, half, limit)
    over = excess > limit
    big = np.zeros(steps.shape, dtype=bool)                # step t -> t+1 over the limit
    big[rows[over], cols[over]] = True
    baseline = np.zeros(steps.shape)
    baseline[rows, cols] = steps[rows, cols] - excess
    # A spike at frame t: steps t-1 and t both over, and frames t-1 and t+1 agree.
    r, c = np.nonzero(big[:-1] & big[1:])                  # step r and r+1: spike at r+1
    across = np.degrees(quat.angle(q[r, c], q[r + 2, c])) - baseline[r, c] - baseline[r + 1, c]
    spike = np.zeros(steps.shape, dtype=bool)
    spike[r[across <= limit], c[across <= limit]] = True   # indexed by the first step
    landed = big.copy()
    landed[1:] &= ~spike[:-1]       # the step back from a spike lands on no new pop
    flagged = np.zeros(m.n_frames, dtype=bool)
    flagged[1:] = landed.any(axis=1)
    i = int(np.argmax(excess))
    t, k = int(rows[i]), int(cols[i])
    j = int(joints[k])
    frame = t + 1
    if t > 0 and spike[t - 1, k]:
        frame = t                   # the second step of a spike: the spike's frame
    mad = np.median(np.abs(steps[:, k] - np.median(steps[:, k])))
    value = max(float(excess[i]), 0.0)
    detail = {"joint": sk.names[j], "frame": frame,
              "speed_deg_s": float(steps[t, k] / m.frame_time),
              "median_speed_deg_s": float(np.median(steps[:, k]) / m.frame_time),
              "robust_sigmas": float(excess[i] / (_MAD_TO_SIGMA * mad)) if mad > 0
              else None}
    return Measurement("pop", value, limit, frame_ranges(flagged),
                       f"{sk.names[j]} at frame {frame}", detail)
