"""``rename-joints``: new names for some joints, nothing else changed.

A map ``{old name: new name}`` comes from a YAML file (``OLD: NEW`` lines, or the same
under a top-level ``map:`` key, as retarget's joint maps are written) or from
``OLD=NEW`` texts; both may be given and are merged. Names not in the map are kept.
Every old name must be a joint (close names are suggested), and the new names must
stay unique.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from mocapcli.core.motion import Motion
from mocapcli.core.values import parse_joint_map
from mocapcli.errors import MotionError, SpecError
from mocapcli.ops.params import Operation, Param, motion_param
from mocapcli.ops.skeleton_edit.joints import find_joint

__all__ = ["rename_joints", "parse_renames", "merge_renames", "OPERATIONS"]


def _pair(text: Any, key: str) -> tuple[str, str]:
    if not isinstance(text, str) or text.count("=") != 1:
        raise SpecError(f"rename: expected OLD=NEW, got {text!r}", key=key)
    old, new = (t.strip() for t in text.split("="))
    if not old or not new:
        raise SpecError(f"rename: expected OLD=NEW with both names, got {text!r}", key=key)
    return old, new


def parse_renames(value: Any) -> dict[str, str]:
    """A rename map from YAML data (a mapping) or ``OLD=NEW`` texts (one, or a list).

    Examples
    --------
    >>> from mocapcli.ops.skeleton_edit.rename import parse_renames
    >>> parse_renames(["Hips=pelvis", "Head = head"])
    {'Hips': 'pelvis', 'Head': 'head'}
    >>> parse_renames({"map": {"Hips": "pelvis"}})
    {'Hips': 'pelvis'}
    """
    if isinstance(value, Mapping):
        return dict(parse_joint_map(value, allow_null=False))  # type: ignore[arg-type]
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not items:
        raise SpecError("rename: expected a map OLD: NEW or OLD=NEW texts")
    out: dict[str, str] = {}
    for i, text in enumerate(items):
        old, new = _pair(text, f"[{i}]")
        if old in out:
            raise SpecError(f"rename: {old!r} is renamed twice", key=f"[{i}]")
        out[old] = new
    return out


def merge_renames(data: Any, texts: list[str]) -> dict[str, str]:
    """A map file's entries with ``OLD=NEW`` texts given beside it (a text may not rename
    a joint the file renames)."""
    out = parse_renames(data)
    for old, new in parse_renames(texts).items():
        if old in out:
            raise SpecError(f"rename: {old!r} is renamed by the file and by {old}={new}")
        out[old] = new
    return out


def rename_joints(motion: Motion, names: Mapping[str, str] | None = None) -> Motion:
    """Rename joints; rotations, offsets and channels are unchanged.

    Parameters
    ----------
    motion : Motion
    names : mapping old name -> new name

    Examples
    --------
    >>> from mocapcli.ops.skeleton_edit.rename import rename_joints
    >>> from mocapcli.samples import walk
    >>> out = rename_joints(walk(), {"Hips": "pelvis", "Head": "head"})
    >>> out.skeleton.names[:5]
    ('pelvis', 'Spine', 'Chest', 'Neck', 'head')
    """
    if not names:
        raise MotionError("rename: give OLD=NEW pairs or a map file of OLD: NEW lines")
    sk = motion.skeleton
    new = list(sk.names)
    for old, name in names.items():
        new[find_joint(sk, old, "rename")] = str(name)
    seen: dict[str, str] = {}
    for old, name in zip(sk.names, new, strict=True):
        if name in seen:
            raise MotionError(f"rename: {seen[name]!r} and {old!r} would both be named {name!r}")
        seen[name] = old
    return motion.replace(skeleton=sk.with_names(tuple(new)))


OPERATIONS = (
    Operation("rename-joints", rename_joints, (
        motion_param(),
        Param("names", "data", None, help="new joint names, OLD=NEW (repeat the option), merged "
              "with a YAML map file of OLD: NEW lines", parse=parse_renames, multiple=True,
              file_flag="--rename-map", merge=merge_renames, metavar="OLD=NEW")),
        "Rename joints (a YAML map and/or OLD=NEW pairs); nothing else changes.",
        example="mocapcli rename-joints walk.bvh -o renamed.bvh --names Hips=pelvis\n"
                "mocapcli rename-joints walk.bvh -o renamed.bvh --rename-map names.yaml"),
)
