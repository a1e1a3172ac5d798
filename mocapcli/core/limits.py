"""Per-joint rotation limits, as skeleton files state them (ASF ``limits``).

A limit bounds one degree of freedom of a joint: the angle about one axis of the
joint's own rest frame. The Acclaim format (ASF) gives them per bone and per DOF; they
are kept here in the joint's frame of a :class:`~mocapcli.core.skeleton.Skeleton` read
from it (the joint at the bone's start), so that operations (``ops.ik``,
``ops.check``) can use them without knowing the file format.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["DofLimit"]


@dataclass(frozen=True, eq=False)
class DofLimit:
    """The range of one rotational degree of freedom.

    Parameters
    ----------
    joint : str
        The joint's name.
    dof : str
        The file's name of the DOF (``"rx"``, ``"ry"``, ``"rz"``).
    axis : (3,) ndarray
        The unit axis of the rotation in the joint's rest frame (the parent's frame at
        rest; for an ASF bone, the column of its ``axis`` rotation C).
    least, most : float
        Radians; ``-inf`` or ``inf`` where the file says ``-inf`` / ``inf``.
    """

    joint: str
    dof: str
    axis: NDArray[np.float64]
    least: float
    most: float
