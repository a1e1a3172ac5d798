"""glTF 2.0 / GLB reading and writing of skinned skeletons and their animation.

Only the standard library and numpy: the JSON document (``json``), its binary buffers
(a GLB's BIN chunk, ``data:`` URIs, or files beside a ``.gltf``) read as numpy views of
the accessors (Khronos, *glTF 2.0 Specification*, 2021, sections 3.6 and 4.4).

Reading
-------
*The skeleton* is a skin's joints (the first skin, or ``skin=``), with any node between
two joints, and their lowest common ancestor as the root, in depth-first order of the
nodes' ``children``. Each joint's offset is its node's rest translation; nodes may give
``matrix`` or TRS. Everything above the root (``Z_UP`` and ``Armature`` nodes, an
armature's scale) is baked into the root's rotation and translation per frame, and a
uniform scale there into every offset, so the motion is in the scene's world frame:
**metres, Y up**, as glTF defines. Scale on a joint cannot be kept by a BVH skeleton: a
joint whose scale differs from 1 by more than :data:`SCALE_TOL` is refused.

*Rest rotations.* A glTF node has a rest rotation, a BVH joint does not (its rest pose is
all rotations zero). Each joint's local rotation in the motion is its node's rotation at
that frame (animated, or the node's rest rotation when no channel drives it), and its
offset is the node's translation, so the chain ``parent * T(offset) * R(rotation)`` is the
glTF node chain itself and world positions are exact, frame by frame. The motion's zero
pose is then the glTF skeleton with every rotation removed (not its bind pose); the bind
pose is the skin's ``inverseBindMatrices``, which belong to the mesh and are not kept.
The other choice, re-expressing every joint in a world-aligned frame so that the zero
pose is the rest pose, changes every rotation by constants and could not give back
identical node transforms.

*Time.* One animation (the first, or ``animation=`` by name or index) is sampled at its
keys when all of its keys lie on one uniform grid (within :data:`GRID_TOL` of a step):
the keys are kept exactly and the frame time is that step (snapped to ``1/n`` s for an
integer ``n`` when float32 times agree with it). Otherwise it is resampled at ``fps``
(:data:`DEFAULT_RESAMPLE_FPS`). ``LINEAR`` interpolates translations linearly and
rotations by slerp, ``STEP`` holds, ``CUBICSPLINE`` is the spec's Hermite spline (and a
normalized quaternion). ``weights`` (morph target) channels are ignored.

Writing
-------
A motion becomes one node per joint (End Sites included, so bones keep their tails), a
skin over them with inverse bind matrices of the zero pose, one animation with a
``rotation`` channel per joint with rotation channels and a ``translation`` channel per
joint with position channels, sampled per frame and ``LINEAR``, and a minimal mesh: one
small triangle weighted to the root, because a skin must be used by a skinned mesh node
(otherwise the validator reports it unused and importers such as Blender's or three.js
have no skinned mesh to build the armature for). Lengths are written in metres and Y up
(``units``/``up``, guessed by default as everywhere in mocapcli); the BVH channel layout,
End Sites, frame time and file units are kept in ``extras`` so that our own files read
back as the motion that was written (rotations to float32 precision).

Bad input is a :class:`~mocapcli.errors.GltfError` naming the file and the JSON pointer
of the bad object (``/accessors/3``), or the GLB chunk.
"""

from __future__ import annotations

import base64
import json
import os
import struct
from dataclasses import dataclass
from urllib.parse import unquote

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import resolve_units
from mocapcli.errors import GltfError
from mocapcli.io.files import read_bytes, write_bytes

__all__ = [
    "parse_gltf", "read_gltf", "gltf_bytes", "write_gltf", "gltf_document", "GltfAnimation",
    "animation_names", "DEFAULT_RESAMPLE_FPS", "SCALE_TOL", "GRID_TOL", "READ_ROTATION_ORDER",
]

#: Frame rate used when an animation's keys are not on one uniform grid.
DEFAULT_RESAMPLE_FPS = 30.0
#: How far a joint's scale may be from 1: float32 rounding of exported unit scales
#: (CesiumMan has 1.0000001) is accepted, a real scale is refused (BVH has none).
SCALE_TOL = 1e-5
#: Keys count as on a uniform grid when each lies within this fraction of a step of
#: ``t0 + k * step`` (float32 times of a 2-minute clip at 120 Hz are off by ~1e-3 step
#: at most, a hand-keyed clip is off by whole fractions).
GRID_TOL = 1e-2
#: A step snaps to ``1/n`` seconds when its rate is within this of the integer ``n``:
#: float32 key times give 29.99999 Hz for a 30 Hz export.
RATE_SNAP_TOL = 1e-4
#: Sample times closer than this to a key (relative, at least 1 s scale) are at the key:
#: float32 key times are off by up to 6e-8 relative.
KEY_TIME_TOL = 1e-6
#: Translation keys that stay within this of the node's rest translation (relative to
#: its length, plus an absolute 1e-9 m) are float32 copies of it, not motion: the joint
#: gets no position channels.
TRANSLATION_HOLD_TOL = 1e-6
#: The Euler order of the rotation channels of a skeleton read from a foreign file.
READ_ROTATION_ORDER = "ZXY"
#: Size of the written triangle, as a fraction of the skeleton's extent.
_TRIANGLE_FRACTION = 0.01

_GLB_MAGIC = 0x46546C67  # "glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942
_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_COMPONENT_TYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
                    5125: np.uint32, 5126: np.float32}
_INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
_PATHS = {"translation": 3, "rotation": 4, "scale": 3}
#: Rotation taking Z-up coordinates to Y-up ones (-90 degrees about X): (x, y, z) -> (x, z, -y).
_Z_TO_Y_UP = quat.from_axis_angle([1.0, 0.0, 0.0], -np.pi / 2)
_EXTRAS = "mocapcli"


# --------------------------------------------------------------------------- container
def _glb_chunks(data: bytes, source: str | None) -> tuple[dict, bytes | None]:
    """The JSON document and the BIN chunk (or None) of a GLB file."""
    def bad(msg: str) -> GltfError:
        return GltfError(f"GLB: {msg}", path=source)
    if len(data) < 12:
        raise bad(f"truncated header: {len(data)} bytes, a GLB header has 12")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if version != 2:
        raise bad(f"version {version}, only glTF 2 is supported")
    if length > len(data):
        raise bad(f"truncated: the header says {length} bytes, the file has {len(data)}")
    offset = 12
    chunks: list[tuple[int, bytes]] = []
    while offset < length:
        if offset + 8 > length:
            raise bad(f"truncated chunk {len(chunks)} header at byte {offset}")
        size, kind = struct.unpack_from("<II", data, offset)
        if offset + 8 + size > length:
            raise bad(f"truncated chunk {len(chunks)}: it needs {size} bytes at byte "
                      f"{offset + 8}, the file has {length - offset - 8}")
        chunks.append((kind, data[offset + 8:offset + 8 + size]))
        offset += 8 + size
    if not chunks or chunks[0][0] != _CHUNK_JSON:
        raise bad("the first chunk is not JSON")
    doc = _json(chunks[0][1], source)
    binary = next((c for k, c in chunks[1:] if k == _CHUNK_BIN), None)
    return doc, binary


def _json(text: bytes, source: str | None) -> dict:
    try:
        doc = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GltfError(f"not glTF JSON: {exc}", path=source) from None
    if not isinstance(doc, dict):
        raise GltfError("not glTF JSON: the document is not an object", path=source)
    version = str(doc.get("asset", {}).get("version", ""))
    if not version.startswith("2"):
        raise GltfError(f"/asset/version: {version or 'missing'}, only glTF 2.0 is supported",
                        path=source)
    return doc


class _Document:
    """A glTF document with its buffers, and checked access to its objects."""

    def __init__(self, doc: dict, binary: bytes | None, base: str | None, source: str | None):
        self.doc, self.binary, self.base, self.source = doc, binary, base, source
        # Keyed by the index as written (validated by ``get``, which names a bad one).
        self._buffers: dict[object, bytes] = {}
        self._accessors: dict[object, NDArray[np.float64]] = {}

    def error(self, pointer: str, msg: str) -> GltfError:
        return GltfError(f"{pointer}: {msg}", path=self.source)

    def get(self, kind: str, index: object, where: str) -> dict:
        items = self.doc.get(kind, [])
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
            raise self.error(where, f"{kind[:-1]} {index!r} does not exist "
                                    f"(/{kind} has {len(items)})")
        item = items[index]
        if not isinstance(item, dict):
            raise self.error(f"/{kind}/{index}", "is not an object")
        return item

    def buffer(self, index: object, where: str) -> bytes:
        if index in self._buffers:
            return self._buffers[index]
        buf = self.get("buffers", index, where)
        ptr = f"/buffers/{index}"
        uri = buf.get("uri")
        if uri is None:
            if index != 0 or self.binary is None:
                raise self.error(ptr, "missing buffer: no uri and no GLB BIN chunk")
            data = self.binary
        elif uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            if not head.endswith(";base64"):
                raise self.error(ptr, "data URI is not base64")
            try:
                data = base64.b64decode(payload, validate=True)
            except ValueError:
                raise self.error(ptr, "data URI is not valid base64") from None
        else:
            if self.base is None:
                raise self.error(ptr, f"missing buffer: external file {uri!r} and no folder "
                                      "to read it from")
            path = os.path.join(self.base, unquote(uri))
            if not os.path.isfile(path):
                raise self.error(ptr, f"missing buffer: {uri!r} not found beside the file")
            data = read_bytes(path)
        length = buf.get("byteLength")
        if not isinstance(length, int) or length > len(data):
            raise self.error(ptr, f"byteLength {length!r} but the buffer has {len(data)} bytes")
        self._buffers[index] = data
        return data

    def accessor(self, index: object, where: str) -> NDArray[np.float64]:
        """(count, components) float64 values of an accessor (normalized ints scaled),
        decoded once (every channel of a sampled animation shares one time accessor)."""
        acc = self.get("accessors", index, where)
        if index in self._accessors:
            return self._accessors[index]
        ptr = f"/accessors/{index}"
        if "sparse" in acc:
            raise self.error(ptr + "/sparse", "sparse accessors are not supported")
        ctype, kind, count = acc.get("componentType"), acc.get("type"), acc.get("count")
        if ctype not in _COMPONENT_TYPES:
            raise self.error(ptr, f"componentType {ctype!r} is not a glTF component type")
        if kind not in _COMPONENTS:
            raise self.error(ptr, f"type {kind!r} is not a glTF accessor type")
        if not isinstance(count, int) or count < 1:
            raise self.error(ptr, f"count {count!r} must be a positive integer")
        dtype = np.dtype(_COMPONENT_TYPES[ctype]).newbyteorder("<")
        n = _COMPONENTS[kind]
        if "bufferView" not in acc:
            return np.zeros((count, n))
        view = self.get("bufferViews", acc["bufferView"], ptr + "/bufferView")
        vptr = f"/bufferViews/{acc['bufferView']}"
        data = self.buffer(view.get("buffer"), vptr + "/buffer")
        v_off, v_len = view.get("byteOffset", 0), view.get("byteLength")
        if not isinstance(v_len, int) or not isinstance(v_off, int) or v_off < 0 \
                or v_off + v_len > len(data):
            raise self.error(vptr, f"range {v_off}..{v_off}+{v_len} is outside buffer "
                                   f"{view.get('buffer')} ({len(data)} bytes)")
        elem = dtype.itemsize * n
        stride = view.get("byteStride") or elem
        a_off = acc.get("byteOffset", 0)
        need = a_off + stride * (count - 1) + elem
        if not isinstance(a_off, int) or a_off < 0 or need > v_len:
            raise self.error(ptr, f"out of range: {count} elements need {need} bytes of "
                                  f"bufferView {acc['bufferView']}, which has {v_len}")
        if kind.startswith("MAT") and dtype.itemsize < 4 and stride == elem:
            # Column padding of byte/short matrices (spec 3.6.2.4): not used for animation.
            raise self.error(ptr, "byte and short matrices are not supported")
        raw = np.ndarray((count, n), dtype=dtype, buffer=data, offset=v_off + a_off,
                         strides=(stride, dtype.itemsize))
        values = raw.astype(np.float64)
        if acc.get("normalized"):
            if dtype.kind == "u":
                values /= np.iinfo(dtype).max
            else:
                values = np.maximum(values / np.iinfo(dtype).max, -1.0)
        if not np.all(np.isfinite(values)):
            raise self.error(ptr, "contains NaN or infinite values")
        values.flags.writeable = False
        self._accessors[index] = values
        return values


def gltf_document(data: bytes, *, source: str | None = None,
                  base: str | None = None) -> _Document:
    """The parsed document of a GLB or a ``.gltf`` JSON text, with its buffers."""
    if len(data) >= 4 and struct.unpack_from("<I", data, 0)[0] == _GLB_MAGIC:
        doc, binary = _glb_chunks(bytes(data), source)
    else:
        doc, binary = _json(bytes(data), source), None
    return _Document(doc, binary, base, source)


# --------------------------------------------------------------------------- transforms
def _node_trs(d: _Document, i: int) -> tuple[NDArray, NDArray, NDArray]:
    """Rest ``(translation (3,), rotation wxyz (4,), scale (3,))`` of node ``i``."""
    node = d.get("nodes", i, f"/nodes/{i}")
    if "matrix" in node:
        m = np.asarray(node["matrix"], dtype=np.float64)
        if m.shape != (16,) or not np.all(np.isfinite(m)):
            raise d.error(f"/nodes/{i}/matrix", "must be 16 finite numbers")
        m = m.reshape(4, 4).T  # column-major in the file
        scale = np.linalg.norm(m[:3, :3], axis=0)
        if np.any(scale <= 0) or np.linalg.det(m[:3, :3]) <= 0:
            raise d.error(f"/nodes/{i}/matrix", "is not a rotation with a positive scale")
        return m[:3, 3].copy(), quat.from_matrix(m[:3, :3] / scale), scale
    t = np.asarray(node.get("translation", [0.0, 0.0, 0.0]), dtype=np.float64)
    r = np.asarray(node.get("rotation", [0.0, 0.0, 0.0, 1.0]), dtype=np.float64)
    s = np.asarray(node.get("scale", [1.0, 1.0, 1.0]), dtype=np.float64)
    for name, v, n in (("translation", t, 3), ("rotation", r, 4), ("scale", s, 3)):
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise d.error(f"/nodes/{i}/{name}", f"must be {n} finite numbers")
    norm = np.linalg.norm(r)
    if not abs(norm - 1.0) < 1e-3:
        raise d.error(f"/nodes/{i}/rotation", f"is not a unit quaternion (norm {norm:g})")
    return t, np.array([r[3], r[0], r[1], r[2]]) / norm, s


def _parents(d: _Document) -> dict[int, int]:
    parent: dict[int, int] = {}
    for i, node in enumerate(d.doc.get("nodes", [])):
        for c in node.get("children", []) if isinstance(node, dict) else []:
            d.get("nodes", c, f"/nodes/{i}/children")
            if c in parent:
                raise d.error(f"/nodes/{c}", "has two parents")
            parent[c] = i
    return parent


def _ancestors(parent: dict[int, int], i: int) -> list[int]:
    """``i`` and its ancestors, ``i`` first."""
    out = [i]
    while out[-1] in parent:
        out.append(parent[out[-1]])
        if len(out) > len(parent) + 1:
            raise GltfError(f"/nodes/{i}: the node hierarchy has a cycle")
    return out


# --------------------------------------------------------------------------- animation
@dataclass(frozen=True)
class GltfAnimation:
    """An animation of a file: its index, name and time span in seconds."""

    index: int
    name: str
    start: float
    end: float


@dataclass
class _Channel:
    node: int
    path: str
    times: NDArray[np.float64]      # (K,)
    values: NDArray[np.float64]     # (K, C), or (K, 3, C) for CUBICSPLINE
    interpolation: str


def _channels(d: _Document, a: int) -> list[_Channel]:
    anim = d.get("animations", a, f"/animations/{a}")
    samplers = anim.get("samplers", [])
    out = []
    key_times: dict[int, NDArray[np.float64]] = {}
    for c, ch in enumerate(anim.get("channels", [])):
        ptr = f"/animations/{a}/channels/{c}"
        target = ch.get("target", {})
        path = target.get("path")
        if path == "weights" or "node" not in target:
            continue
        if path not in _PATHS:
            raise d.error(ptr + "/target/path", f"{path!r} is not a glTF animation path")
        s = ch.get("sampler")
        if not isinstance(s, int) or not 0 <= s < len(samplers):
            raise d.error(ptr + "/sampler", f"sampler {s!r} does not exist")
        sampler, sptr = samplers[s], f"/animations/{a}/samplers/{s}"
        interp = sampler.get("interpolation", "LINEAR")
        if interp not in _INTERPOLATIONS:
            raise d.error(sptr + "/interpolation", f"{interp!r} is not LINEAR, STEP or "
                                                   "CUBICSPLINE")
        times = key_times.get(sampler.get("input"))
        if times is None:
            times = d.accessor(sampler.get("input"), sptr + "/input")[:, 0]
            if np.any(np.diff(times) <= 0):
                raise d.error(f"/accessors/{sampler['input']}", "key times must increase")
            key_times[sampler["input"]] = times
        values = d.accessor(sampler.get("output"), sptr + "/output")
        n = _PATHS[path]
        per_key = 3 if interp == "CUBICSPLINE" else 1
        if values.shape != (len(times) * per_key, n):
            raise d.error(f"/accessors/{sampler['output']}",
                          f"{values.shape[0]} x {values.shape[1]} values for {len(times)} "
                          f"{interp} keys of {path} (expected {len(times) * per_key} x {n})")
        if path == "rotation":
            values = values[:, [3, 0, 1, 2]]
        if per_key == 3:
            values = values.reshape(len(times), 3, n)
        d.get("nodes", target["node"], ptr + "/target/node")
        out.append(_Channel(target["node"], path, times, values, interp))
    return out


def _sample(ch: _Channel, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """(T, C) values of a channel at times ``t`` (clamped outside its keys)."""
    K = len(ch.times)
    keys = ch.values[:, 1] if ch.interpolation == "CUBICSPLINE" else ch.values
    if K == 1:
        return np.broadcast_to(keys[0], (len(t),) + keys.shape[1:]).copy()
    # Sample times within float32 rounding of a key are at the key (a 30 Hz frame at
    # 0.3 s and a key stored as 0.30000001 s).
    slack = KEY_TIME_TOL * np.maximum(np.abs(t), 1.0)
    if K == len(t) and np.all(np.abs(ch.times - t) <= slack):
        # Keys at the frames (every file we write, and uniform exports): the keys.
        # (Rotations are normalized once for the whole motion by the caller.)
        return keys.copy()
    k = np.clip(np.searchsorted(ch.times, t + slack, side="right") - 1, 0, K - 2)
    dt = ch.times[k + 1] - ch.times[k]
    u = np.clip((t - ch.times[k]) / dt, 0.0, 1.0)
    u[np.abs(t - ch.times[k]) <= slack] = 0.0
    u[np.abs(t - ch.times[k + 1]) <= slack] = 1.0
    u = u[:, None]
    a, b = keys[k], keys[k + 1]
    if ch.interpolation == "STEP":
        out = np.where(u >= 1.0, b, a)
    elif ch.interpolation == "LINEAR":
        if ch.path == "rotation":
            out = quat.slerp(a, b, u[:, 0])
        else:
            out = a + u * (b - a)
        # Exactly at a key the key itself, whatever the arithmetic rounds to.
        out = np.where(u == 0.0, a, np.where(u == 1.0, b, out))
    else:  # CUBICSPLINE (spec appendix C): Hermite with tangents scaled by the interval
        out_tangent, in_tangent = ch.values[k, 2], ch.values[k + 1, 0]
        u2, u3 = u * u, u * u * u
        out = ((2 * u3 - 3 * u2 + 1) * a + (u3 - 2 * u2 + u) * dt[:, None] * out_tangent
               + (-2 * u3 + 3 * u2) * b + (u3 - u2) * dt[:, None] * in_tangent)
    if ch.path == "rotation":
        out = quat.normalize(out)
    return out


def _frame_times(channels: list[_Channel], fps: float, stated: float | None
                 ) -> tuple[NDArray[np.float64], float]:
    """Sample times and the frame time of an animation (see the module docstring)."""
    if not channels:
        return np.zeros(1), 1.0 / fps if stated is None else stated
    distinct = {id(c.times): c.times for c in channels}  # shared accessors once
    keys = np.unique(np.concatenate(list(distinct.values())))
    t0, t1 = float(keys[0]), float(keys[-1])
    if len(keys) == 1:
        return keys, 1.0 / fps if stated is None else stated
    if stated is not None:
        n = int(round((t1 - t0) / stated)) + 1
        return t0 + np.arange(n) * stated, stated
    step = float(np.min(np.diff(keys)))
    k = np.round((keys - t0) / step)
    if np.all(np.abs(keys - t0 - k * step) <= GRID_TOL * step):
        step = (t1 - t0) / k[-1]
        rate = round(1.0 / step)
        if rate >= 1 and abs(1.0 / step - rate) <= RATE_SNAP_TOL * rate:
            step = 1.0 / rate
        return t0 + np.arange(int(k[-1]) + 1) * step, step
    n = int(np.floor((t1 - t0) * fps + 1e-9)) + 1
    return t0 + np.arange(n) / fps, 1.0 / fps


def animation_names(data: bytes, *, source: str | None = None) -> list[GltfAnimation]:
    """The animations of a glTF/GLB file, in file order."""
    d = gltf_document(data, source=source)
    out = []
    for a, anim in enumerate(d.doc.get("animations", [])):
        times = [c.times for c in _channels(d, a)]
        span = np.concatenate(times) if times else np.zeros(1)
        out.append(GltfAnimation(a, str(anim.get("name", "")), float(span.min()),
                                 float(span.max())))
    return out


def _pick_animation(d: _Document, animation: str | int | None) -> int | None:
    anims = d.doc.get("animations", [])
    if not anims:
        return None
    if animation is None:
        return 0
    names = [str(x.get("name", "")) for x in anims]
    if isinstance(animation, str) and animation in names:
        return names.index(animation)   # a name first: an animation may be named "1"
    if isinstance(animation, int) or str(animation).isdigit():
        a = int(animation)
        if not 0 <= a < len(anims):
            raise GltfError(f"animation {a} does not exist: the file has {len(anims)}",
                            path=d.source)
        return a
    if animation not in names:
        raise GltfError(f"no animation named {animation!r}; the file has: "
                        f"{', '.join(repr(n) for n in names)}", path=d.source)
    return names.index(animation)


# --------------------------------------------------------------------------- reading
def _joint_tree(d: _Document, skin_index: int, parent: dict[int, int]) -> list[int]:
    """Node indices of the skeleton in depth-first order, the root first."""
    skin = d.get("skins", skin_index, "/skins")
    joints = skin.get("joints")
    sptr = f"/skins/{skin_index}/joints"
    if not isinstance(joints, list) or not joints:
        raise d.error(sptr, "a skin needs at least one joint")
    for j in joints:
        d.get("nodes", j, sptr)
    chains = [_ancestors(parent, j)[::-1] for j in joints]  # root of the scene first
    common = 0
    while all(len(c) > common and c[common] == chains[0][common] for c in chains):
        common += 1
    if common == 0:
        raise d.error(sptr, "the joints have no common root node")
    root = chains[0][common - 1]
    members = {root}
    for c in chains:
        members.update(c[common - 1:])
    order, stack = [], [root]
    while stack:
        i = stack.pop()
        order.append(i)
        kids = [c for c in d.doc["nodes"][i].get("children", []) if c in members]
        stack.extend(reversed(kids))
    return order


def _unique_names(d: _Document, nodes: list[int]) -> list[str]:
    names, seen = [], set()
    for i in nodes:
        base = str(d.doc["nodes"][i].get("name") or f"node_{i}")
        name, k = base, 1
        while name in seen:
            k += 1
            name = f"{base}_{k}"
        seen.add(name)
        names.append(name)
    return names


def parse_gltf(data: bytes, *, animation: str | int | None = None, skin: int | None = None,
               fps: float = DEFAULT_RESAMPLE_FPS, source: str | None = None,
               base: str | None = None) -> Motion:
    """A motion from the bytes of a GLB or ``.gltf`` file.

    Parameters
    ----------
    data : bytes
        The file's contents.
    animation : str or int, optional
        The animation's name or index (default: the first; none gives one frame).
    skin : int, optional
        The skin whose joints are the skeleton (default: the first).
    fps : float
        Resampling rate for keys that are not on one uniform grid.
    source : str, optional
        The file's name, for error messages.
    base : str, optional
        Folder of external buffer files (``read_gltf`` passes the file's folder).

    Returns
    -------
    Motion
        ``(T, J, 4)`` rotations and ``(T, J, 3)`` translations in metres, Y up (in the
        units and axes that were written, for a file that mocapcli wrote).
    """
    if not (np.isfinite(fps) and fps > 0):
        raise GltfError(f"fps must be positive, got {fps}", path=source)
    d = gltf_document(data, source=source, base=base)
    if not d.doc.get("skins"):
        raise d.error("/skins", "the file has no skin (no skeleton)")
    skin_index = 0 if skin is None else skin
    parent = _parents(d)
    nodes = _joint_tree(d, skin_index, parent)
    root = nodes[0]
    above = _ancestors(parent, root)[1:]        # the root's parent first
    a = _pick_animation(d, animation)
    channels = _channels(d, a) if a is not None else []
    ours = d.doc.get("extras", {}).get(_EXTRAS) if isinstance(d.doc.get("extras"), dict) \
        else None
    stated = None
    if ours and a is not None:
        stated = d.doc["animations"][a].get("extras", {}).get(_EXTRAS, {}).get("frame_time")
    times, frame_time = _frame_times(
        [c for c in channels if c.node in set(nodes) | set(above)], fps, stated)
    T = len(times)
    by_node: dict[int, dict[str, _Channel]] = {}
    for c in channels:
        by_node.setdefault(c.node, {})[c.path] = c

    def track(i: int) -> tuple[NDArray, NDArray, NDArray, bool]:
        t, r, s = _node_trs(d, i)
        got = by_node.get(i, {})
        tt = _sample(got["translation"], times) if "translation" in got else np.tile(t, (T, 1))
        rr = _sample(got["rotation"], times) if "rotation" in got else np.tile(r, (T, 1))
        ss = _sample(got["scale"], times) if "scale" in got else np.tile(s, (T, 1))
        return tt, rr, ss, "translation" in got

    # The world transform of everything above the root, per frame: rotation, position
    # and a uniform scale (baked into the offsets).
    up_rot, up_pos, up_scale = quat.identity((T,)), np.zeros((T, 3)), np.ones(T)
    for i in above:  # the root's parent first: compose from the outside in afterwards
        tt, rr, ss, _ = track(i)
        if np.ptp(ss, axis=-1).max() > SCALE_TOL * ss.max():
            raise d.error(f"/nodes/{i}", "non-uniform scale above the skeleton cannot be "
                                         "baked into it")
        s = ss[:, 0]
        up_pos = tt + s[:, None] * quat.mul_vec(rr, up_pos)
        up_rot = quat.mul(rr, up_rot)
        up_scale = s * up_scale
    if np.ptp(up_scale) > SCALE_TOL * up_scale.max():
        raise d.error(f"/nodes/{above[0]}", "animated scale above the skeleton is not "
                                            "supported")
    scale = float(up_scale[0])

    J = len(nodes)
    rotations = np.empty((T, J, 4))
    translations = np.empty((T, J, 3))
    offsets = np.empty((J, 3))
    animated = np.zeros(J, dtype=bool)
    for j, i in enumerate(nodes):
        t, _, _ = _node_trs(d, i)
        tt, rr, ss, moved = track(i)
        if np.abs(ss - 1.0).max() > SCALE_TOL:
            raise d.error(f"/nodes/{i}", f"joint scale {ss[np.abs(ss - 1).argmax() // 3]} "
                                         "cannot be kept: BVH skeletons have no scale")
        offsets[j] = t * scale
        rotations[:, j] = rr
        translations[:, j] = tt * scale
        hold = TRANSLATION_HOLD_TOL * np.linalg.norm(t) + 1e-9
        animated[j] = j == 0 or (moved and np.abs(tt - t).max() > hold)
    rotations[:, 0] = quat.mul(up_rot, rotations[:, 0])
    translations[:, 0] = up_pos + quat.mul_vec(up_rot, translations[:, 0])
    # The root's OFFSET: its rest position in the world (nodes above it baked in too).
    offsets[0] = up_pos[0] + quat.mul_vec(up_rot[0], offsets[0])
    names = _unique_names(d, nodes)
    parents = [-1] + [nodes.index(parent[i]) for i in nodes[1:]]
    channels_of, end_sites = [], np.zeros(J, dtype=bool)
    for j, i in enumerate(nodes):
        extra = d.doc["nodes"][i].get("extras", {})
        extra = extra.get(_EXTRAS) if ours and isinstance(extra, dict) else None
        if extra is not None:
            channels_of.append(tuple(extra.get("channels", ())))
            end_sites[j] = bool(extra.get("end_site", False))
            continue
        pos = ("Xposition", "Yposition", "Zposition") if animated[j] else ()
        channels_of.append(pos + tuple(f"{a}rotation" for a in READ_ROTATION_ORDER))
    if ours:
        rotations, translations, offsets = _from_written(ours, rotations, translations, offsets)
    sk = Skeleton(names=tuple(names), parents=np.asarray(parents, dtype=np.intp),
                  offsets=offsets,
                  channels=tuple(channels_of), end_sites=end_sites)
    fixed = ~sk.animated_translation
    translations[:, fixed] = np.broadcast_to(offsets, translations.shape)[:, fixed]
    return Motion(sk, quat.normalize(rotations), translations, frame_time)


def _from_written(ours: dict, rotations, translations, offsets):
    """Undo the unit scale and up-axis change of a file that mocapcli wrote."""
    s = float(ours.get("metres_per_unit", 1.0))
    up = ours.get("up", "y")
    translations, offsets = translations / s, offsets / s
    if up == "z":
        back = quat.inv(_Z_TO_Y_UP)
        rotations[:, 0] = quat.mul(back, rotations[:, 0])
        translations[:, 0] = quat.mul_vec(back, translations[:, 0])
        offsets[0] = quat.mul_vec(back, offsets[0])
    return rotations, translations, offsets


def read_gltf(path: str, *, animation: str | int | None = None, skin: int | None = None,
              fps: float = DEFAULT_RESAMPLE_FPS) -> Motion:
    """Read a ``.glb`` or ``.gltf`` file (external buffers from its folder)."""
    data = read_bytes(path)
    return parse_gltf(data, animation=animation, skin=skin, fps=fps, source=str(path),
                      base=os.path.dirname(os.path.abspath(path)))


# --------------------------------------------------------------------------- writing
class _Buffer:
    """The binary buffer being written: 4-byte aligned views, one accessor each."""

    def __init__(self):
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, values: NDArray, kind: str, *, bounds: bool = False,
            target: int | None = None) -> int:
        arr = np.ascontiguousarray(values, dtype="<f4")
        while len(self.data) % 4:
            self.data.append(0)
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": arr.nbytes}
        if target is not None:
            view["target"] = target
        self.data += arr.tobytes()
        self.views.append(view)
        n = _COMPONENTS[kind]
        acc = {"bufferView": len(self.views) - 1, "componentType": 5126,
               "count": int(arr.size // n), "type": kind}
        if bounds:
            flat = arr.reshape(-1, n).astype(np.float64)
            acc["min"] = [float(x) for x in flat.min(axis=0)]
            acc["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _xyzw(q: NDArray) -> NDArray:
    return q[..., [1, 2, 3, 0]]


def gltf_bytes(motion: Motion, *, binary: bool = True, units: str | float = "auto",
               up: str = "auto", name: str = "mocapcli") -> bytes:
    """A GLB (or, ``binary=False``, a ``.gltf`` with an embedded buffer) of a motion.

    Parameters
    ----------
    motion : Motion
        ``(T, J, 4)`` rotations and ``(T, J, 3)`` translations.
    binary : bool
        GLB (default) or glTF JSON with a base64 ``data:`` buffer.
    units : str or float
        The motion's length unit (``"auto"`` guesses, as ``mocapcli.core.units``);
        lengths are written in metres.
    up : str
        The motion's up axis (``"auto"``, ``"y"`` or ``"z"``); the file is Y up.
    name : str
        The animation's name.
    """
    u = resolve_units(motion, units, up)
    s = u.metres_per_unit
    sk = motion.skeleton
    J, T = sk.n_joints, motion.n_frames
    rot = np.array(motion.rotations)
    tr = motion.translations * s
    offsets = sk.offsets * s
    if u.up == "z":
        rot[:, 0] = quat.mul(_Z_TO_Y_UP, rot[:, 0])
        tr[:, 0] = quat.mul_vec(_Z_TO_Y_UP, tr[:, 0])
        offsets[0] = quat.mul_vec(_Z_TO_Y_UP, offsets[0])
    root_rest = _Z_TO_Y_UP if u.up == "z" else quat.identity()
    buf = _Buffer()
    nodes = []
    for j in range(J):
        node: dict = {"name": sk.names[j],
                      "translation": [float(x) for x in offsets[j]],
                      "extras": {_EXTRAS: {"channels": list(sk.channels[j]),
                                           "end_site": bool(sk.end_sites[j])}}}
        if j == 0 and u.up == "z":
            node["rotation"] = [float(x) for x in _xyzw(root_rest)]
        if sk.children[j]:
            node["children"] = list(sk.children[j])
        nodes.append(node)
    # Inverse bind matrices of the zero pose (root rest rotation only).
    world_rot = np.broadcast_to(quat.to_matrix(root_rest), (J, 3, 3))
    world_pos = np.zeros((J, 3))
    for j in range(J):
        p = sk.parents[j]
        world_pos[j] = offsets[j] if p < 0 else world_pos[p] + world_rot[p] @ offsets[j]
    ibm = np.zeros((J, 4, 4))
    ibm[:, :3, :3] = np.swapaxes(world_rot, -1, -2)
    ibm[:, :3, 3] = -np.einsum("jab,jb->ja", ibm[:, :3, :3], world_pos)
    ibm[:, 3, 3] = 1.0
    ibm_acc = buf.add(np.swapaxes(ibm, -1, -2).reshape(J, 16), "MAT4")  # column-major
    # The minimal skinned mesh: one triangle at the root's rest position.
    size = max(float(np.ptp(world_pos, axis=0).max()), 1e-3) * _TRIANGLE_FRACTION
    tri = world_pos[0] + np.array([[0.0, 0.0, 0.0], [size, 0.0, 0.0], [0.0, size, 0.0]])
    pos_acc = buf.add(tri, "VEC3", bounds=True, target=34962)
    nodes.append({"name": f"{name}_mesh", "mesh": 0, "skin": 0})
    joints_acc = len(buf.accessors)
    buf.accessors.append({"bufferView": len(buf.views), "componentType": 5121, "count": 3,
                          "type": "VEC4"})
    while len(buf.data) % 4:
        buf.data.append(0)
    buf.views.append({"buffer": 0, "byteOffset": len(buf.data), "byteLength": 12,
                      "target": 34962})
    buf.data += bytes(12)
    weights_acc = buf.add(np.tile([1.0, 0.0, 0.0, 0.0], (3, 1)), "VEC4", target=34962)
    # The animation: one time accessor shared by every channel.
    samplers: list[dict] = []
    channels: list[dict] = []
    if T:
        times = np.arange(T) * motion.frame_time
        time_acc = buf.add(times[:, None], "SCALAR", bounds=True)
        rq = quat.unroll(rot, axis=0)
        for j in range(J):
            if sk.end_sites[j]:
                continue
            paths = []
            if sk.position_axes(j) or j == 0:
                paths.append(("translation", buf.add(tr[:, j], "VEC3")))
            if sk.rotation_order(j) or not sk.channels[j]:
                paths.append(("rotation", buf.add(_xyzw(rq[:, j]), "VEC4")))
            for path, out in paths:
                channels.append({"sampler": len(samplers), "target": {"node": j, "path": path}})
                samplers.append({"input": time_acc, "output": out, "interpolation": "LINEAR"})
    doc: dict = {
        "asset": {"version": "2.0", "generator": "mocapcli"},
        "extras": {_EXTRAS: {"metres_per_unit": s, "up": u.up}},
        "scene": 0,
        "scenes": [{"nodes": [0, J]}],
        "nodes": nodes,
        "skins": [{"joints": list(range(J)), "skeleton": 0, "inverseBindMatrices": ibm_acc}],
        "meshes": [{"primitives": [{"attributes": {
            "POSITION": pos_acc, "JOINTS_0": joints_acc, "WEIGHTS_0": weights_acc}}]}],
    }
    if channels:
        doc["animations"] = [{"name": name, "channels": channels, "samplers": samplers,
                              "extras": {_EXTRAS: {"frame_time": motion.frame_time}}}]
    doc["accessors"] = buf.accessors
    doc["bufferViews"] = buf.views
    while len(buf.data) % 4:
        buf.data.append(0)
    if not binary:
        doc["buffers"] = [{"byteLength": len(buf.data), "uri": "data:application/"
                           "octet-stream;base64," + base64.b64encode(buf.data).decode()}]
        return json.dumps(doc, separators=(",", ":")).encode("utf-8")
    doc["buffers"] = [{"byteLength": len(buf.data)}]
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    total = 12 + 8 + len(text) + 8 + len(buf.data)
    return b"".join([struct.pack("<III", _GLB_MAGIC, 2, total),
                     struct.pack("<II", len(text), _CHUNK_JSON), text,
                     struct.pack("<II", len(buf.data), _CHUNK_BIN), bytes(buf.data)])


def write_gltf(motion: Motion, path: str, *, units: str | float = "auto",
               up: str = "auto") -> None:
    """Write a GLB (``.glb``) or an embedded-buffer glTF (``.gltf``) atomically."""
    binary = not str(path).lower().endswith(".gltf")
    write_bytes(path, gltf_bytes(motion, binary=binary, units=units, up=up))
