"""The one registry of pipeline step ops.

Every operation a pipeline can run is a :class:`Step`: its op name (the CLI command's
name, kebab-case), the library function it calls, and its parameters with their kinds,
defaults and help. The runner validates a spec against these declarations before
running anything, then calls ``step.function(**resolved_params)``. CLI commands call the
same library functions, with the same parameter names (snake_case here, kebab-case as
options).

Registering an op is one declarative call, next to the others in this file::

    register(Step(
        "resample", timing.resample,
        (Param("motion", "motion", help="the motion to edit (default: the previous step)"),
         Param("fps", "float", help="new frame rate", minimum=1e-9)),
        "Resample to a new frame rate."))

:func:`register` checks the declaration against the function's signature (every
parameter is a keyword the function accepts, every required function parameter is
declared, defaults agree), so a mistake fails at import time, not in a user's run.

What a step returns
-------------------
``produces="motion"`` (the default): a :class:`~mocapcli.core.motion.Motion`, or an
object with a ``motion`` attribute (the result) and a ``report`` attribute or method
(a JSON-able dict recorded in the manifest, and written by an output with
``report: true``). ``produces="report"``: a dict, or an object with a ``report``
attribute or method or a ``to_dict()`` method; such a step's result can only be written
to a ``.json`` output, and other steps cannot use it as a motion.

If the function has a ``progress`` parameter, the runner passes a
``progress(done, total)`` callback (or None when stderr is not a terminal).

Parameter kinds
---------------
``motion``
    A motion reference: the name of an ``inputs`` entry or the ``id`` of a step. The
    step's ``motion_param`` defaults to the result of the nearest earlier step that
    produces a motion (the first input for the first step). Function gets a Motion.
``motions``
    A list of motion references or BVH paths/globs (relative to the spec; a single
    string is a one-element list). Function gets a list of Motions, globs expanded in
    sorted order.
``named_motions``
    As ``motions``; the function gets a dict ``label -> Motion`` (label: the reference
    name, or the file's path relative to the spec), in the same order.
``skeleton``
    A motion reference or a BVH path (relative to the spec). Function gets the
    :class:`~mocapcli.core.skeleton.Skeleton`.
``float``, ``int``, ``bool``, ``str``
    Scalars (ints are accepted where floats are expected; ``str`` takes a scalar as
    written, so ``trim: 1:30`` stays the text ``"1:30"``).
``choice``
    A string from ``choices`` (matched case-insensitively, passed as declared).
``floats``, ``ints``, ``strs``
    Lists of numbers / integers / strings (bounds apply to each element).
``data``
    YAML data (mapping or list) given inline, or a path to a YAML file relative to the
    spec; the function receives the parsed data (plain dicts, lists and scalars).

A parameter whose default is ``None`` also accepts ``null``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from mocapcli.ops import dtw, timing, transform

__all__ = ["Param", "Step", "STEPS", "REQUIRED", "PARAM_KINDS", "REFERENCE_KINDS", "PRODUCES",
           "register", "get_step"]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Default of a parameter that must be given.
REQUIRED: Any = _Required()

PARAM_KINDS = ("motion", "motions", "named_motions", "skeleton", "float", "int", "bool", "str",
               "choice", "floats", "ints", "strs", "data")
#: Kinds whose values name other motions (inputs, steps or files).
REFERENCE_KINDS = ("motion", "motions", "named_motions", "skeleton")
#: What a step's result is.
PRODUCES = ("motion", "report")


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
    #: Optional validator of a ``data`` value, run when the spec is validated (before
    #: anything runs); raises MocapError naming what is wrong.
    check: Callable[[Any], Any] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in PARAM_KINDS:
            raise ValueError(f"unknown parameter kind {self.kind!r}")
        if self.kind == "choice" and not self.choices:
            raise ValueError(f"choice parameter {self.name!r} needs choices")
        if not self.name.isidentifier():
            raise ValueError(f"parameter name {self.name!r} must be a Python identifier")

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
    #: ``"motion"`` or ``"report"`` (see the module docstring).
    produces: str = "motion"
    #: Parameters whose values are other motions (derived from ``params``).
    references: tuple[str, ...] = field(init=False)
    #: Whether the function takes a ``progress`` callback (derived from its signature).
    takes_progress: bool = field(init=False)

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"step {self.name!r} declares a parameter twice")
        if self.produces not in PRODUCES:
            raise ValueError(f"step {self.name!r}: produces must be one of {PRODUCES}")
        if self.motion_param is not None:
            p = self.param(self.motion_param)
            if p is None:
                raise ValueError(f"step {self.name!r}: motion_param {self.motion_param!r} "
                                 "undeclared")
            if p.kind != "motion":
                raise ValueError(f"step {self.name!r}: motion_param {self.motion_param!r} "
                                 "must be of kind 'motion'")
        object.__setattr__(self, "references", tuple(
            p.name for p in self.params if p.kind in REFERENCE_KINDS))
        object.__setattr__(self, "takes_progress", self._check_signature())

    def _check_signature(self) -> bool:
        """Compare the declaration with the function; True if it takes ``progress``."""
        try:
            sig = inspect.signature(self.function)
        except (TypeError, ValueError):  # builtins without a signature: trust the declaration
            return False
        fparams = sig.parameters
        var_kw = any(p.kind is p.VAR_KEYWORD for p in fparams.values())
        for p in self.params:
            fp = fparams.get(p.name)
            if fp is None or fp.kind in (fp.POSITIONAL_ONLY, fp.VAR_POSITIONAL):
                if not var_kw:
                    raise ValueError(f"step {self.name!r}: {self.function.__qualname__}() "
                                     f"has no keyword parameter {p.name!r}")
                continue
            if (not p.required and fp.default is not fp.empty and p.default != fp.default
                    and not (isinstance(p.default, tuple) and list(p.default) == fp.default)):
                raise ValueError(f"step {self.name!r}: default of {p.name!r} is {p.default!r} "
                                 f"but {self.function.__qualname__}() has {fp.default!r}")
        declared = {p.name for p in self.params}
        for fp in fparams.values():
            if (fp.default is fp.empty and fp.kind not in (fp.VAR_POSITIONAL, fp.VAR_KEYWORD)
                    and fp.name not in declared):
                raise ValueError(f"step {self.name!r}: required parameter {fp.name!r} of "
                                 f"{self.function.__qualname__}() is not declared")
        return "progress" in fparams and "progress" not in declared

    def param(self, name: str) -> Param | None:
        return next((p for p in self.params if p.name == name), None)


#: op name -> Step. Op names are the CLI command names.
STEPS: dict[str, Step] = {}


def register(step: Step) -> Step:
    """Add ``step`` to :data:`STEPS` under its op name (once)."""
    if not isinstance(step, Step):
        raise TypeError("register() takes a Step")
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
from mocapcli.ops import curves as _curves  # noqa: E402
from mocapcli.ops import warp as _warp  # noqa: E402

register(Step(
    "warp", _warp.warp,
    (_MOTION,
     Param("keys", "data", None, "keys: a list of {frame | time, joint, world_position | "
                                 "world_offset | rotate_deg | position, ease, chain} "
                                 "(or a keys file)", check=_warp.check_keys),
     Param("time_keys", "data", None, "time warp: [[output_s, source_s], ...], applied first",
           check=_warp.parse_time_keys),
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
     Param("curve", "choice", "quintic", "crossfade weight curve", choices=_curves.CURVES),
     Param("method", "choice", "crossfade", "transition method", choices=_blend.METHODS),
     Param("up", "choice", "auto", "up axis", choices=("auto", "y", "z"))),
    "Weighted, target (IDW) or transition blend of clips (root in the heading frame).",
    motion_param=None))

# -------------------------------------------------------------------------- fourier
from mocapcli.ops import fourier  # noqa: E402

register(Step(
    "fourier-style", fourier.style,
    (Param("a", "motion", help="motion A, the style at s = 0 (default: the previous step)"),
     Param("b", "motion", help="motion B, the style at s = 1"),
     Param("s", "float", 0.5, "style weight: 0 gives A, 1 gives B, outside [0, 1] extrapolates"),
     Param("s_end", "float", None, "ramp the weight linearly from s to this over the output"),
     Param("transfer", "motion", None, "motion C: apply the style difference B - A (times s) "
                                       "to it instead"),
     Param("period", "str", "auto", "cycle period of every motion: 'auto' or seconds"),
     Param("period_a", "str", None, "period of A: 'auto' or seconds (overrides period)"),
     Param("period_b", "str", None, "period of B: 'auto' or seconds (overrides period)"),
     Param("period_c", "str", None, "period of C: 'auto' or seconds (overrides period)"),
     Param("min_period", "float", fourier.DEFAULT_MIN_PERIOD,
           "shortest period the detector considers, seconds", minimum=1e-9),
     Param("cycles", "int", 1, "consecutive cycles averaged (outliers rejected from 3 on)",
           minimum=1),
     Param("harmonics", "int", fourier.DEFAULT_HARMONICS, "Fourier harmonics kept; 0 keeps all",
           minimum=0),
     Param("duration", "float", None, "output length in seconds (default: A's, or C's)",
           minimum=0),
     Param("loop", "bool", False, "write whole cycles with whole frames per cycle, so that "
                                  "the file itself loops"),
     Param("plant_feet", "bool", False, "take the root velocity from the planted stance "
                                        "feet so that they do not slide"),
     Param("align", "str", "correlation",
           "phase alignment: correlation, contacts, none or a joint name"),
     Param("units", "str", "auto", "length unit: auto, m, cm, mm, inch, cmu or metres per unit"),
     Param("up", "choice", "auto", "up axis", choices=("auto", "y", "z"))),
    "Interpolate or extrapolate the style of cyclic motions by Fourier coefficients "
    "(Unuma et al. 1995); `transfer` applies B - A to a third motion.",
    motion_param="a"))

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
    motion_param="query", produces="report"))

# ------------------------------------------------------------------ retarget-ik
from mocapcli.ops import contacts as _contacts  # noqa: E402
from mocapcli.ops import retarget as _retarget  # noqa: E402

_UNITS = Param("units", "str", "auto", "length unit of the motion: auto, m, cm, mm, inch, cmu "
               "or metres per unit")
_UP = Param("up", "choice", "auto", "up axis of the motion", choices=("auto", "y", "z"))

register(Step(
    "retarget-ik", _retarget.retarget,
    (_MOTION,
     Param("to", "motion", None, "target motion (list it under inputs): its skeleton, channel "
           "layout and frame time are used"),
     Param("joint_map", "data", None, "joint map {source joint: target joint or null}, inline "
           "or a YAML file (default: automatic)"),
     Param("match", "choice", "auto", "automatic correspondence without a joint_map",
           choices=("auto", "heuristic", "names")),
     Param("scale_bones", "data", None, "retarget onto the motion's own skeleton with bones "
           "scaled: {JOINT or pattern: factor} (instead of `to`)",
           check=_retarget.parse_scale_bones),
     Param("contacts", "bool", True, "hold detected foot plants (false: rotation transfer only)"),
     Param("pins", "strs", (), "target joints held at one point: JOINT or JOINT:START-END"),
     _UNITS, _UP,
     Param("target_units", "str", "auto", "length unit of the target"),
     Param("target_up", "choice", "auto", "up axis of the target", choices=("auto", "y", "z")),
     Param("height", "float", _contacts.DEFAULT_HEIGHT, "contact height threshold (m)",
           minimum=0),
     Param("speed", "float", _contacts.DEFAULT_SPEED, "contact speed threshold (m/s)", minimum=0),
     Param("min_duration", "float", _contacts.DEFAULT_MIN_DURATION,
           "shortest contact kept (s)", minimum=0),
     Param("blend", "float", _retarget.DEFAULT_BLEND, "plant blend in/out (s)", minimum=0),
     Param("tolerance", "float", 1e-4, "IK position tolerance (m)", minimum=1e-12),
     Param("max_iterations", "int", 30, "IK iteration cap", minimum=1)),
    "Retarget to another skeleton or to scaled bones, keeping foot plants "
    "(`mocapcli retarget-ik`)."))

register(Step(
    "contacts", _contacts.detect,
    (_MOTION,
     Param("joints", "strs", None, "contact joints (default: heel and toe of each foot)"),
     _UNITS, _UP,
     Param("height", "float", _contacts.DEFAULT_HEIGHT, "height threshold (m above the "
           "point's planted level)", minimum=0),
     Param("speed", "float", _contacts.DEFAULT_SPEED, "speed threshold (m/s)", minimum=0),
     Param("hysteresis", "float", _contacts.DEFAULT_HYSTERESIS, "exit / entry threshold "
           "ratio", minimum=1),
     Param("min_duration", "float", _contacts.DEFAULT_MIN_DURATION, "shortest contact (s)",
           minimum=0),
     Param("min_gap", "float", _contacts.DEFAULT_MIN_GAP, "longest gap closed (s)",
           minimum=0)),
    "Detect foot contact phases: heel and toe, start/end frames, plant positions "
    "(`mocapcli contacts`); write it to a .json output.", produces="report"))

# ------------------------------------------------------------------------ spacetime
from mocapcli.ops import spacetime as _spacetime  # noqa: E402
from mocapcli.ops.spacetime import api as _spacetime_api  # noqa: E402
from mocapcli.ops.spacetime import fit as _spacetime_fit  # noqa: E402
from mocapcli.ops.spacetime import model as _spacetime_model  # noqa: E402
from mocapcli.ops.spacetime import spec as _spacetime_spec  # noqa: E402

register(Step(
    "spacetime-edit", _spacetime.spacetime_edit,
    (_MOTION,
     Param("edit", "data", None, "the edit: {gravity, footprints, widen, time_scale, phases, "
                                 "obstacle, mass_scale, leg_scale, locked_joint, balance, "
                                 "soft_landing, slippery, friction, ...} (or an edit file)",
           check=_spacetime_spec.parse_edit),
     Param("units", "str", "auto", "length unit: auto, m, cm, mm, inch, cmu or metres per unit"),
     Param("up", "choice", "auto", "up axis", choices=("auto", "y", "z")),
     Param("mass", "float", 70.0, "body mass, kg", minimum=1e-9),
     Param("max_iter", "int", _spacetime_api.DEFAULT_MAX_ITER,
           "outer iterations of the fit's and the edit's solvers", minimum=1),
     Param("knot_spacing", "float", _spacetime_fit.DEFAULT_KNOT_SPACING,
           "span of the centre-of-mass spline, seconds", minimum=1e-9),
     Param("contact_height", "float", _spacetime_model.DEFAULT_CONTACT_HEIGHT,
           "foot contact height threshold, metres", minimum=1e-9),
     Param("contact_speed", "float", _spacetime_model.DEFAULT_CONTACT_SPEED,
           "foot contact speed threshold, m/s", minimum=1e-9),
     Param("strict", "bool", True, "fail (exit 1) if a solver does not converge or a "
                                   "tolerance is missed")),
    "Physically based motion transformation (Popovic & Witkin 1999): edit gravity, "
    "footprints, timing, obstacles or the body and re-solve the spacetime problem."))
