"""The pipeline's steps: every registered operation.

A step op is an :class:`~mocapcli.ops.params.Operation`, declared once beside its
library function and registered once in :mod:`mocapcli.ops.registry`; the CLI command
of the same name is made from the same declaration. The runner validates a spec against
these declarations before running anything, then calls ``op.run(**typed_params)``.
See :mod:`mocapcli.ops.params` for the parameter kinds and what a step returns.
"""

from __future__ import annotations

from mocapcli.ops.params import PARAM_KINDS, PRODUCES, REFERENCE_KINDS, REQUIRED, Operation, Param
from mocapcli.ops.registry import operations

__all__ = ["Param", "Operation", "STEPS", "REQUIRED", "PARAM_KINDS", "REFERENCE_KINDS",
           "PRODUCES", "register", "get_step"]

#: op name -> Operation. Op names are the CLI command names.
STEPS: dict[str, Operation] = operations()


def register(op: Operation) -> Operation:
    """Add an operation that is not in the registry (a plug-in, a test) under its name."""
    if not isinstance(op, Operation):
        raise TypeError("register() takes an Operation")
    if op.name in STEPS:
        raise ValueError(f"step {op.name!r} registered twice")
    STEPS[op.name] = op
    return op


def get_step(name: str) -> Operation | None:
    return STEPS.get(name)
