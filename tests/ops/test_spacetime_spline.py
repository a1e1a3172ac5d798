"""Cubic B-spline bases as sparse maps: values and derivatives agree with scipy, and
the second derivative is linear between breakpoints (what pins flights exactly)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.interpolate import BSpline

from mocapcli.ops.spacetime.spline import CubicSpline, breakpoints

#: Derivatives of O(1) control points on ~0.05 s spans: a few roundings of 1/h^3.
TOL = 1e-7


def test_breakpoints_keep_every_boundary_and_near_uniform_spans():
    b = breakpoints([0.0, 0.31, 0.33, 1.0], 0.05)
    for x in (0.0, 0.31, 0.33, 1.0):
        assert np.min(np.abs(b - x)) == 0.0
    assert np.all(np.diff(b) > 0)
    spans = np.diff(b)
    inside = (b[:-1] >= 0.33)
    assert np.allclose(spans[inside], spans[inside][0])
    assert 0.04 < spans[inside][0] < 0.06
    # A boundary interval shorter than the spacing keeps one span.
    assert np.sum((b > 0.31) & (b < 0.33)) == 0


def test_breakpoints_reject_unsorted():
    with pytest.raises(ValueError):
        breakpoints([0.0, 0.5, 0.4], 0.1)


@pytest.mark.parametrize("derivative", [0, 1, 2, 3])
def test_basis_matches_scipy(derivative):
    rng = np.random.default_rng(7)
    s = CubicSpline(breakpoints([0.0, 0.4, 0.45, 1.3], 0.07))
    coef = rng.normal(size=(s.n_coef, 3))
    ref = BSpline(s.knots, coef, 3)
    # Midpoints of spans: the third derivative is discontinuous at breakpoints.
    x = np.sort(np.concatenate([rng.uniform(0, 1.3, 50),
                                0.5 * (s.breaks[:-1] + s.breaks[1:])]))
    want = ref.derivative(derivative)(x) if derivative else ref(x)
    got = s.evaluate(coef, x, derivative)
    assert sp.issparse(s.basis(x, derivative))
    np.testing.assert_allclose(got, want, atol=TOL * np.abs(want).max())


def test_second_derivative_is_linear_between_breakpoints():
    rng = np.random.default_rng(3)
    s = CubicSpline(breakpoints([0.0, 1.0], 0.1))
    coef = rng.normal(size=s.n_coef)
    for lo, hi in zip(s.breaks[:-1], s.breaks[1:]):
        x = np.linspace(lo, hi, 9)
        acc = s.evaluate(coef, x, 2)
        line = acc[0] + (acc[-1] - acc[0]) * (x - lo) / (hi - lo)
        np.testing.assert_allclose(acc, line, atol=1e-9)


def test_basis_is_sparse_and_local():
    s = CubicSpline(breakpoints([0.0, 2.0], 0.025))
    B = s.basis(np.linspace(0, 2, 400), 2)
    # A cubic B-spline value depends on at most 4 control points.
    assert np.diff(B.indptr).max() <= 4
    assert B.nnz <= 4 * B.shape[0]
