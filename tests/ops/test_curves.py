"""Curves: monotone time-warp maps, C2 offset curves, ramp weights."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from mocapcli.errors import MotionError, SpecError
from mocapcli.ops.curves import (
    CURVES,
    eval_offsets,
    offset_curves,
    offset_spline,
    time_warp_curve,
    time_warp_frames,
    time_warp_rate,
    weight_curve,
)

#: Spline identities are exact up to a few roundings of O(1) values.
SPLINE_TOL = 1e-9
#: Left and right limits of a continuous quantity at a knot, evaluated one ulp either
#: side of it, differ only by rounding in the de Boor recursion (relative to the
#: quantity's size); a jump is O(1) of it.
KNOT_RTOL = 1e-9
#: Ramp weights are low-degree polynomials in Horner form: rounding of O(1) numbers.
RAMP_TOL = 1e-15


# ---------------------------------------------------------------------- time warps

# Slow, then a sudden burst, then slow again: a C2 cubic spline through these keys
# overshoots and runs time backwards after the burst; PCHIP must not.
BURST = np.array([[0.0, 0.0], [1.0, 0.1], [1.2, 1.9], [3.0, 2.0]])


def test_a_cubic_spline_would_reverse_time_through_the_burst_keys():
    # The premise of the next test: the keys really are ones a plain spline gets wrong.
    x = np.linspace(0.0, 3.0, 3001)
    assert CubicSpline(BURST[:, 0], BURST[:, 1])(x, 1).min() < 0


@pytest.mark.parametrize("seed", [None, 0, 1, 2, 3])
def test_time_warp_is_strictly_increasing_and_passes_through_the_keys(seed):
    if seed is None:
        keys, duration = BURST, 2.0
    else:
        rng = np.random.default_rng(seed)
        n = int(rng.integers(2, 8))
        # Steps of very different sizes in both columns, the hard case for monotonicity.
        out = np.cumsum(rng.uniform(0.05, 1.0, n) ** 3) + rng.uniform(0.0, 0.5)
        src = np.cumsum(rng.uniform(0.05, 1.0, n) ** 3)
        keys, duration = np.column_stack([out, src]), float(src[-1])
    curve, used = time_warp_curve(keys, duration)
    np.testing.assert_allclose(curve(used[:, 0]), used[:, 1], atol=SPLINE_TOL)
    x = np.linspace(0.0, used[-1, 0], 20001)
    assert np.all(np.diff(curve(x)) > 0)
    assert time_warp_rate(curve, x).min() >= 0


def test_time_warp_starts_at_zero_unless_the_first_key_does():
    _, used = time_warp_curve(np.array([[1.0, 0.5], [2.0, 1.0]]), 1.0)
    np.testing.assert_array_equal(used, [[0.0, 0.0], [1.0, 0.5], [2.0, 1.0]])
    keys = np.array([[0.0, 0.25], [2.0, 1.0]])
    curve, used = time_warp_curve(keys, 1.0)
    np.testing.assert_array_equal(used, keys)
    assert curve(0.0) == 0.25


@pytest.mark.parametrize("keys, words", [
    ([[-1.0, 0.0], [1.0, 1.0]], "output time -1 s is negative"),
    ([[1.0, 0.0], [2.0, 1.0]], "must have a source time after 0"),
    ([[0.0, 0.0], [1.0, 1.5]], r"source time 1.5 s \(output 1 s\) is outside the clip"),
    ([[0.0, 0.0]], "last output time must be after 0"),
])
def test_time_warp_curve_errors(keys, words):
    with pytest.raises(SpecError, match=words):
        time_warp_curve(np.array(keys), 1.0)


def test_time_warp_frames_are_whole_for_an_identity_map_and_stay_in_the_clip():
    dt, n = 1 / 30, 91
    curve, _ = time_warp_curve(np.array([[0.0, 0.0], [3.0, 3.0]]), 3.0)
    # n * dt is not exactly whole frames' worth of seconds; the frames must still be.
    src = time_warp_frames(curve, np.arange(n) * dt, dt, n)
    np.testing.assert_array_equal(src, np.arange(n, dtype=np.float64))
    # Past the last key the map extrapolates; positions are clipped to the clip.
    far = time_warp_frames(curve, np.array([-1.0, 10.0]), dt, n)
    np.testing.assert_array_equal(far, [0.0, n - 1.0])


def test_time_warp_rate_of_a_uniform_slow_down():
    curve, _ = time_warp_curve(np.array([[0.0, 0.0], [2.0, 1.0], [4.0, 2.0]]), 2.0)
    np.testing.assert_allclose(time_warp_rate(curve, np.linspace(0, 4, 9)), 0.5,
                               atol=SPLINE_TOL)


# ------------------------------------------------------------------- offset curves

def _knot_jumps(sp, a, b, nu):
    """Largest jump of the nu-th derivative over the interior knots, relative to its size."""
    knots = np.unique(sp.t)
    inner = knots[(knots > a) & (knots < b)]
    d = sp.derivative(nu) if nu else sp
    left = d(np.nextafter(inner, -np.inf))
    right = d(inner)
    scale = np.abs(d(np.linspace(a, b, 2001)[1:-1])).max()
    return np.abs(left - right).max() / scale


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("hold", [False, True])
def test_offset_spline_hits_keys_and_is_c2_at_every_knot(seed, hold):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    t = np.cumsum(rng.uniform(0.1, 0.6, n))
    y = rng.normal(0, 1, (n, 3))
    ease = rng.uniform(0.2, 0.8, n)
    sp, a, b = offset_spline(t, y, ease=ease, hold=hold)
    np.testing.assert_allclose(sp(t), y, atol=SPLINE_TOL)
    for nu in (0, 1, 2):
        assert _knot_jumps(sp, a, b, nu) < KNOT_RTOL, nu
    # A cubic is not C3: the third derivative does jump, so the check above can see one.
    assert _knot_jumps(sp, a, b, 3) > 1e-3
    # The ends join the constant outside with value, slope and curvature.
    for end, outside in ((a, y[0] if hold else 0.0), (b, y[-1] if hold else 0.0)):
        np.testing.assert_allclose(sp(end), np.broadcast_to(outside, (3,)), atol=SPLINE_TOL)
        np.testing.assert_allclose(sp.derivative(1)(end), 0.0, atol=SPLINE_TOL)
        np.testing.assert_allclose(sp.derivative(2)(end), 0.0, atol=SPLINE_TOL)
    if hold:
        assert (a, b) == (t[0], t[-1])
    else:
        np.testing.assert_allclose([a, b], [t[0] - ease[0], t[-1] + ease[-1]])


def test_offset_spline_one_held_key_is_a_constant():
    sp, a, b = offset_spline([0.7], [[1.0, -2.0, 3.0]], hold=True)
    assert a == b == 0.7
    mask, vals = eval_offsets(sp, a, b, True, np.linspace(0.0, 2.0, 5))
    assert mask.all()
    np.testing.assert_array_equal(vals, np.tile([1.0, -2.0, 3.0], (5, 1)))


def test_single_eased_key_is_a_bump_without_overshoot():
    sp, a, b = offset_spline([1.0], [[2.0]], ease=[0.5])
    x = np.linspace(a, b, 1001)
    v = sp(x)[:, 0]
    assert v.min() >= -SPLINE_TOL and v.max() <= 2.0 + SPLINE_TOL
    assert np.argmax(v) == 500
    # Symmetric about the key.
    np.testing.assert_allclose(v, v[::-1], atol=SPLINE_TOL)


def test_offset_spline_rejects_unordered_keys_and_empty_windows():
    with pytest.raises(ValueError, match="increase strictly"):
        offset_spline([1.0, 1.0], [[0.0], [1.0]], ease=[0.5, 0.5])
    with pytest.raises(ValueError, match="positive"):
        offset_spline([1.0], [[1.0]], ease=[0.0])


def test_eval_offsets_eased_changes_only_the_inside_of_the_window():
    sp, a, b = offset_spline([1.0, 1.4], [[1.0], [-0.5]], ease=[0.5, 0.5])
    times = np.arange(0, 61) / 30
    mask, vals = eval_offsets(sp, a, b, False, times)
    np.testing.assert_array_equal(mask, (times > 0.5) & (times < 1.9))
    np.testing.assert_allclose(vals, sp(times[mask]), atol=0)


def test_eval_offsets_held_keeps_the_end_values_outside_the_keys():
    y = np.array([[1.0, 2.0], [-1.0, 0.5], [3.0, -4.0]])
    sp, a, b = offset_spline([1.0, 1.5, 2.0], y, hold=True)
    times = np.array([0.0, 0.5, 1.0, 2.0, 2.5, 9.0])
    mask, vals = eval_offsets(sp, a, b, True, times)
    assert mask.all()
    np.testing.assert_allclose(vals[:3], np.tile(y[0], (3, 1)), atol=SPLINE_TOL)
    np.testing.assert_allclose(vals[3:], np.tile(y[-1], (3, 1)), atol=SPLINE_TOL)
    # Past the last knot the value is the last coefficient exactly, whatever the time.
    np.testing.assert_array_equal(vals[4], vals[5])


def test_offset_curves_share_a_curve_only_where_windows_overlap():
    t = np.array([1.0, 1.6, 4.0, 6.0])
    y = np.array([[1.0], [2.0], [0.5], [0.0]])
    ease = np.array([0.5, 0.5, 0.5, 0.5])
    curves = offset_curves(t, y, ease=ease)
    # Keys 0 and 1 overlap; key 2 is alone; key 3 is alone and zero, so it gets no curve.
    assert [(a, b) for _, a, b in curves] == [(0.5, 2.1), (3.5, 4.5)]
    sp, a, b = offset_spline(t[:2], y[:2], ease=ease[:2])
    np.testing.assert_array_equal(curves[0][0].c, sp.c)
    # Windows that only touch are separate edits (the offset is exactly 0 in between).
    touching = offset_curves([1.0, 2.0], [[1.0], [1.0]], ease=[0.5, 0.5])
    assert [(a, b) for _, a, b in touching] == [(0.5, 1.5), (1.5, 2.5)]


def test_offset_curves_hold_is_one_curve_through_every_key():
    t = np.array([1.0, 4.0, 9.0])
    y = np.array([[1.0], [0.0], [2.0]])
    curves = offset_curves(t, y, ease=np.full(3, 0.5), hold=True)
    assert len(curves) == 1
    sp, a, b = curves[0]
    assert (a, b) == (1.0, 9.0)
    np.testing.assert_allclose(sp(t), y, atol=SPLINE_TOL)


# ---------------------------------------------------------------------- ramp weights

@pytest.mark.parametrize("curve", CURVES)
def test_ramp_endpoints_are_exact_and_outside_is_clipped(curve):
    assert weight_curve(0.0, curve) == 0.0
    assert weight_curve(1.0, curve) == 1.0
    assert weight_curve(0.5, curve) == 0.5
    np.testing.assert_array_equal(weight_curve([-3.0, -1e-12, 1 + 1e-12, 7.0], curve),
                                  [0.0, 0.0, 1.0, 1.0])


@pytest.mark.parametrize("curve", CURVES)
def test_ramp_is_symmetric_and_increasing(curve):
    s = np.random.default_rng(7).uniform(0.0, 1.0, 10001)
    np.testing.assert_allclose(weight_curve(s, curve) + weight_curve(1 - s, curve), 1.0,
                               atol=RAMP_TOL)
    w = weight_curve(np.linspace(0, 1, 1001), curve)
    assert np.all(np.diff(w) > 0)


def test_ramp_smoothness_at_the_ends():
    s = np.linspace(0, 1, 101)
    h = 1e-4
    for curve, c2 in (("smoothstep", False), ("quintic", True)):
        w = weight_curve(s, curve)
        assert w[0] == 0 and w[-1] == 1 and np.all(np.diff(w) >= 0)
        # Flat at both ends (C1 joins to the constant weights outside the window) ...
        for end, side in ((0.0, h), (1.0, -h)):
            slope = (weight_curve(end + side, curve) - weight_curve(end, curve)) / side
            assert abs(slope) < 1e-3
            # ... and, for the quintic only, without a jump in curvature (C2).
            curv = (weight_curve(end + 2 * side, curve) - 2 * weight_curve(end + side, curve)
                    + weight_curve(end, curve)) / h ** 2
            assert (abs(curv) < 1e-2) == c2


def test_ramp_default_and_unknown_names():
    s = np.linspace(0, 1, 11)
    np.testing.assert_array_equal(weight_curve(s), weight_curve(s, "quintic"))
    assert CURVES == ("smoothstep", "quintic")
    with pytest.raises(MotionError, match="unknown weight curve 'cosine'"):
        weight_curve(s, "cosine")
