"""Pops: a joint's rotation jumping between two frames.

A joint's *step* on frame pair ``(t, t+1)`` is the geodesic angle between its local
rotations on the two frames (degrees; :func:`mocapcli.core.quat.angle`), so its angular
speed is ``step / dt``. What a step should be is taken from the clip itself: the median
of the joint's steps within :data:`POP_WINDOW_S` around it (at least
:data:`POP_MIN_NEIGHBOURS` steps on each side), which a one- or two-frame jump cannot
move. A pop's size is the step's excess over that median, in degrees: a 20 degree
glitch on a joint turning 1 degree per frame is a pop of 20 degrees, and a fast swing
that turns 8 degrees per frame for many frames is no pop at all.

A pop is reported on the frame it lands on (the later frame of the step). A one-frame
spike (the joint jumps away and straight back) makes two large steps; it is reported
on the one frame that is out, when the frames either side of it are within the
threshold of each other. The report gives the worst step's angular speed beside the
joint's median angular speed over the whole clip (its own distribution) and the excess
in robust standard deviations (MAD x 1.4826) of the joint's steps.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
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


def local_median(steps: NDArray, half_width: int) -> NDArray:
    """Median of ``steps (N, J)`` over ``2 half_width + 1`` neighbouring rows (the
    clip's ends repeat their last value)."""
    padded = np.pad(steps, ((half_width, half_width), (0, 0)), mode="edge")
    windows = sliding_window_view(padded, 2 * half_width + 1, axis=0)   # (N, J, W)
    return np.median(windows, axis=-1)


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
    baseline = local_median(steps, half)
    excess = steps - baseline
    over_step = excess > limit                                          # step t -> t+1
    # A spike at frame t: steps t-1 and t both over, and frames t-1 and t+1 agree.
    across = np.degrees(quat.angle(q[:-2], q[2:])) - 2 * baseline[:-1]  # (T-2, K)
    spike = over_step[:-1] & over_step[1:] & (across <= limit)          # at frame t = i+1
    landed = over_step.copy()
    landed[1:] &= ~spike            # the step back from a spike lands on no new pop
    over = np.zeros(m.n_frames, dtype=bool)
    over[1:] = landed.any(axis=1)
    t, k = np.unravel_index(int(np.argmax(excess)), excess.shape)
    j = int(joints[k])
    frame = t + 1
    if t > 0 and spike[t - 1, k]:
        frame = t                   # the second step of a spike: the spike's frame
    mad = np.median(np.abs(steps[:, k] - np.median(steps[:, k])))
    value = max(float(excess[t, k]), 0.0)
    detail = {"joint": sk.names[j], "frame": int(frame),
              "speed_deg_s": float(steps[t, k] / m.frame_time),
              "median_speed_deg_s": float(np.median(steps[:, k]) / m.frame_time),
              "robust_sigmas": float(excess[t, k] / (_MAD_TO_SIGMA * mad)) if mad > 0
              else None}
    return Measurement("pop", value, limit, frame_ranges(over),
                       f"{sk.names[j]} at frame {frame}", detail)
