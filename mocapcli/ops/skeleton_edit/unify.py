"""``unify``: a clip put on a reference skeleton, so a dataset shares one.

A dataset recorded on several rigs (Bandai's and CMU's), or on one rig with each
take's own bone lengths, has as many skeletons as takes, and whatever needs one
skeleton (``graph build``, blending, training data) refuses it. ``unify`` puts a clip
on the reference's skeleton: its joint names and tree, rest pose (offsets), channel
layout and frame time. The reference is the first clip of the dataset unless one is
given (``mocapcli skeleton --unify FOLDER [--like S.bvh]``).

Method
------
A clip already on the reference's skeleton (the same names, tree, channels, offsets and
frame time) is returned as it is. Any other is retargeted onto the reference with
:func:`mocapcli.ops.retarget.retarget`, which is the reuse this edit is made of:

* joints are matched by the humanoid rig tables and naming rules of
  :mod:`mocapcli.core.rig` and :mod:`mocapcli.core.naming` where names differ, and by
  identical names otherwise (:mod:`mocapcli.ops.retarget.correspondence`), or by a
  given ``joint_map``;
* world bone orientations are carried over relative to one canonical T-pose of both
  rigs (:mod:`mocapcli.ops.retarget.stance`), so differing rest poses and local axes
  do not matter, and the clip is resampled (slerp) to the reference's frame time;
* the root path is scaled by the leg-length ratio and, with ``contacts`` (the
  default), the detected foot plants are held on the ground by IK.

Reference joints without a counterpart in the clip keep the reference's rest pose
relative to their parent; the report names them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from mocapcli.core.motion import Motion
from mocapcli.core.values import parse_joint_map
from mocapcli.errors import MotionError, SpecError
from mocapcli.ops.clean.result import Filtered
from mocapcli.ops.params import Operation, Param, motion_param, units_param, up_param
from mocapcli.ops.retarget import MATCH_MODES, retarget

__all__ = ["unify", "on_skeleton", "OPERATIONS"]


def on_skeleton(motion: Motion, like: Motion) -> bool:
    """Whether ``motion`` is already on ``like``'s skeleton and frame time, exactly."""
    a, b = motion.skeleton, like.skeleton
    return (a.same_topology(b) and a.channels == b.channels
            and np.array_equal(a.offsets, b.offsets) and np.array_equal(a.end_sites, b.end_sites)
            and motion.frame_time == like.frame_time)


def unify(motion: Motion, like: Motion | None = None,
          joint_map: Mapping[str, str | None] | str = "auto", contacts: bool = True,
          units: str | float = "auto", up: str = "auto") -> Filtered:
    """Put ``motion`` on ``like``'s skeleton and frame time (see the module docstring).

    Parameters
    ----------
    motion : Motion
    like : Motion
        The reference clip (its skeleton and frame time).
    joint_map : mapping or {"auto", "heuristic", "names"}
        The correspondence, as :func:`mocapcli.ops.retarget.retarget` takes it.
    contacts : bool
        Hold the detected foot plants on the ground (IK).
    units, up : as in :func:`mocapcli.core.units.resolve_units`, of ``motion``

    Returns
    -------
    Filtered
        The motion on the reference skeleton; the report says whether it was
        retargeted and which reference joints nothing drives.

    Examples
    --------
    >>> from mocapcli.ops.skeleton_edit.unify import unify
    >>> from mocapcli.samples import target_tall, walk
    >>> tall = target_tall()
    >>> out = unify(walk(), tall, contacts=False)
    >>> out.motion.skeleton.names == tall.skeleton.names, out.report["retargeted"]
    (True, True)
    >>> unify(tall, tall).report["retargeted"]
    False
    """
    if like is None:
        raise MotionError("unify: give the reference clip (--like S.bvh)")
    if on_skeleton(motion, like):
        return Filtered(motion, {"retargeted": False, "unmapped_reference": [],
                                 "frames": motion.n_frames})
    result = retarget(motion, like, joint_map=joint_map, contacts=contacts, units=units, up=up)
    out = result.motion
    if not out.skeleton.same_topology(like.skeleton) or out.skeleton.channels != \
            like.skeleton.channels:
        raise MotionError("internal: unify's retarget left the reference skeleton")
    # The retarget keeps the target's skeleton object; the exact same offsets are what
    # a motion graph compares.
    rep = result.report
    return Filtered(Motion(like.skeleton, out.rotations, out.translations, like.frame_time),
                    {"retargeted": True, "rigs": rep.get("rigs"),
                     "mapped_joints": rep.get("mapped_joints"),
                     "unmapped_reference": list(rep.get("unmapped_target", [])),
                     "frames": out.n_frames, "resampled": bool(rep.get("resampled"))})


def _correspondence(value: Any) -> str | dict[str, str | None]:
    """``auto``, ``heuristic``, ``names`` or a joint map ``{clip joint: reference joint}``."""
    if isinstance(value, str):
        if value.lower() in MATCH_MODES:
            return value.lower()
        raise SpecError(f"map: expected {', '.join(MATCH_MODES)} or a YAML map, got {value!r}")
    return parse_joint_map(value)


OPERATIONS = (
    Operation("unify", unify, (
        motion_param(),
        Param("like", "motion", None, "the reference clip: its joint names, rest pose, "
              "channels and frame time are the output's", metavar="S.bvh"),
        Param("joint_map", "data", "auto", "joint correspondence where names differ: rig "
              "tables plus structure (auto), structure only (heuristic), identical names "
              "(names), or a YAML map {clip joint: reference joint or null}",
              parse=_correspondence, flag="--map", file_flag="--map", words=MATCH_MODES,
              metavar="auto|heuristic|names|MAP.yaml"),
        Param("contacts", "bool", True, "hold the detected foot plants on the ground (IK)"),
        units_param(), up_param()),
        "Put a clip on a reference clip's skeleton and frame time (names, rest pose, "
        "channels), retargeting it where the skeletons differ.",
        example="mocapcli unify bandai_walk.bvh --like 12_01.bvh -o walk_on_cmu.bvh"),
)
