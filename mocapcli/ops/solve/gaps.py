"""Joints with missing data: gaps (NaN runs) filled, and what was filled reported.

A gap inside a joint's track is filled by interpolating each coordinate linearly in time
between the last frame before it and the first after it; frames before the first
observation or after the last hold that observation. Linear interpolation never
overshoots (a spline across a long gap can swing a limb through the body), and the
temporal smoothness term of the rotation solve (:mod:`.rotations`) rounds the corners it
leaves. A joint that is never observed cannot be filled: that is an error naming it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.errors import SpecError

__all__ = ["GapReport", "fill_gaps"]


@dataclass(frozen=True)
class GapReport:
    """What :func:`fill_gaps` filled, per joint that had missing frames.

    Attributes
    ----------
    filled : dict of str -> dict
        ``{joint: {"frames": n, "longest": n, "runs": n}}``: frames filled, the longest
        run of missing frames, and how many runs.
    """

    filled: dict[str, dict[str, int]]

    @property
    def frames(self) -> int:
        return sum(v["frames"] for v in self.filled.values())


def _runs(missing: NDArray[np.bool_]) -> list[int]:
    """Lengths of the runs of True."""
    edges = np.diff(np.concatenate([[0], missing.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [int(e - s) for s, e in zip(starts, ends)]


def fill_gaps(positions: NDArray[np.float64], names: Sequence[str],
              observed: Sequence[bool] | NDArray[np.bool_],
              source: str = "positions") -> tuple[NDArray[np.float64], GapReport]:
    """Fill the missing frames of every observed joint.

    Parameters
    ----------
    positions : (T, J, 3) ndarray
        Joint positions, NaN where missing (a frame counts as missing for a joint if any
        of its coordinates is NaN).
    names : sequence of str
        Joint names, for the report and messages.
    observed : (J,) sequence of bool
        Joints that have data at all (joints without points are left NaN, not an error).
    source : str
        The file, for messages.

    Returns
    -------
    filled : (T, J, 3) ndarray
    report : GapReport

    Examples
    --------
    >>> p = np.array([[[0.0, 0, 0]], [[np.nan, 0, 0]], [[2.0, 0, 0]]])
    >>> out, rep = fill_gaps(p, ["a"], [True])
    >>> out[1, 0, 0], rep.filled["a"]["frames"]
    (np.float64(1.0), 1)
    """
    out = np.array(positions, dtype=np.float64, copy=True)
    T = out.shape[0]
    frames = np.arange(T, dtype=np.float64)
    filled: dict[str, dict[str, int]] = {}
    for j, name in enumerate(names):
        if not observed[j]:
            continue
        missing: NDArray[np.bool_] = np.asarray(~np.isfinite(out[:, j]).all(axis=1))
        if not missing.any():
            continue
        if missing.all():
            raise SpecError(f"{source}: joint {name!r} has no data on any frame "
                            "(its markers are all missing)")
        seen = ~missing
        for a in range(3):
            out[missing, j, a] = np.interp(frames[missing], frames[seen], out[seen, j, a])
        runs = _runs(missing)
        filled[name] = {"frames": int(missing.sum()), "longest": max(runs), "runs": len(runs)}
    return out, GapReport(filled)
