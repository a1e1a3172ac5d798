"""Small clips and spec files for the pipeline tests (tests/pipeline, tests/cli/test_run.py).

A ten-joint body with left and right legs (so ``mirror`` has pairs to swap), moving
smoothly, written as BVH into a test's temporary folder.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.io import bvh

_ROT = ("Zrotation", "Xrotation", "Yrotation")
_POS = ("Xposition", "Yposition", "Zposition")


def body_skeleton() -> Skeleton:
    names = ("Hips", "Spine", "Head", "Head_End", "LeftUpLeg", "LeftLeg", "LeftLeg_End",
             "RightUpLeg", "RightLeg", "RightLeg_End")
    parents = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8)
    offsets = ((0, 90, 0), (0, 10, 0), (0, 40, 0), (0, 15, 0),
               (9, -5, 0), (0, -42, 0), (0, -40, 0),
               (-9, -5, 0), (0, -42, 0), (0, -40, 0))
    channels = (_POS + _ROT, _ROT, _ROT, (), _ROT, _ROT, (), _ROT, _ROT, ())
    end = [n.endswith("_End") for n in names]
    return Skeleton(names, parents, offsets, channels, end)


def body_motion(n_frames: int = 60, seed: int = 0, frame_time: float = 1 / 30) -> Motion:
    """Smooth joint swings with seeded random amplitudes and phases; the root walks +Z."""
    rng = np.random.default_rng(seed)
    sk = body_skeleton()
    t = np.arange(n_frames) * frame_time
    angles = np.zeros((n_frames, sk.n_joints, 3))
    for j in range(sk.n_joints):
        if sk.end_sites[j]:
            continue
        amp = rng.uniform(0.05, 0.6, 3)
        phase = rng.uniform(0, 2 * np.pi, 3)
        angles[:, j] = amp * np.sin(2 * np.pi * 1.1 * t[:, None] + phase)
    rot = quat.from_euler(angles, "ZXY")
    root = np.stack([3 * np.sin(t), 90 + 2 * np.cos(3 * t), 120 * t], axis=-1)
    return Motion.from_rotations(sk, rot, frame_time, root_positions=root)


def write_body(path: Path, n_frames: int = 60, seed: int = 0) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    bvh.write_bvh(body_motion(n_frames, seed), str(path))
    return path


def write_spec(folder: Path, text: str, name: str = "spec.yaml") -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
    return path


def tree(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` (relative posix path -> bytes)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}
