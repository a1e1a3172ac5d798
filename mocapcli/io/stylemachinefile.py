"""Style machine files (``.npz``): a :class:`~mocapcli.ops.style.machine.model.StyleMachine`,
whole.

A numpy ``.npz`` archive (no pickles) holding:

* ``style_machine``: a JSON header: ``format`` (:data:`STYLE_MACHINE_FORMAT`),
  ``version``, the style names, the frame time and the provenance (``info``: clips,
  their styles and hashes, parameters, the learning curve);
* the HMM: ``log_start``, ``transitions``, ``mean_base``, ``mean_style``,
  ``variances``, ``dwell_base``, ``dwell_style``, ``pca_mean``, ``pca_components``;
* the template frame on the training skeleton: ``template.rotations (1, J, 4)``,
  ``template.translations (1, J, 3)`` and the skeleton (``template.names``,
  ``.parents``, ``.offsets``, ``.end_sites``, ``.channels``);
* ``extra.NAME``: the feature layout and root scales the model carries
  (:attr:`StyleMachine.arrays`), as they are.

io does not import ops: :func:`style_machine_bytes` reads the model by its attributes and
:func:`style_machine_fields` gives the keyword arguments of ``StyleMachine``
(:mod:`mocapcli.pipeline.artifacts` makes the object). The bytes are deterministic
(numpy's zip entries have a fixed date; the header is JSON with sorted keys).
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

__all__ = ["STYLE_MACHINE_FORMAT", "STYLE_MACHINE_VERSION", "style_machine_bytes",
           "style_machine_fields", "is_style_machine_file", "not_a_style_machine"]

STYLE_MACHINE_FORMAT = "mocapcli-style-machine"
STYLE_MACHINE_VERSION = 1
_HEADER = "style_machine"
_ARRAYS = ("log_start", "transitions", "mean_base", "mean_style", "variances", "dwell_base",
           "dwell_style", "pca_mean", "pca_components")
_EXTRA = "extra."


def _text(value: str) -> np.ndarray:
    return np.frombuffer(value.encode("utf-8"), dtype=np.uint8)


def style_machine_bytes(model: Any) -> bytes:
    """The ``.npz`` bytes of a style machine."""
    header = {"format": STYLE_MACHINE_FORMAT, "version": STYLE_MACHINE_VERSION,
              "style_names": list(model.style_names), "frame_time": float(model.frame_time),
              "info": model.info}
    arrays: dict[str, Any] = {_HEADER: _text(json.dumps(header, sort_keys=True,
                                                        allow_nan=False))}
    for name in _ARRAYS:
        arrays[name] = np.asarray(getattr(model, name), dtype="<f8")
    t = model.template
    sk = t.skeleton
    arrays["template.rotations"] = np.asarray(t.rotations, dtype="<f8")
    arrays["template.translations"] = np.asarray(t.translations, dtype="<f8")
    arrays["template.names"] = _text(json.dumps(list(sk.names)))
    arrays["template.channels"] = _text(json.dumps([list(c) for c in sk.channels]))
    arrays["template.parents"] = np.asarray(sk.parents, dtype="<i8")
    arrays["template.offsets"] = np.asarray(sk.offsets, dtype="<f8")
    arrays["template.end_sites"] = np.asarray(sk.end_sites, dtype=bool)
    for name in sorted(model.arrays):
        arrays[_EXTRA + name] = np.asarray(model.arrays[name])
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.require(v, requirements="C") for k, v in arrays.items()})
    return buf.getvalue()


def is_style_machine_file(data: bytes) -> bool:
    """Whether ``data`` is a zip archive holding a style machine header."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            return f"{_HEADER}.npy" in z.namelist()
    except (zipfile.BadZipFile, ValueError, OSError):
        return False


def not_a_style_machine(why: str, source: str | None) -> MocapError:
    """The error for a file that is not a style machine, and how to make one."""
    return MocapError(f"not a style machine file ({why}); make one with 'mocapcli style "
                      "machine learn CLIP... --styles LABELS -o SM.npz'", path=source)


def style_machine_fields(data: bytes, *, source: str | None = None) -> dict[str, Any]:
    """The keyword arguments of ``StyleMachine`` stored in ``data``."""
    if not is_style_machine_file(data):
        raise not_a_style_machine("no style machine header" if data[:2] == b"PK"
                                  else "not an .npz archive", source)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            header = json.loads(bytes(z[_HEADER]).decode("utf-8"))
            if not isinstance(header, dict) or header.get("format") != STYLE_MACHINE_FORMAT:
                raise not_a_style_machine("its header is not a mocapcli style machine's",
                                          source)
            if header.get("version") != STYLE_MACHINE_VERSION:
                raise MocapError(f"style machine file version {header.get('version')!r}: this "
                                 f"mocapcli reads version {STYLE_MACHINE_VERSION}", path=source)
            sk = Skeleton(tuple(json.loads(bytes(z["template.names"]).decode("utf-8"))),
                          z["template.parents"].astype(np.intp), z["template.offsets"],
                          tuple(tuple(c) for c in json.loads(
                              bytes(z["template.channels"]).decode("utf-8"))),
                          z["template.end_sites"])
            frame_time = float(header["frame_time"])
            template = Motion(sk, z["template.rotations"], z["template.translations"],
                              frame_time)
            extra = {k[len(_EXTRA):]: z[k] for k in z.files if k.startswith(_EXTRA)}
            return {"style_names": tuple(header["style_names"]),
                    **{name: z[name] for name in _ARRAYS}, "frame_time": frame_time,
                    "template": template, "arrays": extra,
                    "info": dict(header.get("info") or {})}
    except MocapError as err:
        raise err.located(source) from None
    except (KeyError, ValueError, TypeError, OSError, zipfile.BadZipFile,
            UnicodeDecodeError, EOFError) as err:
        raise not_a_style_machine(f"damaged: {type(err).__name__}: {err}", source) from None
