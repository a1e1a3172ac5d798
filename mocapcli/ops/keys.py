"""Warp keys: the typed keyframe constraints :func:`mocapcli.ops.warp.warp` takes, and
their parsing from what users write.

A key asks for a joint's world position, a world offset from where it is, a local
rotation offset or a local translation at one frame or time (Witkin & Popović 1995
call these the keyframe constraints of a motion warp). Users write keys two ways, and
both are parsed here, so the command line and the pipeline accept the same keys:

* the command-line syntax ``JOINT@WHEN:KIND=X,Y,Z[:ease=SECONDS][:chain=N|JOINT]``
  (:func:`parse_key`);
* a keys document, from a YAML file or inline in a pipeline: a list of keys
  (``{frame | time, joint, world_position | world_offset | rotate_deg | position, ease,
  chain}`` mappings or command-line strings), or ``{ease, hold, time_keys, keys}``
  (:func:`parse_keys`).

Only the structure is checked here; joints, frames and reach are checked against the
motion when the keys are applied. Errors name the key as the user wrote it
(``keys[2].rotate_deg: ...``) and carry its key path in the document (``.keys[2]``),
so a caller can report the file's line.

The Examples sections run as doctests (``tests/test_doctests.py``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.values import MAX_SECONDS, number
from mocapcli.errors import SpecError

__all__ = ["WarpKey", "WarpKeys", "parse_key", "parse_keys", "parse_time_keys", "add_texts",
           "KEY_KINDS"]

#: The kinds of value key, as keys documents name them.
KEY_KINDS = ("world_position", "world_offset", "rotate_deg", "position")
_KEY_FIELDS = {"joint", "frame", "time", "ease", "chain"} | set(KEY_KINDS)
_DOC_FIELDS = ("ease", "hold", "keys", "time_keys")
_KIND_WORDS = {"world": "world_position", "world_position": "world_position",
               "move": "world_offset", "world_offset": "world_offset",
               "rot": "rotate_deg", "rotate": "rotate_deg", "rotate_deg": "rotate_deg",
               "pos": "position", "position": "position"}
_WHEN = re.compile(r"^\s*(?P<num>[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?)\s*(?P<s>s)?\s*$")


@dataclass(frozen=True)
class WarpKey:
    """One keyframe constraint.

    ``joint`` is a joint name; exactly one of ``frame`` (output frame) and ``time``
    (output seconds) is set. ``value`` is ``(3,)``: a world position or offset (file
    units), a rotation offset (intrinsic XYZ degrees) or a local translation, where NaN
    leaves a ``position`` component free. ``ease`` overrides the warp's ease window for
    this key; ``chain`` (world keys only) is how many joints above it IK may turn, or
    the name of the topmost. ``label`` names the key in messages, ``where`` is its key
    path in the keys document it came from (None for a command-line key).
    """

    joint: str
    kind: str
    value: tuple[float, float, float]
    frame: int | None = None
    time: float | None = None
    ease: float | None = None
    chain: int | str | None = None
    label: str = "key"
    where: str | None = None

    @property
    def vector(self) -> NDArray[np.float64]:
        return np.array(self.value, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class WarpKeys:
    """A keys document: the keys, and the settings it asks for (None: not given).

    ``time_keys`` is an ``(n, 2)`` array of ``(output_s, source_s)`` (see
    :func:`parse_time_keys`).
    """

    keys: tuple[WarpKey, ...] = ()
    ease: float | None = None
    hold: bool | None = None
    time_keys: NDArray[np.float64] | None = None


def _key_error(label: str, where: str | None, message: str,
               fld: str | None = None) -> SpecError:
    # The key path is the key's own (its first line), which the message's field refines.
    return SpecError(f"{label}{'.' + fld if fld else ''}: {message}", key=where)


def parse_key(text: str) -> WarpKey:
    """One key in the command-line syntax.

    Syntax: ``JOINT@WHEN:KIND=X,Y,Z[:ease=SECONDS][:chain=N|JOINT]`` where ``WHEN`` is a
    frame number (``100``) or a time in seconds (``1.5s``) and ``KIND`` is ``world``
    (``world_position``: where the joint should be, file units), ``move``
    (``world_offset``: how far to move it from where it is, world axes), ``rot``
    (``rotate_deg``: a local rotation offset, intrinsic XYZ degrees) or ``pos``
    (``position``: the joint's local translation; ``_`` or an empty component leaves
    that component alone). Joint names may contain ``:`` (``mixamorig:Hips@10:...``).

    Examples
    --------
    >>> from mocapcli.ops.keys import parse_key
    >>> k = parse_key("RightHand@100:world=10,150,20")
    >>> k.joint, k.frame, k.kind, k.value
    ('RightHand', 100, 'world_position', (10.0, 150.0, 20.0))

    A time in seconds, a local translation with two components left free (NaN), and
    an ease window of its own; the joint name has a ``:`` in it:

    >>> k = parse_key("mixamorig:Hips@1.5s:pos=_,90,_:ease=0.3")
    >>> k.joint, k.time, k.frame, k.kind, k.value, k.ease
    ('mixamorig:Hips', 1.5, None, 'position', (nan, 90.0, nan), 0.3)

    A world offset solved by IK on the chain up to ``LeftArm``:

    >>> k = parse_key("LeftHand@40:move=0,10,0:chain=LeftArm")
    >>> k.kind, k.chain, k.vector
    ('world_offset', 'LeftArm', array([ 0., 10.,  0.]))
    >>> parse_key("RightHand@100:world=10,150")
    Traceback (most recent call last):
        ...
    mocapcli.errors.SpecError: --key 'RightHand@100:world=10,150': world needs three ...
    """
    label = f"--key {text!r}"
    return _from_mapping(_key_mapping(text, label), label, None)


def _key_mapping(text: str, where: str) -> dict:
    """The command-line syntax as the equivalent keys-document mapping."""
    if "@" not in text:
        raise SpecError(f"{where}: expected JOINT@FRAME:KIND=X,Y,Z "
                        "(e.g. RightHand@100:world=10,150,20)")
    joint, rest = text.rsplit("@", 1)
    if not joint.strip():
        raise SpecError(f"{where}: no joint name before '@'")
    parts = rest.split(":")
    m = _WHEN.match(parts[0])
    if m is None:
        raise SpecError(f"{where}: {parts[0]!r} is not a frame number or a time like 1.5s")
    out: dict[str, Any] = {"joint": joint.strip()}
    if m.group("s"):
        out["time"] = float(m.group("num"))
    else:
        try:
            out["frame"] = int(m.group("num"))
        except ValueError:
            raise SpecError(f"{where}: frame {m.group('num')!r} must be a whole number "
                            "(write a time in seconds with an 's', e.g. 1.5s)") from None
    kinds = 0
    for part in parts[1:]:
        if "=" not in part:
            raise SpecError(f"{where}: {part!r} should look like NAME=VALUE")
        name, value = (s.strip() for s in part.split("=", 1))
        if name in _KIND_WORDS:
            kinds += 1
            comps = [c.strip() for c in value.split(",")]
            if len(comps) != 3:
                raise SpecError(f"{where}: {name} needs three comma-separated numbers, "
                                f"got {value!r}")
            vals: list[float | None] = []
            for c in comps:
                if c in ("", "_") and _KIND_WORDS[name] == "position":
                    vals.append(None)
                    continue
                try:
                    vals.append(float(c))
                except ValueError:
                    raise SpecError(f"{where}: {c!r} in {name} is not a number") from None
            out[_KIND_WORDS[name]] = vals
        elif name == "ease":
            try:
                out["ease"] = float(value)
            except ValueError:
                raise SpecError(f"{where}: ease {value!r} is not a number of seconds") from None
        elif name == "chain":
            out["chain"] = int(value) if value.lstrip("+-").isdigit() else value
        else:
            raise SpecError(f"{where}: unknown field {name!r} (expected world, move, rot, "
                            "pos, ease or chain)")
    if kinds != 1:
        raise SpecError(f"{where}: give exactly one of world=..., move=..., rot=... or pos=...")
    return out


def _from_mapping(raw: Any, label: str, where: str | None) -> WarpKey:
    """A key from its keys-document mapping (structure only)."""
    if not isinstance(raw, Mapping):
        raise _key_error(label, where, f"expected a mapping like {{frame: 100, joint: "
                                       f"RightHand, world_position: [x, y, z]}}, got {raw!r}")
    unknown = [str(k) for k in raw if k not in _KEY_FIELDS]
    if unknown:
        raise _key_error(label, where, f"unknown field (expected joint, frame or time, one of "
                                       f"{', '.join(KEY_KINDS)}, and optionally ease, chain)",
                         unknown[0])
    if "joint" not in raw:
        raise _key_error(label, where, "missing (which joint does this key move?)", "joint")
    name = raw["joint"]
    if not isinstance(name, str):
        raise _key_error(label, where, f"expected a joint name, got {name!r}", "joint")
    if ("frame" in raw) == ("time" in raw):
        raise _key_error(label, where, "give exactly one of frame or time", "frame")
    frame = time = None
    if "frame" in raw:
        f = raw["frame"]
        if isinstance(f, bool) or not isinstance(f, (int, np.integer)):
            if isinstance(f, float) and f.is_integer():
                f = int(f)
            else:
                raise _key_error(label, where, f"expected a whole frame number, got {f!r} "
                                               "(use time: for seconds)", "frame")
        frame = int(f)
    else:
        time = number(raw["time"], f"{label}.time", key=where)
    kinds = [k for k in KEY_KINDS if k in raw]
    if len(kinds) != 1:
        raise _key_error(label, where, "give exactly one of " + ", ".join(KEY_KINDS),
                         kinds[1] if len(kinds) > 1 else None)
    kind = kinds[0]
    vals = raw[kind]
    if not isinstance(vals, Sequence) or isinstance(vals, str) or len(vals) != 3:
        raise _key_error(label, where, f"expected three numbers [x, y, z], got {vals!r}", kind)
    value = []
    for c, v in enumerate(vals):
        if v is None and kind == "position":
            value.append(float("nan"))
            continue
        try:
            value.append(number(v, ""))
        except SpecError:
            raise _key_error(label, where, f"component {c} is {v!r}, not a finite number",
                             kind) from None
    ease = None
    if raw.get("ease") is not None:
        ease = number(raw["ease"], f"{label}.ease", key=where)
        if not 0 < ease <= MAX_SECONDS:
            raise _key_error(label, where, f"must be a positive number of seconds up to "
                                           f"{MAX_SECONDS:g}, got {ease:g}", "ease")
    chain = raw.get("chain")
    if chain is not None:
        if kind not in ("world_position", "world_offset"):
            raise _key_error(label, where, "only world_position and world_offset keys use an "
                                           "IK chain", "chain")
        if isinstance(chain, bool) or not isinstance(chain, (int, str)):
            raise _key_error(label, where, f"expected a joint count or an ancestor's name, "
                                           f"got {chain!r}", "chain")
        if isinstance(chain, int) and chain < 1:
            raise _key_error(label, where, f"needs at least one joint, got {chain}", "chain")
    return WarpKey(name, kind, (value[0], value[1], value[2]), frame, time, ease, chain,
                   label, where)


def parse_keys(value: Any) -> WarpKeys:
    """A keys document: ``None``, one command-line key, a list of keys (mappings or
    command-line strings), or ``{ease, hold, time_keys, keys}``.

    Examples
    --------
    A document as a YAML keys file holds it, with a mapping key and a command-line key:

    >>> from mocapcli.ops.keys import parse_keys
    >>> doc = parse_keys({"ease": 0.25, "time_keys": "1:2,3:4", "keys": [
    ...     {"frame": 100, "joint": "RightHand", "world_position": [10, 150, 20]},
    ...     "Spine@20:rot=0,30,0"]})
    >>> doc.ease, doc.hold
    (0.25, None)
    >>> print(doc.time_keys)
    [[1. 2.]
     [3. 4.]]
    >>> [(k.joint, k.kind, k.frame, k.where) for k in doc.keys]
    [('RightHand', 'world_position', 100, '.keys[0]'), ('Spine', 'rotate_deg', 20, None)]
    >>> parse_keys(None).keys, len(parse_keys("Spine@20:rot=0,30,0").keys)
    ((), 1)

    Errors name the key and its field, and carry the key path:

    >>> from mocapcli.errors import SpecError
    >>> try:
    ...     parse_keys([{"frame": 100, "joint": "RightHand", "rotate_deg": [0, 30]}])
    ... except SpecError as err:
    ...     print(err.key, "|", err)
    [0] | keys[0].rotate_deg: expected three numbers [x, y, z], got [0, 30]
    """
    if isinstance(value, WarpKeys):
        return value
    if value is None:
        return WarpKeys()
    if isinstance(value, WarpKey):
        return WarpKeys((value,))
    ease = hold = time_keys = None
    base = ""
    if isinstance(value, str):
        value = [value]
    if isinstance(value, Mapping):
        unknown = [str(k) for k in value if k not in _DOC_FIELDS]
        if unknown:
            raise SpecError(f"unknown field {unknown[0]!r} in the keys document "
                            f"(expected {', '.join(_DOC_FIELDS)})")
        if value.get("ease") is not None:
            ease = number(value["ease"], "ease", key=".ease", maximum=MAX_SECONDS)
        if value.get("hold") is not None:
            if not isinstance(value["hold"], bool):
                raise SpecError(f"hold: expected true or false, got {value['hold']!r}",
                                key=".hold")
            hold = value["hold"]
        if value.get("time_keys") is not None:
            try:
                time_keys = parse_time_keys(value["time_keys"])
            except SpecError as err:
                raise SpecError(err.message, key=".time_keys") from None
        items = value.get("keys") or []
        base = ".keys"
    else:
        items = value
    if not isinstance(items, Sequence) or isinstance(items, str):
        raise SpecError(f"keys: expected a list of keys, got {items!r}", key=base or None)
    keys = []
    n_map = 0
    for i, raw in enumerate(items):
        if isinstance(raw, WarpKey):
            keys.append(raw)
        elif isinstance(raw, str):
            keys.append(parse_key(raw))
        else:
            keys.append(_from_mapping(raw, f"keys[{n_map}]", f"{base}[{i}]"))
            n_map += 1
    return WarpKeys(tuple(keys), ease, hold, time_keys)


def add_texts(document: Any, texts: list[str]) -> Any:
    """A keys document (as read from a file) with command-line keys after its own.

    Examples
    --------
    >>> doc = {"ease": 0.3, "keys": [{"frame": 1, "joint": "Head", "rotate_deg": [0, 9, 0]}]}
    >>> add_texts(doc, ["Head@5:rot=0,1,0"])["keys"][-1]
    'Head@5:rot=0,1,0'
    >>> len(add_texts(doc, ["Head@5:rot=0,1,0"])["keys"]), len(doc["keys"])  # doc unchanged
    (2, 1)
    >>> add_texts(None, ["Head@5:rot=0,1,0"])
    ['Head@5:rot=0,1,0']
    """
    if document is None:
        return list(texts)
    if isinstance(document, Mapping):
        return {**document, "keys": list(document.get("keys") or []) + list(texts)}
    if isinstance(document, Sequence) and not isinstance(document, str):
        return list(document) + list(texts)
    return document  # not a keys document: parse_keys says why


def parse_time_keys(value: Any, *, where: str = "time_keys") -> NDArray[np.float64]:
    """Time keys as an ``(n, 2)`` array of ``(output_time, source_time)`` seconds.

    Accepts the command-line string ``"OUT_T:SRC_T,OUT_T:SRC_T,..."``, a list of
    ``[out, src]`` pairs, or a list of ``{out: ..., src: ...}`` mappings. Both columns
    must increase strictly. Range checks against a clip happen in
    :func:`mocapcli.ops.warp.time_warp`.

    Examples
    --------
    >>> from mocapcli.ops.keys import parse_time_keys
    >>> print(parse_time_keys("1:0.5,2:2"))
    [[1.  0.5]
     [2.  2. ]]
    >>> bool(np.array_equal(parse_time_keys([[1, 0.5], {"out": 2, "src": 2}]),
    ...                     parse_time_keys("1:0.5,2:2")))
    True
    >>> parse_time_keys("1:2,2:1")
    Traceback (most recent call last):
        ...
    mocapcli.errors.SpecError: time_keys: source times must increase strictly, ...
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    pairs: list[tuple[float, float]] = []
    if isinstance(value, str):
        items = [s for s in value.replace(" ", "").split(",") if s]
        for i, item in enumerate(items):
            if item.count(":") != 1:
                raise SpecError(f"{where}: {item!r} (item {i}) should look like OUT_T:SRC_T")
            a, b = item.split(":")
            pairs.append((number(a, f"{where}[{i}] output time"),
                          number(b, f"{where}[{i}] source time")))
    elif isinstance(value, Sequence):
        for i, item in enumerate(value):
            if isinstance(item, Mapping):
                extra = set(item) - {"out", "src"}
                if extra or len(item) != 2:
                    raise SpecError(f"{where}[{i}]: expected {{out: SECONDS, src: SECONDS}}, "
                                    f"got fields {sorted(map(str, item))}", key=f"[{i}]")
                a, b = item["out"], item["src"]
            elif isinstance(item, Sequence) and not isinstance(item, str) and len(item) == 2:
                a, b = item
            else:
                raise SpecError(f"{where}[{i}]: expected a pair [OUT_T, SRC_T], got {item!r}",
                                key=f"[{i}]")
            pairs.append((number(a, f"{where}[{i}] output time", key=f"[{i}]"),
                          number(b, f"{where}[{i}] source time", key=f"[{i}]")))
    else:
        raise SpecError(f"{where}: expected 'OUT_T:SRC_T,...' or a list of pairs, got {value!r}")
    if not pairs:
        raise SpecError(f"{where}: no time keys given")
    arr = np.array(pairs, dtype=np.float64)
    for col, what in ((0, "output"), (1, "source")):
        bad = np.flatnonzero(np.diff(arr[:, col]) <= 0)
        if bad.size:
            i = int(bad[0])
            raise SpecError(f"{where}: {what} times must increase strictly, but key {i} has "
                            f"{arr[i, col]:g} s and key {i + 1} has {arr[i + 1, col]:g} s")
    return arr
