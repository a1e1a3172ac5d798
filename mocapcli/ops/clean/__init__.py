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

Adding a filter is one entry in :data:`STAGES` (and its module in the registry); the
table mechanism is :mod:`mocapcli.ops.compose`, which ``skeleton`` shares.
"""

from __future__ import annotations

from typing import Any

from mocapcli.core.motion import Motion
from mocapcli.ops.clean.result import Filtered
from mocapcli.ops.compose import Stage, composed_params, run_stages, sign
from mocapcli.ops.params import Operation, Param, motion_param, units_param, up_param

__all__ = ["Stage", "STAGES", "SHARED_PARAMS", "clean", "clean_params", "OPERATIONS"]

#: Parameters every filter that declares them shares in ``clean``: one value each.
SHARED_PARAMS = ("units", "up")


#: The filters of ``clean``, in the order they run (:class:`mocapcli.ops.compose.Stage`).
STAGES = (
    Stage("despike"),
    Stage("smooth", select="smooth"),
    Stage("fix-feet"),
    Stage("floor", select="floor"),
    Stage("root-motion", select="mode"),
    Stage("loop", select="frames"),
    Stage("reduce", select="tolerance_deg"),
)


def clean_params() -> tuple[Param, ...]:
    """clean's declaration: the motion, every stage's parameters, the shared ones."""
    return composed_params("clean", STAGES, [motion_param()], [units_param(), up_param()])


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
    motion, order, reports = run_stages("clean", STAGES, motion, options, clean_params(),
                                        SHARED_PARAMS)
    return Filtered(motion, {"order": order,
                             "filters": [{"filter": name, **report}
                                         for name, report in zip(order, reports)],
                             "frames": motion.n_frames})


_CLEAN_PARAMS = clean_params()
sign(clean, _CLEAN_PARAMS, Filtered)

OPERATIONS = (
    Operation("clean", clean, _CLEAN_PARAMS,
              "Clean a recording with the selected filters, always in this order: "
              f"{', '.join(s.op for s in STAGES)} (each is also its own command and step).",
              example="mocapcli clean walk.bvh -o clean.bvh --despike --smooth butterworth:6\n"
                      "mocapcli clean walk.bvh -o clean.bvh --smooth savgol:31 --floor 0"),
)
