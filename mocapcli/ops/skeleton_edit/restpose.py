"""``rest-pose``: another rest pose, the same animation.

Method
------
A new rest pose is given as local rotations ``Q`` (one per joint) that pose the old
rest skeleton in it; ``V`` are their world rotations (forward kinematics of ``Q``).
The skeleton is rebuilt with its joint frames aligned with the world in the new rest
pose (every joint's rest rotation the identity, as BVH files and Blender's importer
expect), and every frame is re-expressed on it:

    o'_j = V_p o_j,      t'_j = V_p t_j,      R'_j = V_p R_j V_j^-1

(``p`` the parent; the root's translation is unchanged). The world rotations become
``W'_j = W_j V_j^-1`` and the world positions are exactly those of the input: only
the rest pose and the local axes change. Because the new joint frames are the world's
axes in the new rest pose, this is also the bone-roll fix: a rig whose local axes
point anywhere (Bandai's bones along local +X) comes out with the same axes on every
joint. Joints without rotation channels keep ``Q_j = 1`` (they cannot carry a turn).

The new rest pose
-----------------
``tpose``
    Built from the skeleton by names and geometry (the humanoid rig of
    :mod:`mocapcli.core.rig`, posed by :func:`mocapcli.ops.retarget.stance.stance`):
    spine, neck and head up, arms straight out to the sides (horizontal), legs straight
    down, feet forward at the rest pose's own flat-foot pitch (20 degrees toe-down when
    the rest legs do not hang down), toes forward. The body faces +Z with its left
    towards +X when the up axis (``--up``, guessed from the rest pose by default) is Y,
    and faces -Y with its left towards +X when it is Z.
``FRAME``
    The clip's pose at that frame (0-based; negative counts from the end).
``like`` (the command line's ``--rest-pose FILE``)
    The rest pose of another file on the same skeleton (same joint names and tree):
    each joint is turned so its bones point as the file's do (the longest one exactly,
    the next one as close as a twist about it allows). Bone lengths stay this clip's.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.kinematics import forward
from mocapcli.core.motion import Motion
from mocapcli.core.rig import humanoid_rig
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError, SpecError
from mocapcli.ops.clean.result import Filtered
from mocapcli.ops.params import Operation, Param, motion_param, up_param
from mocapcli.ops.retarget.stance import foot_pitch, stance
from mocapcli.ops.skeleton_edit.joints import rebuild

__all__ = ["rest_pose", "re_rest", "tpose_rotations", "parse_rest_pose", "REST_WORDS",
           "OPERATIONS"]

#: The named rest poses; ``like`` takes the rest pose of the ``like`` skeleton.
REST_WORDS = ("tpose", "like")
#: Bones shorter than this fraction of the longest offset give no direction.
_SHORT = 1e-9

Array = NDArray[np.float64]


def parse_rest_pose(value: Any) -> str | int:
    """``tpose``, ``like`` or a frame number (an int, or its text).

    Examples
    --------
    >>> from mocapcli.ops.skeleton_edit.restpose import parse_rest_pose
    >>> parse_rest_pose("TPose"), parse_rest_pose("12"), parse_rest_pose(-1)
    ('tpose', 12, -1)
    """
    if isinstance(value, bool):
        raise SpecError(f"rest-pose: expected tpose, like or a frame number, got {value!r}")
    if isinstance(value, int):
        return value
    if isinstance(value, str):
        word = value.strip().lower().replace("-", "")
        if word in REST_WORDS:
            return word
        try:
            return int(value.strip())
        except ValueError:
            pass
    raise SpecError(f"rest-pose: expected tpose, like (with a file) or a frame number, "
                    f"got {value!r}")


def re_rest(motion: Motion, local_rest: Array) -> Motion:
    """The motion on the skeleton posed at ``local_rest`` (see the module docstring).

    Parameters
    ----------
    motion : Motion
    local_rest : (J, 4) ndarray
        The new rest pose as local rotations of the current skeleton.
    """
    sk = motion.skeleton
    Q = np.array(local_rest, dtype=np.float64)
    still = np.array([sk.rotation_order(j) == "" for j in range(sk.n_joints)])
    Q[still] = quat.identity()
    V, _ = forward(sk.parents, Q, sk.offsets)
    p = sk.parents[1:]
    offsets = sk.offsets.copy()
    offsets[1:] = quat.mul_vec(V[p], sk.offsets[1:])
    tr = motion.translations.copy()
    tr[:, 1:] = quat.mul_vec(V[None, p], motion.translations[:, 1:])
    rot = quat.mul_inv(motion.rotations, V[None])
    rot[:, 1:] = quat.mul(V[None, p], rot[:, 1:])
    return rebuild(sk.names, sk.parents, offsets, sk.channels, sk.end_sites, rot, tr,
                   motion.frame_time, orders=sk.rotation_orders)


def tpose_rotations(motion: Motion, up: str = "auto") -> Array:
    """Local rotations ``(J, 4)`` that pose ``motion``'s skeleton in the T-pose of the
    module docstring."""
    sk = motion.skeleton
    try:
        rig = humanoid_rig(sk)
    except MotionError as err:
        raise MotionError(f"rest-pose tpose: {err.message}") from None
    units = resolve_units(motion, "auto", up)
    W = stance(sk, rig, units.up, foot_pitch=foot_pitch(None, sk, rig, units))
    Q = W.copy()
    Q[1:] = quat.inv_mul(W[sk.parents[1:]], W[1:])
    return quat.normalize(Q)


def _turn(vecs: list[Array], dirs: list[Array]) -> Array:
    """Rotation taking ``vecs[0]`` onto the direction ``dirs[0]``, then twisting about
    it so ``vecs[1]`` (if any) comes as close to ``dirs[1]`` as it can."""
    q = quat.between(vecs[0], dirs[0])
    if len(vecs) > 1:
        axis = dirs[0] / np.linalg.norm(dirs[0])
        a = quat.mul_vec(q, vecs[1])
        a, b = a - (a @ axis) * axis, dirs[1] - (dirs[1] @ axis) * axis
        if np.linalg.norm(a) > _SHORT * np.linalg.norm(vecs[1]) and \
                np.linalg.norm(b) > _SHORT * np.linalg.norm(dirs[1]):
            angle = np.arctan2(np.cross(a, b) @ axis, a @ b)
            q = quat.mul(quat.from_axis_angle(axis, angle), q)
    return quat.normalize(q)


def like_rotations(sk: Skeleton, like: Skeleton) -> Array:
    """Local rotations ``(J, 4)`` that turn ``sk``'s bones to point as ``like``'s do at
    rest (the same joint names and tree)."""
    why = sk.differences(like)
    if why:
        first = why[0] if len(why[0]) <= 80 else why[0][:77].rsplit(",", 1)[0] + ", ..."
        raise MotionError(f"rest-pose: the rest file is on another skeleton ({first}); it "
                          "must have this clip's joint names and tree")
    scale = max(float(np.abs(sk.offsets).max()), 1e-300)
    W = quat.identity((sk.n_joints,))
    for j in range(sk.n_joints):
        base = W[sk.parents[j]] if j else quat.identity()
        kids = sorted((k for k in sk.children[j]
                       if np.linalg.norm(sk.offsets[k]) > _SHORT * scale
                       and np.linalg.norm(like.offsets[k]) > _SHORT * scale),
                      key=lambda k: -np.linalg.norm(sk.offsets[k]))
        W[j] = base
        if kids:
            vecs = [quat.mul_vec(base, sk.offsets[k]) for k in kids[:2]]
            dirs = [np.asarray(like.offsets[k], dtype=np.float64) for k in kids[:2]]
            W[j] = quat.mul(_turn(vecs, dirs), base)
    Q = W.copy()
    Q[1:] = quat.inv_mul(W[sk.parents[1:]], W[1:])
    return quat.normalize(Q)


def rest_pose(motion: Motion, pose: str | int | None = None, like: Skeleton | None = None,
              up: str = "auto") -> Filtered:
    """Give the skeleton another rest pose, keeping the animation (world positions).

    Parameters
    ----------
    motion : Motion
    pose : ``"tpose"``, ``"like"`` or int
        The new rest pose (module docstring); a frame number is 0-based, negative from
        the end.
    like : Skeleton, optional
        The skeleton whose rest pose ``"like"`` takes (same joints).
    up : str
        Up axis of the T-pose (``auto``: guessed from the rest pose).

    Returns
    -------
    Filtered
        The re-expressed motion; the report gives the pose and the largest turn of a
        joint's rest orientation.

    Examples
    --------
    >>> from mocapcli.core.kinematics import world_positions
    >>> from mocapcli.ops.skeleton_edit.restpose import rest_pose
    >>> from mocapcli.samples import walk
    >>> clip = walk()
    >>> out = rest_pose(clip, "tpose").motion
    >>> bool(np.abs(world_positions(out) - world_positions(clip)).max() < 1e-9)
    True
    >>> arm = out.skeleton.offsets[out.skeleton.joint_index("LeftForeArm")]
    >>> print(np.round(arm / np.linalg.norm(arm), 6) + 0.0)     # straight out to the left
    [1. 0. 0.]
    """
    sk = motion.skeleton
    if pose is None and like is not None:
        pose = "like"
    if pose is None:
        raise MotionError("rest-pose: give tpose, a frame number or a rest file")
    if pose == "tpose":
        Q = tpose_rotations(motion, up)
    elif pose == "like":
        if like is None:
            raise MotionError("rest-pose: 'like' needs the rest file (--rest-pose FILE)")
        Q = like_rotations(sk, like)
    elif isinstance(pose, (int, np.integer)) and not isinstance(pose, bool):
        n = motion.n_frames
        if not -n <= int(pose) < n:
            raise MotionError(f"rest-pose: frame {pose} is out of range 0..{n - 1}")
        Q = motion.rotations[int(pose)]
    else:
        raise MotionError(f"rest-pose: expected tpose, like or a frame number, got {pose!r}")
    out = re_rest(motion, Q)
    turned = np.degrees(quat.angle(quat.identity(), Q))
    return Filtered(out, {"pose": pose, "max_rest_turn_deg": float(turned.max()),
                          "joints_turned": int((turned > 1e-6).sum())})


OPERATIONS = (
    Operation("rest-pose", rest_pose, (
        motion_param(),
        Param("pose", "data", None, "the new rest pose: tpose (arms out, legs down, spine "
              "up, from the skeleton's names and geometry), a frame number of the clip, or "
              "like (the rest pose of --like FILE)", parse=parse_rest_pose,
              metavar="tpose|FRAME|like"),
        Param("like", "skeleton", None, "a BVH on the same skeleton whose rest pose to take"),
        up_param(of="the T-pose")),
        "Re-express the rotations on another rest pose (T-pose, a frame, another file's): "
        "the animation's world positions do not change; joint axes become the world's in "
        "the new rest pose (bone roll fixed).",
        example="mocapcli rest-pose bandai.bvh -o tpose.bvh --pose tpose\n"
                "mocapcli rest-pose walk.bvh -o rest30.bvh --pose 30"),
)
