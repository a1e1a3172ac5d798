"""Thresholds of the check measures, per kind of motion.

A profile is a threshold for every measure (:data:`~.measure.MEASURES`, in its unit).
``walk`` is strict where a walk is easy (slow plants, no flight), ``run`` allows what
running does (fast strikes, short plants, flights, more jerk), and ``any`` only what no
clean capture of any everyday motion should show. ``--max NAME=VALUE`` overrides single
thresholds. Each value below is a named constant with its reason; where a reason cites
measured values they come from ``mocapcli check`` on ``data-samples/`` (constructed
clean clips) and on the corpus of real captures (CMU, Bandai Namco, LaFAN1, Xia).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from mocapcli.ops.check.measure import MEASURES

__all__ = ["Profile", "PROFILES", "PROFILE_NAMES", "DEFAULT_PROFILE", "thresholds"]

# --- feet ---------------------------------------------------------------------------
#: Planted heels and toes roll (heel strike to foot flat, heel-off to toe-off), so an
#: ankle joint moves 1-5 cm during a clean plant: the constructed sample walks slide
#: 1.0-2.8 cm at 3-5 cm/s, Bandai Namco's captured walks 1-5.5 cm at 4-14 cm/s. 15 cm/s
#: and 6 cm are above that and below the 10-30 cm slides that make skating visible.
WALK_SKATE_SPEED = 0.15
WALK_SKATE_DISTANCE = 0.06
#: A running plant lasts 0.2-0.3 s and the foot rolls over it faster (Bandai runs:
#: up to 14 cm/s, 4.4 cm).
RUN_SKATE_SPEED = 0.25
RUN_SKATE_DISTANCE = 0.08
#: CMU's 120 Hz captures: up to 50 cm/s (marker jitter over long plants), 6-10 cm.
ANY_SKATE_SPEED = 0.5
ANY_SKATE_DISTANCE = 0.15
#: Joints are inside the body: a toe tip a centimetre below the floor is capture and
#: solver error that no viewer notices; 2 cm starts to show.
WALK_PENETRATION = 0.02
RUN_PENETRATION = 0.02
#: Xia's captures (CMU units) have feet 1-2.6 cm under their floor.
ANY_PENETRATION = 0.05

# --- smoothness ---------------------------------------------------------------------
#: RMS jerk of the worst joint (a foot or a hand). Differencing multiplies noise by
#: (2 pi f)^3, so the frame rate matters: the constructed sample walks (60 Hz, C1
#: curves whose acceleration steps at keys) reach 1060 m/s^3, Bandai's 30 Hz walks 700,
#: the sample run's foot strikes 2800, and CMU's 120 Hz captures 1-2.3e4 (white noise of
#: 0.5 mm per axis alone makes ~2400 at 120 Hz, 2 mm ~1e4).
WALK_JERK = 2000.0
RUN_JERK = 5000.0
ANY_JERK = 30000.0
#: RMS above 10 Hz of the worst joint: sample and Bandai walks 0.5-2.3 mm, the sample
#: run's foot strikes 6.5 mm, CMU's finger joints 1-2.3 cm.
WALK_JITTER = 0.005
RUN_JITTER = 0.01
ANY_JITTER = 0.03

# --- pops ---------------------------------------------------------------------------
#: A joint turning this much more in one frame than in the frames around it (degrees)
#: is a visible pop; fast motion changes its per-frame rotation smoothly. Measured:
#: sample clips 1-6.5, CMU walks up to 14 (toes), Bandai's 30 Hz runs up to 30 (feet at
#: strike, 4 frames of 30 Hz per 130 ms); Xia's and CMU 131's 180-degree toe and thumb
#: flips are pops.
WALK_POP = 15.0
RUN_POP = 30.0
ANY_POP = 35.0

# --- bones --------------------------------------------------------------------------
#: Bones of position-channel files may stretch by solver error; 1 cm is visible on a
#: forearm.
BONE_DRIFT = 0.01

# --- limits -------------------------------------------------------------------------
#: Degrees beyond the AAOS range tolerated: estimated joint centres are off by a few
#: degrees, and people vary by about 10 degrees around the AAOS averages.
JOINT_LIMITS = 10.0
#: Knee and elbow hyperextension up to 10 degrees is within normal variation (AAOS).
HYPEREXTENSION = 10.0

# --- flights, root, loops -----------------------------------------------------------
#: COM acceleration error in flight (m/s^2). Played 8 % too slow, a clip's flights fall
#: at 0.85 g and score 1.5; the constructed jump and run score 0. Bandai's 30 Hz runs
#: score 0.5-3.5: their flights are 5-6 frames, so a fit's acceleration is uncertain by
#: about 1-2 m/s^2.
WALK_BALLISTIC = 1.5
RUN_BALLISTIC = 2.0
ANY_BALLISTIC = 4.0
#: An in-place clip may sway and shift its weight, but 10 cm (20 cm for runs and any
#: motion) is travel.
WALK_ROOT_DRIFT = 0.1
RUN_ROOT_DRIFT = 0.2
ANY_ROOT_DRIFT = 0.2
#: A seam may jump as much as a frame may pop.
WALK_LOOP_SEAM = WALK_POP
RUN_LOOP_SEAM = RUN_POP
ANY_LOOP_SEAM = ANY_POP


@dataclass(frozen=True)
class Profile:
    """A named set of thresholds, one per measure."""

    name: str
    description: str
    limits: Mapping[str, float]

    def __post_init__(self) -> None:
        if set(self.limits) != set(MEASURES):
            raise ValueError(f"profile {self.name!r} must set every measure: "
                             f"{sorted(set(MEASURES) ^ set(self.limits))}")
        object.__setattr__(self, "limits", MappingProxyType(dict(self.limits)))


def _profile(name: str, description: str, **limits: float) -> Profile:
    return Profile(name, description, limits)


#: The profiles, by name.
PROFILES = {p.name: p for p in (
    _profile("walk", "walking and standing: long plants, no flight",
             skate_speed=WALK_SKATE_SPEED, skate_distance=WALK_SKATE_DISTANCE,
             penetration=WALK_PENETRATION, jerk=WALK_JERK, jitter=WALK_JITTER, pop=WALK_POP,
             bone_drift=BONE_DRIFT, joint_limits=JOINT_LIMITS, hyperextension=HYPEREXTENSION,
             ballistic=WALK_BALLISTIC, root_drift=WALK_ROOT_DRIFT, loop_seam=WALK_LOOP_SEAM),
    _profile("run", "running and jumping: short plants, flights, foot strikes",
             skate_speed=RUN_SKATE_SPEED, skate_distance=RUN_SKATE_DISTANCE,
             penetration=RUN_PENETRATION, jerk=RUN_JERK, jitter=RUN_JITTER, pop=RUN_POP,
             bone_drift=BONE_DRIFT, joint_limits=JOINT_LIMITS, hyperextension=HYPEREXTENSION,
             ballistic=RUN_BALLISTIC, root_drift=RUN_ROOT_DRIFT, loop_seam=RUN_LOOP_SEAM),
    _profile("any", "any everyday motion: only what no clean capture shows",
             skate_speed=ANY_SKATE_SPEED, skate_distance=ANY_SKATE_DISTANCE,
             penetration=ANY_PENETRATION, jerk=ANY_JERK, jitter=ANY_JITTER, pop=ANY_POP,
             bone_drift=BONE_DRIFT, joint_limits=JOINT_LIMITS, hyperextension=HYPEREXTENSION,
             ballistic=ANY_BALLISTIC, root_drift=ANY_ROOT_DRIFT, loop_seam=ANY_LOOP_SEAM),
)}
#: What ``--profile`` accepts.
PROFILE_NAMES = tuple(PROFILES)
DEFAULT_PROFILE = "any"


def thresholds(profile: str, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
    """The profile's thresholds with ``overrides`` (measure name -> value) applied."""
    out = dict(PROFILES[profile].limits)
    out.update(overrides or {})
    return out
