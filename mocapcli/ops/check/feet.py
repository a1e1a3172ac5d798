"""Feet: skating of planted heels and toes, and floor penetration.

**Skating.** Plants are the heel and toe contact phases of :mod:`mocapcli.ops.contacts`
(a point low and slow, with hysteresis). While planted, a point should not move along
the floor; footskate is whatever it does (Kovar, Schreiner & Gleicher 2002,
"Footskate cleanup for motion capture editing", SCA). For each plant:

* **slide distance**: the point's farthest horizontal distance from where it was on the
  plant's first frame (where it landed), in metres;
* **skating speed**: its horizontal path length over the plant divided by the plant's
  duration, in m/s. The path is sampled every :data:`SPEED_STEP_S` seconds, so that
  marker jitter on 120 Hz files does not add path length that is no slide.

The measure's value is the worst plant; its frames are the frames of the plants over
the speed threshold, and the frames on which a point is farther from its landing spot
than the distance threshold.

**Penetration.** The floor is the horizontal plane ``floor`` metres along up (0: the
file's own ground plane, where nearly all capture files put it). The depth on a frame is
how far the lowest body point (every joint and End Site, toe tips included) is below it.
"""

from __future__ import annotations

import numpy as np

from mocapcli.ops.check.measure import Clip, Measurement, frame_ranges, not_applicable

__all__ = ["SPEED_STEP_S", "plant_slides", "skating", "penetration"]

#: Sampling step of a plant's path for its speed (s): 30 Hz, the rate of video, above
#: which capture jitter rather than motion dominates a planted point's path.
SPEED_STEP_S = 1 / 30


def plant_slides(clip: Clip) -> list[dict]:
    """Every plant with its slide: ``joint, start, end`` (frames, inclusive),
    ``distance_m``, ``speed_m_s`` and ``over (n,)``, the horizontal distance from the
    landing spot on each of its frames (metres)."""
    found = clip.contacts
    if found is None:
        return []
    h = clip.horizontal
    step = max(1, int(round(SPEED_STEP_S / clip.frame_time)))
    out = []
    for ph in found.phases:
        j = clip.motion.skeleton.joint_index(ph.joint)
        track = clip.positions[ph.start:ph.end + 1, j][:, h]           # (n, 2)
        away = np.linalg.norm(track - track[0], axis=-1)
        samples = np.unique(np.r_[np.arange(0, len(track), step), len(track) - 1])
        path = float(np.linalg.norm(np.diff(track[samples], axis=0), axis=-1).sum())
        duration = ph.frames * clip.frame_time
        out.append({"joint": ph.joint, "start": ph.start, "end": ph.end,
                    "distance_m": float(away.max()), "speed_m_s": path / duration,
                    "away": away})
    return out


def skating(clip: Clip, speed_limit: float, distance_limit: float,
            ) -> tuple[Measurement, Measurement]:
    """``skate_speed`` and ``skate_distance`` (see the module docstring)."""
    if clip.contacts is None:
        why = "no feet found by name (foot/ankle joints)"
        return (not_applicable("skate_speed", speed_limit, why),
                not_applicable("skate_distance", distance_limit, why))
    slides = plant_slides(clip)
    if not slides:
        why = "no plants detected (no heel or toe is low and slow)"
        return (not_applicable("skate_speed", speed_limit, why),
                not_applicable("skate_distance", distance_limit, why))
    T = clip.motion.n_frames
    fast = np.zeros(T, dtype=bool)
    far = np.zeros(T, dtype=bool)
    for s in slides:
        if s["speed_m_s"] > speed_limit:
            fast[s["start"]:s["end"] + 1] = True
        far[s["start"]:s["end"] + 1] |= s["away"] > distance_limit
    by_speed = max(slides, key=lambda s: s["speed_m_s"])
    by_distance = max(slides, key=lambda s: s["distance_m"])
    plants = [{k: v for k, v in s.items() if k != "away"} for s in slides]

    def plant(s: dict) -> str:
        return f"{s['joint']} plant {s['start']}-{s['end']}"

    return (Measurement("skate_speed", by_speed["speed_m_s"], speed_limit, frame_ranges(fast),
                        plant(by_speed)),
            Measurement("skate_distance", by_distance["distance_m"], distance_limit,
                        frame_ranges(far), plant(by_distance), {"plants": plants}))


def penetration(clip: Clip, limit: float) -> Measurement:
    """``penetration``: depth (m) of the lowest body point below the floor."""
    sk = clip.motion.skeleton
    body = set(clip.body.tolist())
    points = [j for j in range(sk.n_joints) if j in body or sk.end_sites[j]]
    height = clip.positions[:, points, clip.up]                     # (T, P)
    lowest = height.argmin(axis=1)
    depth = clip.floor - height[np.arange(len(height)), lowest]
    t = int(depth.argmax())
    below = depth > 0
    return Measurement("penetration", max(float(depth[t]), 0.0), limit,
                       frame_ranges(depth > limit),
                       f"{sk.names[points[lowest[t]]]} at frame {t}" if below[t] else "",
                       {"frames_below_floor": int(below.sum()), "floor_m": clip.floor})
