"""Motion graph files (``.npz``): a :class:`~mocapcli.ops.graph.model.MotionGraph`, whole.

The file is a numpy ``.npz`` archive (zip, deflated) holding everything a walk needs, so
``graph synth`` reads only this file:

* ``graph``: a JSON header: ``format`` (:data:`GRAPH_FORMAT`), ``version``, the clips'
  names and source SHA-256 hashes, the label names, ``blend_frames`` and the build
  parameters (window, threshold and how it was chosen, weights...);
* per clip ``k``: ``clip{k}.rotations (T, J, 4)`` (local unit quaternions, w first),
  ``clip{k}.translations (T, J, 3)`` (file units), ``clip{k}.frame_time``, the skeleton
  (``clip{k}.names``, ``.parents``, ``.offsets``, ``.end_sites``, ``.channels`` as JSON)
  and ``clip{k}.labels (T, L)`` (which labels each frame carries);
* the graph: ``node_clip``, ``node_frame``, ``edge_from``, ``edge_to``, ``edge_kind``,
  ``edge_cost``.

Clips are stored as their float64 arrays rather than BVH text: a BVH file holds Euler
angles, and reading them back gives quaternions a last bit away from the clips the graph
was built from; with the arrays, a graph loaded from its file is the very graph that was
built, so a pipeline that builds and walks a graph in one run and one that walks the
saved file give the same bytes.

The bytes are deterministic: numpy writes every zip entry with a fixed date, every
array is written in C order with a fixed dtype, and the header is JSON with sorted keys.
Two builds of the same clips with the same parameters give identical files.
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
from mocapcli.io.files import read_bytes, write_bytes

__all__ = ["GRAPH_FORMAT", "GRAPH_VERSION", "graph_bytes", "graph_fields", "read_graph_fields",
           "write_graph", "is_graph_file", "not_a_graph"]

#: The ``format`` of a graph file's header.
GRAPH_FORMAT = "mocapcli-motion-graph"
GRAPH_VERSION = 1
_HEADER = "graph"
_GRAPH_ARRAYS = (("node_clip", "<i8"), ("node_frame", "<i8"), ("edge_from", "<i8"),
                 ("edge_to", "<i8"), ("edge_kind", "<i8"), ("edge_cost", "<f8"))


def _text(value: str) -> np.ndarray:
    """A string as a uint8 array (no pickles, no numpy unicode width quirks)."""
    return np.frombuffer(value.encode("utf-8"), dtype=np.uint8)


def graph_bytes(graph: Any) -> bytes:
    """The ``.npz`` bytes of ``graph``, a :class:`~mocapcli.ops.graph.model.MotionGraph`
    (read by its attributes: io does not import ops)."""
    header = {
        "format": GRAPH_FORMAT, "version": GRAPH_VERSION,
        "clip_names": list(graph.clip_names), "clip_hashes": list(graph.clip_hashes),
        "label_names": list(graph.label_names), "blend_frames": int(graph.blend_frames),
        "params": graph.params,
    }
    arrays: dict[str, Any] = {_HEADER: _text(json.dumps(header, sort_keys=True,
                                                        allow_nan=False))}
    for k, clip in enumerate(graph.clips):
        sk = clip.skeleton
        p = f"clip{k}."
        arrays[p + "rotations"] = np.asarray(clip.rotations, dtype="<f8")
        arrays[p + "translations"] = np.asarray(clip.translations, dtype="<f8")
        arrays[p + "frame_time"] = np.asarray(clip.frame_time, dtype="<f8")
        arrays[p + "names"] = _text(json.dumps(list(sk.names)))
        arrays[p + "channels"] = _text(json.dumps([list(c) for c in sk.channels]))
        arrays[p + "parents"] = np.asarray(sk.parents, dtype="<i8")
        arrays[p + "offsets"] = np.asarray(sk.offsets, dtype="<f8")
        arrays[p + "end_sites"] = np.asarray(sk.end_sites, dtype=bool)
        arrays[p + "labels"] = np.asarray(graph.frame_labels[k], dtype=bool)
    for name, dtype in _GRAPH_ARRAYS:
        arrays[name] = np.asarray(getattr(graph, name), dtype=dtype)
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.require(v, requirements="C") for k, v in arrays.items()})
    return buf.getvalue()


def write_graph(graph: Any, path: str) -> None:
    """Write ``graph`` to ``path`` atomically."""
    write_bytes(path, graph_bytes(graph))


def is_graph_file(data: bytes) -> bool:
    """Whether ``data`` is a zip archive holding a graph header (a cheap check)."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            return f"{_HEADER}.npy" in z.namelist()
    except (zipfile.BadZipFile, ValueError, OSError):
        return False


def not_a_graph(why: str, source: str | None) -> MocapError:
    """The error for a file that is not a graph: what it is, and how to make one."""
    return MocapError(f"not a motion graph file ({why}); make one with "
                      "'mocapcli graph build CLIP... -o GRAPH.npz'", path=source)


def graph_fields(data: bytes, *, source: str | None = None) -> dict[str, Any]:
    """The keyword arguments of :class:`~mocapcli.ops.graph.model.MotionGraph` stored in
    ``data`` (a graph file's bytes): ``MotionGraph(**graph_fields(data))`` is the graph.
    MocapError naming ``source`` when it is not a graph file or is damaged."""
    def bad(why: str) -> MocapError:
        return not_a_graph(why, source)

    if not is_graph_file(data):
        raise bad("no graph header" if data[:2] == b"PK" else "not an .npz archive")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            header = json.loads(bytes(z[_HEADER]).decode("utf-8"))
            if not isinstance(header, dict) or header.get("format") != GRAPH_FORMAT:
                raise bad("its header is not a mocapcli graph's")
            if header.get("version") != GRAPH_VERSION:
                raise MocapError(f"motion graph file version {header.get('version')!r}: "
                                 f"this mocapcli reads version {GRAPH_VERSION}", path=source)
            names = header["clip_names"]
            clips, labels = [], []
            for k in range(len(names)):
                p = f"clip{k}."
                sk = Skeleton(tuple(json.loads(bytes(z[p + "names"]).decode("utf-8"))),
                              z[p + "parents"].astype(np.intp), z[p + "offsets"],
                              tuple(tuple(c) for c in json.loads(
                                  bytes(z[p + "channels"]).decode("utf-8"))),
                              z[p + "end_sites"])
                clips.append(Motion(sk, z[p + "rotations"], z[p + "translations"],
                                    float(z[p + "frame_time"])))
                labels.append(z[p + "labels"])
            arrays = {name: z[name] for name, _ in _GRAPH_ARRAYS}
            return {"clips": tuple(clips), "clip_names": tuple(names),
                    "clip_hashes": tuple(header["clip_hashes"]),
                    "label_names": tuple(header["label_names"]),
                    "frame_labels": tuple(labels),
                    "blend_frames": int(header["blend_frames"]),
                    "params": dict(header.get("params") or {}), **arrays}
    except MocapError as err:
        raise err.located(source) from None
    except (KeyError, ValueError, TypeError, OSError, zipfile.BadZipFile,
            UnicodeDecodeError, EOFError) as err:
        raise bad(f"damaged: {type(err).__name__}: {err}") from None


def read_graph_fields(path: str) -> dict[str, Any]:
    """:func:`graph_fields` of the file at ``path``."""
    return graph_fields(read_bytes(path), source=str(path))
