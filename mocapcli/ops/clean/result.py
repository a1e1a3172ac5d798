"""What a clean-up filter returns: the cleaned motion and a plain report."""

from __future__ import annotations

from dataclasses import dataclass, field

from mocapcli.core.motion import Motion

__all__ = ["Filtered"]


@dataclass(frozen=True, eq=False)
class Filtered:
    """A filter's result: ``motion`` (the cleaned clip) and ``report`` (a JSON-able dict
    of what it changed), as :func:`mocapcli.ops.params.result_of` reads it."""

    motion: Motion
    report: dict = field(default_factory=dict)
