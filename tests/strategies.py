"""Hypothesis strategies (random skeletons and motions) and small shared test helpers.

Import from test modules as ``from strategies import ...`` (``tests/`` is on
``sys.path`` because it holds the root ``conftest.py``).
"""

from __future__ import annotations

import functools

import numpy as np
from hypothesis import strategies as st

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton

__all__ = ["rotation_error", "skeletons", "motions", "joint_names", "CHANNEL_KINDS",
           "reference_fk", "dfs_order", "read_cached"]

CHANNEL_KINDS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


def rotation_error(a, b) -> np.ndarray:
    """Largest quaternion component difference up to sign, per rotation ``(...)``.

    Independent of ``mocapcli.core.quat`` (so it can check it); about half the
    rotation angle for small differences.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))


def reference_fk(skeleton: Skeleton, rotations, translations):
    """World positions and rotation matrices by the textbook loop, with scipy.

    ``rotations`` are local ``(T, J, 4)`` quaternions (w first) or ``(T, J, 3, 3)``
    matrices.

    For each frame and joint: ``R_world[j] = R_world[p] @ R_local[j]`` and
    ``p_world[j] = p_world[p] + R_world[p] @ t_local[j]``. Written to be obviously
    right, not fast; it shares no code with ``mocapcli.core.kinematics``.
    """
    from scipy.spatial.transform import Rotation

    rotations = np.asarray(rotations, dtype=float)
    translations = np.asarray(translations, dtype=float)
    T, J = rotations.shape[:2]
    if rotations.shape[2:] == (3, 3):  # already matrices
        local = rotations
    else:
        local = Rotation.from_quat(rotations.reshape(-1, 4), scalar_first=True).as_matrix()
        local = local.reshape(T, J, 3, 3)
    world_m = np.zeros((T, J, 3, 3))
    world_p = np.zeros((T, J, 3))
    for j in range(J):
        p = skeleton.parents[j]
        if p < 0:
            world_m[:, j] = local[:, j]
            world_p[:, j] = translations[:, j]
        else:
            world_m[:, j] = world_m[:, p] @ local[:, j]
            world_p[:, j] = world_p[:, p] + np.einsum("tab,tb->ta", world_m[:, p],
                                                     translations[:, j])
    return world_p, world_m


def dfs_order(parents) -> list[int]:
    """Joint indices in depth-first pre-order (children in index order)."""
    parents = list(parents)
    kids: dict[int, list[int]] = {}
    for j, p in enumerate(parents):
        kids.setdefault(p, []).append(j)
    out: list[int] = []
    stack = [0]
    while stack:
        j = stack.pop()
        out.append(j)
        stack.extend(reversed(kids.get(j, [])))
    return out


# ----------------------------------------------------------------------------- names

_NAME_ALPHABET = "abcxyzABCXYZ019_-.:|éßØ"
_token = st.text(_NAME_ALPHABET, min_size=1, max_size=6)
#: Names as BVH files have them: tokens separated by single spaces (the format cannot
#: keep runs of whitespace), with ':' (Mixamo) and non-ASCII letters.
joint_names = st.lists(_token, min_size=1, max_size=3).map(" ".join)


def _case_style(name: str, style: int) -> str:
    return (name, name.lower(), name.upper())[style]


@st.composite
def skeletons(draw, max_joints: int = 8) -> Skeleton:
    """Random trees (in depth-first order, as BVH nesting requires), 0-6 channels
    per joint in any order (rotations before positions, partial rotation sets),
    End Sites on some leaves, names with spaces, ':' and non-ASCII letters."""
    n = draw(st.integers(1, max_joints))
    drawn = [-1] + [draw(st.integers(0, j - 1)) for j in range(1, n)]
    # Skeletons keep BVH's depth-first joint order: relabel the random tree in pre-order.
    order = dfs_order(drawn)
    new_index = {old: new for new, old in enumerate(order)}
    parents = [-1] + [new_index[drawn[old]] for old in order[1:]]
    has_kids = {p for p in parents if p >= 0}
    end_sites = [j > 0 and j not in has_kids and draw(st.booleans()) for j in range(n)]
    names = draw(st.lists(joint_names, min_size=n, max_size=n, unique=True))
    offsets = draw(st.lists(
        st.tuples(*[st.floats(-500, 500, allow_nan=False, allow_subnormal=False)] * 3),
        min_size=n, max_size=n))
    channels = []
    for j in range(n):
        if end_sites[j]:
            channels.append(())
            continue
        kinds = draw(st.lists(st.sampled_from(CHANNEL_KINDS), unique=True, max_size=6))
        style = draw(st.sampled_from([0, 0, 0, 1, 2]))
        channels.append(tuple(_case_style(k, style) for k in kinds))
    # End Site names are made up by the reader (<parent>_End); use the same scheme so a
    # round trip can compare names directly, and keep them unique.
    used = {names[j] for j in range(n) if not end_sites[j]}
    for j in range(n):
        if end_sites[j]:
            base = f"{names[parents[j]]}_End"
            name, k = base, 2
            while name in used:
                name, k = f"{base}{k}", k + 1
            used.add(name)
            names[j] = name
    return Skeleton(tuple(names), np.array(parents), np.array(offsets, dtype=float),
                    tuple(channels), np.array(end_sites, dtype=bool))


@st.composite
def motions(draw, max_joints: int = 8, max_frames: int = 6, min_frames: int = 0) -> Motion:
    """Random motions on :func:`skeletons`: each joint's rotation is composed from its
    own rotation channels (a full order: any rotation; a partial one: only what the
    channels can express), animated translations anywhere."""
    sk = draw(skeletons(max_joints=max_joints))
    T = draw(st.integers(min_frames, max_frames))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    rot = np.zeros((T, sk.n_joints, 4))
    rot[..., 0] = 1.0
    for j in range(sk.n_joints):
        order = sk.rotation_order(j)
        if len(order) == 3:
            q = rng.normal(size=(T, 4))
            rot[:, j] = q / np.linalg.norm(q, axis=-1, keepdims=True)
        elif order:
            rot[:, j] = quat.from_euler(rng.uniform(-2 * np.pi, 2 * np.pi, (T, len(order))), order)
    tr = np.broadcast_to(sk.offsets, (T,) + sk.offsets.shape).copy()
    mask = sk.animated_translation
    tr[:, mask] = rng.uniform(-300, 300, (T, int(mask.sum())))
    frame_time = draw(st.sampled_from([1 / 30, 1 / 120, 0.0083333, 0.04, 1.0, 1e-3]))
    return Motion(sk, rot, tr, frame_time)


@functools.cache
def read_cached(path, nonroot_positions: str = "replace") -> Motion:
    """``read_bvh`` memoized for tests that visit the whole real corpus more than once
    (motions are immutable, so sharing them between tests is safe)."""
    from mocapcli.io.bvh import read_bvh

    return read_bvh(path, nonroot_positions=nonroot_positions)
