"""``reroot``: another joint becomes the root, the animation unchanged.

When it is well defined
-----------------------
Making joint ``X`` the root reverses the bones on the path from the old root
``a_0`` to ``X = a_n``: ``a_k`` then hangs from ``a_{k+1}``, at

    t'_{a_k} = -R_{a_{k+1}}^-1 o_{a_{k+1}}

in ``a_{k+1}``'s frame (``R`` the local rotation, ``o`` the rest offset of the joint
below). A BVH bone is a constant offset, so this is a skeleton only when each of
``a_1 .. a_n`` either keeps one local rotation through the whole clip (its bone is
rigid: a reference root's carrier, a fixed helper joint) or has no offset (it sits on
its parent). Then the reversed offsets are constants, every reversed joint's local
rotation ``R'_{a_k} = R_{a_{k+1}}^-1`` is constant too, and the new root takes ``X``'s
world rotation and position (six channels). Otherwise the bone from ``a_k`` to
``a_{k+1}`` turns, its reversed offset would change every frame, and the edit is
refused with that joint named: remove the turning joints first (``--remove``, which
keeps world positions), or reroot at a joint above them.

Every joint's world transform is unchanged; joints off the path keep their own local
transforms.
"""

from __future__ import annotations

import numpy as np

from mocapcli.core import quat
from mocapcli.core.kinematics import world_transforms
from mocapcli.core.motion import Motion
from mocapcli.errors import MotionError
from mocapcli.ops.clean.result import Filtered
from mocapcli.ops.params import Operation, Param, motion_param
from mocapcli.ops.skeleton_edit.joints import (
    POSITIONS,
    STATIC_ROTATION_TOL,
    STATIC_TRANSLATION_TOL,
    find_joint,
    rebuild,
)

__all__ = ["reroot", "OPERATIONS"]


def _depth_first(children: list[list[int]], root: int) -> list[int]:
    out, stack = [], [root]
    while stack:
        j = stack.pop()
        out.append(j)
        stack.extend(reversed(children[j]))
    return out


def reroot(motion: Motion, joint: str | None = None) -> Filtered:
    """Make ``joint`` the root where that is well defined (see the module docstring).

    Parameters
    ----------
    motion : Motion
    joint : str
        The new root (not an End Site).

    Returns
    -------
    Filtered
        The motion on the rerooted tree; the report names the reversed path.

    Examples
    --------
    A chain whose first bone never turns is rerooted at its second joint:

    >>> from mocapcli.core import quat
    >>> from mocapcli.core.kinematics import world_positions
    >>> from mocapcli.core.motion import Motion
    >>> from mocapcli.core.skeleton import Skeleton
    >>> from mocapcli.ops.skeleton_edit.reroot import reroot
    >>> rot6 = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    >>> sk = Skeleton(("base", "hips", "spine", "spine_End"), [-1, 0, 1, 2],
    ...               [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]],
    ...               (rot6, ("Zrotation", "Xrotation", "Yrotation"),
    ...                ("Zrotation", "Xrotation", "Yrotation"), ()), [0, 0, 0, 1])
    >>> rot = quat.identity((2, 4))
    >>> rot[:, 2] = quat.from_axis_angle([0, 0, 1], [0.1, 0.5])
    >>> clip = Motion.from_rotations(sk, rot, 1 / 30)
    >>> out = reroot(clip, "hips").motion
    >>> out.skeleton.names, out.skeleton.parents.tolist()
    (('hips', 'base', 'spine', 'spine_End'), [-1, 0, 0, 2])
    >>> keep = [sk.joint_index(n) for n in out.skeleton.names]
    >>> bool(np.abs(world_positions(out) - world_positions(clip)[:, keep]).max() < 1e-12)
    True
    """
    if joint is None:
        raise MotionError("reroot: name the joint to make the root")
    sk = motion.skeleton
    x = find_joint(sk, joint, "reroot")
    if sk.end_sites[x]:
        raise MotionError(f"reroot: {joint!r} is an End Site; the root must be a joint")
    if x == 0:
        return Filtered(motion, {"root": sk.names[0], "reversed": []})
    path = sk.chain(x)                     # a_0 (old root) ... a_n = x
    scale = max(float(np.abs(sk.offsets).max()), 1e-300)
    for a in path[1:]:
        moved = float(np.abs(motion.translations[:, a] - motion.translations[:1, a]).max())
        if moved > STATIC_TRANSLATION_TOL * scale:
            raise MotionError(f"reroot: {joint!r} is not a well-defined root: "
                              f"{sk.names[a]!r} moves on its parent (position channels), "
                              "so the bone reversed would not be a constant offset")
        if np.linalg.norm(sk.offsets[a]) <= STATIC_TRANSLATION_TOL * scale:
            continue
        turn = float(quat.angle(motion.rotations[:1, a], motion.rotations[:, a]).max())
        if turn > STATIC_ROTATION_TOL:
            fix = ("" if a == x else f"; remove {sk.names[a]!r} first (--remove keeps world "
                   "positions) or reroot above it")
            raise MotionError(
                f"reroot: {joint!r} is not a well-defined root: the bone from "
                f"{sk.names[sk.parents[a]]!r} to {sk.names[a]!r} turns during the clip "
                f"(by up to {np.degrees(turn):.3g} deg), so reversed it would not be a "
                f"constant offset{fix}")
    on_path = {a: k for k, a in enumerate(path)}
    new_parent = list(sk.parents)
    for k in range(len(path) - 1):
        new_parent[path[k]] = path[k + 1]
    new_parent[x] = -1
    children: list[list[int]] = [[] for _ in range(sk.n_joints)]
    for j in range(sk.n_joints):
        if new_parent[j] >= 0:
            children[new_parent[j]].append(j)
    order = _depth_first(children, x)
    index = {j: i for i, j in enumerate(order)}
    W, P = world_transforms(motion)
    T = motion.n_frames
    J = sk.n_joints
    rot = np.empty((T, J, 4))
    tr = np.empty((T, J, 3))
    offsets = np.empty((J, 3))
    channels = []
    for i, j in enumerate(order):
        if j == x:
            rot[:, i], tr[:, i], offsets[i] = W[:, x], P[:, x], P[0, x]
            channels.append(POSITIONS + tuple(c for c in sk.channels[x]
                                              if c.lower().endswith("rotation")))
        elif j in on_path:
            below = path[on_path[j] + 1]
            rot[:, i] = quat.inv(motion.rotations[:, below])
            tr[:, i] = quat.mul_vec(rot[:, i], -motion.translations[:, below])
            offsets[i] = tr[0, i]
            channels.append(tuple(c for c in sk.channels[j] if c.lower().endswith("rotation")))
        else:
            rot[:, i], tr[:, i], offsets[i] = (motion.rotations[:, j],
                                               motion.translations[:, j], sk.offsets[j])
            channels.append(sk.channels[j])
    parents = np.array([-1 if new_parent[j] < 0 else index[new_parent[j]] for j in order],
                       dtype=np.intp)
    out = rebuild([sk.names[j] for j in order], parents, offsets, channels,
                  sk.end_sites[order], rot, tr, motion.frame_time,
                  orders=[sk.rotation_order(j) for j in order])
    return Filtered(out, {"root": sk.names[x], "reversed": [sk.names[a] for a in path]})


OPERATIONS = (
    Operation("reroot", reroot, (
        motion_param(),
        Param("joint", "str", None, "the new root: a joint on a path from the root whose "
              "bones do not turn during the clip", metavar="JOINT"),),
        "Make another joint the root, keeping every joint's world transform (refused, with "
        "the reason, where a reversed bone would turn).",
        example="mocapcli reroot bandai.bvh -o hips_root.bvh --joint Hips"),
)
