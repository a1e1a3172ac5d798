"""Marker and joint maps: which points of a positions file give which joint.

A :class:`JointMap` is a joint tree (names, parents, depth-first) and, per joint, the
points whose mean is its position (a joint centre from one virtual marker, or the
middle of a medial/lateral pair). It comes from

* a YAML map (:func:`parse_map`)::

      joints:
        Pelvis: {markers: [LASI, RASI, LPSI, RPSI]}
        LeftHip: {parent: Pelvis, markers: LHJC}
        LeftKnee: {parent: LeftHip, markers: [LLFC, LMFC]}

  joints in any order with their parents named (with ``--skeleton`` the parents are the
  skeleton's and may be left out);
* a built-in layout by name (:data:`BUILTIN_MAPS`): ``cmu`` (the 38 points, End Sites
  included, of the CMU skeleton as ``convert --positions`` writes them), ``smpl24`` and
  ``smpl22`` (SMPL's joints, and SMPL-X/HumanML3D's 22 without the hands; Loper et al.
  2015), whose points are matched by name or, for a bare array, by order;
* a skeleton (:func:`skeleton_map`): every joint, End Sites included, its own point, in
  the skeleton's order: the layout ``convert --positions`` writes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.markers import Markers
from mocapcli.core.skeleton import Skeleton
from mocapcli.errors import SpecError

__all__ = ["JointMap", "BUILTIN_MAPS", "MAP_WORDS", "parse_map", "builtin_map", "skeleton_map",
           "guess_map", "on_skeleton", "joint_positions", "depth_first"]

_CMU_NAMES = (
    "Hips", "LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "LeftToeBase_End",
    "RHipJoint", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "RightToeBase_End",
    "LowerBack", "Spine", "Spine1", "Neck", "Neck1", "Head", "Head_End", "LeftShoulder",
    "LeftArm", "LeftForeArm", "LeftHand", "LeftFingerBase", "LeftHandIndex1",
    "LeftHandIndex1_End", "LThumb", "LThumb_End", "RightShoulder", "RightArm", "RightForeArm",
    "RightHand", "RightFingerBase", "RightHandIndex1", "RightHandIndex1_End", "RThumb",
    "RThumb_End")
_CMU_PARENTS = (-1, 0, 1, 2, 3, 4, 5, 0, 7, 8, 9, 10, 11, 0, 13, 14, 15, 16, 17, 18, 15, 20,
                21, 22, 23, 24, 25, 23, 27, 15, 29, 30, 31, 32, 33, 34, 32, 36)
# SMPL's kinematic tree (Loper et al. 2015, "SMPL: a skinned multi-person linear model",
# the kintree of the released model), in its own joint order.
_SMPL_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "left_hand", "right_hand")
_SMPL_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
                 20, 21)


@dataclass(frozen=True, eq=False)
class JointMap:
    """A joint tree and the points that give each joint's position.

    Attributes
    ----------
    names : tuple of str
        Joints, depth-first, the root first (a BVH's order).
    parents : (J,) tuple of int
        Parent of each joint (-1 for the root).
    sources : tuple of tuple of str
        Per joint, the points averaged to give it (empty: no data; its rotation is then
        not observed and stays at rest).
    order : tuple of int or None
        For a built-in layout: the column of each joint in a bare array (its layout's
        order); None otherwise.
    label : str
        What the map is (``cmu``, ``smpl24``, a file name), for the report.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    sources: tuple[tuple[str, ...], ...]
    order: tuple[int, ...] | None = None
    label: str = "map"


def depth_first(names: Sequence[str], parents: Sequence[int]) -> list[int]:
    """Indices of a tree's joints in depth-first order (children in their given order).

    Examples
    --------
    >>> depth_first(["a", "b", "c", "d"], [-1, 0, 0, 1])
    [0, 1, 3, 2]
    """
    children: dict[int, list[int]] = {}
    roots = []
    for j, p in enumerate(parents):
        if p < 0:
            roots.append(j)
        else:
            children.setdefault(int(p), []).append(j)
    if len(roots) != 1:
        raise SpecError(f"map: the joints need exactly one root, found {len(roots)}"
                        + (f" ({', '.join(names[r] for r in roots)})" if roots else ""))
    out: list[int] = []
    stack = [roots[0]]
    while stack:
        j = stack.pop()
        out.append(j)
        stack.extend(reversed(children.get(j, [])))
    if len(out) != len(names):
        lost = sorted(set(range(len(names))) - set(out))
        raise SpecError(f"map: joint {names[lost[0]]!r} is not connected to the root "
                        "(a cycle of parents)")
    return out


def _layout(label: str, names: Sequence[str], parents: Sequence[int]) -> JointMap:
    dfs = depth_first(names, parents)
    where = {j: k for k, j in enumerate(dfs)}
    return JointMap(tuple(names[j] for j in dfs),
                    tuple(-1 if parents[j] < 0 else where[parents[j]] for j in dfs),
                    tuple((names[j],) for j in dfs), tuple(dfs), label)


#: Built-in layouts by name: (joint names in the layout's order, parents).
BUILTIN_MAPS: dict[str, tuple[tuple[str, ...], tuple[int, ...]]] = {
    "cmu": (_CMU_NAMES, _CMU_PARENTS),
    "smpl24": (_SMPL_NAMES, _SMPL_PARENTS),
    "smpl22": (_SMPL_NAMES[:22], _SMPL_PARENTS[:22]),
}
#: The words ``--map`` takes besides a YAML file.
MAP_WORDS = tuple(BUILTIN_MAPS)


def builtin_map(name: str) -> JointMap:
    """The built-in layout ``name`` (one of :data:`MAP_WORDS`)."""
    if name not in BUILTIN_MAPS:
        raise SpecError(f"map: unknown built-in map {name!r} (known: {', '.join(MAP_WORDS)})")
    return _layout(name, *BUILTIN_MAPS[name])


def skeleton_map(skeleton: Skeleton) -> JointMap:
    """Every joint of ``skeleton`` (End Sites included) its own point, in its order."""
    return JointMap(skeleton.names, tuple(int(p) for p in skeleton.parents),
                    tuple((n,) for n in skeleton.names), tuple(range(skeleton.n_joints)),
                    "skeleton")


def parse_map(value: Any) -> JointMap | str:
    """A ``--map`` value: a built-in map's name, or YAML data (see the module docstring).

    Returns the name (resolved later, when the positions are known) or a JointMap.

    Examples
    --------
    >>> m = parse_map({"joints": {"root": {"markers": ["a", "b"]},
    ...                           "tip": {"parent": "root", "markers": "c"}}})
    >>> m.names, m.parents, m.sources
    (('root', 'tip'), (-1, 0), (('a', 'b'), ('c',)))
    """
    if isinstance(value, JointMap):
        return value
    if isinstance(value, str):
        if value not in BUILTIN_MAPS:
            raise SpecError(f"map: unknown built-in map {value!r} (known: {', '.join(MAP_WORDS)}; "
                            "or a YAML file)")
        return value
    if not isinstance(value, Mapping) or not isinstance(value.get("joints"), Mapping):
        raise SpecError("map: expected a mapping with 'joints: {JOINT: {parent, markers}}'")
    unknown = sorted(set(value) - {"joints"})
    if unknown:
        raise SpecError(f"map: unknown key {unknown[0]!r}", key=f".{unknown[0]}")
    names: list[str] = []
    parent_names: list[str | None] = []
    sources: list[tuple[str, ...]] = []
    for name, entry in value["joints"].items():
        key = f".joints.{name}"
        if isinstance(entry, (str, list)):
            entry = {"markers": entry}
        if not isinstance(entry, Mapping):
            raise SpecError(f"map: joint {name!r}: expected {{parent, markers}}", key=key)
        bad = sorted(set(entry) - {"parent", "markers"})
        if bad:
            raise SpecError(f"map: joint {name!r}: unknown key {bad[0]!r}", key=f"{key}.{bad[0]}")
        markers = entry.get("markers", [])
        if isinstance(markers, str):
            markers = [markers]
        if not isinstance(markers, list) or not all(isinstance(m, str) for m in markers):
            raise SpecError(f"map: joint {name!r}: markers must be a name or a list of names",
                            key=f"{key}.markers")
        parent = entry.get("parent")
        if parent is not None and not isinstance(parent, str):
            raise SpecError(f"map: joint {name!r}: parent must be a joint name",
                            key=f"{key}.parent")
        names.append(str(name))
        parent_names.append(parent)
        sources.append(tuple(markers))
    if not names:
        raise SpecError("map: no joints", key=".joints")
    index = {n: j for j, n in enumerate(names)}
    parents = []
    for n, p in zip(names, parent_names):
        if p is not None and p not in index:
            raise SpecError(f"map: joint {n!r}: unknown parent {p!r}", key=f".joints.{n}.parent")
        parents.append(-1 if p is None else index[p])
    roots = [n for n, p in zip(names, parents) if p < 0]
    if len(roots) > 1:
        # With --skeleton the parents come from the skeleton; keep the order given.
        return JointMap(tuple(names), tuple(parents), tuple(sources), None, "map")
    dfs = depth_first(names, parents)
    where = {j: k for k, j in enumerate(dfs)}
    return JointMap(tuple(names[j] for j in dfs),
                    tuple(-1 if parents[j] < 0 else where[parents[j]] for j in dfs),
                    tuple(sources[j] for j in dfs), None, "map")


def guess_map(markers: Markers, skeleton: Skeleton | None) -> JointMap:
    """The map when none is given: the skeleton's joints with ``--skeleton``, else the
    built-in layout whose names the points have, or whose joint count a bare array has."""
    if skeleton is not None:
        return skeleton_map(skeleton)
    J = len(markers.names)
    for name, (names, _) in BUILTIN_MAPS.items():
        if markers.named and set(names) <= set(markers.names):
            return builtin_map(name)
        if not markers.named and len(names) == J:
            return builtin_map(name)
    counts = ", ".join(f"{len(n)} ({k})" for k, (n, _) in BUILTIN_MAPS.items())
    raise SpecError(f"{markers.source}: {J} points match no built-in layout ({counts}): "
                    "give --map or --skeleton")


def on_skeleton(joint_map: JointMap, skeleton: Skeleton) -> JointMap:
    """``joint_map`` with the skeleton's tree: every skeleton joint, in its order, with
    the map's points for the joints it names (unknown joint names are an error)."""
    known = set(skeleton.names)
    for n in joint_map.names:
        if n not in known:
            raise SpecError(f"map: joint {n!r} is not in the skeleton", key=f".joints.{n}")
    by_name = dict(zip(joint_map.names, joint_map.sources))
    order = None
    if joint_map.order is not None:
        col = dict(zip(joint_map.names, joint_map.order))
        if set(col) == known:
            order = tuple(col[n] for n in skeleton.names)
    return JointMap(skeleton.names, tuple(int(p) for p in skeleton.parents),
                    tuple(by_name.get(n, ()) for n in skeleton.names), order, joint_map.label)


def joint_positions(joint_map: JointMap, markers: Markers) -> NDArray[np.float64]:
    """Each joint's position: the mean of its points (NaN on frames where one of them is
    missing, or for a joint without points).

    Returns
    -------
    (T, J, 3) ndarray
    """
    P = markers.positions
    T, J = markers.n_frames, len(joint_map.names)
    if not markers.named:
        if joint_map.order is None:
            raise SpecError(f"{markers.source}: the array has no point names; give a built-in "
                            "map or --skeleton to match its columns by order")
        if P.shape[1] != len(joint_map.order):
            raise SpecError(f"{markers.source}: positions shaped {P.shape} but the "
                            f"{joint_map.label} layout has {len(joint_map.order)} joints "
                            "(End Sites included): expected (frames, "
                            f"{len(joint_map.order)}, 3)")
        out = np.full((T, J, 3), np.nan)
        for j, col in enumerate(joint_map.order):
            out[:, j] = P[:, col]
        return out
    out = np.full((T, J, 3), np.nan)
    for j, src in enumerate(joint_map.sources):
        if not src:
            continue
        cols = []
        for s in src:
            if s not in markers.names:
                raise SpecError(f"{markers.source}: map joint {joint_map.names[j]!r}: no marker "
                                f"named {s!r} in the file", key=f".joints.{joint_map.names[j]}")
            cols.append(markers.names.index(s))
        # A plain mean: NaN if any of them is missing, so that a joint centre does not
        # jump toward the markers that remain.
        out[:, j] = P[:, cols].mean(axis=1)
    return out
