"""Forward kinematics, world-to-local conversion and the body mass model.

World quantities are in the file's length units and axes; nothing here guesses units.
FK loops over joints (parents come before children) and vectorizes over frames.

The Examples sections run as doctests (``tests/test_doctests.py``). They assume
``import numpy as np`` and print rounded values; ``+ 0.0`` turns a rounded ``-0.`` into
``0.``.
"""

from __future__ import annotations

import math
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

    Examples
    --------
    A two-bone arm along X, the shoulder turned a quarter turn about Z, the elbow not:

    >>> from mocapcli.core import quat
    >>> from mocapcli.core.kinematics import forward
    >>> parents = [-1, 0, 1]
    >>> offsets = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    >>> rotations = quat.identity((3,))
    >>> rotations[0] = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> world_rot, world_pos = forward(parents, rotations, offsets)
    >>> print(np.round(world_pos, 6) + 0.0)
    [[0. 0. 0.]
     [0. 2. 0.]
     [0. 3. 0.]]

    Leading axes are frames (or anything else): ``(T, J, 4)`` rotations give ``(T, J, 3)``
    positions, and translations broadcast against them:

    >>> frames = np.stack([quat.identity((3,)), rotations])
    >>> forward(parents, frames, offsets)[1].shape
    (2, 3, 3)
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
    """``(world_rotations (T, J, 4), world_positions (T, J, 3))`` of every frame.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> from mocapcli.core.kinematics import world_transforms
    >>> from mocapcli.core.motion import Motion
    >>> from mocapcli.core.skeleton import Skeleton
    >>> arm = Skeleton(names=("shoulder", "elbow", "hand"), parents=[-1, 0, 1],
    ...                offsets=[[0, 0, 0], [2, 0, 0], [1, 0, 0]],
    ...                channels=(("Zrotation",), ("Zrotation",), ()),
    ...                end_sites=[False, False, True])
    >>> angles = np.radians([[0, 0], [90, 0], [90, 90]])    # shoulder, elbow per frame
    >>> rotations = quat.identity((3, 3))
    >>> rotations[:, :2] = quat.from_euler(angles[..., None], "Z")
    >>> motion = Motion(arm, rotations, np.broadcast_to(arm.offsets, (3, 3, 3)), 1 / 30)
    >>> world_rot, world_pos = world_transforms(motion)
    >>> world_rot.shape, world_pos.shape
    ((3, 3, 4), (3, 3, 3))
    >>> print(np.round(np.degrees(quat.angle(quat.identity(), world_rot[:, 2])), 6))
    [  0.  90. 180.]
    """
    return forward(motion.skeleton.parents, motion.rotations, motion.translations)


def world_positions(motion: Motion) -> NDArray[np.float64]:
    """(T, J, 3) world joint positions (file units and axes).

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> from mocapcli.core.kinematics import world_positions
    >>> from mocapcli.core.motion import Motion
    >>> from mocapcli.core.skeleton import Skeleton
    >>> arm = Skeleton(names=("shoulder", "elbow", "hand"), parents=[-1, 0, 1],
    ...                offsets=[[0, 0, 0], [2, 0, 0], [1, 0, 0]],
    ...                channels=(("Zrotation",), ("Zrotation",), ()),
    ...                end_sites=[False, False, True])
    >>> angles = np.radians([[0, 0], [90, 0], [90, 90]])    # shoulder, elbow per frame
    >>> rotations = quat.identity((3, 3))
    >>> rotations[:, :2] = quat.from_euler(angles[..., None], "Z")
    >>> motion = Motion(arm, rotations, np.broadcast_to(arm.offsets, (3, 3, 3)), 1 / 30)
    >>> print(np.round(world_positions(motion)[:, 2], 6) + 0.0)   # the hand in each frame
    [[ 3.  0.  0.]
     [ 0.  3.  0.]
     [-1.  2.  0.]]
    """
    return world_transforms(motion)[1]


def world_rotations(motion: Motion) -> NDArray[np.float64]:
    """(T, J, 4) world joint rotations.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> from mocapcli.core.kinematics import world_rotations
    >>> from mocapcli.core.motion import Motion
    >>> from mocapcli.core.skeleton import Skeleton
    >>> arm = Skeleton(names=("shoulder", "elbow", "hand"), parents=[-1, 0, 1],
    ...                offsets=[[0, 0, 0], [2, 0, 0], [1, 0, 0]],
    ...                channels=(("Zrotation",), ("Zrotation",), ()),
    ...                end_sites=[False, False, True])
    >>> angles = np.radians([[0, 0], [90, 0], [90, 90]])    # shoulder, elbow per frame
    >>> rotations = quat.identity((3, 3))
    >>> rotations[:, :2] = quat.from_euler(angles[..., None], "Z")
    >>> motion = Motion(arm, rotations, np.broadcast_to(arm.offsets, (3, 3, 3)), 1 / 30)
    >>> print(np.round(np.degrees(quat.angle(quat.identity(), world_rotations(motion)[:, 1])), 6))
    [  0.  90. 180.]
    """
    return world_transforms(motion)[0]


def local_from_world(parents: ArrayLike, world_rotations: ArrayLike, world_positions: ArrayLike,
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Inverse of :func:`forward`: local rotations and translations from world ones.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> from mocapcli.core.kinematics import forward, local_from_world
    >>> parents = [-1, 0, 1]
    >>> local_rot = quat.from_axis_angle([[0, 0, 1], [1, 0, 0], [0, 1, 0]], [0.3, -0.5, 1.1])
    >>> local_pos = np.array([[0.5, 1.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    >>> back_rot, back_pos = local_from_world(parents, *forward(parents, local_rot, local_pos))
    >>> bool(np.allclose(back_rot, local_rot)), bool(np.allclose(back_pos, local_pos))
    (True, True)
    """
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
    the skeleton's :attr:`Rig.limbs <mocapcli.core.rig.Rig.limbs>`.

    Examples
    --------
    Feet, hands and head are found by name:

    >>> from mocapcli.core.kinematics import limb_chains
    >>> from mocapcli.core.skeleton import Skeleton
    >>> names = ("Hips", "Spine", "Head", "LeftArm", "LeftHand", "LeftUpLeg", "LeftLeg",
    ...          "LeftFoot", "LeftToeBase")
    >>> body = Skeleton(names, parents=[-1, 0, 1, 1, 3, 0, 5, 6, 7], offsets=np.zeros((9, 3)),
    ...                 channels=((),) * 9)
    >>> limbs = limb_chains(body)
    >>> [names[j] for j in limbs.feet], [names[j] for j in limbs.hands], names[limbs.head]
    (['LeftFoot'], ['LeftHand'], 'Head')
    >>> [names[j] for j in limbs.toes]
    ['LeftToeBase']
    """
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


#: Body mass when none is given, kg: it scales forces and torques, not the motion.
DEFAULT_MASS_KG = 70.0


def mass_model(skeleton: Skeleton, *, total_mass: float = DEFAULT_MASS_KG) -> MassModel:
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

    Examples
    --------
    A body with one leg: de Leva's classes (trunk 0.4346 of the body mass, head 0.0694,
    thigh 0.1416, shank 0.0433, foot 0.0137) renormalized to the classes it has, each
    shared by its bones in proportion to their lengths:

    >>> from mocapcli.core.kinematics import mass_model
    >>> from mocapcli.core.skeleton import Skeleton
    >>> body = Skeleton(
    ...     ("Hips", "Spine", "Head", "Head_End", "LeftUpLeg", "LeftLeg", "LeftFoot",
    ...      "LeftFoot_End"), parents=[-1, 0, 1, 2, 0, 4, 5, 6],
    ...     offsets=[[0, 0, 0], [0, 10, 0], [0, 50, 0], [0, 20, 0], [10, 0, 0],
    ...              [0, -45, 0], [0, -45, 0], [0, -5, 15]],
    ...     channels=((),) * 8, end_sites=[0, 0, 0, 1, 0, 0, 0, 1])
    >>> model = mass_model(body, total_mass=70.0)
    >>> model.method
    'de Leva 1996 (male), shared by bone length'
    >>> for p, d, c, kg in zip(model.proximal, model.distal, model.segment_class,
    ...                        model.masses()):
    ...     print(f"{body.names[p]:>9} -> {body.names[d]:<12} {c:<6} {kg:6.2f} kg")
     LeftFoot -> LeftFoot_End foot     1.36 kg
        Spine -> Head         head     4.94 kg
         Head -> Head_End     head     1.98 kg
      LeftLeg -> LeftFoot     shank    4.31 kg
    LeftUpLeg -> LeftLeg      thigh   14.11 kg
         Hips -> Spine        trunk   21.65 kg
         Hips -> LeftUpLeg    trunk   21.65 kg

    Without recognisable limbs, mass follows bone length:

    >>> rod = Skeleton(("a", "b", "c"), parents=[-1, 0, 1],
    ...                offsets=[[0, 0, 0], [1, 0, 0], [3, 0, 0]], channels=((), (), ()))
    >>> print(mass_model(rod).method, mass_model(rod).fraction)
    bone length [0.25 0.75]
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
        # Exactly rounded, so independent of the set's order (string hashes, hence
        # PYTHONHASHSEED): a plain sum in set order changed the mass fractions' last
        # digit from one run to the next.
        norm = math.fsum(weight_of.values())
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
    """(..., S, 3) centre of each mass segment from world joint positions (..., J, 3).

    Examples
    --------
    >>> from mocapcli.core.kinematics import mass_model, segment_centres
    >>> from mocapcli.core.skeleton import Skeleton
    >>> rod = Skeleton(("a", "b", "c"), parents=[-1, 0, 1],
    ...                offsets=[[0, 0, 0], [1, 0, 0], [3, 0, 0]], channels=((), (), ()))
    >>> positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    >>> print(segment_centres(positions, mass_model(rod)))        # the middle of each bone
    [[0.5 0.  0. ]
     [2.5 0.  0. ]]
    """
    world_pos = np.asarray(world_pos, dtype=np.float64)
    a = world_pos[..., model.proximal, :]
    b = world_pos[..., model.distal, :]
    return a + model.ratio[:, None] * (b - a)


def centre_of_mass(motion_or_positions: Motion | ArrayLike, model: MassModel | None = None,
                   ) -> NDArray[np.float64]:
    """(T, 3) whole-body centre of mass (file units) from a motion or world positions.

    With positions, ``model`` is required; with a motion, it defaults to
    ``mass_model(motion.skeleton)``.

    Examples
    --------
    A rod of two bones (1 and 3 units) weighs its bones by length; its centre of mass is
    ``0.25 * 0.5 + 0.75 * 2.5 = 2`` along it:

    >>> from mocapcli.core.kinematics import centre_of_mass, mass_model
    >>> from mocapcli.core.skeleton import Skeleton
    >>> rod = Skeleton(("a", "b", "c"), parents=[-1, 0, 1],
    ...                offsets=[[0, 0, 0], [1, 0, 0], [3, 0, 0]], channels=((), (), ()))
    >>> positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    >>> print(centre_of_mass(positions, mass_model(rod)))
    [2. 0. 0.]

    Given a :class:`~mocapcli.core.motion.Motion`, the positions come from forward
    kinematics and the model defaults to ``mass_model(motion.skeleton)``; one row per frame:

    >>> from mocapcli.core import quat
    >>> from mocapcli.core.motion import Motion
    >>> still = Motion(rod, quat.identity((1, 3)), rod.offsets[None], 1.0)
    >>> print(centre_of_mass(still))
    [[2. 0. 0.]]
    """
    if isinstance(motion_or_positions, Motion):
        model = model or mass_model(motion_or_positions.skeleton)
        pos = world_positions(motion_or_positions)
    else:
        if model is None:
            raise ValueError("a mass model is needed with raw positions")
        pos = np.asarray(motion_or_positions, dtype=np.float64)
    return np.einsum("...si,s->...i", segment_centres(pos, model), model.fraction)
