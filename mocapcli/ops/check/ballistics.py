"""Ballistics: in flight, the body's centre of mass must fall freely.

With no foot on the ground nothing but gravity acts on the body (air resistance is a
few per mille at running speeds), so the whole-body centre of mass follows a parabola
with acceleration ``g`` straight down, whatever the limbs do. A flight is a run of
frames on which no heel or toe is planted (:mod:`mocapcli.ops.contacts`) and every one
is :data:`FLIGHT_CLEARANCE` above its planted level (and on one of them
:data:`FLIGHT_PEAK_CLEARANCE`), not touching
the clip's ends, without :data:`FLIGHT_MARGIN_S` at each end (the last push and first
touch blur into the detected contacts' edges) and at least :data:`MIN_FLIGHT_FRAMES`
long. The centre of mass is the de Leva (1996) segment model of
:func:`mocapcli.core.kinematics.mass_model`; a least-squares quadratic in time fitted to
it on the flight's frames gives its acceleration. The measure is the largest distance
(m/s^2) of that acceleration from ``(0, -9.81, 0)`` (up along the clip's up axis) over
the flights: a moon jump (1.6 m/s^2) scores 8.2, a clip stretched to 1.2 times its duration 3.0.
"""

from __future__ import annotations

import numpy as np

from mocapcli.core.kinematics import centre_of_mass, mass_model
from mocapcli.ops.check.measure import Clip, Measurement, frame_ranges, not_applicable
from mocapcli.ops.contacts import DEFAULT_HEIGHT, runs

__all__ = ["STANDARD_GRAVITY", "FLIGHT_MARGIN_S", "FLIGHT_CLEARANCE",
           "FLIGHT_PEAK_CLEARANCE", "MIN_FLIGHT_FRAMES", "flights", "ballistic"]

#: Standard gravity (m/s^2), as the spacetime solver uses.
STANDARD_GRAVITY = 9.81
#: Frames within this of a detected take-off or landing are left out of a flight (s).
FLIGHT_MARGIN_S = 0.01
#: In flight every heel and toe is at least this high above its planted level (m): a
#: running flight's feet skim 2-5 cm above the floor, while a walk whose plants the
#: detector misses for a few frames (120 Hz jitter) keeps a foot within a centimetre.
FLIGHT_CLEARANCE = 0.01
#: ... and at some frame of a flight every one is higher than a contact may be
#: (:data:`mocapcli.ops.contacts.DEFAULT_HEIGHT`, 3 cm): the feet really leave the floor.
FLIGHT_PEAK_CLEARANCE = DEFAULT_HEIGHT
#: Fewest frames of a flight to fit a parabola to (a quadratic has 3 coefficients).
MIN_FLIGHT_FRAMES = 5


def flights(clip: Clip) -> list[tuple[int, int]]:
    """``(start, stop)`` (stop exclusive) of every flight's fitted frames."""
    found = clip.contacts
    if found is None:
        return []
    T = clip.motion.n_frames
    margin = int(np.ceil(FLIGHT_MARGIN_S / clip.frame_time - 1e-9))
    joints = [p.joint for p in found.points]
    level = clip.units.to_metres(found.ground + found.planted_level)           # (K,)
    lowest = np.min(clip.positions[:, joints, clip.up] - level, axis=1)      # (T,)
    out = []
    for a, b in runs(~found.mask.any(axis=1) & (lowest > FLIGHT_CLEARANCE)):
        if a == 0 or b == T or lowest[a:b].max() <= FLIGHT_PEAK_CLEARANCE:
            continue
        a, b = a + margin, b - margin
        if b - a >= MIN_FLIGHT_FRAMES:
            out.append((a, b))
    return out


def ballistic(clip: Clip, limit: float) -> Measurement:
    """``ballistic``: the largest distance (m/s^2) of a flight's COM acceleration from g."""
    if clip.contacts is None:
        return not_applicable("ballistic", limit, "no feet found by name")
    spans = flights(clip)
    if not spans:
        return not_applicable("ballistic", limit, "no flight phase (a foot is always planted)")
    com = centre_of_mass(clip.positions, mass_model(clip.motion.skeleton))   # (T, 3), m
    g = np.zeros(3)
    g[clip.up] = -STANDARD_GRAVITY
    over = np.zeros(clip.motion.n_frames, dtype=bool)
    found = []
    for a, b in spans:
        t = np.arange(a, b) * clip.frame_time
        acceleration = 2.0 * np.polyfit(t - t.mean(), com[a:b], 2)[0]
        error = float(np.linalg.norm(acceleration - g))
        over[a:b] = error > limit
        found.append({"start": a, "end": b - 1, "error_m_s2": error,
                      "acceleration_m_s2": acceleration.tolist()})
    worst = max(found, key=lambda f: f["error_m_s2"])
    return Measurement("ballistic", worst["error_m_s2"], limit, frame_ranges(over),
                       f"flight {worst['start']}-{worst['end']}", {"flights": found})
