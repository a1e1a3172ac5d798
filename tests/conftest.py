"""Shared test fixtures and builders.

Real recorded data lives outside the repo; tests that use it take the ``real_data``
fixture, which reads ``$MOCAPCLI_REAL_DATA``. If the variable is unset the tests are
skipped (a fresh clone without the corpus); if it is set and the folder is missing
they fail, so CI cannot silently pass without the data.
"""

from __future__ import annotations

import os
from pathlib import Path

# One BLAS thread unless the caller chose (set before numpy loads): the test machine has
# two cores shared by several runs, where two BLAS threads make the small dense solves of
# the style models (100 x 100) tens of times slower than one.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mocapcli.core import quat  # noqa: E402
from mocapcli.core.motion import Motion  # noqa: E402
from mocapcli.core.skeleton import Skeleton  # noqa: E402

REAL_DATA_ENV = "MOCAPCLI_REAL_DATA"
REPO = Path(__file__).resolve().parent.parent
SAMPLES = REPO / "data-samples"


@pytest.fixture(scope="session")
def real_data() -> Path:
    value = os.environ.get(REAL_DATA_ENV)
    if not value:
        pytest.skip(f"{REAL_DATA_ENV} is not set")
    path = Path(value).resolve()  # CI gives a relative path; tests may chdir or symlink
    if not path.is_dir():
        pytest.fail(f"{REAL_DATA_ENV}={value} is set but is not a folder")
    return path


def real_file(real_data: Path, relative: str) -> Path:
    """A file inside the real-data folder; fails (never skips) if it is missing."""
    path = real_data / relative
    if not path.is_file():
        pytest.fail(f"real-data file missing: {path}")
    return path


#: The corpus: 89 recorded BVH files (mocap/SOURCES.md) and the MotionBuilder conversion
#: of CMU 16_15 beside its ASF/AMC in formats/asf-amc/imusim/.
N_REAL_FILES = 90


def all_real_files(real_data: Path) -> list[Path]:
    files = sorted(real_data.rglob("*.bvh"))
    if not files:
        pytest.fail(f"no .bvh files under {real_data}")
    return files


def chain_skeleton(n: int = 3, *, length: float = 1.0, order: str = "ZXY") -> Skeleton:
    """A straight chain along +Y: root with 6 channels, then n-1 joints, then an End Site."""
    rot = tuple(f"{a}rotation" for a in order)
    names = tuple(f"j{i}" for i in range(n)) + (f"j{n - 1}_End",)
    parents = np.arange(-1, n, dtype=np.intp)
    offsets = np.zeros((n + 1, 3))
    offsets[1:, 1] = length
    channels = (("Xposition", "Yposition", "Zposition") + rot,) + (rot,) * (n - 1) + ((),)
    end = np.zeros(n + 1, dtype=bool)
    end[-1] = True
    return Skeleton(names, parents, offsets, channels, end)


def random_motion(skeleton: Skeleton, n_frames: int, rng: np.random.Generator,
                  frame_time: float = 1 / 30) -> Motion:
    """Random rotations on every joint with rotation channels, random animated translations."""
    rot = np.zeros((n_frames, skeleton.n_joints, 4))
    rot[..., 0] = 1.0
    for j in range(skeleton.n_joints):
        order = skeleton.rotation_order(j)
        if order:
            rot[:, j] = quat.from_euler(rng.uniform(-np.pi, np.pi, (n_frames, len(order))), order)
    tr = np.broadcast_to(skeleton.offsets, (n_frames,) + skeleton.offsets.shape).copy()
    mask = skeleton.animated_translation
    tr[:, mask] = rng.normal(0, 10, (n_frames, int(mask.sum())))
    return Motion(skeleton, rot, tr, frame_time)


def random_parents(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random tree of ``n`` joints in depth-first order (each joint's parent is the
    previous joint or one of its ancestors), as BVH nesting requires."""
    parents = [-1]
    for j in range(1, n):
        ancestors = [j - 1]
        while parents[ancestors[-1]] != -1:
            ancestors.append(parents[ancestors[-1]])
        parents.append(int(ancestors[rng.integers(0, len(ancestors))]))
    return np.array(parents, dtype=np.intp)
