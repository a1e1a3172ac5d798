"""Clean-up: filters for recorded motion, each its own operation, and ``clean``, which
applies the selected ones in one fixed order.

Every filter is a registered operation with its own declaration (its command and its
pipeline step): ``despike`` (:mod:`.despike`), ``smooth`` (:mod:`.smooth`),
``fix-feet`` (:mod:`.feet`, Kovar, Schreiner & Gleicher 2002), ``floor`` (:mod:`.floor`),
``root-motion`` (:mod:`.rootmotion`), ``loop`` (:mod:`.loop`) and ``reduce``
(:mod:`.reduce`). ``clean`` is one more operation, whose parameters are made from the filters'
declarations by the table :data:`STAGES`:

* a filter with a *selector* (the parameter that says how to filter: ``smooth``'s
  ``KIND:ARGS``, ``floor``'s height) becomes ``clean``'s option named after the filter
  (``--smooth butterworth:6``, ``--floor auto``), off unless given;
* a filter without one becomes a flag (``--despike``);
* its other parameters come along, prefixed with the filter's name unless they already
  start with it (``despike``'s ``threshold`` is ``clean --despike-threshold``); the
  shared ``units`` and ``up`` are declared once and passed to every filter that takes
  them.

``clean`` runs the selected filters in the table's order, whatever order the options
were given in: despike first (a spike smoothed is a bump, a spike removed is gone),
then smooth (feet are then fixed on the smoothed motion, and nothing smooths them
away), foot-skate clean-up, floor (after the feet are fixed, the clip is placed on the
floor), root motion, loop, and key reduction last (it reduces the final curves).

Adding a filter is one entry in :data:`STAGES` (and its module in the registry).
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from mocapcli.core.motion import Motion
from mocapcli.errors import MotionError
from mocapcli.ops.clean.result import Filtered
from mocapcli.ops.params import (
    REFERENCE_KINDS,
    Operation,
    Param,
    motion_param,
    result_of,
    units_param,
    up_param,
)
from mocapcli.ops.registry import operation

__all__ = ["Stage", "STAGES", "SHARED_PARAMS", "clean", "clean_params", "OPERATIONS"]

#: Parameters every filter that declares them shares in ``clean``: one value each.
SHARED_PARAMS = ("units", "up")


@dataclass(frozen=True)
class Stage:
    """One filter of ``clean``: the registered operation ``op`` and its ``select``
    parameter (None: the filter is a flag and runs with its own defaults)."""

    op: str
    select: str | None = None

    @property
    def key(self) -> str:
        """clean's parameter that turns the filter on (``fix_feet`` for ``fix-feet``)."""
        return self.op.replace("-", "_")

    def operation(self) -> Operation:
        return operation(self.op)

    def names(self) -> dict[str, str]:
        """clean's parameter name -> the filter's, for every parameter clean passes on
        (the selector under the stage's key, the others prefixed; not the motion, nor
        the shared ``units`` and ``up``)."""
        op = self.operation()
        out = {} if self.select is None else {self.key: self.select}
        for p in op.params:
            if p.name in (op.motion_param, self.select) or p.name in SHARED_PARAMS or not p.cli:
                continue
            out[p.name if p.name.startswith(self.key) else f"{self.key}_{p.name}"] = p.name
        return out


#: The filters of ``clean``, in the order they run.
STAGES = (
    Stage("despike"),
    Stage("smooth", select="smooth"),
    Stage("fix-feet"),
    Stage("floor", select="floor"),
    Stage("root-motion", select="mode"),
    Stage("loop", select="frames"),
    Stage("reduce", select="tolerance_deg"),
)


def _stage_params(stage: Stage) -> list[Param]:
    """clean's parameters for one stage: its switch, then its other parameters."""
    op = stage.operation()
    if stage.select is None:
        out = [Param(stage.key, "bool", False, f"run {stage.op}: {op.help}")]
    else:
        p = op.param(stage.select)
        if p is None:
            raise ValueError(f"clean: {stage.op} declares no parameter {stage.select!r}")
        out = [replace(p, name=stage.key, default=None, flag=None, argument=False, short=None)]
    for name, own in stage.names().items():
        if name == stage.key:
            continue
        p = op.param(own)
        assert p is not None
        if p.kind in REFERENCE_KINDS:
            raise ValueError(f"clean: {stage.op}'s parameter {p.name!r} names another motion")
        help_text = f"{stage.op}: {p.help}" if p.help else stage.op
        out.append(replace(p, name=name, flag=None, short=None, help=help_text))
    return out


def clean_params() -> tuple[Param, ...]:
    """clean's declaration: the motion, every stage's parameters, the shared ones."""
    params = [motion_param()]
    for stage in STAGES:
        params.extend(_stage_params(stage))
    params += [units_param(), up_param()]
    seen = [p.name for p in params]
    twice = sorted({n for n in seen if seen.count(n) > 1})
    if twice:
        raise ValueError(f"clean: parameter {twice[0]!r} is declared by two filters")
    return tuple(params)


def _selected(stage: Stage, options: Mapping[str, Any]) -> bool:
    value = options.get(stage.key)
    return bool(value) if stage.select is None else value is not None


def clean(motion: Motion, **options: Any) -> Filtered:
    """Apply the selected clean-up filters in the fixed order of :data:`STAGES`.

    Parameters
    ----------
    motion : Motion
    **options
        ``clean``'s parameters (:func:`clean_params`): for each stage its selector (a
        typed value, or True for a flag) and its prefixed options; ``units`` and ``up``.

    Returns
    -------
    Filtered
        The cleaned motion; the report lists the filters that ran, in order, with each
        one's own report.

    Examples
    --------
    >>> from mocapcli.ops.clean import clean
    >>> from mocapcli.ops.clean.smooth import parse_smooth
    >>> from mocapcli.samples import walk
    >>> out = clean(walk(), smooth=parse_smooth("butterworth:6"), despike=True)
    >>> out.report["order"]
    ['despike', 'smooth']
    >>> clean(walk()).report["order"]
    []
    """
    known = {p.name for p in clean_params()}
    unknown = sorted(set(options) - known)
    if unknown:
        raise MotionError(f"clean: unknown option {unknown[0]!r}")
    shared = {k: options[k] for k in SHARED_PARAMS if k in options}
    order, reports = [], []
    for stage in STAGES:
        if not _selected(stage, options):
            continue
        op = stage.operation()
        kwargs: dict[str, Any] = {op.motion_param or "motion": motion}
        for clean_name, name in stage.names().items():
            if clean_name in options and options[clean_name] is not None:
                kwargs[name] = options[clean_name]
        kwargs.update({k: v for k, v in shared.items() if op.param(k) is not None})
        result = result_of(op.function(**kwargs))
        if result.motion is None:
            raise MotionError(f"clean: {stage.op} returned no motion")
        motion = result.motion
        order.append(stage.op)
        reports.append({"filter": stage.op, **result.report})
    return Filtered(motion, {"order": order, "filters": reports,
                             "frames": motion.n_frames})


def _signature(params: tuple[Param, ...]) -> inspect.Signature:
    """The signature ``clean`` really has: the motion, then every declared option as a
    keyword with its default (it takes them as ``**options``, so that a stage added
    to the table needs no edit here)."""
    kinds = [inspect.Parameter("motion", inspect.Parameter.POSITIONAL_OR_KEYWORD,
                               annotation=Motion)]
    kinds += [inspect.Parameter(p.name, inspect.Parameter.KEYWORD_ONLY, default=p.default)
              for p in params if p.name != "motion"]
    return inspect.Signature(kinds, return_annotation=Filtered)


_CLEAN_PARAMS = clean_params()
clean.__signature__ = _signature(_CLEAN_PARAMS)  # type: ignore[attr-defined]

OPERATIONS = (
    Operation("clean", clean, _CLEAN_PARAMS,
              "Clean a recording with the selected filters, always in this order: "
              f"{', '.join(s.op for s in STAGES)} (each is also its own command and step).",
              example="mocapcli clean walk.bvh -o clean.bvh --despike --smooth butterworth:6\n"
                      "mocapcli clean walk.bvh -o clean.bvh --smooth savgol:31 --floor 0"),
)
