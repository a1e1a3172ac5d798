"""Joint naming conventions: which side a name says, and its counterpart's name.

The skeleton-level pairs (:func:`mirror_pairs`) are the rig's
(:class:`mocapcli.core.rig.Rig`), which builds on these rules.
"""

from __future__ import annotations

import re

from mocapcli.core.skeleton import Skeleton

__all__ = ["mirror_pairs", "swap_side", "side_of"]

# (left pattern, left text, right pattern, right text): one naming style each.
_SIDE_STYLES = [
    (r"Left", "Left", r"Right", "Right"),
    (r"left", "left", r"right", "right"),
    (r"LEFT", "LEFT", r"RIGHT", "RIGHT"),
    (r"(?<![A-Za-z])L(?=[A-Z_])", "L", r"(?<![A-Za-z])R(?=[A-Z_])", "R"),  # LHipJoint, L_Thigh
    (r"(?<![A-Za-z])l(?=[A-Z])", "l", r"(?<![A-Za-z])r(?=[A-Z])", "r"),    # lThigh (Daz)
    (r"(?<=[_.\s])L(?=$|[_.\s])", "L", r"(?<=[_.\s])R(?=$|[_.\s])", "R"),  # Hand_L, Hand.L
    (r"(?<=[_.\s])l(?=$|[_.\s])", "l", r"(?<=[_.\s])r(?=$|[_.\s])", "r"),
]


def swap_side(name: str) -> str | None:
    for lpat, ltxt, rpat, rtxt in _SIDE_STYLES:
        if re.search(lpat, name):
            return re.sub(lpat, rtxt, name, count=1)
        if re.search(rpat, name):
            return re.sub(rpat, ltxt, name, count=1)
    return None


def mirror_pairs(skeleton: Skeleton) -> list[int]:
    """For each joint, the index of its left/right counterpart (itself if unpaired): the
    skeleton's :attr:`Rig.mirror <mocapcli.core.rig.Rig.mirror>`, paired by these
    naming styles or a bare l/r first or last letter ("lhand"/"rhand")."""
    # The rig builds on the naming rules here, so it is imported when first needed.
    from mocapcli.core.rig import Rig

    return list(Rig.from_skeleton(skeleton).mirror)


def side_of(name: str) -> str | None:
    """``"left"``, ``"right"`` or None, from the naming styles above."""
    for lpat, _, rpat, _ in _SIDE_STYLES:
        if re.search(lpat, name):
            return "left"
        if re.search(rpat, name):
            return "right"
    low = name.lower()
    if low[:1] in "lr" and len(low) > 1 and not low[1].isalpha():
        return "left" if low[0] == "l" else "right"
    return None
