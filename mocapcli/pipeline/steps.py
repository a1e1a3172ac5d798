"""The one registry of pipeline step ops.

Every operation a pipeline can run is a :class:`Step`: its op name (the CLI command's
name, kebab-case), the library function it calls, and its parameters with their kinds,
defaults and help. The runner validates a spec against these declarations before
running anything, then calls ``step.function(**resolved_params)``. CLI commands call the
same library functions, with the same parameter names (snake_case here, kebab-case as
options).

A step function returns a :class:`~mocapcli.core.motion.Motion`, or an object with a
``motion`` attribute (the result) and a ``report`` attribute or method (a JSON-able dict
recorded in the manifest).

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

from mocapcli.ops import timing, transform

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

# ----------------------------------------------------------------------- warp, blend
from mocapcli.ops import blend as _blend  # noqa: E402
from mocapcli.ops import warp as _warp  # noqa: E402

register(Step(
    "warp", _warp.warp,
    (_MOTION,
     Param("keys", "data", None, "keys: a list of {frame | time, joint, world_position | "
                                 "world_offset | rotate_deg | position, ease, chain} "
                                 "(or a keys file)"),
     Param("time_keys", "data", None, "time warp: [[output_s, source_s], ...], applied first"),
     Param("ease", "float", None, "seconds each key fades in and out over (default 0.5)",
           minimum=1e-9),
     Param("hold", "bool", None, "keep offsets constant outside the keys instead of easing")),
    "Motion warping to keyframe constraints (C2 exp-map offsets) after an optional time warp."))

register(Step(
    "blend", _blend.blend,
    (Param("motions", "motions", help="the clips to blend (same skeleton)"),
     Param("weight", "float", None, "two clips: 0 = first, 1 = second"),
     Param("weights", "floats", None, "one weight per clip (normalized)"),
     Param("align", "choice", "length", "time correspondence", choices=_blend.ALIGNS),
     Param("target_joint", "str", None, "IDW blend: joint measured in each clip"),
     Param("target_pos", "floats", None, "IDW blend: target position [x, y, z]"),
     Param("at_frame", "int", None, "IDW blend: frame where the joint is measured", minimum=0),
     Param("power", "float", 1.0, "IDW exponent", minimum=1e-9),
     Param("transition", "bool", False, "join the two clips with a transition"),
     Param("at", "int", None, "transition: first clip's switch frame", minimum=1),
     Param("frames", "int", None, "transition: length in frames", minimum=1),
     Param("curve", "choice", "quintic", "crossfade weight curve", choices=_blend.CURVES),
     Param("method", "choice", "crossfade", "transition method", choices=_blend.METHODS),
     Param("up", "choice", "auto", "up axis", choices=("auto", "y", "z"))),
    "Weighted, target (IDW) or transition blend of clips (root in the heading frame).",
    motion_param=None))
