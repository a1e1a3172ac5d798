"""Quaternion algebra checked against scipy.spatial.transform.Rotation (scalar first)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.spatial.transform import Rotation, Slerp
from strategies import rotation_error

from mocapcli.core import quat

#: Products and conversions of unit quaternions are exact up to a few float64 roundings.
ALG_TOL = 1e-12
#: Euler round trips at and near gimbal lock: the outer angles are ill-conditioned one
#: by one, but the rotation they compose must still come back to float64 precision.
EULER_TOL = 1e-12

ALL_ORDERS = quat.EULER_ORDERS
TAIT_BRYAN = ALL_ORDERS[:6]
PROPER = ALL_ORDERS[6:]


def random_quats(rng, n):
    return Rotation.random(n, rng=rng).as_quat(scalar_first=True)


def sp(q):
    return Rotation.from_quat(np.reshape(q, (-1, 4)), scalar_first=True)


def test_twelve_orders():
    assert len(set(ALL_ORDERS)) == 12
    assert all(o[0] != o[1] and o[1] != o[2] for o in ALL_ORDERS)


def test_mul_matches_scipy():
    rng = np.random.default_rng(1843)
    a, b = random_quats(rng, 200), random_quats(rng, 200)
    expected = (sp(a) * sp(b)).as_quat(scalar_first=True)
    assert rotation_error(quat.mul(a, b), expected).max() < ALG_TOL


def test_mul_broadcasts_and_is_associative():
    rng = np.random.default_rng(55)
    a = random_quats(rng, 4)                # (4, 4)
    b = random_quats(rng, 12).reshape(3, 4, 4)  # (3, 4, 4)
    out = quat.mul(a, b)
    assert out.shape == (3, 4, 4)
    assert_allclose(out[2, 1], quat.mul(a[1], b[2, 1]), atol=ALG_TOL)
    c = random_quats(rng, 4)
    assert_allclose(quat.mul(quat.mul(a, b), c), quat.mul(a, quat.mul(b, c)), atol=ALG_TOL)


def test_inv_matches_scipy_and_does_not_mutate():
    rng = np.random.default_rng(7)
    q = random_quats(rng, 50)
    before = q.copy()
    qi = quat.inv(q)
    assert_array_equal(q, before)
    assert rotation_error(qi, sp(q).inv().as_quat(scalar_first=True)).max() < ALG_TOL
    assert rotation_error(quat.mul(q, qi), quat.identity((50,))).max() < ALG_TOL
    assert_allclose(quat.inv_mul(q, q[::-1]), quat.mul(qi, q[::-1]), atol=ALG_TOL)
    assert_allclose(quat.mul_inv(q, q[::-1]), quat.mul(q, quat.inv(q[::-1])), atol=ALG_TOL)


def test_mul_vec_matches_scipy():
    rng = np.random.default_rng(3)
    q = random_quats(rng, 100)
    v = rng.normal(size=(100, 3)) * 10
    assert_allclose(quat.mul_vec(q, v), sp(q).apply(v), atol=1e-11)
    # composition: rotating by a*b is rotating by b then by a
    q2 = random_quats(rng, 100)
    assert_allclose(quat.mul_vec(quat.mul(q, q2), v), quat.mul_vec(q, quat.mul_vec(q2, v)),
                    atol=1e-11)


@pytest.mark.parametrize("order", ALL_ORDERS)
def test_from_euler_matches_scipy(order):
    rng = np.random.default_rng(9001)
    angles = rng.uniform(-4, 4, (300, 3))
    expected = Rotation.from_euler(order, angles).as_quat(scalar_first=True)
    got = quat.from_euler(angles, order)
    assert rotation_error(got, expected).max() < ALG_TOL
    # the matrix form must be the intrinsic product R_a @ R_b @ R_c
    m = quat.to_matrix(got)
    e = [Rotation.from_euler(order[k], angles[:, k:k + 1]).as_matrix() for k in range(3)]
    assert_allclose(m, e[0] @ e[1] @ e[2], atol=ALG_TOL)


@pytest.mark.parametrize("order", ["X", "Y", "Z", "ZX", "XZ", "YX", "ZY", "XY", "YZ"])
def test_from_euler_partial_orders_match_scipy(order):
    rng = np.random.default_rng(404)
    angles = rng.uniform(-4, 4, (100, len(order)))
    expected = Rotation.from_euler(order, angles).as_quat(scalar_first=True)
    assert rotation_error(quat.from_euler(angles, order), expected).max() < ALG_TOL


def test_from_euler_rejects_bad_orders():
    for bad in ("", "XYW", "XXY", "XYZX", "xyq"):
        with pytest.raises(ValueError):
            quat.from_euler(np.zeros(max(len(bad), 1)), bad)
    with pytest.raises(ValueError, match="needs 3 angles"):
        quat.from_euler(np.zeros(2), "ZXY")
    with pytest.raises(ValueError):
        quat.to_euler(quat.identity(), "ZX")  # to_euler needs a full order


@pytest.mark.parametrize("order", ALL_ORDERS)
def test_to_euler_round_trip_and_principal_range(order):
    rng = np.random.default_rng(2718)
    q = random_quats(rng, 2000)
    e = quat.to_euler(q, order)
    assert rotation_error(quat.from_euler(e, order), q).max() < EULER_TOL
    assert np.all(np.abs(e[:, [0, 2]]) <= np.pi)
    if order in TAIT_BRYAN:
        assert np.all(np.abs(e[:, 1]) <= np.pi / 2)
    else:
        assert np.all((e[:, 1] >= 0) & (e[:, 1] <= np.pi))
    # scipy's principal solution is the same rotation (compare as rotations, not angles)
    ref = Rotation.from_euler(order, sp(q).as_euler(order)).as_quat(scalar_first=True)
    assert rotation_error(quat.from_euler(e, order), ref).max() < EULER_TOL


def _near_lock_angles(order, rng, n=50):
    """Middle angles at and within 10^-k of gimbal lock, random outer angles."""
    if order in TAIT_BRYAN:
        centres = (np.pi / 2, -np.pi / 2)
    else:
        centres = (0.0, np.pi)
    mids = []
    for c in centres:
        mids.append(c)
        for k in range(1, 17):
            mids.extend([c + 10.0 ** -k, c - 10.0 ** -k])
    mids = np.repeat(mids, n)
    outer = rng.uniform(-np.pi, np.pi, (mids.size, 2))
    return np.column_stack([outer[:, 0], mids, outer[:, 1]])


@pytest.mark.parametrize("order", ALL_ORDERS)
def test_to_euler_at_and_near_gimbal_lock(order):
    rng = np.random.default_rng(1111)
    q = quat.from_euler(_near_lock_angles(order, rng), order)
    e = quat.to_euler(q, order)
    assert np.all(np.isfinite(e))
    assert rotation_error(quat.from_euler(e, order), q).max() < EULER_TOL
    # a single quaternion takes the same path
    one = quat.to_euler(q[7], order)
    assert one.shape == (3,)
    assert rotation_error(quat.from_euler(one, order), q[7]).max() < EULER_TOL


@pytest.mark.parametrize("order", ALL_ORDERS)
def test_to_euler_identity_and_half_turns(order):
    # axis-aligned half turns sit exactly on or next to the singular configurations
    special = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],
                        [np.sqrt(0.5), np.sqrt(0.5), 0, 0], [np.sqrt(0.5), 0, -np.sqrt(0.5), 0],
                        [0.5, 0.5, 0.5, 0.5], [0.5, -0.5, 0.5, -0.5]])
    e = quat.to_euler(special, order)
    assert rotation_error(quat.from_euler(e, order), special).max() < EULER_TOL


def test_to_from_matrix_match_scipy():
    rng = np.random.default_rng(31)
    q = random_quats(rng, 500)
    assert_allclose(quat.to_matrix(q), sp(q).as_matrix(), atol=ALG_TOL)
    back = quat.from_matrix(sp(q).as_matrix())
    assert rotation_error(back, q).max() < ALG_TOL
    assert np.all(back[:, 0] >= 0)
    assert_allclose(np.linalg.norm(back, axis=-1), 1.0, atol=1e-15)
    # every branch of the stable conversion: near-identity and the three half turns
    for axis in range(3):
        v = np.zeros(3)
        v[axis] = np.pi - 1e-9
        for r in (v, v * 1e-9 / np.pi):
            m = Rotation.from_rotvec(r).as_matrix()
            expected = Rotation.from_rotvec(r).as_quat(scalar_first=True)
            assert rotation_error(quat.from_matrix(m), expected).max() < ALG_TOL


def test_matrix_shapes_broadcast():
    rng = np.random.default_rng(5)
    q = random_quats(rng, 6).reshape(2, 3, 4)
    m = quat.to_matrix(q)
    assert m.shape == (2, 3, 3, 3)
    assert quat.from_matrix(m).shape == (2, 3, 4)


def test_rotvec_matches_scipy_including_small_and_half_turn():
    rng = np.random.default_rng(77)
    axes = rng.normal(size=(300, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    angles = np.concatenate([rng.uniform(0, np.pi, 100), 10.0 ** -rng.uniform(3, 15, 100),
                             np.pi - 10.0 ** -rng.uniform(3, 12, 100)])
    r = axes * angles[:, None]
    q = quat.from_rotvec(r)
    assert rotation_error(q, Rotation.from_rotvec(r).as_quat(scalar_first=True)).max() < ALG_TOL
    assert_allclose(quat.to_rotvec(q), r, atol=1e-10, rtol=1e-12)
    # to_rotvec is shortest arc for either sign
    assert_allclose(quat.to_rotvec(-q), r, atol=1e-10, rtol=1e-12)
    assert_allclose(quat.to_rotvec(q), sp(q).as_rotvec(), atol=1e-10)
    assert_array_equal(quat.to_rotvec(quat.identity((3,))), np.zeros((3, 3)))


def test_log_exp_inverse():
    rng = np.random.default_rng(12)
    q = random_quats(rng, 400)
    q[::2] *= -1  # log does not flip hemispheres: exp(log(q)) must be q itself
    assert_allclose(quat.exp(quat.log(q)), q, atol=ALG_TOL)
    v = rng.normal(size=(400, 3))
    assert_allclose(quat.log(quat.exp(v * 0.5)), v * 0.5, atol=1e-11)
    assert_array_equal(quat.exp(np.zeros(3)), [1.0, 0.0, 0.0, 0.0])
    assert_array_equal(quat.log(quat.identity()), np.zeros(3))
    tiny = np.array([1e-14, -2e-14, 3e-14])
    assert_allclose(quat.log(quat.exp(tiny)), tiny, rtol=1e-12)


def test_axis_angle():
    rng = np.random.default_rng(8)
    axis = rng.normal(size=(50, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    ang = rng.uniform(1e-3, np.pi - 1e-3, 50)
    q = quat.from_axis_angle(axis, ang)
    assert rotation_error(q, Rotation.from_rotvec(axis * ang[:, None]).as_quat(
        scalar_first=True)).max() < ALG_TOL
    ax2, ang2 = quat.to_axis_angle(q)
    assert_allclose(ang2, ang, atol=1e-12)
    assert_allclose(ax2, axis, atol=1e-11)
    ax0, ang0 = quat.to_axis_angle(quat.identity())
    assert ang0 == 0
    assert_array_equal(ax0, [1.0, 0.0, 0.0])


def test_normalize():
    q = np.array([[2.0, 0, 0, 0], [1, 1, 1, 1]])
    assert_allclose(quat.normalize(q), [[1, 0, 0, 0], [0.5, 0.5, 0.5, 0.5]])
    with pytest.raises(ValueError):
        quat.normalize(np.zeros(4))
    with pytest.raises(ValueError):
        quat.normalize([np.nan, 0, 0, 0])


def test_slerp_matches_scipy():
    rng = np.random.default_rng(21)
    a, b = random_quats(rng, 100), random_quats(rng, 100)
    t = rng.uniform(0, 1, 100)
    got = quat.slerp(a, b, t)
    expected = np.array([Slerp([0, 1], sp(np.stack([a[i], b[i]])))(t[i]).as_quat(
        scalar_first=True) for i in range(100)])
    assert rotation_error(got, expected).max() < 1e-11
    assert_allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-15)


def test_slerp_hemisphere_and_exact_endpoints():
    rng = np.random.default_rng(22)
    a, b = random_quats(rng, 100), random_quats(rng, 100)
    t = rng.uniform(0, 1, 100)
    # -b is the same rotation: the result must not change (shorter arc)
    assert rotation_error(quat.slerp(a, -b, t), quat.slerp(a, b, t)).max() < 1e-12
    # the shorter arc: the angle travelled is t times the geodesic angle
    full = quat.angle(a, b)
    assert_allclose(quat.angle(a, quat.slerp(a, -b, t)), t * full, atol=1e-11)
    assert_array_equal(quat.slerp(a, b, np.zeros(100)), a)
    end = quat.slerp(a, -b, np.ones(100))
    assert np.all(np.all(end == b, axis=-1) | np.all(end == -b, axis=-1))
    # broadcasting a scalar t over (T, J) pairs
    assert quat.slerp(a.reshape(10, 10, 4), b.reshape(10, 10, 4), 0.5).shape == (10, 10, 4)


def test_nlerp_short_arc_and_unit():
    rng = np.random.default_rng(23)
    a, b = random_quats(rng, 50), random_quats(rng, 50)
    out = quat.nlerp(a, -b, np.full(50, 0.5))
    assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-15)
    # at t = 1/2 nlerp and slerp agree
    assert rotation_error(out, quat.slerp(a, b, np.full(50, 0.5))).max() < 1e-12


def test_unroll_makes_signs_continuous_without_mutating():
    rng = np.random.default_rng(24)
    # a smooth random walk of rotations for 3 joints, built with scipy
    steps = Rotation.from_rotvec(rng.normal(scale=0.2, size=(500, 3, 3)).reshape(-1, 3))
    series = np.empty((500, 3, 4))
    r = Rotation.identity(3)
    for t in range(500):
        r = steps[3 * t:3 * t + 3] * r
        series[t] = r.as_quat(scalar_first=True)
    signs = rng.choice([-1.0, 1.0], size=(500, 3, 1))
    q = series * signs
    before = q.copy()
    u = quat.unroll(q, axis=0)
    assert_array_equal(q, before)
    assert np.all(np.einsum("tji,tji->tj", u[1:], u[:-1]) >= 0)
    assert_array_equal(u[0], q[0])  # the first sample keeps its sign
    assert rotation_error(u, q).max() == 0
    # along another axis
    u1 = quat.unroll(np.moveaxis(q, 0, 1), axis=1)
    assert_array_equal(np.moveaxis(u1, 1, 0), u)


def test_angle_matches_scipy_and_is_sign_invariant():
    rng = np.random.default_rng(25)
    a, b = random_quats(rng, 300), random_quats(rng, 300)
    expected = (sp(a).inv() * sp(b)).magnitude()
    assert_allclose(quat.angle(a, b), expected, atol=1e-12)
    assert_allclose(quat.angle(-a, b), expected, atol=1e-12)
    assert_allclose(quat.angle(a, -b), expected, atol=1e-12)
    # precise for tiny angles (where 2 acos |a.b| loses everything)
    small = quat.mul(a, quat.from_rotvec(np.array([1e-10, 0, 0])))
    assert_allclose(quat.angle(a, small), 1e-10, rtol=1e-5)
    assert np.all(quat.angle(a, b) <= np.pi)
    # equal rotations are exactly 0 apart (so `diff a a` reports 0)
    assert_array_equal(quat.angle(a, a), 0.0)
    assert_array_equal(quat.angle(a, -a), 0.0)
    # half turns
    assert_allclose(quat.angle(quat.identity(), [0.0, 1.0, 0.0, 0.0]), np.pi, atol=1e-15)


def test_between():
    rng = np.random.default_rng(26)
    u = rng.normal(size=(200, 3)) * 3
    v = rng.normal(size=(200, 3))
    q = quat.between(u, v)
    un = u / np.linalg.norm(u, axis=-1, keepdims=True)
    vn = v / np.linalg.norm(v, axis=-1, keepdims=True)
    assert_allclose(quat.mul_vec(q, un), vn, atol=1e-12)
    # shortest: the rotation angle is the angle between the directions
    assert_allclose(quat.angle(q, quat.identity((200,))),
                    np.arccos(np.clip(np.sum(un * vn, -1), -1, 1)), atol=1e-7)
    # parallel and antiparallel
    assert rotation_error(quat.between(u, 2 * u), quat.identity((200,))).max() < 1e-12
    for d in (np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), un[0]):
        q = quat.between(d, -d)
        assert_allclose(quat.mul_vec(q, d), -d, atol=1e-12)
        assert_allclose(np.linalg.norm(q), 1.0)


def test_average_matches_scipy_mean():
    rng = np.random.default_rng(27)
    base = Rotation.random(rng=rng)
    spread = Rotation.from_rotvec(rng.normal(scale=0.4, size=(40, 3)))
    q = (base * spread).as_quat(scalar_first=True)
    w = rng.uniform(0.1, 2.0, 40)
    assert rotation_error(quat.average(q, w), sp(q).mean(weights=w).as_quat(
        scalar_first=True)).max() < 1e-10
    assert rotation_error(quat.average(q), sp(q).mean().as_quat(scalar_first=True)).max() < 1e-10


def test_average_sign_invariance_and_axes():
    rng = np.random.default_rng(28)
    q = random_quats(rng, 5 * 6).reshape(5, 6, 4)
    w = rng.uniform(0.1, 1.0, 5)
    flipped = q * rng.choice([-1.0, 1.0], size=(5, 6, 1))
    avg = quat.average(q, w, axis=0)
    assert avg.shape == (6, 4)
    assert rotation_error(quat.average(flipped, w, axis=0), avg).max() < 1e-12
    # the result sits in the hemisphere of the heaviest input
    heavy = flipped[np.argmax(w)]
    assert np.all(quat.dot(quat.average(flipped, w, axis=0), heavy) >= 0)
    # reducing axis 1 of the transposed stack is the same thing
    assert rotation_error(quat.average(np.swapaxes(q, 0, 1), w, axis=1), avg).max() < 1e-12
    # equal weights of two rotations is the slerp midpoint
    mid = quat.average(q[:2, 0], axis=0)
    assert rotation_error(mid, quat.slerp(q[0, 0], q[1, 0], 0.5)).max() < 1e-10


def test_swing_twist():
    rng = np.random.default_rng(29)
    q = random_quats(rng, 300)
    axis = rng.normal(size=(300, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    swing, twist = quat.swing_twist(q, axis)
    assert_allclose(quat.mul(swing, twist), q, atol=1e-12)
    # twist is a rotation about the axis; swing's axis is perpendicular to it
    assert_allclose(np.cross(twist[:, 1:], axis), 0.0, atol=1e-12)
    assert_allclose(np.sum(swing[:, 1:] * axis, axis=-1), 0.0, atol=1e-12)
    assert_allclose(np.linalg.norm(twist, axis=-1), 1.0, atol=1e-12)
    # a half turn perpendicular to the axis: the twist is the identity
    s, t = quat.swing_twist(np.array([0.0, 1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    assert_allclose(t, [1, 0, 0, 0])
    assert_allclose(quat.mul(s, t), [0, 1, 0, 0], atol=1e-15)
    # a pure twist has an identity swing
    pure = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), 1.2)
    s, t = quat.swing_twist(pure, np.array([0.0, 1.0, 0.0]))
    assert rotation_error(s, quat.identity()).max() < 1e-15
    assert rotation_error(t, pure).max() < 1e-15


def test_functions_do_not_mutate_inputs():
    rng = np.random.default_rng(30)
    a, b = random_quats(rng, 20), random_quats(rng, 20)
    v = rng.normal(size=(20, 3))
    copies = a.copy(), b.copy(), v.copy()
    quat.mul(a, b), quat.inv(a), quat.mul_vec(a, v), quat.to_euler(a, "ZXY"), quat.log(a)
    quat.slerp(a, b, 0.3), quat.unroll(a), quat.average(a), quat.swing_twist(a, v)
    quat.between(v, v[::-1]), quat.align_hemisphere(a, b), quat.to_rotvec(a)
    for x, c in zip((a, b, v), copies, strict=True):
        assert_array_equal(x, c)


def test_wrap_angle_shifts_by_whole_turns_into_range():
    rng = np.random.default_rng(7)
    x = rng.uniform(-50.0, 50.0, 1000)
    w = quat.wrap_angle(x)
    assert np.all(np.abs(w) <= np.pi)
    turns = (x - w) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), rtol=0, atol=1e-12)
    inside = rng.uniform(-np.pi, np.pi, 100)
    np.testing.assert_array_equal(quat.wrap_angle(inside), inside)
