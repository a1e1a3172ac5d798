"""Smoothness: jerk and high-frequency energy of every joint's world path.

**Jerk** is the third time derivative of a joint's world position (m/s^3), by the
central difference ``(x[t+2] - 2 x[t+1] + 2 x[t-1] - x[t-2]) / (2 dt^3)``. Smooth human
movement minimizes it (Flash & Hogan 1985, "The coordination of arm movements", J.
Neurosci. 5(7)); capture noise and solver jitter raise it by orders of magnitude,
because differencing multiplies noise at frequency ``f`` by ``(2 pi f)^3``. A joint's
value is its RMS jerk magnitude over the clip; the measure is the largest joint's.

**High-frequency energy** (``jitter``) is the RMS, over the clip, of the part of a
joint's world position above :data:`JITTER_CUTOFF_HZ`, in metres: the amplitude of what
a 10 Hz low-pass filter would remove. Voluntary movement has almost no power there
(Winter 2009, "Biomechanics and Motor Control of Human Movement", 4th ed., ch. 3, filters
gait marker paths at 6 Hz). The part is found by FFT: the line through each path's first
and last point is removed and the rest extended as an odd function, so the periodic
extension the FFT assumes has no jump in value or slope at the clip's ends (no leakage
of a walk's travel into the high band); the bins below the cut-off are zeroed.

For both, the frames reported are those on which a joint over the threshold is itself
over it (jerk magnitude, or high-frequency displacement).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapcli.ops.check.measure import Clip, Measurement, frame_ranges, not_applicable

__all__ = ["JITTER_CUTOFF_HZ", "jerk_of", "high_frequency", "jerk", "jitter"]

#: Jitter's cut-off (Hz): above physiological tremor's 8-12 Hz band centre, and above the
#: 6 Hz at which gait marker data are commonly filtered (Winter 2009).
JITTER_CUTOFF_HZ = 10.0


def jerk_of(positions: NDArray, frame_time: float) -> NDArray:
    """``(T - 4, ..., 3)`` jerk of ``positions (T, ..., 3)`` by central differences
    (frames 2 .. T-3)."""
    x = positions
    return (x[4:] - 2 * x[3:-1] + 2 * x[1:-3] - x[:-4]) / (2 * frame_time ** 3)


def high_frequency(positions: NDArray, frame_time: float, cutoff: float) -> NDArray:
    """``(T, ..., 3)`` part of ``positions (T, ..., 3)`` above ``cutoff`` Hz (see the
    module docstring)."""
    T = positions.shape[0]
    # Time last and contiguous: the transforms run along memory.
    flat = np.ascontiguousarray(positions.reshape(T, -1).T)            # (C, T)
    ramp = np.linspace(0.0, 1.0, T)[None, :]
    y = flat - (flat[:, :1] + ramp * (flat[:, -1:] - flat[:, :1]))
    odd = np.concatenate([y, -y[:, -2:0:-1]], axis=1)          # period 2T - 2
    spectrum = np.fft.rfft(odd, axis=1)
    freq = np.fft.rfftfreq(odd.shape[1], frame_time)
    spectrum[:, freq < cutoff] = 0.0
    high = np.fft.irfft(spectrum, n=odd.shape[1], axis=1)[:, :T]
    return high.T.reshape(positions.shape)


def _worst(clip: Clip, name: str, magnitude: NDArray, first: int, limit: float,
           unit_detail: str) -> Measurement:
    """The measure from per-frame magnitudes ``(n, B)`` of the body joints (frames
    ``first .. first + n - 1``): per joint RMS, worst joint, frames over ``limit`` of
    the joints over it."""
    rms = np.sqrt(np.mean(magnitude ** 2, axis=0))                   # (B,)
    worst = int(rms.argmax())
    failing = rms > limit
    over = np.zeros(clip.motion.n_frames, dtype=bool)
    if failing.any():
        over[first:first + len(magnitude)] = np.any(magnitude[:, failing] > limit, axis=1)
    per_joint = {clip.name(int(j)): float(v) for j, v in zip(clip.body, rms)}
    return Measurement(name, float(rms[worst]), limit, frame_ranges(over),
                       clip.name(int(clip.body[worst])), {unit_detail: per_joint})


def jerk(clip: Clip, limit: float) -> Measurement:
    """``jerk``: the largest per-joint RMS jerk (m/s^3)."""
    if clip.motion.n_frames < 5:
        return not_applicable("jerk", limit, "jerk needs at least 5 frames")
    j = jerk_of(clip.positions[:, clip.body], clip.frame_time)
    return _worst(clip, "jerk", np.linalg.norm(j, axis=-1), 2, limit, "rms_jerk_m_s3")


def jitter(clip: Clip, limit: float) -> Measurement:
    """``jitter``: the largest per-joint RMS position above :data:`JITTER_CUTOFF_HZ` (m)."""
    nyquist = 0.5 / clip.frame_time
    if nyquist <= JITTER_CUTOFF_HZ:
        return not_applicable("jitter", limit, f"the frame rate ({2 * nyquist:.4g} Hz) has "
                              f"no band above {JITTER_CUTOFF_HZ:g} Hz")
    if clip.motion.n_frames < 4:
        return not_applicable("jitter", limit, "jitter needs at least 4 frames")
    hf = high_frequency(clip.positions[:, clip.body], clip.frame_time, JITTER_CUTOFF_HZ)
    return _worst(clip, "jitter", np.linalg.norm(hf, axis=-1), 0, limit, "rms_above_10hz_m")
