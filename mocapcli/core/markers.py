"""Named 3-D points over time: markers from a lab, or joint positions from an estimator.

:class:`Markers` is what every positions reader (:mod:`mocapcli.io.positions`) returns
and what :func:`mocapcli.ops.solve.solve` takes: bare arrays, component axis last, NaN
where a point was not seen. :func:`markers_from_data` builds one from plain data (the
YAML form a pipeline step may give inline or in a file).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapcli.errors import SpecError

__all__ = ["Markers", "markers_from_data"]


@dataclass(frozen=True, eq=False)
class Markers:
    """Positions of named points, frame by frame.

    Parameters
    ----------
    names : tuple of str
        One name per point (unique).
    positions : (T, N, 3) float ndarray
        World positions, NaN where a point is missing on a frame.
    frame_time : float
        Seconds per frame.
    metres_per_unit : float or None
        The length unit the file states (C3D, TRC), or None when it does not say.
    source : str
        Where the points came from (a file name), for messages.
    named : bool
        False when the file gave no names (a bare array): ``names`` are then ``p0``,
        ``p1``... and points are matched to joints by their order.
    """

    names: tuple[str, ...]
    positions: NDArray[np.float64]
    frame_time: float
    metres_per_unit: float | None = None
    source: str = "<positions>"
    named: bool = True

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.names)
        pos = np.array(self.positions, dtype=np.float64)
        if pos.ndim != 3 or pos.shape[2] != 3:
            raise SpecError(f"{self.source}: positions must be shaped (frames, points, 3), "
                            f"got {pos.shape}")
        if pos.shape[1] != len(names):
            raise SpecError(f"{self.source}: {pos.shape[1]} points but {len(names)} names")
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise SpecError(f"{self.source}: point names repeat: {', '.join(dup)}")
        if pos.shape[0] == 0 or pos.shape[1] == 0:
            raise SpecError(f"{self.source}: no points (shape {pos.shape})")
        if np.isinf(pos).any():
            raise SpecError(f"{self.source}: positions contain infinite values")
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise SpecError(f"{self.source}: frame time must be positive, got {self.frame_time}")
        pos.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "frame_time", float(self.frame_time))

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    def index(self, name: str) -> int:
        """Column of point ``name`` (SpecError naming the source if there is none)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise SpecError(f"{self.source}: no point named {name!r}") from None


def markers_from_data(value: Any, source: str = "positions") -> Markers:
    """A :class:`Markers` from plain data (or a Markers, returned as it is).

    The data is a mapping ``{frame_time: SECONDS, points: {NAME: [[x, y, z], ...]}}``,
    one ``[x, y, z]`` (or ``null`` where missing) per frame, the same count for every
    point; ``metres_per_unit`` is optional.

    Examples
    --------
    >>> m = markers_from_data({"frame_time": 0.01, "points": {"a": [[0, 0, 0], None]}})
    >>> m.positions.shape, bool(np.isnan(m.positions[1, 0]).all())
    ((2, 1, 3), True)
    """
    if isinstance(value, Markers):
        return value
    if not isinstance(value, Mapping):
        raise SpecError(f"{source}: expected a mapping with frame_time and points, "
                        f"got {type(value).__name__}")
    unknown = sorted(set(value) - {"frame_time", "points", "metres_per_unit"})
    if unknown:
        raise SpecError(f"{source}: unknown key {unknown[0]!r}", key=f".{unknown[0]}")
    points = value.get("points")
    if not isinstance(points, Mapping) or not points:
        raise SpecError(f"{source}: points must be a non-empty mapping NAME -> frames",
                        key=".points")
    frames: list[NDArray[np.float64]] = []
    count = None
    for name, rows in points.items():
        if not isinstance(rows, list):
            raise SpecError(f"{source}: points.{name} must be a list of [x, y, z]",
                            key=f".points.{name}")
        arr = np.full((len(rows), 3), np.nan)
        for t, row in enumerate(rows):
            if row is None:
                continue
            if (not isinstance(row, list) or len(row) != 3
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                               for x in row)):
                raise SpecError(f"{source}: points.{name}[{t}] must be [x, y, z] or null",
                                key=f".points.{name}[{t}]")
            arr[t] = row
        if count is not None and len(rows) != count:
            raise SpecError(f"{source}: points.{name} has {len(rows)} frames, "
                            f"the first point {count}", key=f".points.{name}")
        count = len(rows)
        frames.append(arr)
    ft = value.get("frame_time")
    if isinstance(ft, bool) or not isinstance(ft, (int, float)) or not ft > 0:
        raise SpecError(f"{source}: frame_time must be a positive number of seconds",
                        key=".frame_time")
    mpu = value.get("metres_per_unit")
    if mpu is not None and (isinstance(mpu, bool) or not isinstance(mpu, (int, float))
                            or not mpu > 0):
        raise SpecError(f"{source}: metres_per_unit must be a positive number",
                        key=".metres_per_unit")
    return Markers(tuple(str(n) for n in points), np.stack(frames, axis=1), float(ft),
                   None if mpu is None else float(mpu), source)
