"""What the skeleton edits share: joints found by name (with close names suggested), and
a motion rebuilt on an edited joint tree with the channels its animation needs.

An edit computes each joint's local rotation and translation on every frame in the new
tree (from the world transforms, which it keeps). A BVH joint can only carry what its
channels say: a joint without rotation channels is at its rest orientation relative to
its parent, one without position channels at its rest offset. :func:`rebuild` adds the
channels an edit made necessary (a bone that now turns, an offset that now changes) and
nothing else, so an edit that needs none leaves the channel layout as it was.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.errors import MotionError

__all__ = ["find_joint", "rebuild", "STATIC_ROTATION_TOL", "STATIC_TRANSLATION_TOL",
           "POSITIONS", "DEFAULT_ORDER"]

#: A joint without rotation channels may turn this much (radians) and still get none:
#: the round-off of the few quaternion products an edit takes, far below anything a
#: BVH file's decimals can hold.
STATIC_ROTATION_TOL = 1e-12
#: A joint without position channels may move this much, as a fraction of the largest
#: rest offset, and still get none: the same round-off for translations.
STATIC_TRANSLATION_TOL = 1e-12
#: The position channels a joint gets when it needs them (BVH writes them first).
POSITIONS = ("Xposition", "Yposition", "Zposition")
#: Rotation order of a joint that needs rotation channels and has no order to inherit.
DEFAULT_ORDER = "ZXY"
#: How many close names an unknown name's message suggests.
_SUGGESTIONS = 3


def find_joint(skeleton: Skeleton, name: str, what: str) -> int:
    """The index of joint ``name``; an unknown name raises a
    :class:`~mocapcli.errors.MotionError` naming ``what`` (the option or edit) and the
    closest names of the skeleton.

    Examples
    --------
    >>> from mocapcli.ops.skeleton_edit.joints import find_joint
    >>> from mocapcli.samples import walk
    >>> find_joint(walk().skeleton, "LeftFoot", "remove")
    18
    >>> try:
    ...     find_joint(walk().skeleton, "LeftFot", "remove")
    ... except Exception as err:
    ...     print(err)
    remove: no joint 'LeftFot' (did you mean 'LeftFoot', 'LeftForeArm'?)
    """
    if skeleton.has_joint(name):
        return skeleton.joint_index(name)
    close = difflib.get_close_matches(name, skeleton.names, n=_SUGGESTIONS, cutoff=0.6)
    if not close:
        lowered = {n.lower(): n for n in skeleton.names}
        close = [lowered[n] for n in difflib.get_close_matches(
            name.lower(), list(lowered), n=_SUGGESTIONS, cutoff=0.5)]
    hint = (f" (did you mean {', '.join(repr(c) for c in close)}?)" if close
            else f"; this skeleton has {', '.join(skeleton.names[:8])}"
                 + (", ..." if skeleton.n_joints > 8 else ""))
    raise MotionError(f"{what}: no joint {name!r}{hint}")


def _rotation_channels(order: str) -> tuple[str, ...]:
    return tuple(f"{a}rotation" for a in order)


def rebuild(names: Sequence[str], parents: NDArray[np.intp], offsets: NDArray[np.float64],
            channels: Sequence[tuple[str, ...]], end_sites: NDArray[np.bool_],
            rotations: NDArray[np.float64], translations: NDArray[np.float64],
            frame_time: float, *, orders: Sequence[str] | None = None) -> Motion:
    """A motion on a new joint tree, with the channels its animation needs.

    Parameters
    ----------
    names, parents, offsets, channels, end_sites
        The new skeleton (as :class:`~mocapcli.core.skeleton.Skeleton` takes them);
        ``channels`` are the channels the joints keep from before.
    rotations : (T, J, 4) ndarray
        Local rotations in the new tree.
    translations : (T, J, 3) ndarray
        Local translations in the new tree.
    frame_time : float
    orders : sequence of str, optional
        For each joint, the rotation order to give it if it needs rotation channels it
        lacks (default :data:`DEFAULT_ORDER`).

    Returns
    -------
    Motion
        A joint that turns (more than :data:`STATIC_ROTATION_TOL`) gets rotation
        channels, one that moves off its offset (more than
        :data:`STATIC_TRANSLATION_TOL` of the largest offset) gets all three position
        channels; elsewhere the rotation is set to the identity and the translation to
        the offset exactly, as the file will read them back.
    """
    rot = np.array(rotations, dtype=np.float64)
    tr = np.array(translations, dtype=np.float64)
    offsets = np.array(offsets, dtype=np.float64)
    scale = max(float(np.abs(offsets).max()) if offsets.size else 0.0, 1e-300)
    out_channels: list[tuple[str, ...]] = []
    for j, given in enumerate(channels):
        own = tuple(given)
        if end_sites[j]:
            moved = np.abs(tr[:, j] - offsets[j]).max() if tr.shape[0] else 0.0
            if moved > STATIC_TRANSLATION_TOL * scale:
                raise MotionError(f"internal: End Site {names[j]!r} would move off its offset")
            out_channels.append(())
            continue
        has_rotation = any(c.lower().endswith("rotation") for c in own)
        if not has_rotation and rot.shape[0] and float(
                quat.angle(quat.identity(), rot[:, j]).max()) > STATIC_ROTATION_TOL:
            own = own + _rotation_channels(orders[j] if orders is not None and orders[j]
                                           else DEFAULT_ORDER)
        axes = {c.lower()[0] for c in own if c.lower().endswith("position")}
        missing = [a for a in range(3) if "xyz"[a] not in axes]
        if missing and tr.shape[0] and np.abs(tr[:, j, missing] - offsets[j, missing]).max() \
                > STATIC_TRANSLATION_TOL * scale:
            own = POSITIONS + tuple(c for c in own if not c.lower().endswith("position"))
        out_channels.append(own)
    sk = Skeleton(tuple(names), parents, offsets, tuple(out_channels), end_sites)
    fixed = ~sk.animated_translation
    tr = np.where(fixed[None], sk.offsets[None], tr)
    still = np.array([sk.rotation_order(j) == "" for j in range(sk.n_joints)])
    rot = np.where(still[None, :, None], quat.identity(), rot)
    rot = quat.unroll(quat.normalize(rot), axis=0)
    return Motion(sk, rot, tr, frame_time)
