"""The one registry of pipeline step ops.

Every operation a pipeline can run is a :class:`Step`: its op name (the CLI command's
name, kebab-case), the library function it calls, and its parameters with their kinds,
defaults and help. The runner validates a spec against these declarations before
running anything, then calls ``step.function(**resolved_params)``. CLI commands call the
same library functions, with the same parameter names (snake_case here, kebab-case as
options).

A step function returns a :class:`~mocapcli.core.motion.Motion`, or an object with a
``motion`` attribute (the result) and a ``report`` attribute or method (a JSON-able dict
recorded in the manifest). A step declared with ``produces_motion=False`` (e.g.
``dtw-search``) returns only a report (its ``motion`` is None): later steps cannot use
it as a motion and it cannot be a pipeline output file.

Parameter kinds
---------------
``motion``
    A motion reference: the name of an ``inputs`` entry or the ``id`` of an earlier
    step. The step's ``motion_param`` defaults to the previous step's result.
``motions``
    A list of motion references.
``skeleton``
    A motion reference or a BVH path (relative to the spec) whose skeleton is used.
``float``, ``int``, ``bool``, ``str``
    Scalars (ints are accepted where floats are expected).
``choice``
    A string from ``choices``.
``floats``, ``strs``
    Lists of numbers / strings.
``data``
    YAML data (mapping or list) given inline, or a path to a YAML file relative to the
    spec; the function receives the parsed data.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from mocapcli.ops import dtw, timing, transform

__all__ = ["Param", "Step", "STEPS", "REQUIRED", "PARAM_KINDS", "register", "get_step"]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Default of a parameter that must be given.
REQUIRED: Any = _Required()

PARAM_KINDS = ("motion", "motions", "skeleton", "float", "int", "bool", "str", "choice",
               "floats", "strs", "data")


@dataclass(frozen=True)
class Param:
    """One parameter of a step op (see the module docstring for ``kind``)."""

    name: str
    kind: str
    default: Any = REQUIRED
    help: str = ""
    choices: tuple[str, ...] = ()
    #: Optional bounds for numbers (inclusive).
    minimum: float | None = None
    maximum: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in PARAM_KINDS:
            raise ValueError(f"unknown parameter kind {self.kind!r}")
        if self.kind == "choice" and not self.choices:
            raise ValueError(f"choice parameter {self.name!r} needs choices")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


@dataclass(frozen=True)
class Step:
    """A pipeline op: name, library function, parameters."""

    name: str
    function: Callable[..., Any]
    params: tuple[Param, ...]
    help: str
    #: The motion parameter that defaults to the previous step's result (None: none).
    motion_param: str | None = "motion"
    #: False for report-only steps, whose result has no motion.
    produces_motion: bool = True
    #: Parameters whose values are other motions (derived from ``params``).
    references: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"step {self.name!r} declares a parameter twice")
        if self.motion_param is not None and self.motion_param not in names:
            raise ValueError(f"step {self.name!r}: motion_param {self.motion_param!r} undeclared")
        object.__setattr__(self, "references", tuple(
            p.name for p in self.params if p.kind in ("motion", "motions", "skeleton")))

    def param(self, name: str) -> Param | None:
        return next((p for p in self.params if p.name == name), None)


#: op name -> Step. Op names are the CLI command names.
STEPS: dict[str, Step] = {}


def register(step: Step) -> Step:
    if step.name in STEPS:
        raise ValueError(f"step {step.name!r} registered twice")
    STEPS[step.name] = step
    return step


def get_step(name: str) -> Step | None:
    return STEPS.get(name)


_MOTION = Param("motion", "motion", help="the motion to edit (default: the previous step)")

# --------------------------------------------------------------------------- timing
register(Step(
    "trim", timing.trim,
    (_MOTION,
     Param("start", "int", 0, "first frame kept (negative counts from the end)"),
     Param("end", "int", None, "frame after the last one kept (default: the end)")),
    "Keep frames start..end-1 (the `convert --trim START:END` option)."))

register(Step(
    "resample", timing.resample,
    (_MOTION, Param("fps", "float", help="new frame rate (frames per second)", minimum=1e-9)),
    "Resample to a new frame rate, slerping rotations (the `convert --fps` option)."))

# ------------------------------------------------------------------------ transform
register(Step(
    "rotation-order", transform.rotation_order,
    (_MOTION, Param("order", "choice", help="intrinsic Euler order for every joint",
                    choices=("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"))),
    "Re-express every joint's rotation channels in one order (`convert --rotation-order`)."))

register(Step(
    "scale", transform.scale,
    (_MOTION, Param("factor", "float", help="length multiplier", minimum=1e-12)),
    "Scale all lengths (offsets and translations) (`convert --scale`)."))

register(Step(
    "mirror", transform.mirror,
    (_MOTION, Param("axis", "choice", "x", "normal of the mirror plane", choices=("x", "y", "z"))),
    "Mirror across a plane and swap left and right joints (`convert --mirror`)."))

register(Step(
    "convert", transform.convert,
    (_MOTION,
     Param("trim", "str", None, "frame range START:END to keep"),
     Param("fps", "float", None, "new frame rate", minimum=1e-9),
     Param("scale_factor", "float", None, "length multiplier", minimum=1e-12),
     Param("mirror_axis", "choice", None, "mirror plane normal", choices=("x", "y", "z")),
     Param("order", "choice", None, "rotation order for every joint",
           choices=("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"))),
    "The `convert` command's edits in one step: trim, fps, scale, mirror, rotation order."))

# ------------------------------------------------------------------------------ dtw
_DTW_PARAMS = (
    Param("features", "choice", "positions", "per-frame features",
          choices=dtw.FEATURE_KINDS),
    Param("alpha", "float", dtw.DEFAULT_ALPHA, "weight of the velocity term (s^2)", minimum=0),
    Param("joints", "strs", None, "feature joints (reference names)"),
    Param("joint_map", "data", None, "reference joint -> other joint names"),
    Param("step_pattern", "choice", "symmetric2", "DTW step pattern",
          choices=dtw.STEP_PATTERNS),
    Param("band", "float", None, "Sakoe-Chiba band radius, fraction of the longer clip",
          minimum=0),
    Param("max_slope", "int", None, "most consecutive horizontal or vertical steps",
          minimum=1),
    Param("rotation_metric", "choice", "chordal", "rotation distance (rotations features)",
          choices=dtw.ROTATION_METRICS),
    Param("units", "str", "auto", "length unit of the files (auto, m, cm, ... or m/unit)"),
    Param("up", "choice", "auto", "up axis", choices=("auto", "y", "z")),
)

register(Step(
    "dtw-align", dtw.align,
    (Param("reference", "motion", help="the clip whose timeline is kept"),
     Param("motion", "motion", help="the clip being aligned (default: the previous step)"),
     *_DTW_PARAMS,
     Param("smoothing", "float", None, "warp-curve knot spacing, seconds (default 0.1)",
           minimum=0)),
    "Time-align a clip onto a reference's timeline by dynamic time warping (`dtw-align`)."))

register(Step(
    "dtw-search", dtw.search,
    (Param("query", "motion", help="the query clip (default: the previous step)"),
     Param("database", "motions", help="the clips searched"),
     Param("subsequence", "bool", False, "match the best segment inside each clip"),
     Param("top", "int", 10, "number of matches", minimum=1),
     Param("per_clip", "int", 1, "segments per clip with subsequence", minimum=1),
     *_DTW_PARAMS,
     Param("prune", "bool", True, "lower-bound pruning (same result)")),
    "Rank clips by DTW distance to a query; a report, no motion (`dtw-search`).",
    motion_param="query", produces_motion=False))
