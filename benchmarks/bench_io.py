"""BVH read, read + forward kinematics, and write: mocapcli against pybvh and bvhio.

Runs every library on the same files in this one process and prints the times (best
of several repeats) and the ratios mocapcli / peer (below 1: mocapcli is faster):

(a) the largest BVH file under $MOCAPCLI_REAL_DATA (default ../shared/mocap);
(b) a 10,000-frame file made by tiling the frame lines of the real CMU clip
    pybvh/cmu_12_01_walk.bvh (31 joints, 96 channels), written to a temp folder.

What each library is asked to do:
  read     mocapcli read_bvh (Euler -> quaternions, validated Motion);
           pybvh read_bvh_file (keeps Euler angles); bvhio readAsBvh (its simple API).
  read+FK  the same read, then world positions of every joint and End Site in every
           frame: mocapcli world_positions, pybvh Bvh.node_positions(); bvhio has FK only
           in its hierarchy API (readAsHierarchy, then loadPose + PositionWorld per
           frame), which takes tens of seconds, so it is timed once (--no-bvhio-fk skips it).
  write    the motion read above to a new file with 6 decimals (mocapcli write_bvh,
           pybvh write_bvh_file, bvhio writeBvh(percision=6)).
The FK results are checked against each other before timing.

Peers are benchmark-only dependencies: pip install pybvh==0.9.0 bvhio==1.5.4
(or `make install-bench`).

Usage: python benchmarks/bench_io.py [--repeats 5] [--clock wall|cpu] [--frames 10000]
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from mocapcli.core.kinematics import world_positions
from mocapcli.io.bvh import read_bvh, write_bvh

TILE_SOURCE = "pybvh/cmu_12_01_walk.bvh"
ISSUE_TARGETS = "issue 2 targets vs pybvh: read <= 1.0, read+FK <= 0.33, write <= 1.0"


def best_of(fn, repeats: int, clock) -> float:
    """Best time in milliseconds of ``repeats`` calls (garbage collected in between)."""
    best = float("inf")
    for _ in range(repeats):
        gc.collect()
        start = clock()
        fn()
        best = min(best, clock() - start)
    return best * 1e3


def tiled_file(source: Path, n_frames: int, folder: Path) -> Path:
    """``source`` with its frame lines repeated to ``n_frames`` frames (text only, so the
    file is independent of any library's writer)."""
    lines = source.read_bytes().decode("latin-1").replace("\r\n", "\n").split("\n")
    at = next(i for i, ln in enumerate(lines) if ln.strip().lower().startswith("frame time"))
    frames = [ln for ln in lines[at + 1:] if ln.strip()]
    out = lines[:at - 1] + [f"Frames: {n_frames}", lines[at]]
    out += [frames[k % len(frames)] for k in range(n_frames)]
    path = folder / f"tiled_{n_frames}.bvh"
    path.write_text("\n".join(out) + "\n")
    return path


# ------------------------------------------------------------------------- libraries

def mocapcli_ops(path: Path, out: Path):
    motion = read_bvh(str(path))
    return {
        "read": lambda: read_bvh(str(path)),
        "read+FK": lambda: world_positions(read_bvh(str(path))),
        "write": lambda: write_bvh(motion, str(out)),
    }, world_positions(motion), list(motion.skeleton.names)


def pybvh_ops(path: Path, out: Path):
    import pybvh

    bvh = pybvh.read_bvh_file(path)
    return {
        "read": lambda: pybvh.read_bvh_file(path),
        "read+FK": lambda: pybvh.read_bvh_file(path).node_positions(),
        "write": lambda: pybvh.write_bvh_file(bvh, out),
    }, bvh.node_positions()


def bvhio_ops(path: Path, out: Path):
    import bvhio

    container = bvhio.readAsBvh(str(path))
    return {
        "read": lambda: bvhio.readAsBvh(str(path)),
        "write": lambda: bvhio.writeBvh(str(out), container, percision=6),
    }


def bvhio_fk(path: Path):
    """World positions of bvhio's joints for every frame, and their names."""
    import bvhio

    root = bvhio.readAsHierarchy(str(path))
    layout = [joint for joint, _, _ in root.layout()]
    n_frames = len(root.Keyframes)
    pos = np.empty((n_frames, len(layout), 3))
    for frame in range(n_frames):
        root.loadPose(frame, recursive=True)
        for j, joint in enumerate(layout):
            pos[frame, j] = tuple(joint.PositionWorld)
    return pos, [joint.Name for joint in layout]


def version(module: str) -> str:
    try:
        from importlib.metadata import version as v

        return v(module)
    except Exception:  # noqa: BLE001 - only for the report line
        return "?"


# ------------------------------------------------------------------------- run

def run_file(label: str, path: Path, args, clock, folder: Path) -> list[tuple]:
    motion = read_bvh(str(path))
    print(f"\n== {label}: {path.name}, {motion.n_frames} frames, "
          f"{int((~motion.skeleton.end_sites).sum())} joints, {motion.skeleton.n_channels} "
          f"channels, {path.stat().st_size / 1e6:.1f} MB")
    rows = []
    ops, ours_pos, names = mocapcli_ops(path, folder / "out_mocapcli.bvh")
    times = {"mocapcli": {op: best_of(fn, args.repeats, clock) for op, fn in ops.items()}}
    try:
        pops, pybvh_pos = pybvh_ops(path, folder / "out_pybvh.bvh")
        err = np.abs(pybvh_pos - ours_pos).max() if pybvh_pos.shape == ours_pos.shape else None
        print(f"   pybvh FK vs mocapcli: max |difference| = {err:.2e} file units"
              if err is not None else f"   pybvh FK shape {pybvh_pos.shape} differs")
        times["pybvh"] = {op: best_of(fn, args.repeats, clock) for op, fn in pops.items()}
    except ImportError:
        print("   pybvh not installed (pip install pybvh==0.9.0)")
    try:
        bops = bvhio_ops(path, folder / "out_bvhio.bvh")
        times["bvhio"] = {op: best_of(fn, args.bvhio_repeats, clock) for op, fn in bops.items()}
        if args.bvhio_fk:
            start = clock()
            bpos, bnames = bvhio_fk(path)
            times["bvhio"]["read+FK"] = (clock() - start) * 1e3
            idx = [names.index(n) for n in bnames]
            err = np.abs(bpos - ours_pos[:, idx]).max()
            print(f"   bvhio FK (float32 glm) vs mocapcli: max |difference| = {err:.2e}; "
                  "bvhio read+FK timed once (hierarchy API)")
    except ImportError:
        print("   bvhio not installed (pip install bvhio==1.5.4)")
    peers = [p for p in ("pybvh", "bvhio") if p in times]
    head = f"   {'':8s} {'mocapcli':>10s}" + "".join(
        f" {p:>10s} {'ratio':>7s}" for p in peers)
    print(head)
    for op in ("read", "read+FK", "write"):
        ours = times["mocapcli"][op]
        line = f"   {op:8s} {ours:8.1f}ms"
        for p in peers:
            theirs = times[p].get(op)
            line += (f" {theirs:8.1f}ms {ours / theirs:7.3f}" if theirs is not None
                     else f" {'-':>10s} {'-':>7s}")
            rows.append((label, op, p, ours, theirs))
        print(line)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default=os.environ.get("MOCAPCLI_REAL_DATA", "../shared/mocap"))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--bvhio-repeats", type=int, default=2,
                        help="repeats for bvhio's (slow) simple API")
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--clock", choices=["wall", "cpu"], default="wall",
                        help="wall: time.perf_counter; cpu: time.process_time (steadier on a "
                             "busy machine)")
    parser.add_argument("--no-bvhio-fk", dest="bvhio_fk", action="store_false",
                        help="skip bvhio's hierarchy-API FK (tens of seconds)")
    args = parser.parse_args(argv)
    data = Path(args.data)
    files = sorted(data.rglob("*.bvh"), key=lambda p: (p.stat().st_size, str(p)))
    if not files:
        print(f"no .bvh files under {data} (set MOCAPCLI_REAL_DATA)", file=sys.stderr)
        return 2
    clock = time.perf_counter if args.clock == "wall" else time.process_time
    print(f"mocapcli vs pybvh {version('pybvh')} and bvhio {version('bvhio')}; numpy "
          f"{np.__version__}; best of {args.repeats} ({args.bvhio_repeats} for bvhio), "
          f"{args.clock} clock; ratio = mocapcli / peer (< 1: mocapcli faster)")
    warnings.simplefilter("ignore")  # peers warn about guessed up axes and the like
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        run_file("largest real file", files[-1], args, clock, folder)
        tiled = tiled_file(data / TILE_SOURCE, args.frames, folder)
        run_file(f"{args.frames}-frame tiled CMU clip", tiled, args, clock, folder)
    print(f"\n{ISSUE_TARGETS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
