"""glTF/GLB write and read: mocapcli against pygltflib on the same content.

Content: the real CMU clip pybvh/cmu_12_01_walk.bvh (38 joints with End Sites) from
$MOCAPCLI_REAL_DATA (default ../shared/mocap), and the same clip tiled to 10,000 frames.

What each library is asked to do:
  write  mocapcli: ``gltf_bytes(motion)``, the whole job (units, inverse bind matrices,
         the mesh, per-frame channels, JSON and the GLB container).
         pygltflib: the same document and binary buffer (made once by mocapcli, outside
         the timing) turned into its objects (``GLTF2.from_dict`` + ``set_binary_blob``)
         and saved (``save_to_bytes``): only the container, so the ratio flatters it.
  read   mocapcli: ``parse_gltf(data)``, the whole job (every accessor decoded and
         checked, channels sampled, a validated Motion).
         pygltflib: ``GLTF2.load_from_bytes`` then every accessor decoded to a numpy
         array from its buffer view (what a user must add to get numbers out).
  size   bytes of each GLB (the same JSON and buffer; pygltflib's JSON layout differs).

Times are the best of several repeats; ratios are mocapcli / pygltflib (below 1:
mocapcli is faster). pygltflib is a benchmark-only dependency: pip install pygltflib==1.16.5
(`make install-bench`).

Usage: python benchmarks/bench_gltf.py [--repeats 5] [--frames 10000]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import struct
import time
from pathlib import Path

import numpy as np

from mocapcli.io.bvh import read_bvh
from mocapcli.io.gltf import gltf_bytes, parse_gltf

SOURCE = "pybvh/cmu_12_01_walk.bvh"
_DTYPES = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_COMPONENTS = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def best_of(fn, repeats: int) -> float:
    """Best wall time in milliseconds of ``repeats`` calls."""
    best = float("inf")
    for _ in range(repeats):
        gc.collect()
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best * 1e3


def tiled(motion, n_frames: int):
    reps = -(-n_frames // motion.n_frames)
    idx = np.tile(np.arange(motion.n_frames), reps)[:n_frames]
    return motion.frames(idx)


def split_glb(data: bytes) -> tuple[dict, bytes]:
    n = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + n]), data[28 + n:]


def pygltflib_write(doc: dict, blob: bytes):
    import pygltflib

    def run() -> bytes:
        gltf = pygltflib.GLTF2.from_dict(doc)
        gltf.set_binary_blob(blob)
        return b"".join(gltf.save_to_bytes())
    return run


def pygltflib_read(data: bytes):
    import pygltflib

    def run() -> list[np.ndarray]:
        gltf = pygltflib.GLTF2.load_from_bytes(data)
        blob = gltf.binary_blob()
        out = []
        for acc in gltf.accessors:
            view = gltf.bufferViews[acc.bufferView]
            n = _COMPONENTS[acc.type]
            out.append(np.frombuffer(blob, _DTYPES[acc.componentType], acc.count * n,
                                     (view.byteOffset or 0) + (acc.byteOffset or 0))
                       .reshape(acc.count, n).astype(np.float64))
        return out
    return run


def bench(name: str, motion, repeats: int) -> None:
    ours = gltf_bytes(motion)
    doc, blob = split_glb(ours)
    theirs = pygltflib_write(doc, blob)()
    # Same content: pygltflib's GLB holds the same buffer, and reads back to our motion.
    assert split_glb(theirs)[1][:len(blob)] == blob
    assert np.array_equal(parse_gltf(theirs).rotations, parse_gltf(ours).rotations)
    w_ours = best_of(lambda: gltf_bytes(motion), repeats)
    w_peer = best_of(pygltflib_write(doc, blob), repeats)
    r_ours = best_of(lambda: parse_gltf(ours), repeats)
    r_peer = best_of(pygltflib_read(ours), repeats)
    print(f"{name}: {motion.n_frames} frames, {motion.n_joints} joints")
    print(f"  write  mocapcli {w_ours:8.2f} ms   pygltflib {w_peer:8.2f} ms   "
          f"ratio {w_ours / w_peer:.2f}")
    print(f"  read   mocapcli {r_ours:8.2f} ms   pygltflib {r_peer:8.2f} ms   "
          f"ratio {r_ours / r_peer:.2f}")
    print(f"  size   mocapcli {len(ours):8d} B    pygltflib {len(theirs):8d} B    "
          f"ratio {len(ours) / len(theirs):.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--frames", type=int, default=10_000)
    args = parser.parse_args()
    root = Path(os.environ.get("MOCAPCLI_REAL_DATA", "../shared/mocap"))
    motion = read_bvh(str(root / SOURCE))
    bench(SOURCE, motion, args.repeats)
    bench(f"{SOURCE} tiled", tiled(motion, args.frames), args.repeats)


if __name__ == "__main__":
    main()
