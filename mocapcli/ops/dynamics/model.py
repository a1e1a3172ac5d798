"""The rigid-body model of a skeleton: one rigid link per joint, with mass, centre of
mass and inertia from the de Leva (1996) segment table.

Masses and centres come from :func:`mocapcli.core.kinematics.mass_model` (de Leva's
mass fractions and centre ratios, shared among a class's bones by length). Each of its
segments runs from a joint ``p`` to a child ``d``; the bone is rigid in ``p``'s frame (it
is ``p``'s rotation that turns the offset of ``d``), so the segment belongs to link
``p``. A link is the sum of its segments by the parallel-axis theorem.

Inertias: de Leva's radii of gyration (Table 4, male), as fractions of the segment's
length, about the sagittal, transverse and longitudinal axes through the segment's
centre of mass. A bone has no sagittal direction of its own, so each segment is taken
symmetric about its bone, with the mean of the sagittal and transverse radii across
it: ``I = m L^2 (k_t^2 (1 - u u^T) + k_l^2 u u^T)``, ``u`` the unit bone direction,
``L`` the bone's length. A class shared by several bones (the trunk of a spine of four
bones) gets the radii of each bone's own length, which underestimates the whole
segment's inertia: the skeleton's bones are the rigid bodies here, not de Leva's
segments. Segments of the "bone length" model are slender rods (``k_t^2 = 1/12``);
point masses have none.

de Leva, P. (1996). Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters.
J. Biomech. 29(9), 1223-1230.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core.kinematics import DEFAULT_MASS_KG, MassModel, mass_model
from mocapcli.core.skeleton import Skeleton

__all__ = ["BodyModel", "body_model", "DE_LEVA_1996_GYRATION"]

#: de Leva (1996) Table 4, male: radii of gyration about the sagittal, transverse and
#: longitudinal axes through the segment's centre of mass, fraction of its length.
DE_LEVA_1996_GYRATION = {
    "head": (0.362, 0.376, 0.312),
    "trunk": (0.372, 0.347, 0.191),
    "upper_arm": (0.285, 0.269, 0.158),
    "forearm": (0.276, 0.265, 0.121),
    "hand": (0.628, 0.513, 0.401),
    "thigh": (0.329, 0.329, 0.149),
    "shank": (0.255, 0.249, 0.103),
    "foot": (0.257, 0.245, 0.124),
}
#: A uniform slender rod about its centre, across it (the "bone length" mass model).
_ROD_TRANSVERSE_SQ = 1.0 / 12.0


@dataclass(frozen=True, eq=False)
class BodyModel:
    """Rigid links, one per joint of the skeleton, in metres and kilograms.

    Attributes
    ----------
    parents : (J,) int ndarray
    offsets : (J, 3) ndarray
        Each joint's origin in its parent's frame, metres (the skeleton's offsets).
    mass : (J,) ndarray
        Link masses, kg (zero for links that carry no segment).
    com : (J, 3) ndarray
        Each link's centre of mass in its own frame, metres.
    inertia : (J, 3, 3) ndarray
        Each link's inertia about its centre of mass, in its own frame, kg m^2.
    segments : MassModel
        The segment-mass model the links were built from.
    """

    parents: NDArray[np.intp]
    offsets: NDArray[np.float64]
    mass: NDArray[np.float64]
    com: NDArray[np.float64]
    inertia: NDArray[np.float64]
    segments: MassModel

    @property
    def total_mass(self) -> float:
        return float(self.segments.total_mass)

    @property
    def n_links(self) -> int:
        return int(self.parents.shape[0])


def _segment_inertia(bone: NDArray, mass: float, segment_class: str) -> NDArray:
    """(3, 3) inertia about the segment's centre of a segment along ``bone`` (3,)."""
    length = float(np.linalg.norm(bone))
    if length == 0.0 or mass == 0.0:
        return np.zeros((3, 3))
    u = bone / length
    if segment_class in DE_LEVA_1996_GYRATION:
        sagittal, transverse, longitudinal = DE_LEVA_1996_GYRATION[segment_class]
        across_sq = (0.5 * (sagittal + transverse)) ** 2
        along_sq = longitudinal ** 2
    else:
        across_sq, along_sq = _ROD_TRANSVERSE_SQ, 0.0
    uu = np.outer(u, u)
    return mass * length ** 2 * (across_sq * (np.eye(3) - uu) + along_sq * uu)


def body_model(skeleton: Skeleton, metres_per_unit: float, *,
               total_mass: float = DEFAULT_MASS_KG, offsets: ArrayLike | None = None,
               ) -> BodyModel:
    """The rigid links of ``skeleton`` (offsets scaled to metres by ``metres_per_unit``).

    Parameters
    ----------
    skeleton : Skeleton
    metres_per_unit : float
        The file's length unit (:class:`mocapcli.core.units.Units`).
    total_mass : float
        Body mass, kg.
    offsets : (J, 3) array_like, optional
        Bone offsets in file units (default the skeleton's; a motion's first-frame
        translations where its translation channels restate them).

    Returns
    -------
    BodyModel

    Examples
    --------
    A rod of two bones (1 and 3 m, bone-length masses): each link carries the bone below
    it, its centre half-way along, and a slender rod's inertia ``m L^2 / 12`` across:

    >>> from mocapcli.core.skeleton import Skeleton
    >>> from mocapcli.ops.dynamics.model import body_model
    >>> rod = Skeleton(("a", "b", "c"), parents=[-1, 0, 1],
    ...                offsets=[[0, 0, 0], [1, 0, 0], [3, 0, 0]], channels=((), (), ()))
    >>> body = body_model(rod, 1.0, total_mass=4.0)
    >>> print(body.mass)
    [1. 3. 0.]
    >>> print(body.com[:, 0])
    [0.5 1.5 0. ]
    >>> print(np.round(np.diag(body.inertia[1]), 6))
    [0.   2.25 2.25]
    """
    segments = mass_model(skeleton, total_mass=float(total_mass))
    offsets = np.asarray(skeleton.offsets if offsets is None else offsets,
                         dtype=np.float64) * float(metres_per_unit)
    J = skeleton.n_joints
    mass = np.zeros(J)
    first_moment = np.zeros((J, 3))
    pieces: list[list[tuple[float, NDArray, NDArray]]] = [[] for _ in range(J)]
    for p, d, ratio, m, cls in zip(segments.proximal, segments.distal, segments.ratio,
                                   segments.masses(), segments.segment_class, strict=True):
        p, d = int(p), int(d)
        bone = offsets[d] if d != p else np.zeros(3)
        centre = ratio * bone
        mass[p] += m
        first_moment[p] += m * centre
        pieces[p].append((float(m), centre, _segment_inertia(bone, float(m), cls)))
    com = np.divide(first_moment, mass[:, None], out=np.zeros((J, 3)),
                    where=mass[:, None] > 0)
    inertia = np.zeros((J, 3, 3))
    for j in range(J):
        for m, centre, own in pieces[j]:
            r = centre - com[j]
            # parallel axis: move each segment's inertia to the link's centre of mass
            inertia[j] += own + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return BodyModel(np.asarray(skeleton.parents, dtype=np.intp), offsets, mass, com,
                     inertia, segments)
