"""Forward kinematics, world-to-local conversion and the body mass model.

World quantities are in the file's length units and axes; nothing here guesses units.
FK loops over joints (parents come before children) and vectorizes over frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.rig import LimbChains, Rig
from mocapcli.core.skeleton import Skeleton

__all__ = [
    "forward", "world_transforms", "world_positions", "world_rotations", "local_from_world",
    "MassModel", "mass_model", "segment_centres", "centre_of_mass", "limb_chains",
    "DE_LEVA_1996",
]


def forward(parents: ArrayLike, rotations: ArrayLike, translations: ArrayLike,
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World rotations and positions from local ones.

    Parameters
    ----------
    parents : (J,) int array, topologically ordered, ``parents[0] == -1``
    rotations : (..., J, 4) ndarray, local unit quaternions, w first
    translations : (..., J, 3) ndarray, local translations

    Returns
    -------
    world_rotations : (..., J, 4) ndarray
    world_positions : (..., J, 3) ndarray
    """
    parents = np.asarray(parents)
    lrot = np.asarray(rotations, dtype=np.float64)
    lpos = np.asarray(translations, dtype=np.float64)
    shape = np.broadcast_shapes(lrot.shape[:-1], lpos.shape[:-1])
    lrot = np.broadcast_to(lrot, shape + (4,))
    lpos = np.broadcast_to(lpos, shape + (3,))
    # Joint-major, component-separated copies: each joint's step then works on
    # contiguous arrays over frames, which is several times faster than strided
    # (..., J, 4) slices on long clips.
    R = np.ascontiguousarray(np.moveaxis(lrot, (-2, -1), (1, 0)))  # (4, J, ...)
    P = np.ascontiguousarray(np.moveaxis(lpos, (-2, -1), (1, 0)))  # (3, J, ...)
    GR = np.empty_like(R)
    GP = np.empty_like(P)
    GR[:, 0] = R[:, 0]
    GP[:, 0] = P[:, 0]
    for j in range(1, len(parents)):
        p = parents[j]
        aw, ax, ay, az = GR[0, p], GR[1, p], GR[2, p], GR[3, p]
        vx, vy, vz = P[0, j], P[1, j], P[2, j]
        # rotate the local translation by the parent's world rotation
        tx = 2.0 * (ay * vz - az * vy)
        ty = 2.0 * (az * vx - ax * vz)
        tz = 2.0 * (ax * vy - ay * vx)
        GP[0, j] = GP[0, p] + vx + aw * tx + (ay * tz - az * ty)
        GP[1, j] = GP[1, p] + vy + aw * ty + (az * tx - ax * tz)
        GP[2, j] = GP[2, p] + vz + aw * tz + (ax * ty - ay * tx)
        bw, bx, by, bz = R[0, j], R[1, j], R[2, j], R[3, j]
        GR[0, j] = aw * bw - ax * bx - ay * by - az * bz
        GR[1, j] = aw * bx + ax * bw + ay * bz - az * by
        GR[2, j] = aw * by - ax * bz + ay * bw + az * bx
        GR[3, j] = aw * bz + ax * by - ay * bx + az * bw
    return np.moveaxis(GR, (0, 1), (-1, -2)), np.moveaxis(GP, (0, 1), (-1, -2))


def world_transforms(motion: Motion) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(world_rotations (T, J, 4), world_positions (T, J, 3))`` of every frame."""
    return forward(motion.skeleton.parents, motion.rotations, motion.translations)


def world_positions(motion: Motion) -> NDArray[np.float64]:
    """(T, J, 3) world joint positions (file units and axes)."""
    return world_transforms(motion)[1]


def world_rotations(motion: Motion) -> NDArray[np.float64]:
    """(T, J, 4) world joint rotations."""
    return world_transforms(motion)[0]


def local_from_world(parents: ArrayLike, world_rotations: ArrayLike, world_positions: ArrayLike,
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Inverse of :func:`forward`: local rotations and translations from world ones."""
    parents = np.asarray(parents)
    grot = np.asarray(world_rotations, dtype=np.float64)
    gpos = np.asarray(world_positions, dtype=np.float64)
    lrot = grot.copy()
    lpos = gpos.copy()
    p = parents[1:]
    lrot[..., 1:, :] = quat.inv_mul(grot[..., p, :], grot[..., 1:, :])
    lpos[..., 1:, :] = quat.mul_vec(quat.inv(grot[..., p, :]), gpos[..., 1:, :] - gpos[..., p, :])
    return lrot, lpos


# ---------------------------------------------------------------------------
# Body mass model
# ---------------------------------------------------------------------------

#: de Leva (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters",
#: J. Biomech. 29(9), male values: segment mass as a fraction of body mass, and the
#: segment's centre of mass as a fraction of its length from the proximal joint.
#: Head and trunk centres are taken at the middle of our joint-to-joint bones because
#: skeleton joints do not sit on de Leva's landmarks (vertex, cervicale, mid-hip).
DE_LEVA_1996 = {
    "head": (0.0694, 0.5),
    "trunk": (0.4346, 0.5),
    "upper_arm": (0.0271, 0.5772),
    "forearm": (0.0162, 0.4574),
    "hand": (0.0061, 0.5),
    "thigh": (0.1416, 0.4095),
    "shank": (0.0433, 0.4459),
    "foot": (0.0137, 0.5),
}

def limb_chains(skeleton: Skeleton) -> LimbChains:
    """Feet, hands, head and toes found by name, outermost first (ignores End Sites):
    the skeleton's :attr:`Rig.limbs <mocapcli.core.rig.Rig.limbs>`."""
    return Rig.from_skeleton(skeleton).limbs


@dataclass(frozen=True, eq=False)
class MassModel:
    """Point masses on bones: the documented segment-mass model.

    Each segment is the bone from ``proximal`` to ``distal`` (joint indices); its centre
    of mass lies ``ratio`` of the way along it and carries ``fraction`` of ``total_mass``.
    A segment with ``proximal == distal`` is a point mass at that joint.
    ``segment_class`` names the de Leva segment (or ``"bone length"``) each came from.
    """

    proximal: NDArray[np.intp]
    distal: NDArray[np.intp]
    ratio: NDArray[np.float64]
    fraction: NDArray[np.float64]
    segment_class: tuple[str, ...]
    total_mass: float
    method: str

    def masses(self) -> NDArray[np.float64]:
        return self.fraction * self.total_mass

    def to_dict(self, skeleton: Skeleton) -> dict:
        return {
            "method": self.method,
            "total_mass_kg": self.total_mass,
            "segments": [
                {"from": skeleton.names[p], "to": skeleton.names[d], "class": c,
                 "mass_fraction": float(f), "mass_kg": float(f * self.total_mass),
                 "com_ratio": float(r)}
                for p, d, c, f, r in zip(self.proximal, self.distal, self.segment_class,
                                         self.fraction, self.ratio)
            ],
        }


def mass_model(skeleton: Skeleton, *, total_mass: float = 70.0) -> MassModel:
    """The segment-mass model for a skeleton.

    Bones are classified structurally from the joints whose names say foot/ankle,
    hand/wrist and head: the bone into the foot is the shank, the next one up the
    thigh, the bones below the foot belong to the foot (likewise forearm, upper arm,
    hand), bones above the head joint and the neck bone into it form the head, and every
    other bone is trunk. Each de Leva (1996) class mass is shared among its bones in
    proportion to bone length (a class whose bones all have zero length becomes a point
    mass at its proximal joint). Classes the skeleton does not have are dropped and the
    rest renormalized. If no limb is recognised at all, mass is proportional to bone
    length ("bone length" method).
    """
    J = skeleton.n_joints
    lengths = skeleton.bone_lengths
    rig = Rig.from_skeleton(skeleton)
    classes = rig.segment_class
    prox, dist, ratio, frac, seg_cls = [], [], [], [], []
    if all(c is None for c in classes[1:]):
        total = lengths[1:].sum()
        if J == 1 or total == 0:
            return MassModel(np.array([0]), np.array([0]), np.array([0.0]), np.array([1.0]),
                             ("point",), float(total_mass), "single point")
        for j in range(1, J):
            if lengths[j] > 0:
                prox.append(skeleton.parents[j])
                dist.append(j)
                ratio.append(0.5)
                frac.append(lengths[j] / total)
                seg_cls.append("bone length")
        method = "bone length"
    else:
        # Sides are not needed: each class's mass is shared by all its bones, and a
        # two-legged skeleton has two shanks, so a pair gets twice the single fraction.
        limbs = rig.limbs
        count = {"thigh": len(limbs.feet), "shank": len(limbs.feet), "foot": len(limbs.feet),
                 "upper_arm": len(limbs.hands), "forearm": len(limbs.hands),
                 "hand": len(limbs.hands), "head": 1 if limbs.head >= 0 else 0, "trunk": 1}
        present = {c for c in classes[1:] if c is not None}
        weight_of = {c: DE_LEVA_1996[c][0] * count[c] for c in present}
        norm = sum(weight_of.values())
        for c in sorted(present):
            bones = [j for j in range(1, J) if classes[j] == c]
            L = sum(lengths[j] for j in bones)
            share = weight_of[c] / norm
            if L == 0:
                # Zero-length bones only (e.g. Bandai's hand End Sites): a point mass at
                # the upper joint of each limb's bones, the class shared equally.
                tops = sorted({int(skeleton.parents[j]) for j in bones
                               if skeleton.parents[j] not in bones})
                for top in tops:
                    prox.append(top)
                    dist.append(top)
                    ratio.append(0.0)
                    frac.append(share / len(tops))
                    seg_cls.append(c)
                continue
            for j in bones:
                if lengths[j] > 0:
                    prox.append(skeleton.parents[j])
                    dist.append(j)
                    ratio.append(DE_LEVA_1996[c][1])
                    frac.append(share * lengths[j] / L)
                    seg_cls.append(c)
        method = "de Leva 1996 (male), shared by bone length"
    return MassModel(np.asarray(prox, dtype=np.intp), np.asarray(dist, dtype=np.intp),
                     np.asarray(ratio), np.asarray(frac) / np.sum(frac), tuple(seg_cls),
                     float(total_mass), method)


def segment_centres(world_pos: ArrayLike, model: MassModel) -> NDArray[np.float64]:
    """(..., S, 3) centre of each mass segment from world joint positions (..., J, 3)."""
    world_pos = np.asarray(world_pos, dtype=np.float64)
    a = world_pos[..., model.proximal, :]
    b = world_pos[..., model.distal, :]
    return a + model.ratio[:, None] * (b - a)


def centre_of_mass(motion_or_positions: Motion | ArrayLike, model: MassModel | None = None,
                   ) -> NDArray[np.float64]:
    """(T, 3) whole-body centre of mass (file units) from a motion or world positions.

    With positions, ``model`` is required; with a motion, it defaults to
    ``mass_model(motion.skeleton)``.
    """
    if isinstance(motion_or_positions, Motion):
        model = model or mass_model(motion_or_positions.skeleton)
        pos = world_positions(motion_or_positions)
    else:
        if model is None:
            raise ValueError("a mass model is needed with raw positions")
        pos = np.asarray(motion_or_positions, dtype=np.float64)
    return np.einsum("...si,s->...i", segment_centres(pos, model), model.fraction)
