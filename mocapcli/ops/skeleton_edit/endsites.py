"""``add-end-sites``: an End Site on every leaf joint that has none.

A leaf joint without an End Site has no bone of its own: viewers and importers draw
it as a point, or a stub of arbitrary length (Blender's BVH importer), and the tip of
a hand or head is unknown. The End Site added continues the bone that leads into the
leaf: along the leaf's rest offset (the direction from its parent, in the leaf's rest
frame; a zero offset takes the nearest ancestor bone with a length), ``length`` times
that bone's length (default :data:`DEFAULT_END_SITE_FRACTION`). It is named
``<joint>_End`` (with a number if the name is taken). Nothing moves.
"""

from __future__ import annotations

import numpy as np

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.ops.clean.result import Filtered
from mocapcli.ops.params import Operation, Param, motion_param

__all__ = ["add_end_sites", "DEFAULT_END_SITE_FRACTION", "OPERATIONS"]

#: An added End Site's length as a fraction of the bone leading into its joint: half a
#: bone, a hand's or a head's typical extent beyond its joint relative to the bone
#: before it.
DEFAULT_END_SITE_FRACTION = 0.5
#: The longest End Site, as a multiple of the bone leading into its joint.
MAX_END_SITE_FRACTION = 10.0


def _lead_bone(sk: Skeleton, j: int) -> np.ndarray | None:
    """The bone leading into ``j``: its rest offset, else the nearest ancestor's with a
    length (a zero-offset helper joint continues its parent's bone); None at the root."""
    while j > 0:
        if np.linalg.norm(sk.offsets[j]) > 0:
            return np.array(sk.offsets[j])
        j = int(sk.parents[j])
    return None


def add_end_sites(motion: Motion, length: float = DEFAULT_END_SITE_FRACTION) -> Filtered:
    """Add an End Site to every leaf joint without one (see the module docstring).

    Parameters
    ----------
    motion : Motion
    length : float
        The End Site's length as a fraction of the bone leading into its joint.

    Returns
    -------
    Filtered
        The motion with the End Sites; the report names them.

    Examples
    --------
    >>> from mocapcli.ops.skeleton_edit.endsites import add_end_sites
    >>> from mocapcli.ops.skeleton_edit.remove import remove_joints
    >>> from mocapcli.samples import walk
    >>> no_toes = remove_joints(walk(), ["LeftToeBase"]).motion   # LeftFoot is a leaf now
    >>> out = add_end_sites(no_toes)
    >>> out.report["added"]
    ['LeftFoot_End']
    >>> sk = out.motion.skeleton
    >>> foot, end = sk.joint_index("LeftFoot"), sk.joint_index("LeftFoot_End")
    >>> print(round(float(np.linalg.norm(sk.offsets[end]) / np.linalg.norm(sk.offsets[foot])), 6))
    0.5
    """
    sk = motion.skeleton
    taken = set(sk.names)
    names: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray] = []
    channels: list[tuple[str, ...]] = []
    ends: list[bool] = []
    source: list[int] = []           # the input joint of each output joint (-1: added)
    added: list[str] = []
    skipped: list[str] = []
    new_index: dict[int, int] = {}
    for j in range(sk.n_joints):
        new_index[j] = len(names)
        names.append(sk.names[j])
        parents.append(-1 if j == 0 else new_index[int(sk.parents[j])])
        offsets.append(sk.offsets[j])
        channels.append(sk.channels[j])
        ends.append(bool(sk.end_sites[j]))
        source.append(j)
        if sk.end_sites[j] or sk.children[j]:
            continue
        bone = _lead_bone(sk, j)
        if bone is None:
            skipped.append(sk.names[j])
            continue
        name, k = f"{sk.names[j]}_End", 2
        while name in taken:
            name, k = f"{sk.names[j]}_End{k}", k + 1
        taken.add(name)
        names.append(name)
        parents.append(new_index[j])
        offsets.append(bone * float(length))
        channels.append(())
        ends.append(True)
        source.append(-1)
        added.append(name)
    if not added:
        return Filtered(motion, {"added": [], "skipped": skipped})
    new_sk = Skeleton(tuple(names), np.array(parents, dtype=np.intp), np.array(offsets),
                      tuple(channels), np.array(ends))
    T = motion.n_frames
    rot = np.broadcast_to(quat.identity(), (T, len(names), 4)).copy()
    tr = np.broadcast_to(new_sk.offsets, (T, len(names), 3)).copy()
    old = [i for i, s in enumerate(source) if s >= 0]
    rot[:, old] = motion.rotations
    tr[:, old] = motion.translations
    return Filtered(Motion(new_sk, rot, tr, motion.frame_time),
                    {"added": added, "skipped": skipped, "length_fraction": float(length)})


OPERATIONS = (
    Operation("add-end-sites", add_end_sites, (
        motion_param(),
        Param("length", "float", DEFAULT_END_SITE_FRACTION, "length of each End Site as a "
              "fraction of the bone leading into its joint", minimum=0, open_minimum=True,
              maximum=MAX_END_SITE_FRACTION),),
        "Give every leaf joint without an End Site one, along the bone leading into it.",
        example="mocapcli add-end-sites fewer.bvh -o tips.bvh --length 0.5"),
)
