"""``remove-joints`` and ``keep-joints``: fewer joints, the same world positions.

Method
------
Each removed joint is collapsed into its parent: a kept joint hangs from its nearest
kept ancestor, and its local transform there is read off the world transforms of the
clip, which are kept,

    R'_k = W_a^-1 W_k,        t'_k = W_a^-1 (p_k - p_a)

(``W``, ``p``: world rotation and position, ``a`` the kept ancestor). The removed
joints' rotations and offsets are so baked into their children's. Where the removed
joints turn during the clip, ``t'_k`` changes from frame to frame and ``k`` gets
position channels (the rest offset is then the chain's offsets at rest); where they do
not, ``t'_k`` is one constant and becomes ``k``'s offset, with no new channel. A kept
joint without rotation channels gets them if a removed ancestor turned it. End Sites
of removed joints go with them; the root cannot be removed.

The world position and rotation of every kept joint are those of the input up to
round-off (:mod:`.joints`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mocapcli.core import quat
from mocapcli.core.kinematics import world_transforms
from mocapcli.core.motion import Motion
from mocapcli.core.values import parse_names
from mocapcli.errors import MotionError
from mocapcli.ops.clean.result import Filtered
from mocapcli.ops.params import Operation, Param, motion_param
from mocapcli.ops.skeleton_edit.joints import STATIC_TRANSLATION_TOL, find_joint, rebuild

__all__ = ["remove_joints", "keep_joints", "collapse", "OPERATIONS"]


def collapse(motion: Motion, removed: set[int], what: str) -> Filtered:
    """Remove the joints ``removed`` (indices), collapsing each into its parent.

    Parameters
    ----------
    motion : Motion
    removed : set of int
        Joints to remove (End Sites below them go too). Not the root.
    what : str
        The edit's name, for messages.

    Returns
    -------
    Filtered
        The motion on the smaller tree; the report names the removed joints and those
        that gained channels.
    """
    sk = motion.skeleton
    if 0 in removed:
        raise MotionError(f"{what}: cannot remove the root {sk.names[0]!r} (use --reroot to "
                          "change the root first)")
    gone = np.zeros(sk.n_joints, dtype=bool)
    gone[list(removed)] = True
    for j in range(1, sk.n_joints):
        # An End Site of a removed joint cannot follow it: it has no channels.
        gone[j] |= bool(sk.end_sites[j] and gone[sk.parents[j]])
    kept = np.flatnonzero(~gone)
    new_index = {int(j): i for i, j in enumerate(kept)}
    anchor = np.full(sk.n_joints, -1)      # nearest kept ancestor
    order_from = [""] * sk.n_joints        # rotation order of the nearest removed ancestor
    for j in range(1, sk.n_joints):
        p = int(sk.parents[j])
        anchor[j] = p if not gone[p] else anchor[p]
        order_from[j] = (sk.rotation_order(p) or order_from[p]) if gone[p] else ""
    W, P = world_transforms(motion)
    T = motion.n_frames
    parents = np.array([-1] + [new_index[int(anchor[j])] for j in kept[1:]], dtype=np.intp)
    rot = np.empty((T, len(kept), 4))
    tr = np.empty((T, len(kept), 3))
    offsets = np.empty((len(kept), 3))
    rot[:, 0], tr[:, 0], offsets[0] = motion.rotations[:, 0], motion.translations[:, 0], \
        sk.offsets[0]
    scale = max(float(np.abs(sk.offsets).max()), 1e-300)
    for i, j in enumerate(kept[1:], start=1):
        a = int(anchor[j])
        if a == sk.parents[j]:
            # Its parent stays: its own channels, exactly.
            rot[:, i], tr[:, i], offsets[i] = (motion.rotations[:, j],
                                               motion.translations[:, j], sk.offsets[j])
            continue
        rot[:, i] = quat.inv_mul(W[:, a], W[:, j])
        tr[:, i] = quat.mul_vec(quat.inv(W[:, a]), P[:, j] - P[:, a])
        if T and np.abs(tr[:, i] - tr[:1, i]).max() <= STATIC_TRANSLATION_TOL * scale:
            offsets[i] = tr[0, i]          # the removed joints never turn: one offset
        else:
            offsets[i] = sum((sk.offsets[c] for c in sk.chain(j, to=a)[1:]), np.zeros(3))
    out = rebuild([sk.names[j] for j in kept], parents, offsets,
                  [sk.channels[j] for j in kept], sk.end_sites[kept], rot, tr,
                  motion.frame_time,
                  orders=[sk.rotation_order(int(j)) or order_from[j] for j in kept])
    gained_pos = [out.skeleton.names[i] for i in range(len(kept))
                  if out.skeleton.position_axes(i) != sk.position_axes(int(kept[i]))]
    gained_rot = [out.skeleton.names[i] for i in range(len(kept))
                  if out.skeleton.rotation_order(i) and not sk.rotation_order(int(kept[i]))]
    return Filtered(out, {"removed": [sk.names[j] for j in np.flatnonzero(gone)],
                          "joints": out.n_joints,
                          "position_channels_added": gained_pos,
                          "rotation_channels_added": gained_rot})


def remove_joints(motion: Motion, joints: Sequence[str] | None = None) -> Filtered:
    """Remove ``joints``, each collapsed into its parent, keeping every other joint's
    world transform (see the module docstring).

    Parameters
    ----------
    motion : Motion
    joints : sequence of str
        Names of the joints to remove (not the root).

    Examples
    --------
    >>> from mocapcli.core.kinematics import world_positions
    >>> from mocapcli.ops.skeleton_edit.remove import remove_joints
    >>> from mocapcli.samples import walk
    >>> clip = walk()
    >>> out = remove_joints(clip, ["Spine", "LeftToeBase"])
    >>> out.report["removed"]
    ['Spine', 'LeftToeBase', 'LeftToeBase_End']
    >>> keep = [clip.skeleton.joint_index(n) for n in out.motion.skeleton.names]
    >>> bool(np.abs(world_positions(out.motion) - world_positions(clip)[:, keep]).max() < 1e-9)
    True
    """
    if not joints:
        raise MotionError("remove: name at least one joint")
    sk = motion.skeleton
    return collapse(motion, {find_joint(sk, name, "remove") for name in joints}, "remove")


def keep_joints(motion: Motion, joints: Sequence[str] | None = None) -> Filtered:
    """Keep only ``joints`` (and their End Sites), removing every other one as
    :func:`remove_joints` does. The root must be among them.

    Examples
    --------
    >>> from mocapcli.ops.skeleton_edit.remove import keep_joints
    >>> from mocapcli.samples import walk
    >>> keep_joints(walk(), ["Hips", "Chest", "Head"]).motion.skeleton.names
    ('Hips', 'Chest', 'Head', 'Head_End')
    """
    if not joints:
        raise MotionError("keep-only: name at least one joint")
    sk = motion.skeleton
    keep = {find_joint(sk, name, "keep-only") for name in joints}
    if 0 not in keep:
        raise MotionError(f"keep-only: the root {sk.names[0]!r} must be kept (removing the "
                          "root is not possible)")
    removed = {j for j in range(sk.n_joints) if j not in keep
               and not (sk.end_sites[j] and int(sk.parents[j]) in keep)}
    return collapse(motion, removed, "keep-only")


def _names(value):
    return parse_names(value, what="joints")


OPERATIONS = (
    Operation("remove-joints", remove_joints, (
        motion_param(),
        Param("joints", "data", None, "joints to remove, each collapsed into its parent "
              "(repeat the option or separate by commas)", parse=_names, multiple=True,
              metavar="JOINT")),
        "Remove joints, collapsing each into its parent so that every kept joint's world "
        "position is unchanged (position channels added where the removed joints turned).",
        example="mocapcli remove-joints 12_01.bvh -o fewer.bvh --joints LHipJoint,RHipJoint"),
    Operation("keep-joints", keep_joints, (
        motion_param(),
        Param("joints", "data", None, "the joints to keep (the root among them; their End "
              "Sites stay)", parse=_names, multiple=True, metavar="A,B,..."),),
        "Keep only the listed joints, collapsing the others into their parents (world "
        "positions of kept joints unchanged).",
        example="mocapcli keep-joints 12_01.bvh -o body.bvh --joints Hips,Spine,Head"),
)
