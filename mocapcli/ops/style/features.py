"""Pose features for learned style models: a pose as a vector, and back.

A learned style (Grochow et al. 2004, SGPLVM; Brand & Hertzmann 2000, style machines) is
a distribution over pose vectors ``y``. Grochow's features are the joint angles with the
global placement left out, so that one model covers a walk wherever and whichever way it
goes. Here:

* every moving joint's **local rotation** as an exponential map about that joint's mean
  rotation, ``y_j = log(mean_j^-1 q_j) * 2`` (a rotation vector: close to linear near the
  mean, no gimbal lock, three numbers per joint), or as the 6-D representation (the first
  two columns of the rotation matrix, Zhou et al. 2019) with ``rotation="6d"``;
* the **body root's** rotation is taken in the heading frame: its world rotation with the
  facing yaw about the up axis removed (tilt and roll stay, yaw does not);
* the body root's **height** (up component of its world position); its ground position
  (the other two) is left out;
* optionally **velocities**: the frame-to-frame differences of all the above per second.

Joints whose rotation never moves (within ``STILL_JOINT_RAD``) are left out; their rotation
comes back from the pose the decoder is given. Each dimension is then **scaled**:
``y = (raw - centre) * scale`` with ``scale = 1 / std`` per dimension (``scaling="dimension"``,
the "scaled" of SGPLVM starts here) or one scale per joint (``scaling="joint"``, which keeps
a joint's three rotation-vector components commensurate).

:class:`FeatureLayout` records all of it (which joints, means, scales, names) as plain
arrays (:meth:`FeatureLayout.to_arrays`, :meth:`FeatureLayout.from_arrays`) so that a model
file carries its layout and can check it is applied to the skeleton it was learned on.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core import quat
from mocapcli.core.heading import heading_frame_from_positions, yaw_rotation
from mocapcli.core.kinematics import world_transforms
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import UP_AXES
from mocapcli.errors import MotionError

__all__ = ["FeatureLayout", "fit_layout", "ROTATION_KINDS", "SCALINGS", "STILL_JOINT_RAD",
           "MIN_STD", "SkeletonMismatch"]

Array = NDArray[np.float64]

#: Ways to write a rotation as features.
ROTATION_KINDS = ("expmap", "6d")
#: Ways to scale the features.
SCALINGS = ("dimension", "joint")
#: A joint whose rotation stays within this angle (radians) of its mean in every frame is
#: not a feature: half a degree is below what mocap noise or an eye resolves, and a
#: near-constant dimension would get an enormous 1/std scale.
STILL_JOINT_RAD = np.radians(0.5)
#: Floor of a dimension's standard deviation before it becomes a scale (feature units:
#: radians, file length units for the height, per second for velocities), so that an
#: almost constant dimension does not dominate.
MIN_STD = 1e-3


class SkeletonMismatch(MotionError):
    """A model is applied to a motion on another skeleton."""


@dataclass(frozen=True, eq=False)
class FeatureLayout:
    """How a pose becomes a feature vector (all arrays, so it can be saved).

    Attributes
    ----------
    joint_names : tuple of str
        Every joint name of the skeleton the layout was fitted on (the skeleton check).
    joints : (F,) int ndarray
        Skeleton indices of the joints whose rotations are features.
    mean_rotations : (F, 4) ndarray
        Each feature joint's mean local rotation (the body root's: heading-frame rotation).
    body_root : int
        The body root joint (its rotation is in the heading frame, its height a feature).
    up : str
        Up axis (``"y"`` or ``"z"``).
    rotation : str
        ``"expmap"`` (3 per joint) or ``"6d"`` (6 per joint).
    velocities : bool
        Whether frame-to-frame velocities follow the pose features.
    centre, scale : (D,) ndarray
        ``y = (raw - centre) * scale``.
    names : tuple of str
        One name per dimension (``Hips.r0``, ``Hips.height``, ``d/dt Hips.r0``...).
    """

    joint_names: tuple[str, ...]
    joints: NDArray[np.intp]
    mean_rotations: Array
    body_root: int
    up: str
    rotation: str
    velocities: bool
    centre: Array
    scale: Array
    names: tuple[str, ...]

    # ------------------------------------------------------------- sizes
    @property
    def per_joint(self) -> int:
        return 3 if self.rotation == "expmap" else 6

    @property
    def pose_dim(self) -> int:
        """Dimensions of the pose part (rotations and height), without velocities."""
        return self.per_joint * len(self.joints) + 1

    @property
    def dim(self) -> int:
        """D, the feature dimension."""
        return self.pose_dim * (2 if self.velocities else 1)

    # ------------------------------------------------------------- checks
    def check_skeleton(self, skeleton: Skeleton, what: str = "the model") -> None:
        """Raise :class:`SkeletonMismatch` unless ``skeleton`` has the fitted joint names."""
        if tuple(skeleton.names) != self.joint_names:
            raise SkeletonMismatch(
                f"{what} was learned on another skeleton ({len(self.joint_names)} joints, "
                f"root {self.joint_names[0]!r}) than this clip's ({skeleton.n_joints} joints, "
                f"root {skeleton.names[0]!r}); retarget the clip first (mocapcli retarget-ik)")

    # ------------------------------------------------------------- forward map
    def raw_pose(self, rotations: ArrayLike, body_world_rotation: ArrayLike,
                 height: ArrayLike, yaw: ArrayLike) -> Array:
        """Unscaled pose features from a pose's parts.

        Parameters
        ----------
        rotations : (..., J, 4) ndarray
            Local joint rotations.
        body_world_rotation : (..., 4) ndarray
            World rotation of the body root.
        height : (...) ndarray
            Up component of the body root's world position.
        yaw : (...) ndarray
            Facing angle (radians) to take out of the body root's rotation.

        Returns
        -------
        (..., pose_dim) ndarray
        """
        rot = np.array(rotations, dtype=np.float64)[..., self.joints, :]
        b = int(np.flatnonzero(self.joints == self.body_root)[0]) \
            if self.body_root in self.joints else None
        if b is not None:
            rot[..., b, :] = quat.inv_mul(yaw_rotation(yaw, self.up), body_world_rotation)
        rel = quat.inv_mul(self.mean_rotations, rot)
        if self.rotation == "expmap":
            f = quat.to_rotvec(rel)
        else:
            f = quat.to_matrix(rel)[..., :, :2].swapaxes(-1, -2).reshape(rel.shape[:-1] + (6,))
        f = f.reshape(f.shape[:-2] + (-1,))
        return np.concatenate([f, np.asarray(height, dtype=np.float64)[..., None]], axis=-1)

    def raw(self, motion: Motion) -> Array:
        """(T, D) unscaled features of every frame of ``motion``."""
        self.check_skeleton(motion.skeleton, "the feature layout")
        parts = _pose_parts(motion, self.up)
        pose = self.raw_pose(motion.rotations, *parts)
        if not self.velocities:
            return pose
        return np.concatenate([pose, _velocity(pose, motion.frame_time)], axis=-1)

    def encode(self, motion: Motion) -> Array:
        """(T, D) scaled features ``(raw - centre) * scale``."""
        return (self.raw(motion) - self.centre) * self.scale

    def scaled(self, raw: ArrayLike) -> Array:
        return (np.asarray(raw, dtype=np.float64) - self.centre[:np.shape(raw)[-1]]) \
            * self.scale[:np.shape(raw)[-1]]

    def unscaled(self, y: ArrayLike) -> Array:
        y = np.asarray(y, dtype=np.float64)
        return y / self.scale[:y.shape[-1]] + self.centre[:y.shape[-1]]

    # ------------------------------------------------------------- inverse map
    def pose_rotations(self, y: ArrayLike) -> tuple[Array, Array]:
        """Feature joints' rotations and the height from scaled features.

        Parameters
        ----------
        y : (..., D) or (..., pose_dim) ndarray
            Scaled features; velocities, if present, are ignored.

        Returns
        -------
        rotations : (..., F, 4) ndarray
            Local rotations of ``joints`` (the body root's in the heading frame).
        height : (...) ndarray
        """
        raw = self.unscaled(np.asarray(y, dtype=np.float64)[..., :self.pose_dim])
        f = raw[..., :-1].reshape(raw.shape[:-1] + (len(self.joints), self.per_joint))
        if self.rotation == "expmap":
            rel = quat.from_rotvec(f)
        else:
            rel = quat.from_matrix(_gram_schmidt(f[..., :3], f[..., 3:]))
        return quat.mul(self.mean_rotations, rel), raw[..., -1]

    def decode(self, y: ArrayLike, like: Motion) -> Motion:
        """The motion whose features are ``y``, placed where ``like`` is.

        Parameters
        ----------
        y : (T, D) ndarray
            Scaled features.
        like : Motion
            T frames on the layout's skeleton: joints that are not features keep its
            rotations; the body root keeps its facing yaw and ground position.

        Returns
        -------
        Motion
        """
        self.check_skeleton(like.skeleton, "the feature layout")
        y = np.asarray(y, dtype=np.float64)
        if y.shape[0] != like.n_frames:
            raise MotionError(f"decode: {y.shape[0]} feature rows for {like.n_frames} frames")
        feat_rot, height = self.pose_rotations(y)
        body_world, body_height, yaw = _pose_parts(like, self.up)
        rot = np.array(like.rotations)
        rot[:, self.joints] = feat_rot
        br = self.body_root
        if br in self.joints:
            b = int(np.flatnonzero(self.joints == br)[0])
            parent_world = quat.mul_inv(body_world, like.rotations[:, br])
            world = quat.mul(yaw_rotation(yaw, self.up), feat_rot[:, b])
            rot[:, br] = quat.inv_mul(parent_world, world)
        tr = np.array(like.translations)
        sk = like.skeleton
        up = UP_AXES[self.up]
        if sk.animated_translation[br, up]:
            # Height is a world quantity; the body root's parent is fixed in practice
            # (a reference root at the origin), so the change carries over one to one.
            tr[:, br, up] += height - body_height
        return Motion(sk, quat.normalize(rot), tr, like.frame_time)

    # ------------------------------------------------------------- saving
    def to_arrays(self, prefix: str = "layout_") -> dict[str, np.ndarray]:
        """The layout as named plain arrays (no pickles), for an ``.npz`` model file."""
        return {
            prefix + "joint_names": np.array(self.joint_names, dtype=str),
            prefix + "joints": np.asarray(self.joints, dtype=np.int64),
            prefix + "mean_rotations": self.mean_rotations,
            prefix + "body_root": np.array(self.body_root, dtype=np.int64),
            prefix + "up": np.array(self.up),
            prefix + "rotation": np.array(self.rotation),
            prefix + "velocities": np.array(self.velocities),
            prefix + "centre": self.centre,
            prefix + "scale": self.scale,
            prefix + "names": np.array(self.names, dtype=str),
        }

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray],
                    prefix: str = "layout_") -> FeatureLayout:
        """Inverse of :meth:`to_arrays` (``arrays`` may be an open ``NpzFile``)."""
        a = {k[len(prefix):]: arrays[k] for k in arrays if k.startswith(prefix)}
        return cls(joint_names=tuple(str(s) for s in a["joint_names"]),
                   joints=np.asarray(a["joints"], dtype=np.intp),
                   mean_rotations=np.asarray(a["mean_rotations"], dtype=np.float64),
                   body_root=int(a["body_root"]), up=str(a["up"]),
                   rotation=str(a["rotation"]), velocities=bool(a["velocities"]),
                   centre=np.asarray(a["centre"], dtype=np.float64),
                   scale=np.asarray(a["scale"], dtype=np.float64),
                   names=tuple(str(s) for s in a["names"]))

    def describe(self) -> dict:
        """A JSON-ready summary (``style info``)."""
        return {"dim": self.dim, "rotation": self.rotation, "velocities": self.velocities,
                "up": self.up, "joints": [self.joint_names[j] for j in self.joints],
                "body_root": self.joint_names[self.body_root],
                "skeleton_joints": len(self.joint_names)}


def _gram_schmidt(a: Array, b: Array) -> Array:
    """Rotation matrices (..., 3, 3) whose first two columns are ``a, b`` made orthonormal."""
    x = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - np.sum(x * b, axis=-1, keepdims=True) * x
    y = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def _velocity(pose: Array, frame_time: float) -> Array:
    """Per-second differences; the first frame repeats the second's."""
    v = np.zeros_like(pose)
    if len(pose) > 1:
        v[1:] = np.diff(pose, axis=0) / frame_time
        v[0] = v[1]
    return v


def _pose_parts(motion: Motion, up: str) -> tuple[Array, Array, Array]:
    """Body-root world rotation (T, 4), height (T,) and facing yaw (T,)."""
    sk = motion.skeleton
    GR, GP = world_transforms(motion)
    br = sk.body_root
    frame = heading_frame_from_positions(GP, sk, up, origin_joint=br)
    return GR[:, br], GP[:, br, UP_AXES[up]], frame.yaw


def fit_layout(motions: Sequence[Motion], *, up: str = "y", rotation: str = "expmap",
               velocities: bool = False, scaling: str = "dimension") -> FeatureLayout:
    """Choose the feature joints, means and scales from training clips.

    Parameters
    ----------
    motions : sequence of Motion
        Training clips on one skeleton.
    up : str
        Up axis.
    rotation : {"expmap", "6d"}
    velocities : bool
    scaling : {"dimension", "joint"}

    Returns
    -------
    FeatureLayout

    Examples
    --------
    >>> from mocapcli.samples import load_sample          # doctest: +SKIP
    >>> layout = fit_layout([load_sample("walk")])       # doctest: +SKIP
    >>> y = layout.encode(walk); back = layout.decode(y, like=walk)  # doctest: +SKIP
    """
    if not motions:
        raise MotionError("no clips to learn features from")
    if rotation not in ROTATION_KINDS:
        raise MotionError(f"rotation must be one of {', '.join(ROTATION_KINDS)}, got {rotation!r}")
    if scaling not in SCALINGS:
        raise MotionError(f"scaling must be one of {', '.join(SCALINGS)}, got {scaling!r}")
    sk = motions[0].skeleton
    for m in motions[1:]:
        if tuple(m.skeleton.names) != tuple(sk.names):
            raise SkeletonMismatch("the training clips are on different skeletons; retarget "
                                   "them to one first (mocapcli retarget-ik)")
    br = sk.body_root
    rots, parts = [], []
    for m in motions:
        body_world, height, yaw = _pose_parts(m, up)
        r = np.array(m.rotations)
        r[:, br] = quat.inv_mul(yaw_rotation(yaw, up), body_world)
        rots.append(r)
        parts.append(height)
    allrot = np.concatenate(rots)
    mean = quat.average(allrot, axis=0)                                   # (J, 4)
    spread = quat.angle(allrot, mean[None]).max(axis=0)                   # (J,)
    has_rot = np.array([any(c.lower().endswith("rotation") for c in sk.channels[j])
                        for j in range(sk.n_joints)])
    joints = np.flatnonzero(has_rot & ((spread > STILL_JOINT_RAD) | (np.arange(sk.n_joints) == br)))
    per = 3 if rotation == "expmap" else 6
    names = [f"{sk.names[j]}.r{i}" for j in joints for i in range(per)] + [f"{sk.names[br]}.height"]
    proto = FeatureLayout(tuple(sk.names), joints, mean[joints], br, up, rotation, velocities,
                          np.zeros(len(names) * (2 if velocities else 1)),
                          np.ones(len(names) * (2 if velocities else 1)),
                          tuple(names + ([f"d/dt {n}" for n in names] if velocities else [])))
    raw = np.concatenate([proto.raw(m) for m in motions])
    centre = raw.mean(axis=0)
    std = raw.std(axis=0)
    if scaling == "joint":
        groups = np.repeat(np.arange(len(joints) + 1), [per] * len(joints) + [1])
        if velocities:
            groups = np.concatenate([groups, groups + len(joints) + 1])
        pooled = np.sqrt(np.bincount(groups, std ** 2) / np.bincount(groups))
        std = pooled[groups]
    scale = 1.0 / np.maximum(std, MIN_STD)
    return FeatureLayout(proto.joint_names, joints, proto.mean_rotations, br, up, rotation,
                         velocities, centre, scale, proto.names)
