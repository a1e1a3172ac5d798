"""Reading back the NPZ, CSV and JSON files :mod:`mocapcli.io.export` writes.

Each reader rebuilds the skeleton (names, tree, offsets, channel layout with its
rotation orders, position channels on any joint, End Sites) and the frame time from
what the file stores, so ``BVH -> npz|csv|json -> BVH`` gives back the same file:

* **npz** stores the local quaternions and translations as float64: exact.
* **json** stores the skeleton, the exact frame time and the BVH channel values
  (degrees, rounded to ``--precision`` decimals), turned back into rotations as the BVH
  reader does. A file of channel values read from a BVH file with ``p`` decimals and
  written with ``p`` or more decimals reads back to the same rotations within a few
  1e-15 rad (the values are the file's decimals again).
* **csv** stores the same channel table; its first line, a ``#mocapcli-motion`` comment
  with the skeleton and frame time as JSON, makes it readable (CSV readers skip ``#``
  lines with ``comment="#"``). A CSV without it (written before this line was added, or
  by another program) has no skeleton and is refused with that reason.

Files of world joint positions (``--positions``) hold no rotations and are refused:
turning positions into rotations is a solve, not a read.

Bad input names the file and the place: the CSV line, or the npz or JSON key.
"""

from __future__ import annotations

import io
import json
import zipfile
from typing import Any

import numpy as np

from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.errors import MocapError
from mocapcli.io import bvh
from mocapcli.io.files import decode_text

__all__ = ["parse_npz", "parse_json", "parse_csv", "CSV_META_PREFIX", "skeleton_from_dict"]

#: The first line of a channel CSV: this prefix, then one JSON object (skeleton, frame
#: time, how non-root position channels were written).
CSV_META_PREFIX = "#mocapcli-motion "

_NPZ_KEYS = ("rotations", "translations", "frame_time", "names", "parents", "offsets",
             "channels")


def _error(source: str, where: str, message: str, *, line: int | None = None) -> MocapError:
    """An error naming the file and the place (a key, or a line)."""
    return MocapError(f"{where}: {message}" if where else message, path=source, line=line)


def skeleton_from_dict(doc: Any, source: str, where: str = "skeleton") -> Skeleton:
    """The skeleton of a ``{"names", "parents", "offsets", "channels", "end_sites"}``
    mapping (the JSON and CSV files' ``skeleton``); errors name ``where``."""
    if not isinstance(doc, dict):
        raise _error(source, where, "expected a mapping with names, parents, offsets, channels")
    for key in ("names", "parents", "offsets", "channels"):
        if key not in doc:
            raise _error(source, f"{where}.{key}", "missing")
    try:
        names = doc["names"]
        if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
            raise _error(source, f"{where}.names", "expected a list of strings")
        channels = doc["channels"]
        if not (isinstance(channels, list) and all(
                isinstance(c, list) and all(isinstance(x, str) for x in c) for c in channels)):
            raise _error(source, f"{where}.channels", "expected a list of lists of strings")
        ends = doc.get("end_sites")
        end_sites = (np.zeros(len(names), dtype=bool) if ends is None else
                     _array(ends, np.bool_, source, f"{where}.end_sites"))
        return Skeleton(tuple(names), _array(doc["parents"], np.intp, source, f"{where}.parents"),
                        _array(doc["offsets"], np.float64, source, f"{where}.offsets"),
                        tuple(tuple(c) for c in channels), end_sites)
    except MocapError as err:
        if err.path is not None:
            raise
        raise _error(source, where, err.message) from None


def _array(value: Any, dtype: Any, source: str, where: str) -> np.ndarray:
    try:
        out = np.asarray(value)
        if out.dtype == object or (out.size and out.dtype.kind not in "biuf"):
            raise ValueError
        return out.astype(dtype)
    except (ValueError, TypeError):
        raise _error(source, where, f"expected numbers, got {str(value)[:40]}") from None


def _frame_time(value: Any, source: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _error(source, where, f"expected a number of seconds, got {value!r}")
    ft = float(value)
    if not (np.isfinite(ft) and ft > 0):
        raise _error(source, where, f"must be a positive number of seconds, got {ft:g}")
    return ft


def _nonroot(value: Any, given: str, source: str, where: str) -> str:
    """The file's own non-root position mode if it states one, else the caller's."""
    if value is None:
        return given
    if value not in bvh.NONROOT_MODES:
        raise _error(source, where, f"expected one of {', '.join(bvh.NONROOT_MODES)}, "
                                    f"got {value!r}")
    return str(value)


def _from_channels(skeleton: Skeleton, values: np.ndarray, frame_time: float, mode: str,
                   source: str, where: str, *, line_of_frame: int | None = None) -> Motion:
    try:
        return bvh.motion_from_channels(skeleton, values, frame_time, nonroot_positions=mode)
    except MocapError as err:
        raise _error(source, where, err.message) from None


# --------------------------------------------------------------------------- npz

def parse_npz(data: bytes, source: str, *, nonroot_positions: str = "replace") -> Motion:
    """A motion from the bytes of an npz file :func:`~mocapcli.io.export.motion_bytes`
    wrote (local quaternions and translations: exact).

    Examples
    --------
    >>> from mocapcli.io import bvh, export, readback
    >>> lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0",
    ...          "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ...          "End Site", "{", "OFFSET 0 10 0", "}", "}",
    ...          "MOTION", "Frames: 1", "Frame Time: 0.5", "1 2 3 10 20 30"]
    >>> text = chr(10).join(lines) + chr(10)
    >>> motion = bvh.parse_bvh(text)
    >>> back = readback.parse_npz(export.motion_bytes(motion, "npz"), "w.npz")
    >>> bvh.format_bvh(back) == bvh.format_bvh(motion)
    True
    """
    if not data.startswith(b"PK"):
        raise _error(source, "", "not an npz file (a zip archive of numpy arrays)")
    try:
        z = np.load(io.BytesIO(data), allow_pickle=False)
        keys = set(z.files)
    except (zipfile.BadZipFile, ValueError, OSError) as err:
        raise _error(source, "", f"not a readable npz file ({err})") from None
    for key in _NPZ_KEYS:
        if key not in keys:
            raise _error(source, f"key {key!r}", "missing: not an npz file mocapcli wrote")

    def get(key: str) -> np.ndarray:
        try:
            return z[key]
        except (ValueError, OSError, zipfile.BadZipFile) as err:
            raise _error(source, f"key {key!r}", f"unreadable ({err})") from None

    try:
        channels = json.loads(str(get("channels")))
    except json.JSONDecodeError:
        raise _error(source, "key 'channels'", "not a JSON list of channel lists") from None
    doc = {"names": get("names").tolist(), "parents": get("parents").tolist(),
           "offsets": get("offsets"), "channels": channels,
           "end_sites": get("end_sites").tolist() if "end_sites" in keys else None}
    skeleton = skeleton_from_dict(doc, source, "npz")
    ft = get("frame_time")
    if ft.shape != ():
        raise _error(source, "key 'frame_time'", f"expected a scalar, got shape {ft.shape}")
    frame_time = _frame_time(ft.item(), source, "key 'frame_time'")
    rotations, translations = get("rotations"), get("translations")
    for key, arr in (("rotations", rotations), ("translations", translations)):
        if arr.dtype.kind != "f":
            raise _error(source, f"key {key!r}", f"expected floats, got {arr.dtype}")
    try:
        return Motion(skeleton, rotations, translations, frame_time)
    except MocapError as err:
        key = "translations" if "translation" in err.message else "rotations"
        raise _error(source, f"key {key!r}", err.message) from None


# -------------------------------------------------------------------------- json

def parse_json(data: bytes, source: str, *, nonroot_positions: str = "replace") -> Motion:
    """A motion from a JSON file of BVH channels (``"format": "mocapcli-motion"``).

    ``nonroot_positions`` is used when the file does not state how its non-root
    position channels were written (files written with the default, ``replace``).
    """
    try:
        doc = json.loads(decode_text(data))
    except json.JSONDecodeError as err:
        raise _error(source, "", f"not valid JSON: {err.msg}", line=err.lineno) from None
    if not isinstance(doc, dict) or doc.get("format") != "mocapcli-motion":
        raise _error(source, "key 'format'", "expected \"mocapcli-motion\": not a motion "
                                             "file mocapcli wrote")
    if "positions" in str(doc.get("content", "")):
        raise _error(source, "key 'content'", "the file holds world joint positions, not "
                                              "rotations: it cannot be read back as a motion")
    skeleton = skeleton_from_dict(doc.get("skeleton"), source, "key 'skeleton'")
    frame_time = _frame_time(doc.get("frame_time"), source, "key 'frame_time'")
    mode = _nonroot(doc.get("nonroot_positions"), nonroot_positions, source,
                    "key 'nonroot_positions'")
    labels = bvh.channel_labels(skeleton)
    if doc.get("columns") != labels:
        raise _error(source, "key 'columns'", "do not match the skeleton's channels")
    frames = doc.get("frames")
    if not isinstance(frames, list):
        raise _error(source, "key 'frames'", "expected a list of frames")
    for i, row in enumerate(frames):
        if not isinstance(row, list) or len(row) != len(labels) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in row):
            raise _error(source, f"key 'frames[{i}]'", f"expected {len(labels)} numbers")
    values = np.array(frames, dtype=np.float64).reshape(len(frames), len(labels))
    if doc.get("n_frames", len(frames)) != len(frames):
        raise _error(source, "key 'n_frames'", f"says {doc.get('n_frames')!r} but 'frames' "
                                               f"holds {len(frames)}")
    return _from_channels(skeleton, values, frame_time, mode, source, "key 'frames'")


# --------------------------------------------------------------------------- csv

def csv_meta_line(motion: Motion, nonroot_positions: str) -> str:
    """The first line of a channel CSV: the skeleton and exact frame time as JSON."""
    sk = motion.skeleton
    meta = {"version": 1, "frame_time": motion.frame_time,
            "nonroot_positions": nonroot_positions,
            "skeleton": {"names": list(sk.names), "parents": sk.parents.tolist(),
                         "offsets": sk.offsets.tolist(),
                         "channels": [list(c) for c in sk.channels],
                         "end_sites": sk.end_sites.tolist()}}
    return CSV_META_PREFIX + json.dumps(meta, separators=(",", ":")) + "\n"


def parse_csv(data: bytes, source: str, *, nonroot_positions: str = "replace") -> Motion:
    """A motion from a channel CSV :mod:`~mocapcli.io.export` wrote (its first line
    is the ``#mocapcli-motion`` skeleton line; then ``frame,time,<channels>``)."""
    lines = decode_text(data).splitlines()
    if not lines or not lines[0].startswith(CSV_META_PREFIX):
        what = ("holds world joint positions (--positions), not rotations: it cannot be "
                "read back as a motion" if lines and lines[0].endswith(".z")
                else f"has no '{CSV_META_PREFIX.strip()}' first line, so no skeleton: "
                     "only CSV files of channels written by mocapcli can be read")
        raise _error(source, "", what, line=1)
    try:
        meta = json.loads(lines[0][len(CSV_META_PREFIX):])
    except json.JSONDecodeError as err:
        raise _error(source, "", f"the skeleton line is not valid JSON: {err.msg}",
                     line=1) from None
    if not isinstance(meta, dict):
        raise _error(source, "", "the skeleton line is not a JSON object", line=1)
    try:
        skeleton = skeleton_from_dict(meta.get("skeleton"), source)
        frame_time = _frame_time(meta.get("frame_time"), source, "frame_time")
        mode = _nonroot(meta.get("nonroot_positions"), nonroot_positions, source,
                        "nonroot_positions")
    except MocapError as err:
        raise err.located(source, 1) from None
    labels = bvh.channel_labels(skeleton)
    if len(lines) < 2 or lines[1].split(",") != ["frame", "time"] + labels:
        raise _error(source, "", "the header must be frame,time and the skeleton's "
                                 "channels", line=2)
    width = 2 + len(labels)
    body = lines[2:]
    while body and not body[-1].strip():
        body.pop()
    values = np.empty((len(body), len(labels)))
    for i, row in enumerate(body):
        cells = row.split(",")
        if len(cells) != width:
            raise _error(source, "", f"expected {width} values, found {len(cells)}", line=i + 3)
        try:
            numbers = [float(c) for c in cells]
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise _error(source, "", f"not a number: {bad!r}", line=i + 3) from None
        if numbers[0] != i:
            raise _error(source, "", f"frame number {cells[0]} where {i} was expected",
                         line=i + 3)
        row_values = np.array(numbers[2:])
        bad_value = ~(np.abs(row_values) <= bvh.MAX_ABS_VALUE)
        if bad_value.any():
            k = int(np.argmax(bad_value))
            raise _error(source, "", f"{labels[k]} = {cells[2 + k]} is not finite or beyond "
                                     f"+-{bvh.MAX_ABS_VALUE:g}", line=i + 3)
        values[i] = row_values
    return _from_channels(skeleton, values, frame_time, mode, source, "")


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
