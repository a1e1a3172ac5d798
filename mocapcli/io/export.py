"""Writing motions in other formats: NPZ, CSV and JSON.

Every format states its conventions inside the file: quaternions are w-first local
rotations, Euler channels are in degrees in each joint's own order, lengths are in
the source file's units, time in seconds.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Callable
from pathlib import PurePath
from typing import Any

import numpy as np

from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.errors import MocapError
from mocapcli.io import bvh, readback
from mocapcli.io.files import write_bytes

__all__ = ["FORMATS", "format_from_path", "write_motion", "motion_bytes", "motion_buffer",
           "to_jsonable", "REPORT_DIGITS", "REPORT_ZERO"]

FORMATS = ("bvh", "npz", "csv", "json")

#: Significant digits of the floats in reports (``--json``, report outputs, manifests).
#: Reruns must write the same bytes, and the last of a double's 17 digits is not
#: reproducible: the summation order inside BLAS kernels depends on the data's memory
#: alignment and the thread split, which change with the load and the heap's history.
#: Twelve digits keep far more than any report's use needs (reports are compared at
#: 1e-7 relative at most) while leaving several digits of margin above that noise
#: (about 1e-16 relative, amplified to 1e-13 at worst by the solvers).
REPORT_DIGITS = 12
#: Report floats smaller in magnitude than this are written as 0. Residuals of exact
#: solves (an IK error of 1.7e-13 cm, a bone length change of 1e-13) are rounding noise
#: that differs between reruns in every digit, which significant digits cannot fix.
#: Reports give lengths, angles, times and masses; a billionth of a metre, centimetre,
#: degree, second or kilogram is zero for every use (spacetime reports already round
#: to 9 decimals).
REPORT_ZERO = 1e-9


def format_from_path(path: str, given: str | None = None) -> str:
    """The output format: ``given`` if set, else inferred from the suffix."""
    if given:
        if given not in FORMATS:
            raise MocapError(f"unknown format {given!r}: use one of {', '.join(FORMATS)}")
        return given
    suffix = str(path).rsplit(".", 1)[-1].lower() if "." in str(path) else ""
    if suffix in FORMATS:
        return suffix
    if str(path) == "-":
        return "bvh"
    raise MocapError(f"cannot tell the format from {path!r}: use a .bvh/.npz/.csv/.json "
                     "suffix or --format")


def to_jsonable(obj: Any, convert: Callable[[Any], Any] | None = None, *,
                digits: int | None = REPORT_DIGITS) -> Any:
    """``obj`` as plain JSON data: numpy arrays and scalars as lists and numbers, tuples
    as lists, paths as POSIX strings, objects with ``to_dict()`` as their dict, and
    NaN or infinite floats as None (JSON has no such numbers). Floats are rounded to
    ``digits`` significant digits (:data:`REPORT_DIGITS`), and those below
    :data:`REPORT_ZERO` in magnitude written as 0, so that reruns write the same bytes;
    ``digits=None`` keeps floats as they are (values a user gave).

    ``convert`` is tried first on every value; it returns the replacement, or
    ``NotImplemented`` to leave the value to the rules above. Anything else raises
    TypeError.

    Examples
    --------
    >>> from mocapcli.io.export import to_jsonable
    >>> to_jsonable({"error": 0.1 + 0.2, "frames": (1, 2)})
    {'error': 0.3, 'frames': [1, 2]}
    >>> to_jsonable(0.1 + 0.2, digits=None), to_jsonable([1.7e-13, -2e-16])
    (0.30000000000000004, [0.0, 0.0])
    """
    if convert is not None:
        out = convert(obj)
        if out is not NotImplemented:
            return out
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v, convert, digits=digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, convert, digits=digits) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist(), convert, digits=digits)
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item(), convert, digits=digits)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, float) and digits is not None:
        if abs(obj) < REPORT_ZERO:
            return 0.0
        # Through the decimal text: the nearest double to the rounded decimal, the
        # same for every rerun whose values agree to ``digits`` digits.
        return float(f"{obj:.{digits}g}")
    if isinstance(obj, PurePath):
        return obj.as_posix()
    if obj is None or isinstance(obj, (str, int, float, bool)):
        return obj
    if callable(getattr(obj, "to_dict", None)):
        return to_jsonable(obj.to_dict(), convert, digits=digits)
    raise TypeError(f"cannot write a {type(obj).__name__} as JSON")


def _skeleton_dict(motion: Motion) -> dict:
    sk = motion.skeleton
    return {
        "names": list(sk.names),
        "parents": sk.parents.tolist(),
        "offsets": sk.offsets.tolist(),
        "channels": [list(c) for c in sk.channels],
        "end_sites": sk.end_sites.tolist(),
    }


def _fmt(x: np.ndarray, precision: int) -> str:
    return bvh.format_rows(np.atleast_2d(x), precision)


def motion_bytes(motion: Motion, fmt: str, *, precision: int = bvh.DEFAULT_PRECISION,
                 positions: bool = False, nonroot_positions: str = "replace") -> bytes:
    """The file contents for ``motion`` in format ``fmt``.

    ``positions=True`` stores world joint positions (file units) instead of channels.
    """
    return bytes(_motion_data(motion, fmt, precision=precision, positions=positions,
                              nonroot_positions=nonroot_positions))


def _in_range(table: np.ndarray, labels: list[str]) -> None:
    """Refuse a table of values with one beyond the BVH reader's limit
    (:data:`~mocapcli.io.bvh.MAX_ABS_VALUE`) or not finite, naming its column and frame:
    in every format, values no recording can have are refused as the reader refuses
    them (JSON and CSV have no infinity, and ``1e302`` rounded to 6 decimals is one)."""
    flat = table.reshape(len(table), int(np.prod(table.shape[1:])))
    bad = ~(np.abs(flat) <= bvh.MAX_ABS_VALUE)
    if bad.any():
        frame, column = divmod(int(np.argmax(bad)), flat.shape[1])
        label = labels[column] if column < len(labels) else str(column)
        raise MocapError(f"cannot write {label} = {flat[frame, column]:g} in frame "
                         f"{frame}: values must be finite and within +-{bvh.MAX_ABS_VALUE:g}")


def _motion_data(motion: Motion, fmt: str, *, precision: int, positions: bool,
                 nonroot_positions: str) -> bytes | bytearray:
    """:func:`motion_bytes`, as a bytearray for BVH (built in place, not copied)."""
    if fmt == "bvh":
        if positions:
            raise MocapError("--positions needs a csv, json or npz output, not bvh")
        return bvh.bvh_bytes(motion, precision=precision, nonroot_positions=nonroot_positions)
    sk = motion.skeleton
    times = motion.times
    if positions:
        pos = world_positions(motion)
        labels = [f"{n}.{a}" for n in sk.names for a in "xyz"]
        table = pos.reshape(motion.n_frames, 3 * sk.n_joints)
        kind = "world joint positions (file units)"
    else:
        table = bvh.channel_values(motion, nonroot_positions=nonroot_positions)
        labels = bvh.channel_labels(sk)
        kind = "BVH channels (degrees, file units)"
    far = ~(np.abs(sk.offsets) <= bvh.MAX_ABS_VALUE)
    if far.any():
        raise MocapError(f"cannot write the offset of {sk.names[int(np.argmax(far.any(axis=1)))]}: "
                         f"offsets must be finite and within +-{bvh.MAX_ABS_VALUE:g}")
    _in_range(table, labels)
    if fmt == "csv":
        # A channel CSV starts with its skeleton (a '#' comment line) so that it can be
        # read back; a positions CSV cannot be, and keeps its plain header.
        meta = "" if positions else readback.csv_meta_line(motion, nonroot_positions)
        header = meta + ",".join(["frame", "time"] + labels) + "\n"
        rows = _fmt(np.hstack([times[:, None], table]), precision).replace(" ", ",") \
            if motion.n_frames else ""
        body = "".join(f"{i},{row}\n" for i, row in enumerate(rows.splitlines()))
        return (header + body).encode("utf-8")
    if fmt == "json":
        doc = {
            "format": "mocapcli-motion",
            "version": 1,
            "content": kind,
            "frame_time": motion.frame_time,
            "n_frames": motion.n_frames,
            "skeleton": _skeleton_dict(motion),
            "columns": labels,
            "frames": np.round(table, precision).tolist(),
        }
        if nonroot_positions != "replace" and not positions:
            # Stated only when it is not the default, so that files written with the
            # default keep their bytes; the reader takes the default when absent.
            doc["nonroot_positions"] = nonroot_positions
        return (json.dumps(doc, indent=None, separators=(",", ":")) + "\n").encode("utf-8")
    if fmt == "npz":
        buf = io.BytesIO()
        # Values typed Any: checked for Python >= 3.11, the unpacked dict below would
        # also be matched against savez's allow_pickle: bool.
        arrays: dict[str, Any] = {
            "rotations": motion.rotations,            # (T, J, 4) local, w first
            "translations": motion.translations,      # (T, J, 3) local, file units
            "frame_time": np.float64(motion.frame_time),
            "names": np.array(sk.names),
            "parents": sk.parents,
            "offsets": sk.offsets,
            "end_sites": sk.end_sites,
            "channels": np.array(json.dumps([list(c) for c in sk.channels])),
            "conventions": np.array("rotations: local unit quaternions w-first; translations "
                                    "and offsets: file units; frame_time: seconds"),
        }
        if positions:
            arrays["positions"] = world_positions(motion)
        # numpy writes every zip entry with a fixed date, so the bytes are deterministic.
        # C order always: the file's bytes must not depend on how an edit laid the
        # arrays out in memory (same values, same file).
        ordered: dict[str, Any] = {k: np.asarray(v, order="C") for k, v in arrays.items()}
        np.savez(buf, **ordered)
        return buf.getvalue()
    raise MocapError(f"unknown format {fmt!r}")


def motion_buffer(motion: Motion, fmt: str, *, precision: int = bvh.DEFAULT_PRECISION,
                  positions: bool = False, nonroot_positions: str = "replace",
                  ) -> bytes | bytearray:
    """:func:`motion_bytes` without the copy: BVH as the bytearray it was built in."""
    return _motion_data(motion, fmt, precision=precision, positions=positions,
                        nonroot_positions=nonroot_positions)


def write_motion(motion: Motion, path: str, *, fmt: str | None = None,
                 precision: int = bvh.DEFAULT_PRECISION, positions: bool = False,
                 nonroot_positions: str = "replace") -> None:
    """Write ``motion`` to ``path`` atomically in the given or inferred format."""
    fmt = format_from_path(path, fmt)
    try:
        data = _motion_data(motion, fmt, precision=precision, positions=positions,
                            nonroot_positions=nonroot_positions)
    except MocapError as err:
        raise err.located(path) from None
    write_bytes(path, data)


def table_csv(header: list[str], rows: np.ndarray, *, integer_columns: int = 1,
              digits: int = 9) -> str:
    """A numeric table as CSV text: the header, then one line per row, the first
    ``integer_columns`` columns as integers and the rest with ``digits`` significant
    digits; NaN (a value that does not exist on that row) is an empty field."""
    lines = [",".join(header)]
    for row in np.asarray(rows, dtype=np.float64):
        cells = [str(int(v)) for v in row[:integer_columns]]
        cells += ["" if np.isnan(v) else f"{v:.{digits}g}" for v in row[integer_columns:]]
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"
