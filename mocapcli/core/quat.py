"""Vectorized unit-quaternion algebra.

Conventions
-----------
* Quaternions are bare ``float64`` arrays with the component axis last, **w first**:
  ``q[..., 0]`` is the scalar part, ``q[..., 1:]`` the vector part.
* Every function broadcasts over the leading ``...`` axes, so the same ``mul`` works on
  ``(4,)``, ``(J, 4)`` and ``(T, J, 4)``.
* Rotations act on column vectors: ``mul_vec(q, v)`` rotates ``v`` by ``q``, and
  ``mul(a, b)`` applies ``b`` first, then ``a`` (as matrices ``A @ B``).
* Euler orders are **intrinsic**, written as upper-case axis letters in the order the
  rotations are composed: ``"ZXY"`` means ``Rz(a) @ Rx(b) @ Ry(c)``, which is what the
  BVH channel list ``Zrotation Xrotation Yrotation`` means and what
  ``scipy.spatial.transform.Rotation.from_euler("ZXY", ...)`` computes.
* Angles are radians. Functions never modify their inputs.

``q`` and ``-q`` are the same rotation (the double cover). Functions that compare or
interpolate rotations (``angle``, ``slerp``, ``average``) are sign-invariant; ``unroll``
makes a time series sign-continuous so that differences and filters behave.

The Examples sections run as doctests (``tests/test_doctests.py``). They assume
``import numpy as np`` and print rounded values; ``+ 0.0`` turns a rounded ``-0.`` into
``0.``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "identity", "normalize", "mul", "inv", "inv_mul", "mul_inv", "mul_vec", "dot",
    "from_axis_angle", "to_axis_angle", "from_rotvec", "to_rotvec", "log", "exp",
    "from_euler", "to_euler", "from_matrix", "to_matrix", "slerp", "nlerp", "unroll",
    "align_hemisphere", "angle", "between", "average", "swing_twist", "euler_components",
    "wrap_angle", "EULER_ORDERS",
]

Array = NDArray[np.float64]

_TWO_PI = 2.0 * np.pi

#: The six Tait-Bryan intrinsic orders: the rotation orders a BVH file can state.
TAIT_BRYAN_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
#: The twelve three-axis intrinsic orders (six Tait-Bryan, six proper Euler).
EULER_ORDERS = TAIT_BRYAN_ORDERS + ("XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ")
_AXIS = {"X": 0, "Y": 1, "Z": 2}


def _f(x: ArrayLike) -> Array:
    return np.asarray(x, dtype=np.float64)


def identity(shape: tuple[int, ...] = ()) -> Array:
    """Identity quaternions of the given leading shape, ``shape + (4,)``.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> quat.identity()
    array([1., 0., 0., 0.])
    >>> quat.identity((2, 3)).shape
    (2, 3, 4)
    """
    q = np.zeros(tuple(shape) + (4,))
    q[..., 0] = 1.0
    return q


def normalize(q: ArrayLike) -> Array:
    """Scale quaternions to unit length. ``q : (..., 4)``; a zero quaternion raises.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> print(quat.normalize([0.0, 0.0, 3.0, 4.0]))
    [0.  0.  0.6 0.8]
    """
    q = _f(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0) or not np.all(np.isfinite(n)):
        raise ValueError("cannot normalize a zero or non-finite quaternion")
    return q / n


def dot(a: ArrayLike, b: ArrayLike) -> Array:
    """Four-dimensional dot product, shape ``(...)``.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> q = quat.from_axis_angle([0, 0, 1], np.pi / 3)
    >>> print(round(float(quat.dot(q, q)), 12), round(float(quat.dot(q, -q)), 12))
    1.0 -1.0
    """
    return np.sum(_f(a) * _f(b), axis=-1)


def mul(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``).

    Examples
    --------
    Rotating ``(0, 1, 0)`` by ``mul(a, b)`` applies ``b`` first: here a quarter turn about
    X (taking Y to Z), then one about Z (which leaves Z alone):

    >>> from mocapcli.core import quat
    >>> qz = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> qx = quat.from_axis_angle([1, 0, 0], np.pi / 2)
    >>> print(np.round(quat.mul_vec(quat.mul(qz, qx), [0, 1, 0]), 6) + 0.0)
    [0. 0. 1.]
    >>> print(np.round(quat.mul_vec(quat.mul(qx, qz), [0, 1, 0]), 6) + 0.0)
    [-1.  0.  0.]

    Two quarter turns about Z make a half turn:

    >>> print(np.round(quat.mul(qz, qz), 6) + 0.0)
    [0. 0. 0. 1.]
    """
    a, b = _f(a), _f(b)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def inv(q: ArrayLike) -> Array:
    """Inverse of unit quaternions (the conjugate).

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> q = quat.from_axis_angle([0.6, 0.8, 0.0], 1.2)
    >>> print(np.round(quat.mul(q, quat.inv(q)), 12) + 0.0)
    [1. 0. 0. 0.]
    """
    q = np.array(q, dtype=np.float64, copy=True)
    q[..., 1:] *= -1.0
    return q


def inv_mul(a: ArrayLike, b: ArrayLike) -> Array:
    """``inv(a) * b``: the rotation from ``a`` to ``b`` expressed in ``a``'s frame.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> a = quat.from_axis_angle([0, 0, 1], 0.5)
    >>> b = quat.from_axis_angle([0, 0, 1], 0.8)
    >>> print(np.round(quat.to_rotvec(quat.inv_mul(a, b)), 6) + 0.0)
    [0.  0.  0.3]
    >>> bool(np.allclose(quat.mul(a, quat.inv_mul(a, b)), b))
    True
    """
    return mul(inv(a), b)


def mul_inv(a: ArrayLike, b: ArrayLike) -> Array:
    """``a * inv(b)``.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> a = quat.from_axis_angle([1, 0, 0], 0.9)
    >>> b = quat.from_axis_angle([0, 1, 0], 0.4)
    >>> bool(np.allclose(quat.mul(quat.mul_inv(a, b), b), a))
    True
    """
    return mul(a, inv(b))


def mul_vec(q: ArrayLike, v: ArrayLike) -> Array:
    """Rotate vectors ``v : (..., 3)`` by unit quaternions ``q : (..., 4)``.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> q = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> print(np.round(quat.mul_vec(q, [1.0, 0.0, 0.0]), 6) + 0.0)
    [0. 1. 0.]

    It broadcasts: one rotation applied to several vectors,

    >>> print(np.round(quat.mul_vec(q, [[1, 0, 0], [0, 1, 0], [0, 0, 1]]), 6) + 0.0)
    [[ 0.  1.  0.]
     [-1.  0.  0.]
     [ 0.  0.  1.]]
    """
    q, v = _f(q), _f(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> Array:
    """Quaternions rotating by ``angle`` (radians) about unit ``axis : (..., 3)``.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> print(np.round(quat.from_axis_angle([1, 0, 0], np.pi), 6) + 0.0)
    [0. 1. 0. 0.]
    >>> quat.from_axis_angle([[1, 0, 0], [0, 1, 0]], [0.1, 0.2]).shape
    (2, 4)
    """
    axis, angle = _f(axis), _f(angle)
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def log(q: ArrayLike) -> Array:
    """Quaternion logarithm of unit quaternions: ``axis * angle / 2``, shape ``(..., 3)``.

    No hemisphere flip is made: ``log(-q)`` differs from ``log(q)``. Use
    :func:`to_rotvec` for the shortest-arc rotation vector.

    Examples
    --------
    A quarter turn about Z is ``axis * angle / 2 = (0, 0, pi / 4)``; ``-q``, the same
    rotation, has another logarithm:

    >>> from mocapcli.core import quat
    >>> q = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> print(np.round(quat.log(q), 6) + 0.0)
    [0.       0.       0.785398]
    >>> print(np.round(quat.log(-q), 6) + 0.0)
    [ 0.        0.       -2.356194]
    """
    q = _f(q)
    v = q[..., 1:]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    w = q[..., :1]
    small = n < 1e-12
    # atan2(n, w) / n tends to 1/w as n -> 0; guard the division at the pole.
    pole = 1.0 / np.where(w == 0, 1.0, w)
    scale = np.where(small, pole, np.arctan2(n, w) / np.where(small, 1.0, n))
    return v * scale


def exp(v: ArrayLike) -> Array:
    """Quaternion exponential of pure quaternions ``v : (..., 3)`` (inverse of :func:`log`).

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> print(quat.exp([0.0, 0.0, 0.0]))
    [1. 0. 0. 0.]
    >>> q = quat.from_axis_angle([0.0, 0.6, 0.8], 2.5)
    >>> bool(np.allclose(quat.exp(quat.log(q)), q))
    True
    """
    v = _f(v)
    theta = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(theta)/theta written with np.sinc, which is exact at 0.
    return np.concatenate([np.cos(theta), v * np.sinc(theta / np.pi)], axis=-1)


def to_rotvec(q: ArrayLike) -> Array:
    """Shortest-arc rotation vectors ``axis * angle`` (angle in ``[0, pi]``), ``(..., 3)``.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> q = quat.from_axis_angle([0, 1, 0], 0.5)
    >>> print(np.round(quat.to_rotvec(q), 6) + 0.0)
    [0.  0.5 0. ]
    >>> print(np.round(quat.to_rotvec(-q), 6) + 0.0)
    [0.  0.5 0. ]
    """
    q = _f(q)
    q = np.where(q[..., :1] < 0, -q, q)
    return 2.0 * log(q)


def from_rotvec(r: ArrayLike) -> Array:
    """Quaternions from rotation vectors ``axis * angle`` (the exponential map).

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> print(np.round(quat.from_rotvec([0.0, 0.0, np.pi]), 6) + 0.0)
    [0. 0. 0. 1.]
    >>> r = np.array([0.3, -0.2, 0.9])
    >>> bool(np.allclose(quat.to_rotvec(quat.from_rotvec(r)), r))
    True
    """
    return exp(0.5 * _f(r))


def to_axis_angle(q: ArrayLike) -> tuple[Array, Array]:
    """Unit axis ``(..., 3)`` and angle ``(...)`` in ``[0, pi]``; axis is +X for identity.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> axis, angle = quat.to_axis_angle(quat.from_axis_angle([0, 0, -1], 2.0))
    >>> print(np.round(axis, 6) + 0.0, round(float(angle), 6))
    [ 0.  0. -1.] 2.0
    >>> axis, angle = quat.to_axis_angle(quat.identity())
    >>> print(axis, float(angle))
    [1. 0. 0.] 0.0
    """
    r = to_rotvec(q)
    angle = np.linalg.norm(r, axis=-1)
    safe = np.where(angle > 0, angle, 1.0)[..., None]
    axis = np.where(angle[..., None] > 0, r / safe, np.array([1.0, 0.0, 0.0]))
    return axis, angle


def _check_order(order: str, *, allow_partial: bool) -> str:
    order = order.upper()
    if not order or any(c not in _AXIS for c in order):
        raise ValueError(f"invalid rotation order {order!r}: use letters X, Y, Z")
    if allow_partial:
        if len(order) > 3 or any(order[i] == order[i + 1] for i in range(len(order) - 1)):
            raise ValueError(f"invalid rotation order {order!r}")
    elif order not in EULER_ORDERS:
        raise ValueError(f"invalid rotation order {order!r}: use one of {', '.join(EULER_ORDERS)}")
    return order


def from_euler(angles: ArrayLike, order: str) -> Array:
    """Quaternions from intrinsic Euler angles.

    Parameters
    ----------
    angles : (..., k) array_like
        Radians, one column per letter of ``order``.
    order : str
        One to three axis letters, intrinsic, composed left to right; ``"ZXY"`` gives
        ``Rz(angles[...,0]) @ Rx(angles[...,1]) @ Ry(angles[...,2])``. One- and two-axis
        orders (BVH joints with partial rotation channels) are accepted.

    Examples
    --------
    ``"ZXY"`` is ``Rz @ Rx @ Ry``, the BVH channels ``Zrotation Xrotation Yrotation``:

    >>> from mocapcli.core import quat
    >>> z, x, y = np.radians([30.0, 40.0, 50.0])
    >>> q = quat.from_euler([z, x, y], "ZXY")
    >>> rz = quat.from_axis_angle([0, 0, 1], z)
    >>> rx = quat.from_axis_angle([1, 0, 0], x)
    >>> ry = quat.from_axis_angle([0, 1, 0], y)
    >>> bool(np.allclose(q, quat.mul(quat.mul(rz, rx), ry)))
    True

    A joint with a single rotation channel:

    >>> print(np.round(quat.from_euler(np.radians([90.0]), "Y"), 6))
    [0.707107 0.       0.707107 0.      ]
    """
    order = _check_order(order, allow_partial=True)
    angles = _f(angles)
    if angles.shape[-1] != len(order):
        raise ValueError(f"order {order!r} needs {len(order)} angles, got {angles.shape[-1]}")
    return np.stack(euler_components(np.moveaxis(angles, -1, 0), order), axis=-1)


def euler_components(angles: Array, order: str) -> list[Array]:
    """Quaternion components ``[w, x, y, z]`` from component-first angles ``(k, ...)``.

    The building block of :func:`from_euler` for callers that keep data component-first
    (the BVH reader): the elementals are sparse, and separate contiguous components
    avoid strided ``(..., 4)`` arithmetic on large arrays.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> angles = np.radians([[10.0, 20.0, 30.0], [-40.0, 50.0, 60.0]])   # (frames, 3)
    >>> w, x, y, z = quat.euler_components(angles.T, "ZXY")              # component-first
    >>> bool(np.allclose(np.stack([w, x, y, z], axis=-1), quat.from_euler(angles, "ZXY")))
    True
    """
    angles = np.asarray(angles, dtype=np.float64)
    # cos and sin of the half angles from one tangent of the quarter angle:
    # one transcendental call per angle instead of two (the reader's hot loop).
    t = np.tan(0.25 * angles)
    t2 = t * t
    inv = 1.0 / (1.0 + t2)
    c = (1.0 - t2) * inv
    s = 2.0 * t * inv
    if len(order) == 3 and order[0] != order[2]:
        i, j, k = (_AXIS[a] for a in order)
        e = _parity(i, j, k)
        cacb, sasb = c[0] * c[1], s[0] * s[1]
        sacb, casb = s[0] * c[1], c[0] * s[1]
        # Vector components keyed by axis: i, j, k is a permutation of 0, 1, 2.
        vec = {i: sacb * c[2] + e * casb * s[2],
               j: casb * c[2] - e * sacb * s[2],
               k: e * sasb * c[2] + cacb * s[2]}
        return [cacb * c[2] - e * sasb * s[2], vec[0], vec[1], vec[2]]
    zero = np.zeros(angles.shape[1:])
    comp = [c[0], zero, zero.copy(), zero.copy()]
    comp[1 + _AXIS[order[0]]] = s[0]
    for k in range(1, len(order)):
        comp = _mul_elemental(comp, _AXIS[order[k]], c[k], s[k])
    return comp


def _mul_elemental(q: list[Array], axis: int, c: Array, s: Array) -> list[Array]:
    """Components of ``q * (c, s * e_axis)``."""
    w, x, y, z = q
    if axis == 0:
        return [w * c - x * s, x * c + w * s, y * c + z * s, z * c - y * s]
    if axis == 1:
        return [w * c - y * s, x * c - z * s, y * c + w * s, z * c + x * s]
    return [w * c - z * s, x * c + y * s, y * c - x * s, z * c + w * s]


def to_matrix(q: ArrayLike) -> Array:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> print(np.round(quat.to_matrix(quat.from_axis_angle([0, 0, 1], np.pi / 2)), 6) + 0.0)
    [[ 0. -1.  0.]
     [ 1.  0.  0.]
     [ 0.  0.  1.]]
    """
    q = _f(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (yy + zz)
    m[..., 0, 1] = 2 * (xy - wz)
    m[..., 0, 2] = 2 * (xz + wy)
    m[..., 1, 0] = 2 * (xy + wz)
    m[..., 1, 1] = 1 - 2 * (xx + zz)
    m[..., 1, 2] = 2 * (yz - wx)
    m[..., 2, 0] = 2 * (xz - wy)
    m[..., 2, 1] = 2 * (yz + wx)
    m[..., 2, 2] = 1 - 2 * (xx + yy)
    return m


def from_matrix(m: ArrayLike) -> Array:
    """Unit quaternions (``w >= 0``) from rotation matrices ``(..., 3, 3)``.

    Uses the numerically stable branch (largest of ``w, x, y, z``) per element.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> m = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> print(np.round(quat.from_matrix(m), 6))
    [0.707107 0.       0.       0.707107]
    >>> q = quat.from_axis_angle([0.0, 0.6, -0.8], 2.0)
    >>> bool(np.allclose(quat.from_matrix(quat.to_matrix(q)), q))
    True
    """
    m = _f(m)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    cand = np.stack([trace, m00, m11, m22], axis=-1)
    best = np.argmax(cand, axis=-1)
    q = np.empty(m.shape[:-2] + (4,))
    # Each branch computes all four components from the largest one.
    s0 = np.sqrt(np.maximum(1.0 + trace, 1e-300)) * 2
    b0 = np.stack([0.25 * s0, (m[..., 2, 1] - m[..., 1, 2]) / s0,
                   (m[..., 0, 2] - m[..., 2, 0]) / s0, (m[..., 1, 0] - m[..., 0, 1]) / s0], -1)
    s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2
    b1 = np.stack([(m[..., 2, 1] - m[..., 1, 2]) / s1, 0.25 * s1,
                   (m[..., 0, 1] + m[..., 1, 0]) / s1, (m[..., 0, 2] + m[..., 2, 0]) / s1], -1)
    s2 = np.sqrt(np.maximum(1.0 + m11 - m00 - m22, 1e-300)) * 2
    b2 = np.stack([(m[..., 0, 2] - m[..., 2, 0]) / s2, (m[..., 0, 1] + m[..., 1, 0]) / s2,
                   0.25 * s2, (m[..., 1, 2] + m[..., 2, 1]) / s2], -1)
    s3 = np.sqrt(np.maximum(1.0 + m22 - m00 - m11, 1e-300)) * 2
    b3 = np.stack([(m[..., 1, 0] - m[..., 0, 1]) / s3, (m[..., 0, 2] + m[..., 2, 0]) / s3,
                   (m[..., 1, 2] + m[..., 2, 1]) / s3, 0.25 * s3], -1)
    for k, b in enumerate((b0, b1, b2, b3)):
        sel = best == k
        q[sel] = b[sel]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def _parity(i: int, j: int, k: int) -> float:
    return 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0


def to_euler(q: ArrayLike, order: str) -> Array:
    """Intrinsic Euler angles ``(..., 3)`` (radians) of unit quaternions.

    Returns the principal solution: for Tait-Bryan orders the middle angle is in
    ``[-pi/2, pi/2]``, for proper Euler orders in ``[0, pi]``; the outer angles are in
    ``[-pi, pi]``. At gimbal lock the third angle is 0. The BVH writer picks, frame by
    frame, the equivalent solution closest to the previous frame (see
    ``mocapcli.io.bvh``).

    Near gimbal lock the two outer angles are each ill-conditioned (only their sum or
    difference is well determined), so the third angle is read from what remains of
    ``q`` after the first two rotations: the angles then compose back to ``q`` to float
    precision at, near and away from the singularity.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> q = quat.from_euler(np.radians([30.0, 40.0, 50.0]), "ZXY")
    >>> print(np.round(np.degrees(quat.to_euler(q, "ZXY")), 6) + 0.0)
    [30. 40. 50.]

    At gimbal lock (the middle angle at 90 degrees) only the sum of the outer angles is
    determined; the third angle is then 0:

    >>> q = quat.from_euler(np.radians([30.0, 90.0, 20.0]), "ZXY")
    >>> print(np.round(np.degrees(quat.to_euler(q, "ZXY")), 6) + 0.0)
    [50. 90.  0.]
    """
    order = _check_order(order, allow_partial=False)
    q = _f(q)
    m = to_matrix(q)
    i, j = _AXIS[order[0]], _AXIS[order[1]]
    if order[0] != order[2]:
        k = _AXIS[order[2]]
        e = _parity(i, j, k)
        sb = e * m[..., i, k]
        cb = np.hypot(m[..., i, i], m[..., i, j])
        b = np.arctan2(sb, cb)
        a = np.arctan2(-e * m[..., j, k], m[..., k, k])
        c = np.arctan2(-e * m[..., i, j], m[..., i, i])
        distance = cb  # |cos b|: how far from the singularity
    else:
        k = 3 - i - j
        e = _parity(i, j, k)
        cb = m[..., i, i]
        sb = np.hypot(m[..., i, j], m[..., i, k])
        b = np.arctan2(sb, cb)
        a = np.arctan2(m[..., j, i], -e * m[..., k, i])
        c = np.arctan2(m[..., i, j], e * m[..., i, k])
        distance = sb  # |sin b|
    # Exactly at gimbal lock (to rounding) take c = 0: R = R_i(a) R_j(b), whose j column
    # R_i(a) e_j does not depend on b, so a is read from it.
    lock = distance < 1e-15
    a = np.where(lock, np.arctan2(e * m[..., k, j], m[..., j, j]), a)
    # The matrix entries behind a and c shrink with `distance`, so each has an error of
    # about 1e-16 / distance. a's error does not matter (only a +- c is determined there),
    # but c must then be read from what q leaves after R_i(a) R_j(b): a rotation about
    # the third axis. Done only where the direct value would lose more than ~1e-14 rad.
    near = distance < 1e-2
    if np.any(near):
        c = np.array(c, copy=True)
        p = euler_components(np.stack([a[near], b[near]]), order[:2])
        rest = mul(inv(np.stack(p, axis=-1)), q[near])
        third = 1 + _AXIS[order[2]]
        cn = 2.0 * np.arctan2(rest[..., third], rest[..., 0])
        c[near] = cn - 2.0 * np.pi * np.round(cn / (2.0 * np.pi))
    return np.stack([a, b, c], axis=-1)


def align_hemisphere(q: ArrayLike, reference: ArrayLike) -> Array:
    """Return ``q`` or ``-q``, whichever lies in ``reference``'s hemisphere (a new array).

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> q = quat.from_axis_angle([0, 1, 0], 0.4)
    >>> bool(np.array_equal(quat.align_hemisphere(-q, q), q))
    True
    """
    q, reference = _f(q), _f(reference)
    return np.where(dot(q, reference)[..., None] < 0, -q, q)


def slerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> Array:
    """Spherical linear interpolation along the shorter arc.

    ``t`` broadcasts against the leading axes of ``a`` and ``b``. ``t == 0`` returns ``a``
    and ``t == 1`` returns ``b`` (possibly as ``-b``, the same rotation) exactly.

    Examples
    --------
    Half way from the identity to a quarter turn about Z is an eighth of a turn:

    >>> from mocapcli.core import quat
    >>> a = quat.identity()
    >>> b = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> print(round(float(quat.angle(a, quat.slerp(a, b, 0.5))), 6), round(np.pi / 4, 6))
    0.785398 0.785398
    >>> bool(np.array_equal(quat.slerp(a, b, 0.0), a))
    True

    ``t`` broadcasts against the leading axes, and the angle grows at a constant rate:

    >>> t = np.linspace(0.0, 1.0, 5)
    >>> path = quat.slerp(np.broadcast_to(a, (5, 4)), np.broadcast_to(b, (5, 4)), t)
    >>> print(np.round(quat.angle(a, path), 6))
    [0.       0.392699 0.785398 1.178097 1.570796]
    """
    a, b, t = _f(a), _f(b), _f(t)
    b = align_hemisphere(b, a)
    # The 4-D angle between the quaternions from atan2 of chord lengths: accurate at
    # every angle, unlike acos of the dot product near 0.
    theta = 2.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
    s = np.sin(theta)
    small = s < 1e-9
    safe = np.where(small, 1.0, s)
    t = np.broadcast_to(t, theta.shape)
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(small, t, np.sin(t * theta) / safe)
    out = w0[..., None] * a + w1[..., None] * b
    out /= np.linalg.norm(out, axis=-1, keepdims=True)
    out = np.where((t == 0)[..., None], a, out)
    return np.where((t == 1)[..., None], b, out)


def nlerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> Array:
    """Normalized linear interpolation along the shorter arc (cheaper than slerp).

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> a = quat.identity()
    >>> b = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> bool(np.allclose(quat.nlerp(a, b, 0.5), quat.slerp(a, b, 0.5)))
    True
    >>> print(round(float(quat.angle(a, quat.nlerp(a, b, 0.25))), 4))   # slerp: 0.3927
    0.377
    """
    a, b, t = _f(a), _f(b), _f(t)
    b = align_hemisphere(b, a)
    return normalize((1.0 - t[..., None]) * a + t[..., None] * b)


def wrap_angle(x: ArrayLike) -> Array:
    """Angles (radians) shifted by whole turns into ``[-pi, pi]``.

    Round-based rather than a float modulo: several times faster on large arrays, and
    an angle already in range is returned unchanged.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> print(np.round(quat.wrap_angle([1.5 * np.pi, -7.0, 1.0]), 6))
    [-1.570796 -0.716815  1.      ]
    """
    x = np.asarray(x, dtype=np.float64)
    return x - _TWO_PI * np.round(x / _TWO_PI)


def unroll(q: ArrayLike, axis: int = 0) -> Array:
    """Make a quaternion time series sign-continuous along ``axis`` (a new array).

    Each quaternion is negated where needed so that consecutive quaternions have a
    non-negative dot product; the first sample keeps its sign. Without this, two
    consecutive frames can be ``q`` and ``-q`` (the same rotation), which breaks
    differencing, filtering and linear blending.

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> q = quat.from_axis_angle([0, 0, 1], [0.1, 0.2, 0.3])
    >>> q[1] *= -1.0                                  # the same rotation, other sign
    >>> print(np.round(quat.dot(q[1:], q[:-1]), 3))
    [-0.999 -0.999]
    >>> print(np.round(quat.dot(quat.unroll(q)[1:], quat.unroll(q)[:-1]), 3))
    [0.999 0.999]
    """
    q = np.moveaxis(np.array(q, dtype=np.float64, copy=True), axis, 0)
    if q.shape[0] > 1:
        flips = np.einsum("...i,...i->...", q[1:], q[:-1]) < 0
        if flips.any():
            odd = (np.cumsum(flips, axis=0) % 2).astype(bool)
            q[1:][odd] *= -1.0
    return np.moveaxis(q, 0, axis)


def angle(a: ArrayLike, b: ArrayLike) -> Array:
    """Geodesic angle (radians, in ``[0, pi]``) between rotations; sign-invariant.

    Exactly 0 for equal inputs. For unit quaternions in the same hemisphere
    ``|a - b| = 2 sin(angle / 4)`` and ``|a + b| = 2 cos(angle / 4)``; their atan2 keeps
    full precision for small and large angles alike (``2 acos |a.b|`` loses it near 0).

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> a = quat.identity()
    >>> b = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> print(round(float(quat.angle(a, b)), 6), round(float(quat.angle(b, -b)), 6))
    1.570796 0.0
    """
    a, b = _f(a), _f(b)
    b = align_hemisphere(b, a)
    return 4.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def between(u: ArrayLike, v: ArrayLike) -> Array:
    """Shortest rotation taking direction ``u`` onto direction ``v`` (both ``(..., 3)``).

    Examples
    --------
    >>> from mocapcli.core import quat
    >>> q = quat.between([1.0, 0.0, 0.0], [0.0, 2.0, 0.0])
    >>> print(np.round(quat.mul_vec(q, [1.0, 0.0, 0.0]), 6) + 0.0)
    [0. 1. 0.]
    >>> print(np.round(quat.mul_vec(quat.between([0, 0, 1], [0, 0, -1]), [0, 0, 1]), 6) + 0.0)
    [ 0.  0. -1.]
    """
    u, v = _f(u), _f(v)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    c = np.sum(u * v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    q = np.concatenate([1.0 + c, axis], axis=-1)
    # Antiparallel: any axis perpendicular to u works.
    anti = (1.0 + c[..., 0]) < 1e-12
    if np.any(anti):
        perp = np.cross(u, np.array([1.0, 0.0, 0.0]))
        small = np.linalg.norm(perp, axis=-1, keepdims=True) < 1e-6
        perp = np.where(small, np.cross(u, np.array([0.0, 1.0, 0.0])), perp)
        q = np.where(anti[..., None], np.concatenate([np.zeros_like(c), perp], -1), q)
    return normalize(q)


def average(q: ArrayLike, weights: ArrayLike | None = None, axis: int = 0) -> Array:
    """Weighted rotation average (Markley et al. 2007), reducing ``axis``.

    The result is the eigenvector of ``M = sum_i w_i q_i q_i^T`` with the largest
    eigenvalue, which is insensitive to the signs of the inputs. The sign of the result
    is chosen to agree with the input of largest weight. Note that for two rotations
    this is not slerp except at equal weights: use :func:`slerp` for two-way blends.

    Examples
    --------
    The average of no turn and a quarter turn about Z, with equal weights, is an eighth of
    a turn; a weight of 3 to 1 moves it towards the first, though not to where slerp
    would (``slerp(q[0], q[1], 0.25)`` turns by 0.392699):

    >>> from mocapcli.core import quat
    >>> q = np.stack([quat.identity(), quat.from_axis_angle([0, 0, 1], np.pi / 2)])
    >>> print(np.round(quat.to_rotvec(quat.average(q)), 6) + 0.0)
    [0.       0.       0.785398]
    >>> print(np.round(quat.to_rotvec(quat.average(q, [3.0, 1.0])), 6) + 0.0)
    [0.       0.       0.321751]

    Signs do not matter:

    >>> bool(np.allclose(quat.average(q * [[1.0], [-1.0]]), quat.average(q)))
    True
    """
    q = np.moveaxis(_f(q), axis, 0)
    n = q.shape[0]
    if weights is None:
        w = np.ones(q.shape[:-1])
    else:
        w = _f(weights)
        w = w.reshape((n,) + (1,) * (q.ndim - 2)) if w.ndim == 1 else np.moveaxis(w, axis, 0)
        w = np.broadcast_to(w, q.shape[:-1])
    m = np.einsum("n...i,n...j,n...->...ij", q, q, w)
    _, vecs = np.linalg.eigh(m)
    out = vecs[..., :, -1]
    ref = np.take_along_axis(q, np.argmax(w, axis=0)[None, ..., None], axis=0)[0]
    return align_hemisphere(out, ref)


def swing_twist(q: ArrayLike, axis: ArrayLike) -> tuple[Array, Array]:
    """Split ``q = swing * twist`` with ``twist`` about unit ``axis`` and ``swing`` perpendicular.

    Used to read a heading (the twist about the up axis) from a root rotation. Where the
    rotation is a half-turn perpendicular to ``axis`` the twist is the identity.

    Examples
    --------
    A turn about X after one about Y splits into that turn about Y (the twist) and the
    turn about X (the swing):

    >>> from mocapcli.core import quat
    >>> qx = quat.from_axis_angle([1, 0, 0], np.radians(20.0))
    >>> qy = quat.from_axis_angle([0, 1, 0], np.radians(30.0))
    >>> swing, twist = quat.swing_twist(quat.mul(qx, qy), [0, 1, 0])
    >>> print(np.round(np.degrees(quat.to_rotvec(twist)), 6) + 0.0)
    [ 0. 30.  0.]
    >>> print(np.round(np.degrees(quat.to_rotvec(swing)), 6) + 0.0)
    [20.  0.  0.]
    """
    q, axis = _f(q), _f(axis)
    axis = np.broadcast_to(axis, q.shape[:-1] + (3,))
    proj = np.sum(q[..., 1:] * axis, axis=-1, keepdims=True) * axis
    twist = np.concatenate([q[..., :1], proj], axis=-1)
    n = np.linalg.norm(twist, axis=-1, keepdims=True)
    twist = np.where(n < 1e-12, identity(q.shape[:-1]), twist / np.where(n < 1e-12, 1.0, n))
    swing = mul_inv(q, twist)
    return swing, twist
