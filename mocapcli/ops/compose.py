"""Composing registered operations into one: a table of stages, run in a fixed order.

A *composition* (``clean``, ``skeleton``) is one more operation whose parameters are
made from other operations' declarations by a table of :class:`Stage` entries:

* a stage with a *selector* (the parameter that says how to run it: ``smooth``'s
  ``KIND:ARGS``, ``rest-pose``'s pose) becomes the composition's parameter named after
  the stage (``--smooth butterworth:6``, ``--rest-pose tpose``), off unless given;
* a stage without one becomes a flag (``--despike``, ``--add-end-sites``);
* its other parameters come along, prefixed with the stage's name unless they already
  start with it (``despike``'s ``threshold`` is ``clean --despike-threshold``); the
  shared parameters (``units`` and ``up``) are declared once and passed to every stage
  that takes them.

The composition runs the selected stages in the table's order, whatever order the
options were given in, each stage on the previous stage's motion, and reports the
stages that ran with each one's own report. Adding a stage is one entry in the table.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from mocapcli.core.motion import Motion
from mocapcli.errors import MotionError
from mocapcli.ops.params import REFERENCE_KINDS, Operation, Param, result_of
from mocapcli.ops.registry import operation

__all__ = ["Stage", "stage_params", "composed_params", "selected", "run_stages",
           "composed_signature", "sign"]


@dataclass(frozen=True)
class Stage:
    """One stage of a composition: the registered operation ``op`` and its ``select``
    parameter (None: the stage is a flag and runs with its own defaults); ``name``, the
    stage's name in the composition when it is not the operation's (``remove`` for
    ``remove-joints``)."""

    op: str
    select: str | None = None
    name: str | None = None

    @property
    def key(self) -> str:
        """The composition's parameter that turns the stage on (``fix_feet`` for
        ``fix-feet``, ``remove`` for ``Stage("remove-joints", "joints", "remove")``)."""
        return (self.name or self.op).replace("-", "_")

    def operation(self) -> Operation:
        return operation(self.op)

    def names(self, shared: Sequence[str] = ("units", "up")) -> dict[str, str]:
        """The composition's parameter name -> the stage's, for every parameter the
        composition passes on (the selector under the stage's key, the others prefixed;
        not the motion, nor the ``shared`` ones)."""
        op = self.operation()
        out = {} if self.select is None else {self.key: self.select}
        for p in op.params:
            if p.name in (op.motion_param, self.select) or p.name in shared or not p.cli:
                continue
            out[p.name if p.name.startswith(self.key) else f"{self.key}_{p.name}"] = p.name
        return out


def _renamed(p: Param, name: str, **changes: Any) -> Param:
    """``p`` under the composition's name: its own spelling dropped (the option is the
    new name's), and a one-option file flag (``--map`` reading the map) following it."""
    file_flag = p.file_flag
    if file_flag is not None and file_flag == p.option:
        file_flag = "--" + name.replace("_", "-")
    return replace(p, name=name, flag=None, short=None, file_flag=file_flag, **changes)


def stage_params(owner: str, stage: Stage, shared: Sequence[str], *,
                 references: bool = False) -> list[Param]:
    """The composition's parameters for one stage: its switch, then its other
    parameters. ``references``: whether a stage may take another motion (``unify``'s
    reference clip); ``clean``'s filters may not."""
    op = stage.operation()
    if stage.select is None:
        out = [Param(stage.key, "bool", False, f"run {stage.op}: {op.help}")]
    else:
        p = op.param(stage.select)
        if p is None:
            raise ValueError(f"{owner}: {stage.op} declares no parameter {stage.select!r}")
        out = [_renamed(p, stage.key, default=None, argument=False)]
    for name, own in stage.names(shared).items():
        if name == stage.key:
            continue
        p = op.param(own)
        assert p is not None
        if p.kind in REFERENCE_KINDS and not references:
            raise ValueError(f"{owner}: {stage.op}'s parameter {p.name!r} names another motion")
        help_text = f"{stage.op}: {p.help}" if p.help else stage.op
        out.append(_renamed(p, name, help=help_text))
    return out


def composed_params(owner: str, stages: Sequence[Stage], head: Sequence[Param],
                    tail: Sequence[Param], *, references: bool = False) -> tuple[Param, ...]:
    """A composition's declaration: ``head`` (the motion), every stage's parameters,
    ``tail`` (the shared ones, whose names are left to the stages)."""
    shared = [p.name for p in tail]
    params = list(head)
    for stage in stages:
        params.extend(stage_params(owner, stage, shared, references=references))
    params += list(tail)
    seen = [p.name for p in params]
    twice = sorted({n for n in seen if seen.count(n) > 1})
    if twice:
        raise ValueError(f"{owner}: parameter {twice[0]!r} is declared by two stages")
    return tuple(params)


def selected(stage: Stage, options: Mapping[str, Any]) -> bool:
    """Whether the options turn the stage on (a flag set, or a selector given)."""
    value = options.get(stage.key)
    return bool(value) if stage.select is None else value is not None


def run_stages(owner: str, stages: Sequence[Stage], motion: Motion,
               options: Mapping[str, Any], params: Sequence[Param],
               shared: Sequence[str]) -> tuple[Motion, list[str], list[dict]]:
    """Run the selected stages in table order, each on the previous one's motion.

    Returns the last motion, the names of the stages that ran, in order, and each one's
    own report (the caller labels them). Unknown option names raise
    :class:`~mocapcli.errors.MotionError`.
    """
    known = {p.name for p in params}
    unknown = sorted(set(options) - known)
    if unknown:
        raise MotionError(f"{owner}: unknown option {unknown[0]!r}")
    given_shared = {k: options[k] for k in shared if k in options}
    order, reports = [], []
    for stage in stages:
        if not selected(stage, options):
            continue
        op = stage.operation()
        kwargs: dict[str, Any] = {op.motion_param or "motion": motion}
        for name, own in stage.names(shared).items():
            if name in options and options[name] is not None:
                kwargs[own] = options[name]
        kwargs.update({k: v for k, v in given_shared.items() if op.param(k) is not None})
        result = result_of(op.function(**kwargs))
        if result.motion is None:
            raise MotionError(f"{owner}: {stage.op} returned no motion")
        motion = result.motion
        order.append(stage.op)
        reports.append(result.report)
    return motion, order, reports


def composed_signature(params: Sequence[Param], returns: Any) -> inspect.Signature:
    """The signature a composition really has: the motion, then every declared option
    as a keyword with its default (it takes them as ``**options``, so that a stage added
    to the table needs no edit in the function)."""
    kinds = [inspect.Parameter("motion", inspect.Parameter.POSITIONAL_OR_KEYWORD,
                               annotation=Motion)]
    kinds += [inspect.Parameter(p.name, inspect.Parameter.KEYWORD_ONLY, default=p.default)
              for p in params if p.name != "motion"]
    return inspect.Signature(kinds, return_annotation=returns)


def sign(function: Callable[..., Any], params: Sequence[Param], returns: Any) -> None:
    """Give a composition function (``f(motion, **options)``) its declared signature."""
    function.__signature__ = composed_signature(params, returns)  # type: ignore[attr-defined]
