"""Ground reaction force and centre of pressure, split over the feet in contact.

The ground is the only external body, so while a foot is down the ground's wrench on
the body is the whole body's need: the root residual of the inverse dynamics without
external forces (:func:`.rnea.joint_wrenches`), ``F`` and the moment ``M_o`` about the
root ``o``. In flight it is zero (what the motion still needs then is left as the
root's residual, the measure of the recording's departure from a ballistic flight).

Centre of pressure: the point ``p`` on the floor plane about which the ground's moment
is vertical (a free moment about the floor's normal; Winter 2009, sec. 5.3). With
``d = p - o`` and ``(i, j, k)`` the cyclic axes ending at up, ``M_p = M_o - d x F`` has
no ``i``, ``j`` components when

    d_j = (M_o,i + d_k F_j) / F_k,     d_i = (d_k F_i - M_o,j) / F_k,

``d_k`` the floor's height below the root. Where the vertical force is below
``min_force`` there is no centre of pressure (NaN).

Which foot: frames of support and their feet come from the spacetime model's
footprints (:func:`mocapcli.ops.spacetime.model.build_character`: the plants of
:mod:`mocapcli.ops.contacts`, widened by the frames a foot bears on the floor, and by
the frames a flight's parabola cannot explain). With one foot down it takes the whole
reaction. With two, the split is not determined by the motion (the closed chain through
the floor is statically indeterminate); the spacetime fit cannot say either, since it
eliminates the per-foot forces and keeps only their sum (:mod:`mocapcli.ops.spacetime.fit`).
It is resolved as the centre of pressure's position between the feet: with ``c_L``,
``c_R`` the feet's contact centres on the floor and ``s`` the projection of the centre
of pressure on the segment ``c_L c_R`` (clipped to it), the right foot takes the
fraction ``s`` of the force and the free moment and the left ``1 - s`` (the
"distance-ratio" split used for double support; e.g. Ren, Jones & Howard 2008). Each
foot's own centre of pressure is its contact centre shifted by the whole centre of
pressure's offset from ``(1 - s) c_L + s c_R``, so the feet's forces and moments add up
to exactly the ground's wrench. More than two feet in contact share by inverse distance
to the centre of pressure, the same way.

Ren, L., Jones, R. K., Howard, D. (2008). Whole body inverse dynamics over a complete
gait cycle based only on measured kinematics. J. Biomech. 41(12), 2750-2759.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["GroundReaction", "centre_of_pressure", "ground_reaction"]


@dataclass(frozen=True, eq=False)
class GroundReaction:
    """The ground's wrench per frame, and per foot.

    ``force (T, 3)`` N and ``cop (T, 3)`` m (NaN without support), ``free_moment (T,)``
    N m about the up axis; ``support (T, F)`` which feet bear; ``foot_force (T, F, 3)``,
    ``foot_cop (T, F, 3)`` (NaN where a foot does not bear) and ``share (T, F)`` each
    foot's part. World axes.
    """

    force: NDArray[np.float64]
    cop: NDArray[np.float64]
    free_moment: NDArray[np.float64]
    support: NDArray[np.bool_]
    foot_force: NDArray[np.float64]
    foot_cop: NDArray[np.float64]
    share: NDArray[np.float64]


def centre_of_pressure(force: ArrayLike, moment: ArrayLike, origin: ArrayLike, floor: float,
                       up: int, min_force: float) -> tuple[NDArray, NDArray]:
    """``(cop (T, 3), free_moment (T,))`` of the wrench ``force`` with ``moment`` about
    ``origin`` (all (T, 3)) on the plane ``x[up] == floor``.

    Examples
    --------
    700 N straight up through the point (0.1, 0, 0.2) of the floor y = 0, the moment
    taken about (0, 1, 0): the centre of pressure is that point, the free moment zero.

    >>> from mocapcli.ops.dynamics.grf import centre_of_pressure
    >>> F = np.array([[0.0, 700.0, 0.0]])
    >>> o = np.array([[0.0, 1.0, 0.0]])
    >>> M = np.cross(np.array([0.1, 0.0, 0.2]) - o, F)
    >>> cop, free = centre_of_pressure(F, M, o, 0.0, 1, 10.0)
    >>> print(np.round(cop, 6) + 0.0, np.round(free, 6) + 0.0)
    [[0.1 0.  0.2]] [0.]
    """
    F = np.asarray(force, dtype=np.float64)
    M = np.asarray(moment, dtype=np.float64)
    o = np.asarray(origin, dtype=np.float64)
    k = up
    i, j = (k + 1) % 3, (k + 2) % 3
    Fk = F[:, k]
    ok = np.abs(Fk) >= min_force
    safe = np.where(ok, Fk, 1.0)
    dk = floor - o[:, k]
    d = np.empty_like(F)
    d[:, k] = dk
    d[:, j] = (M[:, i] + dk * F[:, j]) / safe
    d[:, i] = (dk * F[:, i] - M[:, j]) / safe
    cop = np.where(ok[:, None], o + d, np.nan)
    free = np.where(ok, M[:, k] - (d[:, i] * F[:, j] - d[:, j] * F[:, i]), 0.0)
    return cop, free


def ground_reaction(force: ArrayLike, moment: ArrayLike, origin: ArrayLike,
                    support: ArrayLike, foot_centres: ArrayLike, floor: float, up: int,
                    min_force: float) -> GroundReaction:
    """The ground's wrench from the body's need, split over the feet in contact.

    Parameters
    ----------
    force, moment : (T, 3) array_like
        The whole body's need: the root residual without external forces (N), and its
        moment about ``origin`` (N m).
    origin : (T, 3) array_like
        The point the moment is taken about (the root joint), m.
    support : (T, F) array_like of bool
        Which feet bear on the floor.
    foot_centres : (T, F, 3) array_like
        Each foot's contact centre, m (its height is replaced by the floor's).
    floor : float
        Floor height along ``up``, m.
    up : int
    min_force : float
        Smallest vertical force (N) with a centre of pressure.

    Returns
    -------
    GroundReaction
    """
    support = np.asarray(support, dtype=bool)
    T, nf = support.shape
    bearing: NDArray[np.bool_] = np.asarray(support.any(axis=1))
    F = np.where(bearing[:, None], np.asarray(force, dtype=np.float64), 0.0)
    M = np.where(bearing[:, None], np.asarray(moment, dtype=np.float64), 0.0)
    cop, free = centre_of_pressure(F, M, origin, floor, up, min_force)
    centres = np.array(foot_centres, dtype=np.float64)
    centres[..., up] = floor
    share = np.zeros((T, nf))
    n_down = support.sum(axis=1)
    one = n_down == 1
    share[one] = support[one]
    has_cop = np.isfinite(cop[:, 0])
    target = np.where(has_cop[:, None], cop, centres.mean(axis=1))
    if nf == 2:
        both = n_down == 2
        seg = centres[:, 1] - centres[:, 0]
        length2 = np.einsum("ti,ti->t", seg, seg)
        s = np.einsum("ti,ti->t", target - centres[:, 0], seg) / np.where(length2 > 0,
                                                                          length2, 1.0)
        s = np.clip(np.where(length2 > 0, s, 0.5), 0.0, 1.0)
        share[both, 0] = 1.0 - s[both]
        share[both, 1] = s[both]
    else:
        many = n_down >= 2
        dist = np.linalg.norm(target[:, None] - centres, axis=-1)
        inv = np.where(support, 1.0 / np.maximum(dist, 1e-3), 0.0)
        share[many] = (inv / np.maximum(inv.sum(axis=1, keepdims=True), 1e-300))[many]
    mean_centre = np.einsum("tf,tfi->ti", share, centres)
    foot_cop = np.where(support[..., None] & has_cop[:, None, None],
                        centres + (cop - mean_centre)[:, None], np.nan)
    foot_force = share[..., None] * F[:, None]
    return GroundReaction(F, cop, free, support, foot_force, foot_cop, share)
