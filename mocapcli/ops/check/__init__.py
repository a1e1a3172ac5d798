"""``check``: is this motion good? Independent quality measures with thresholds, for CI.

Each measure is one number in physical units, the worst case over the clip, compared
with a threshold from a profile (``walk``, ``run``, ``any``: :mod:`.profiles`) or from
``--max NAME=VALUE``; the report names the frames over each threshold. The measures
(:data:`~.measure.MEASURES`), one concern per module:

========================== ==================================================== ========
module                     measures                                             unit
========================== ==================================================== ========
:mod:`.feet`               ``skate_speed``, ``skate_distance`` per plant         m/s, m
                           (Kovar et al. 2002), ``penetration`` below the floor  m
:mod:`.smoothness`         ``jerk`` (Flash & Hogan 1985), ``jitter``: RMS above  m/s^3, m
                           10 Hz (Winter 2009), per joint
:mod:`.pops`               ``pop``: a frame's rotation against the clip's own    deg
                           frame-to-frame rotation around it
:mod:`.bones`              ``bone_drift`` of position-channel joints             m
:mod:`.limits`             ``joint_limits`` (AAOS 1965 ranges, or the skeleton's deg
                           per-DOF limits), ``hyperextension`` of knees and
                           elbows
:mod:`.ballistics`         ``ballistic``: flight COM acceleration against g      m/s^2
                           (de Leva 1996 masses)
:mod:`.root`               ``root_drift`` of in-place clips (``in_place``)       m
:mod:`.loops`              ``loop_seam`` of loops (``loop``)                     deg
========================== ==================================================== ========

A measure that does not apply (no position channels, no flight, not a loop) is
reported as such and passes. The clip is read once: world positions and rotations by
one forward-kinematics pass (:class:`~.measure.Clip`), foot contacts by
:func:`mocapcli.ops.contacts.detect`.

As a pipeline step, a failing check raises :class:`~mocapcli.errors.CheckFailed` (the
run exits 1 and writes nothing) unless ``fail: false``, which only records the report.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mocapcli.core.limits import DofLimit, limits_on
from mocapcli.core.motion import Motion
from mocapcli.errors import CheckFailed, MotionError, SpecError
from mocapcli.ops.check.ballistics import ballistic
from mocapcli.ops.check.bones import bone_drift
from mocapcli.ops.check.feet import penetration, skating
from mocapcli.ops.check.limits import hyperextension, joint_angles, joint_limits
from mocapcli.ops.check.loops import loop_seam
from mocapcli.ops.check.measure import MEASURES, Clip, Measurement
from mocapcli.ops.check.pops import pops
from mocapcli.ops.check.profiles import DEFAULT_PROFILE, PROFILE_NAMES, PROFILES, thresholds
from mocapcli.ops.check.root import root_drift
from mocapcli.ops.check.smoothness import jerk, jitter
from mocapcli.ops.params import (
    Operation,
    Param,
    limits_param,
    motion_param,
    units_param,
    up_param,
)
from mocapcli.ops.params import parse_limits as parse_dof_limits

__all__ = ["OPERATIONS", "check", "CheckReport", "parse_max", "parse_limits", "HUMAN_WORD",
           "MEASURES", "PROFILES",
           "PROFILE_NAMES", "DEFAULT_PROFILE", "MAX_FLOOR_M"]

#: Largest floor height accepted (m): a floor beyond 1 km is a units mistake.
MAX_FLOOR_M = 1000.0
#: Frame ranges shown per failing measure in the one-line summary.
_SUMMARY_RANGES = 4


def parse_max(value: Any) -> dict[str, float]:
    """Threshold overrides: ``"NAME=VALUE"`` texts (several per text, separated by
    commas), a ``{NAME: VALUE}`` mapping, or a list of either. Names are measure names
    (:data:`MEASURES`), values non-negative numbers in the measure's unit.

    Examples
    --------
    >>> from mocapcli.ops.check import parse_max
    >>> parse_max(["skate_speed=0.1", "pop=5,jerk=400"])
    {'skate_speed': 0.1, 'pop': 5.0, 'jerk': 400.0}
    >>> parse_max({"penetration": 0.01})
    {'penetration': 0.01}
    >>> parse_max("skate=1")                  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    mocapcli.errors.SpecError: unknown measure 'skate' (did you mean 'skate_speed'?); ...
    """
    if value is None:
        return {}
    items = [value] if isinstance(value, (str, Mapping)) else list(value)
    pairs: list[tuple[str, Any, str]] = []
    for i, item in enumerate(items):
        key = "" if isinstance(value, (str, Mapping)) else f"[{i}]"
        if isinstance(item, Mapping):
            pairs.extend((str(k), v, f"{key}.{k}") for k, v in item.items())
            continue
        if not isinstance(item, str):
            raise SpecError(f"expected NAME=VALUE, got {item!r}", key=key or None)
        for part in re.split(r"[,\s]+", item.strip()):
            if not part:
                continue
            if "=" not in part:
                raise SpecError(f"{part!r} must look like NAME=VALUE", key=key or None)
            name, text = part.split("=", 1)
            pairs.append((name.strip(), text.strip(), key))
    out: dict[str, float] = {}
    for name, raw, key in pairs:
        if name not in MEASURES:
            close = difflib.get_close_matches(name, list(MEASURES), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SpecError(f"unknown measure {name!r}{hint}; measures: "
                            f"{', '.join(MEASURES)}", key=key or None)
        try:
            v = float(raw) if not isinstance(raw, bool) else math.nan
        except (TypeError, ValueError):
            v = math.nan
        if not (math.isfinite(v) and v >= 0):
            raise SpecError(f"{name} must be a non-negative number "
                            f"({MEASURES[name].unit}), got {raw!r}", key=key or None)
        out[name] = v
    return out


#: The ``limits`` value that asks for the built-in human table (on the command line,
#: instead of an ASF/AMC clip's own limits).
HUMAN_WORD = "human"


def parse_limits(value: Any) -> tuple[DofLimit, ...] | None:
    """Skeleton limits (:func:`mocapcli.ops.params.parse_limits`: an ASF file's, read
    by the front ends), or :data:`HUMAN_WORD` for the built-in human table (an empty
    tuple).

    Examples
    --------
    >>> from mocapcli.ops.check import parse_limits
    >>> parse_limits("human")
    ()
    """
    if isinstance(value, str) and value.lower() == HUMAN_WORD:
        return ()
    try:
        return parse_dof_limits(value)
    except SpecError:
        raise SpecError(f"limits: give the path of an ASF file (its per-DOF limits) or "
                        f"{HUMAN_WORD!r}, got {type(value).__name__}") from None


@dataclass(frozen=True, eq=False)
class CheckReport:
    """The measures of one clip against their thresholds."""

    profile: str
    measurements: tuple[Measurement, ...]
    clip: Clip
    options: dict

    @property
    def passed(self) -> bool:
        return all(m.passed for m in self.measurements)

    @property
    def failed(self) -> tuple[Measurement, ...]:
        return tuple(m for m in self.measurements if not m.passed)

    def summary(self) -> str:
        """One line: the failing measures with value, threshold and frames."""
        parts = []
        for m in self.failed:
            unit = MEASURES[m.name].unit
            shown = ", ".join(f"{a}" if a == b else f"{a}-{b}"
                              for a, b in m.frames[:_SUMMARY_RANGES])
            more = len(m.frames) - _SUMMARY_RANGES
            frames = f"; frames {shown}" + (f" and {more} more ranges" if more > 0 else "") \
                if m.frames else ""
            assert m.value is not None, "a failing measure has a value"
            parts.append(f"{m.name} {m.value:.4g} {unit} > {m.threshold:g} ({m.where}{frames})")
        return "; ".join(parts)

    def report(self) -> dict:
        motion = self.clip.motion
        return {
            "passed": self.passed,
            "profile": self.profile,
            "failed": [m.name for m in self.failed],
            "frames": motion.n_frames,
            "frame_time": motion.frame_time,
            "units": self.clip.units.to_dict(),
            "options": dict(self.options),
            "measures": {m.name: m.to_dict() for m in self.measurements},
        }


def check(motion: Motion, *, profile: str = DEFAULT_PROFILE, max: Any = None,
          loop: bool = False, in_place: bool = False, floor: float = 0.0,
          units: str | float = "auto", up: str = "auto",
          limits: Sequence[DofLimit] | None = None, fail: bool = True) -> CheckReport:
    """Measure a clip's quality against a profile's thresholds.

    Parameters
    ----------
    motion : Motion
    profile : str
        ``"walk"``, ``"run"`` or ``"any"`` (:data:`PROFILES`).
    max : mapping of str to float, optional
        Thresholds that replace the profile's (measure name -> value in the measure's
        unit; :func:`parse_max` reads them from text).
    loop : bool
        The clip loops: check the seam from its last frame to its first.
    in_place : bool
        The clip stays in place: check the root's horizontal drift.
    floor : float
        Floor height along the up axis (m).
    units, up : str
        The file's length unit and up axis (``"auto"`` guesses).
    limits : sequence of DofLimit, optional
        The skeleton's per-DOF limits (an ASF file's, radians): ``joint_limits`` then
        measures each limited DOF's angle beyond its range instead of the human table.
        Joints the motion lacks are refused. None or empty: the human table.
    fail : bool
        Raise :class:`~mocapcli.errors.CheckFailed` naming the failing measures when
        any measure is over its threshold (a pipeline step then fails its run).

    Returns
    -------
    CheckReport

    Examples
    --------
    >>> from mocapcli.ops.check import check
    >>> from mocapcli.samples import walk
    >>> result = check(walk(), profile="walk")
    >>> result.passed, result.report()["measures"]["skate_distance"]["unit"]
    (True, 'm')
    >>> check(walk(), max={"skate_distance": 0.001}, fail=False).failed[0].name
    'skate_distance'
    """
    if profile not in PROFILES:
        raise MotionError(f"unknown profile {profile!r}: use {', '.join(PROFILE_NAMES)}")
    if not (math.isfinite(floor) and abs(floor) <= MAX_FLOOR_M):
        raise MotionError(f"floor must be a height within +-{MAX_FLOOR_M:g} m, got {floor}")
    if motion.n_frames == 0:
        raise MotionError("the motion has no frames")
    dof_limits = tuple(limits or ())
    if dof_limits:
        limits_on(motion.skeleton.names, dof_limits)     # before any work: joints exist
    maxima = thresholds(profile, parse_max(max))
    clip = Clip.of(motion, units=units, up=up, floor=floor)
    angles = joint_angles(clip)
    measured = (
        *skating(clip, maxima["skate_speed"], maxima["skate_distance"]),
        penetration(clip, maxima["penetration"]),
        jerk(clip, maxima["jerk"]),
        jitter(clip, maxima["jitter"]),
        pops(clip, maxima["pop"]),
        bone_drift(clip, maxima["bone_drift"]),
        joint_limits(clip, maxima["joint_limits"], angles, dof_limits),
        hyperextension(clip, maxima["hyperextension"], angles),
        ballistic(clip, maxima["ballistic"]),
        root_drift(clip, maxima["root_drift"], in_place),
        loop_seam(clip, maxima["loop_seam"], loop),
    )
    assert [m.name for m in measured] == list(MEASURES), "one result per measure, in order"
    result = CheckReport(profile, measured, clip,
                         {"loop": loop, "in_place": in_place, "floor_m": float(floor)})
    if fail and not result.passed:
        raise CheckFailed(f"check failed (profile {profile}): {result.summary()}",
                          report=result.report())
    return result


OPERATIONS = (
    Operation("check", check, (
        motion_param("the motion to check (default: the previous step)"),
        Param("profile", "choice", DEFAULT_PROFILE, "thresholds for this kind of motion",
              choices=PROFILE_NAMES),
        Param("max", "data", None, "replace a threshold: NAME=VALUE in the measure's unit "
              f"(measures: {', '.join(MEASURES)})", parse=parse_max, multiple=True,
              metavar="NAME=VALUE"),
        Param("loop", "bool", False, "the clip loops: check the seam from its last frame to "
              "its first"),
        Param("in_place", "bool", False, "the clip stays in place: check the root's drift"),
        Param("floor", "float", 0.0, "floor height along the up axis", unit="m",
              minimum=-MAX_FLOOR_M, maximum=MAX_FLOOR_M),
        units_param(), up_param(),
        limits_param("per-DOF joint limits: an ASF file, whose limits joint_limits checks "
                     f"instead of the human table; {HUMAN_WORD!r}: the human table",
                     parse=parse_limits, words=(HUMAN_WORD,),
                     cli_help="Default: an .asf or .amc clip's own limits, else the human "
                              "table"),
        Param("fail", "bool", True, "fail the run (nothing is written) when a measure is "
              "over its threshold; false: only record the report", cli=False)),
        "Check a motion's quality: foot skating, floor penetration, jerk and jitter, pops, "
        "bone drift, joint limits, hyperextension, flight ballistics, root drift, loop "
        "seams, each in physical units against a threshold.", produces="report",
        example="mocapcli check walk.bvh --profile walk\n"
                "mocapcli check clips/*.bvh --max skate_speed=0.1 --json"),
)
