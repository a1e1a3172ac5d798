"""Point-cloud frame distance (Kovar, Gleicher & Pighin, "Motion graphs", SIGGRAPH 2002).

How alike are frame ``i`` of clip A and frame ``j`` of clip B, as a place to cut from
one to the other? Comparing the two poses alone misses which way the limbs move, and
comparing joint angles weighs a hip and a toe alike. Kovar et al. compare the *motion
around* the two frames as point clouds of joint positions:

* each frame contributes the world positions of a set of joints; a window of ``L``
  frames (``i + o .. i + o + L - 1`` in A, the same offsets from ``j`` in B) makes a
  cloud of ``L K`` points, so the cloud also holds the velocities;
* the clouds are compared only after the rigid motion that matters least to the eye is
  taken out: a rotation ``theta`` about the vertical axis and a translation
  ``(x0, z0)`` over the ground, the one that aligns B's cloud best with A's;
* the distance is what remains, ``min sum_k w_k |p_k - T(theta, x0, z0) q_k|^2``.

The minimizing transform has a closed form (Kovar et al., eq. 1). Written with the
ground coordinates as complex numbers ``z = a + i b`` (``a``, ``b`` the two ground
axes of the up axis, :func:`mocapcli.core.heading.ground_axes`), weights summing to 1,
and clouds centred on their weighted means ``zbar``:

* ``C = sum_k w_k (z_Ak - zbar_A) conj(z_Bk - zbar_B)``,
* ``theta = arg C``, the translation ``t = zbar_A - exp(i theta) zbar_B``,
* ``D^2 = sum w |z_A - zbar_A|^2 + sum w |z_B - zbar_B|^2 - 2 |C|
  + sum w (u_A - u_B)^2`` (``u``: heights, which are not aligned: a crouch is not a
  stance).

This is Kovar's ``arctan`` formula; with complex numbers the branch is the right one
without a case split. Distances here are the root mean square ``D`` in metres (the
weights sum to 1), so a distance reads as "the joints are this far apart, on
average, after the best alignment"; its minima are Kovar's.

:func:`window_distances` gives the distance from one window of A to every window of B
at once: every sum above is a sum over the window's frames of per-frame sums, so each
costs one matrix-vector product per window frame, not one per candidate. Transitions
(``blend --transition``) use it to pick the entry frame of B; motion graphs use the
same distance between all pairs (:func:`distance_matrix`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.core.heading import ground_axes
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError
from mocapcli.ops.dtw.features import key_joints

__all__ = ["PointClouds", "CloudAlignment", "WindowFeatures", "point_clouds", "align_clouds",
           "window_features", "feature_distances",
           "window_distances", "best_match", "distance_matrix"]


@dataclass(frozen=True, eq=False)
class PointClouds:
    """Joint positions of every frame of a clip, ready for point-cloud distances.

    Attributes
    ----------
    positions : (T, K, 3) ndarray
        World positions of the ``K`` joints in metres, axes reordered to
        ``(ground a, ground b, up)`` whatever the file's up axis.
    weights : (K,) ndarray
        Joint weights, summing to 1.
    joints : tuple of str
        The joints, in column order.
    frame_time : float
    """

    positions: NDArray[np.float64]
    weights: NDArray[np.float64]
    joints: tuple[str, ...]
    frame_time: float

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])


@dataclass(frozen=True)
class CloudAlignment:
    """The best rigid ground alignment of one cloud onto another (:func:`align_clouds`).

    ``distance`` is the root mean square distance (metres) left after it; ``angle``
    (radians) turns the second cloud about the up axis, from ground axis ``a`` towards
    ``b``; ``translation (..., 2)`` then moves it over the ground (metres, ``(a, b)``).
    """

    distance: NDArray[np.float64]
    angle: NDArray[np.float64]
    translation: NDArray[np.float64]


def point_clouds(motion: Motion, *, joints: Sequence[int | str] | None = None,
                 weights: ArrayLike | None = None, units: str | float = "auto",
                 up: str = "auto") -> PointClouds:
    """The point clouds of every frame of ``motion``.

    Parameters
    ----------
    motion : Motion
    joints : joint names or indices, optional
        Default: the structural key joints of the DTW features
        (:func:`mocapcli.ops.dtw.key_joints`: pelvis, chest, head, hips, knees, ankles,
        toes, shoulders, elbows, wrists).
    weights : (K,) array_like, optional
        Per-joint weights (normalized to sum 1); default equal.
    units, up : as in :func:`mocapcli.core.units.resolve_units`
    """
    sk = motion.skeleton
    if joints is None:
        idx = list(key_joints(sk))
    else:
        idx = [sk.joint_index(j) for j in joints]
        if not idx:
            raise MotionError("no joints selected for the point clouds")
        if len(set(idx)) != len(idx):
            raise MotionError("a joint is selected twice for the point clouds")
    if weights is None:
        w = np.ones(len(idx))
    else:
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        if w.shape != (len(idx),) or np.any(w < 0) or not np.all(np.isfinite(w)) \
                or w.sum() <= 0:
            raise MotionError(f"joint weights must be {len(idx)} non-negative numbers, "
                              "not all 0")
    u = resolve_units(motion, units, up)
    a, b, upi = ground_axes(u.up)
    pos = world_positions(motion)[:, idx][..., [a, b, upi]] * u.metres_per_unit
    return PointClouds(pos, w / w.sum(), tuple(sk.names[j] for j in idx), motion.frame_time)


def _complex(p: NDArray) -> NDArray[np.complex128]:
    return p[..., 0] + 1j * p[..., 1]


def align_clouds(p: ArrayLike, q: ArrayLike, weights: ArrayLike | None = None,
                 ) -> CloudAlignment:
    """The rotation about the up axis and ground translation that best align cloud ``q``
    onto cloud ``p``, and the distance left (see the module docstring).

    Parameters
    ----------
    p, q : (..., N, 3) array_like
        Corresponding points, ``(ground a, ground b, up)`` coordinates (as in
        :attr:`PointClouds.positions`); leading axes broadcast.
    weights : (..., N) array_like, optional
        Point weights (normalized to sum 1 over the last axis); default equal.

    Returns
    -------
    CloudAlignment
        ``distance (...)``, ``angle (...)``, ``translation (..., 2)``.
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    n = p.shape[-2]
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / np.sum(w, axis=-1, keepdims=True)
    zp, zq = _complex(p), _complex(q)
    mp = np.sum(w * zp, axis=-1, keepdims=True)
    mq = np.sum(w * zq, axis=-1, keepdims=True)
    cp, cq = zp - mp, zq - mq
    c = np.sum(w * cp * np.conj(cq), axis=-1)
    d2 = (np.sum(w * np.abs(cp) ** 2, axis=-1) + np.sum(w * np.abs(cq) ** 2, axis=-1)
          - 2.0 * np.abs(c) + np.sum(w * (p[..., 2] - q[..., 2]) ** 2, axis=-1))
    angle = np.angle(c)
    t = mp[..., 0] - np.exp(1j * angle) * mq[..., 0]
    return CloudAlignment(np.sqrt(np.maximum(d2, 0.0)), angle,
                          np.stack([t.real, t.imag], axis=-1))


def _window(length: int, start: int) -> tuple[int, int]:
    length, start = int(length), int(start)
    if length < 1:
        raise MotionError(f"a point-cloud window needs at least one frame, got {length}")
    return length, start


def window_distances(a: PointClouds, frame: int, b: PointClouds, *, length: int,
                     start: int = 0) -> NDArray[np.float64]:
    """Distance from A's window at ``frame`` to B's window at every frame of B.

    The window of frame ``i`` is frames ``i + start .. i + start + length - 1``
    (``start = 0``: the frame and the ones after it, Kovar's window at the start of a
    transition; a negative ``start`` reaches back). Returns ``(T_B,)`` RMS distances in
    metres, ``inf`` where B's window does not fit in B. A's window must fit in A.
    """
    length, start = _window(length, start)
    if a.positions.shape[1:] != b.positions.shape[1:] or not np.array_equal(a.weights,
                                                                            b.weights):
        raise MotionError("the point clouds of the two clips have different joints")
    lo = int(frame) + start
    if lo < 0 or lo + length > a.n_frames:
        raise MotionError(f"the window of frame {frame} ({length} frames from offset "
                          f"{start}) does not fit in the first clip's {a.n_frames} frames")
    out = np.full(b.n_frames, np.inf)
    j0 = max(0, -start)
    # Frames j of B whose window j + start .. j + start + length - 1 lies in B.
    n = min(b.n_frames - length - start, b.n_frames - 1) - j0 + 1
    if n <= 0:
        return out
    P = a.positions[lo:lo + length]
    # Each clip moved near its own origin over the ground: translations do not change
    # the distance, and the sums below then cancel far less.
    P = P - np.r_[P[..., :2].mean(axis=(0, 1)), 0.0]
    Q = b.positions - np.r_[b.positions[..., :2].mean(axis=(0, 1)), 0.0]
    zp, up_ = _complex(P), P[..., 2]                 # (L, K)
    zq, uq = _complex(Q), Q[..., 2]                  # (T_B, K)
    wk = a.weights / length                          # every window frame weighs the same
    sq2 = np.zeros(n)
    sq = np.zeros(n, dtype=np.complex128)
    spq = np.zeros(n, dtype=np.complex128)
    su = np.zeros(n)
    su2 = np.zeros(n)
    aq2, au2 = np.abs(zq) ** 2, uq ** 2
    for k in range(length):
        rows = slice(j0 + start + k, j0 + start + k + n)
        sq2 += aq2[rows] @ wk
        sq += zq[rows] @ wk
        spq += np.conj(zq[rows]) @ (wk * zp[k])
        su += uq[rows] @ (wk * up_[k])
        su2 += au2[rows] @ wk
    sp = np.sum(wk * zp)
    sp2 = np.sum(wk * np.abs(zp) ** 2)
    spu2 = np.sum(wk * up_ ** 2)
    c = spq - sp * np.conj(sq)
    d2 = (sp2 - abs(sp) ** 2) + (sq2 - np.abs(sq) ** 2) - 2.0 * np.abs(c) \
        + spu2 - 2.0 * su + su2
    out[j0:j0 + n] = np.sqrt(np.maximum(d2, 0.0))
    return out


def best_match(a: PointClouds, frame: int, b: PointClouds, *, length: int, start: int = 0,
               candidates: ArrayLike | None = None) -> tuple[int, float]:
    """The frame of B whose window is nearest A's window at ``frame``, and its distance.

    ``candidates`` (frames of B, or a ``(T_B,)`` boolean mask) limits the search; ties go
    to the earliest frame. Raises :class:`MotionError` when no candidate's window fits.
    """
    d = window_distances(a, frame, b, length=length, start=start)
    if candidates is not None:
        c = np.asarray(candidates)
        keep = np.zeros(b.n_frames, dtype=bool)
        if c.dtype == bool:
            keep[:] = c
        else:
            keep[c[(c >= 0) & (c < b.n_frames)].astype(np.intp)] = True
        d = np.where(keep, d, np.inf)
    if not np.isfinite(d).any():
        raise MotionError(f"no frame of the second clip ({b.n_frames} frames) has a "
                          f"{length}-frame window to compare")
    j = int(np.argmin(d))
    return j, float(d[j])


def distance_matrix(a: PointClouds, b: PointClouds, *, length: int, start: int = 0,
                    ) -> NDArray[np.float64]:
    """``(T_A, T_B)`` distances between the windows of every frame of A and of B (``inf``
    where a window does not fit): the matrix a motion graph looks for minima in."""
    length, start = _window(length, start)
    out = np.full((a.n_frames, b.n_frames), np.inf)
    for i in range(max(0, -start), a.n_frames - length - start + 1):
        out[i] = window_distances(a, i, b, length=length, start=start)
    return out


# ------------------------------------------------------------------ blockwise windows
@dataclass(frozen=True, eq=False)
class WindowFeatures:
    """Windows of point clouds flattened for the all-pairs distance as matrix products.

    Row ``r`` is the window of ``length`` frames starting at one frame (see
    :func:`window_features`); with ``w`` the point weights over the window (each joint's
    weight over ``length``, summing to 1):

    * ``ground (n, length K)``: ``sqrt(w) (z - zbar)``, the ground coordinates as complex
      numbers centred on the window's weighted mean, so the alignment term ``C`` of the
      module docstring is one complex inner product;
    * ``height (n, length K)``: ``sqrt(w) u``, the heights (not centred: not aligned);
    * ``norms (n,)``: ``|ground|^2 + |height|^2``.

    Then ``D^2 = norms_a + norms_b - 2 |ground_a ground_b^H| - 2 height_a height_b^T``
    (:func:`feature_distances`): a block of distances costs one complex and one real
    matrix product (BLAS), whatever the window length.
    """

    ground: NDArray[np.complex128]
    height: NDArray[np.float64]
    norms: NDArray[np.float64]


def window_features(positions: ArrayLike, weights: ArrayLike, starts: ArrayLike, *,
                    length: int) -> WindowFeatures:
    """The :class:`WindowFeatures` of the windows ``starts[r] .. starts[r] + length - 1``.

    Parameters
    ----------
    positions : (T, K, 3) array_like
        Point positions, ``(ground a, ground b, up)`` metres (:attr:`PointClouds.positions`;
        several clips may be concatenated, as long as no window crosses from one to the
        next).
    weights : (K,) array_like
        Joint weights summing to 1.
    starts : (n,) array_like of int
        First frame of each window; every window must lie inside ``positions``.
    length : int
        Frames per window.
    """
    length, _ = _window(length, 0)
    pos = np.asarray(positions, dtype=np.float64)
    s = np.asarray(starts, dtype=np.intp).reshape(-1)
    if s.size and (s.min() < 0 or s.max() + length > pos.shape[0]):
        raise MotionError("a point-cloud window reaches outside the frames")
    frames = s[:, None] + np.arange(length)                 # (n, L)
    p = pos[frames]                                         # (n, L, K, 3)
    w = np.broadcast_to(np.asarray(weights, dtype=np.float64) / length, p.shape[2:3])
    root_w = np.sqrt(w)
    z = _complex(p)                                         # (n, L, K)
    mean = np.einsum("nlk,k->n", z, w)[:, None, None]
    ground = ((z - mean) * root_w).reshape(len(s), -1)
    height = (p[..., 2] * root_w).reshape(len(s), -1)
    norms = np.sum(ground.real ** 2 + ground.imag ** 2, axis=1) + np.sum(height ** 2, axis=1)
    return WindowFeatures(ground, height, norms)


def feature_distances(a: WindowFeatures, b: WindowFeatures) -> NDArray[np.float64]:
    """``(n_a, n_b)`` RMS distances (metres) between every window of ``a`` and of ``b``
    after the best rigid ground alignment: the same values as :func:`window_distances`,
    computed with two matrix products."""
    c = np.abs(a.ground @ b.ground.conj().T)
    d2 = a.norms[:, None] + b.norms[None, :] - 2.0 * c - 2.0 * (a.height @ b.height.T)
    return np.sqrt(np.maximum(d2, 0.0))
