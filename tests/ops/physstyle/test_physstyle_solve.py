"""The physics-style solvers' guarantees, on the reduced sample walk (the pelvis, a
one-link trunk and both legs; 16 samples and 8 control points per cycle).

These are the parts the two must-shows of issue 17 rest on, checked where they can be
checked in seconds: the forward solve stays on the constraints and only goes down; the
target's best forces obey the same constraints, so ``G`` is never negative; the
stationarity guess makes the target more nearly stationary than the style it starts
from; and the inverse optimization lowers ``G`` from there. The must-shows themselves
(synthetic recovery, generalization against warping) take many minutes and are
benchmarks: ``benchmarks/bench_physstyle_recovery.py``, ``benchmarks/bench_physstyle.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from physstyle_support import CONSTRAINT_TOL, feasible_walk_cycle

from mocapcli.ops.physstyle.learn import (
    ALPHA_FLOOR,
    initial_style,
    inverse_optimize,
    project_theta,
    stationarity_fit,
    stationarity_guess,
    stationarity_residual,
    theta_bounds,
)
from mocapcli.ops.physstyle.problem import (
    Theta,
    evaluate,
    force_only_effort,
    solve_forward,
)

#: Efforts are O(0.1-1); an accepted step lowers the effort, and a solve started from
#: the target ends at or below the target's effort (rounding in E ~1e-15).
EFFORT_ROUNDING = 1e-12
#: Forward iterations in these checks (each ~1.5 s): enough for the effort to fall
#: several-fold from the recorded walk.
FORWARD_ITERATIONS = 6
#: Forward iterations per evaluation of G: few, as in an early learning step.
LEARN_FORWARD_ITERATIONS = 3
#: Iterations of the exact-curvature solve (each ~5 s here).
EXACT_ITERATIONS = 3
#: Springs this many times the starting style's (the old stationarity guess's order).
STIFF = 50.0
#: The starting style is projected onto the learning simplex again (rounding in alpha).
RESIDUAL_ROUNDING = 1e-9
#: The stationarity fit must at least halve the guess's residual (it cuts it ~4x).
FIT_GAIN = 0.5
#: The learning box is met by clipping (exact) after a QP in products (rounding).
BOX_ROUNDING = 1e-9


@pytest.fixture(scope="module")
def walk_cycle():
    return feasible_walk_cycle()


@pytest.fixture(scope="module")
def forward(walk_cycle):
    cycle, theta, z0, _, _ = walk_cycle
    return solve_forward(cycle, theta, z0, max_iter=FORWARD_ITERATIONS)


def test_the_forward_solve_stays_feasible_and_only_goes_down(walk_cycle, forward):
    cycle, theta, z0, Cin, Gd = walk_cycle
    start = evaluate(cycle, theta, z0, jacobian=False).effort
    efforts = [h["effort"] for h in forward.history]
    assert all(b <= a + EFFORT_ROUNDING for a, b in zip(efforts, efforts[1:]))
    assert forward.evaluation.effort < 0.5 * start
    assert np.abs(forward.evaluation.eq).max() <= CONSTRAINT_TOL
    assert (Cin @ forward.z - Gd).min() >= -CONSTRAINT_TOL
    # and it is nearer stationarity than where it started
    assert stationarity_residual(cycle, theta, forward.z) < stationarity_residual(cycle, theta, z0)


def test_the_targets_best_forces_are_feasible_so_g_is_not_negative(walk_cycle, forward):
    cycle, theta, _, Cin, Gd = walk_cycle
    e_target, z_target = force_only_effort(cycle, theta, forward.z)
    ev = evaluate(cycle, theta, z_target, jacobian=False)
    # the kinematics are the target's; the forces meet every row they enter (the shoe
    # rows fix a planted point's vertical force: leaving them out priced the target
    # below any feasible motion, and G came out negative)
    assert np.array_equal(z_target[:cycle.n_coef_vars], forward.z[:cycle.n_coef_vars])
    assert np.abs(ev.eq).max() <= CONSTRAINT_TOL
    assert (Cin @ z_target - Gd).min() >= -CONSTRAINT_TOL
    assert e_target <= forward.evaluation.effort + EFFORT_ROUNDING
    descent = solve_forward(cycle, theta, z_target, max_iter=2)
    assert descent.evaluation.effort <= e_target + EFFORT_ROUNDING


def assert_in_the_box(style, bounds):
    v = style.vector().reshape(5, -1)
    for values, low, high in ((v[0], bounds.k_min, bounds.k_max),
                              (v[1], bounds.k_min, bounds.k_max),
                              (v[2], bounds.rest_low, bounds.rest_high),
                              (v[3], 0.0, bounds.c_max)):
        assert np.all(values >= low - BOX_ROUNDING) and np.all(values <= high + BOX_ROUNDING)
    assert abs(v[4].sum() - 1.0) < 1e-12
    assert v[4].min() >= ALPHA_FLOOR / v.shape[1] - BOX_ROUNDING


@pytest.fixture(scope="module")
def guess(walk_cycle, forward):
    cycle, theta, _, _, _ = walk_cycle
    return stationarity_guess(cycle, forward.z, theta, bounds=theta_bounds(cycle, forward.z))


def test_the_stationarity_guess_stays_in_the_box_and_is_no_less_stationary(walk_cycle,
                                                                           forward, guess):
    cycle, theta, _, _, _ = walk_cycle
    assert_in_the_box(guess, theta_bounds(cycle, forward.z))
    # the target was solved under the starting style, so it is nearly stationary there
    # (the forward solve's few iterations): the guess must not be worse
    assert stationarity_residual(cycle, guess, forward.z) \
        <= stationarity_residual(cycle, theta, forward.z) + RESIDUAL_ROUNDING


@pytest.fixture(scope="module")
def fitted(walk_cycle, forward, guess):
    cycle = walk_cycle[0]
    return stationarity_fit(cycle, forward.z, guess, bounds=theta_bounds(cycle, forward.z))


def test_the_stationarity_fit_stays_in_the_box_and_is_more_stationary(walk_cycle, forward,
                                                                      guess, fitted):
    cycle = walk_cycle[0]
    assert_in_the_box(fitted, theta_bounds(cycle, forward.z))
    # the guess's least squares hold the springs' slopes; the exact Gauss-Newton does
    # not (measured: 0.080 -> 0.018 here)
    assert stationarity_residual(cycle, fitted, forward.z) \
        < FIT_GAIN * stationarity_residual(cycle, guess, forward.z)


def test_the_initial_style_is_the_most_stationary_of_its_starts(walk_cycle, forward,
                                                                fitted):
    cycle, theta, _, _, _ = walk_cycle
    bounds = theta_bounds(cycle, forward.z)
    both = initial_style(cycle, forward.z, theta, bounds=bounds, starts=(1.0, 3.0))
    assert_in_the_box(both, bounds)
    assert stationarity_residual(cycle, both, forward.z) \
        <= stationarity_residual(cycle, fitted, forward.z) + RESIDUAL_ROUNDING


def test_g_is_never_negative_in_the_inverse_optimization(walk_cycle, forward):
    cycle, theta, _, _, _ = walk_cycle
    # a style far from the one the target was solved under (springs 50 times stiffer),
    # and few forward iterations per G: every evaluation must end at or below E(X_T)
    # (a solve from the target's recorded forces, not its best ones, need not; such a G
    # was negative once, under the old stationarity guess's style)
    bounds = theta_bounds(cycle, forward.z)
    v = theta.vector().reshape(5, -1).copy()
    v[:2] *= STIFF
    stiff = project_theta(Theta.from_vector(v.ravel()), bounds)
    inv = inverse_optimize(cycle, forward.z, stiff, max_iter=1, initialize=False,
                           max_forward=LEARN_FORWARD_ITERATIONS, bounds=bounds)
    assert all(h["G"] >= -EFFORT_ROUNDING for h in inv.history)
    assert inv.G == min(h["G"] for h in inv.history)
    assert inv.effort_target > 0


def test_with_the_exact_curvature_every_step_is_taken_and_the_residual_falls(walk_cycle,
                                                                           forward):
    cycle, theta, _, Cin, Gd = walk_cycle
    # the model is the effort's own second-order expansion on the constraints, so its
    # steps hold (the secant model's are rejected a third to a half of the time,
    # docs/physics-style.md)
    exact = solve_forward(cycle, theta, forward.z, max_iter=EXACT_ITERATIONS,
                          curvature="exact")
    steps = exact.history[1:]
    assert len(steps) == EXACT_ITERATIONS and all("gain" in h for h in steps)
    assert all(h.get("step") != 0.0 for h in steps)
    assert exact.evaluation.effort < forward.evaluation.effort
    assert np.abs(exact.evaluation.eq).max() <= CONSTRAINT_TOL
    assert stationarity_residual(cycle, theta, exact.z) \
        < stationarity_residual(cycle, theta, forward.z)
