"""Designed curves: C1 piecewise cubic Hermite keys, C2 quintic segments, ramps, bumps.

Every designed quantity of the samples (angles, ankle paths, heights) is one of these,
so the motion is C1 with bounded acceleration wherever it is not C2 by design.
Slopes left to :class:`Keys` are estimated monotonically (Fritsch & Carlson, "Monotone
piecewise cubic interpolation", SIAM J. Numer. Anal. 17(2), 1980).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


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
        key_slopes = []
        for i, s in enumerate(slopes):
            if s is not None:
                key_slopes.append(np.broadcast_to(np.asarray(s, dtype=np.float64), y.shape[1:]))
            elif period is None and (i == 0 or i == n - 1):
                key_slopes.append(np.zeros(y.shape[1:]))
            else:
                k = i + 1 if period is not None else i
                left = (ys[k] - ys[k - 1]) / (xs[k] - xs[k - 1])
                right = (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k])
                central = (ys[k + 1] - ys[k - 1]) / (xs[k + 1] - xs[k - 1])
                limit = 3.0 * np.minimum(np.abs(left), np.abs(right))
                key_slopes.append(np.where(left * right > 0, np.clip(central, -limit, limit), 0.0))
        m = np.array(key_slopes)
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


def hermite(s, p0, m0, p1, m1):
    """Cubic Hermite between two states, vectorized; ``s`` in [0, 1], (N,) -> (N, d)."""
    s = s[:, None]
    s2, s3 = s * s, s * s * s
    return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 \
        + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1


def smoothstep(s):
    """C1 ramp from 0 to 1 on [0, 1] and its derivative."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3 - 2 * s), 6 * s * (1 - s)


def bump(s, peak_at: float = 0.5):
    """A smooth bump on [0, 1]: zero value and slope at both ends, maximum 1 at
    ``peak_at``: ``s^a (1-s)^b`` with ``a / (a + b) = peak_at`` and ``a, b >= 2``, so its
    second derivative stays bounded (the motion's acceleration is finite)."""
    n = max(5.0, 2.0 / peak_at, 2.0 / (1.0 - peak_at))
    a, b = n * peak_at, n * (1.0 - peak_at)
    top = peak_at ** a * (1 - peak_at) ** b
    s = np.clip(s, 0.0, 1.0)
    return s ** a * (1 - s) ** b / top


QUINTIC_BASIS = np.array([   # monomial coefficients (s^0..s^5) of the quintic's basis
    [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],     # p0
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],       # v0 h
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],       # a0 h^2
    [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],        # a1 h^2
    [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],       # v1 h
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],      # p1
])
