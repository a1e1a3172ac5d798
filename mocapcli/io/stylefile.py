"""Learned style files (``.npz``): a pose model, its feature layout and its provenance.

A numpy ``.npz`` archive, no pickles:

* ``style``: a JSON header (uint8 text): ``format`` (:data:`STYLE_FORMAT`), ``version``,
  ``model`` (``sgplvm``, ``pca``, ``gmm``), the learning options and hyperparameters, the
  sources (path, SHA-256, frames) and the learning curve;
* ``layout_*``: the feature layout (:class:`mocapcli.ops.style.features.FeatureLayout`),
  including the skeleton's joint names;
* ``model_*``: the model's arrays.

io does not import ops: this module moves named arrays and the header;
:mod:`mocapcli.pipeline.styles` makes them into a model.
"""

from __future__ import annotations

import io
import json
import zipfile
from typing import Any

import numpy as np

from mocapcli.errors import MocapError
from mocapcli.io.files import read_bytes, write_bytes

__all__ = ["STYLE_FORMAT", "STYLE_VERSION", "style_bytes", "style_fields", "read_style_fields",
           "write_style"]

STYLE_FORMAT = "mocapcli-style"
STYLE_VERSION = 1
_HEADER = "style"


def style_bytes(arrays: dict[str, np.ndarray], header: dict[str, Any]) -> bytes:
    """The ``.npz`` bytes of a style's arrays and header (deterministic)."""
    head = dict(header, format=STYLE_FORMAT, version=STYLE_VERSION)
    text = json.dumps(head, sort_keys=True, allow_nan=False)
    out: dict[str, Any] = {_HEADER: np.frombuffer(text.encode("utf-8"), dtype=np.uint8)}
    out.update({k: np.asarray(v, order="C") for k, v in sorted(arrays.items())})
    buf = io.BytesIO()
    np.savez_compressed(buf, **out)
    return buf.getvalue()


def write_style(path: str, arrays: dict[str, np.ndarray], header: dict[str, Any]) -> None:
    write_bytes(path, style_bytes(arrays, header))


def style_fields(data: bytes, *, source: str | None = None
                 ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """``(arrays, header)`` of a style file's bytes; MocapError if it is not one."""
    what = source or "style file"
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as err:
        raise MocapError(f"not a style file (.npz from `mocapcli style learn`): {err}",
                         path=source) from None
    if _HEADER not in arrays:
        raise MocapError("not a style file (no style header; made by `mocapcli style learn`?)",
                         path=source)
    try:
        header = json.loads(arrays.pop(_HEADER).tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise MocapError("not a style file (unreadable header)", path=source) from None
    if not isinstance(header, dict) or header.get("format") != STYLE_FORMAT:
        raise MocapError(f"{what} is not a style file (format {header.get('format')!r})"
                         if isinstance(header, dict) else "not a style file", path=source)
    if header.get("version") != STYLE_VERSION:
        raise MocapError(f"style file version {header.get('version')} is not supported "
                         f"(this mocapcli reads version {STYLE_VERSION})", path=source)
    return arrays, header


def read_style_fields(path: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    return style_fields(read_bytes(path), source=str(path))
