"""The stationarity fit's pieces (issue 17's learning): the springs' smooth step is C2,
and the effort's gradient at a fixed target and its exact Jacobian in the style agree
with the model's own gradient and with central differences. On the reduced sample walk
(the pelvis, a one-link trunk and both legs; 16 samples, 8 control points)."""

from __future__ import annotations

import numpy as np
import pytest
from physstyle_support import feasible_walk_cycle

from mocapcli.ops.physstyle.learn import (
    _effort_gradient_z,
    _stationarity_parts,
    theta_bounds,
)
from mocapcli.ops.physstyle.problem import (
    SPRING_BLEND,
    Theta,
    effort_weights,
    evaluate,
    spring_step,
)

#: Central differences of a smooth function with steps ~1e-4 of the variable's size
#: (measured 3e-11 relative on the Jacobian; truncation ~h^2, rounding ~1e-16/h).
CENTRAL_DIFFERENCE_TOL = 1e-8
#: The same gradient summed in two orders (sparse products): rounding.
GRADIENT_ROUNDING = 1e-12
#: Relative step of the central differences; for the rest angles an absolute one,
#: small against the blend's width (truncation ~(h / 2 SPRING_BLEND)^2).
STEP = 1e-4
REST_STEP = 1e-6


def test_the_spring_step_is_c2_and_its_derivatives_are_its_own():
    B = SPRING_BLEND
    h = 1e-6
    dev = np.linspace(-2 * B, 2 * B, 401)
    # central differences straddling an edge see the third derivative's jump (O(h))
    dev = dev[np.abs(np.abs(dev) - B) > 10 * h]
    s, s1, s2 = spring_step(dev)
    sp_, s1p, _ = spring_step(dev + h)
    sm, s1m, _ = spring_step(dev - h)
    assert np.allclose((sp_ - sm) / (2 * h), s1, atol=1e-6)
    assert np.allclose((s1p - s1m) / (2 * h), s2, atol=1e-4)
    # 0 and 1 outside, with value, slope and curvature continuous at the edges (the
    # cubic step's curvature jumped there)
    edges = np.array([-B, B])
    for side in (-1e-12, 1e-12):
        v, d1, d2 = spring_step(edges + side)
        assert np.allclose(v, [0.0, 1.0], atol=1e-9)
        assert np.allclose(d1, 0.0, atol=1e-9) and np.allclose(d2, 0.0, atol=1e-6)


@pytest.fixture(scope="module")
def target():
    cycle, theta, z0, _, _ = feasible_walk_cycle()
    rng = np.random.default_rng(17)
    bounds = theta_bounds(cycle, z0)
    D = cycle.body.n_dofs
    # a style with both spring sides, rest angles across the target's range (so samples
    # fall inside the blend) and damping: every term of the Jacobian is exercised
    style = Theta(bounds.k_min * 3.0, bounds.k_min * 5.0,
                  rng.uniform(bounds.rest_low + 0.4, bounds.rest_high - 0.4),
                  bounds.c_max * 0.1, rng.dirichlet(np.ones(D)))
    return cycle, style, _stationarity_parts(cycle, style, z0)


def test_the_gradient_at_a_fixed_target_is_the_models(target):
    cycle, style, parts = target
    g, _ = _effort_gradient_z(cycle, parts, style, False)
    ev = evaluate(cycle, style, parts.z)
    JQ, _ = ev.jacobians()
    expected = JQ.T @ (effort_weights(cycle, style) * ev.Q.ravel())
    assert np.abs(g - expected).max() <= GRADIENT_ROUNDING * np.abs(expected).max()


def test_the_gradients_jacobian_in_the_style_is_exact(target):
    cycle, style, parts = target
    _, dg = _effort_gradient_z(cycle, parts, style)
    v = style.vector()
    D = cycle.body.n_dofs
    step = STEP * np.maximum(np.abs(v), 1.0)
    step[2 * D:3 * D] = REST_STEP
    dev = parts.r - style.rest_angle
    assert np.any(np.abs(dev) < SPRING_BLEND)  # the blend is exercised
    for j in range(v.size):
        up, down = v.copy(), v.copy()
        up[j] += step[j]
        down[j] -= step[j]
        fd = (_effort_gradient_z(cycle, parts, Theta.from_vector(up), False)[0]
              - _effort_gradient_z(cycle, parts, Theta.from_vector(down), False)[0]) \
            / (2 * step[j])
        # relative to the parameter kind's block (one DOF's preference can be tiny)
        scale = np.abs(dg[:, (j // D) * D:(j // D + 1) * D]).max()
        assert np.abs(dg[:, j] - fd).max() <= CENTRAL_DIFFERENCE_TOL * scale, \
            ("stiffness_low", "stiffness_high", "rest_angle", "damping",
             "muscle_weight")[j // D]
