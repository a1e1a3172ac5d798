"""Stage 2: the centroidal spacetime problem, exact on the continuum."""

from __future__ import annotations

import numpy as np
import pytest
from spacetime_support import sample

from mocapcli.core.units import resolve_units
from mocapcli.ops.spacetime.fit import (
    ComProblem,
    ComSolution,
    Reach,
    Term,
    _reach_constraints,
    com_residuals,
    fit,
    flight_parabola,
    solve_com,
)
from mocapcli.ops.spacetime.model import build_character
from mocapcli.ops.spacetime.spline import CubicSpline, breakpoints

#: Flight acceleration error on the supersampled grid: c'' is linear between
#: breakpoints and pinned at both ends of each span, so only rounding remains.
EXACT = 1e-8


@pytest.fixture(scope="module")
def jump_fit():
    m = sample("jump.bvh")
    return fit(build_character(m, resolve_units(m)))


def test_fit_is_ballistic_and_inside_the_cone_everywhere(jump_fit):
    r = jump_fit.residuals
    assert r["converged"]
    assert r["supersample"] == 4
    assert r["flight_acceleration_error_m_s2"] < EXACT
    assert r["friction_cone_violation_N"] < 1e-6 and r["unilateral_violation_N"] < 1e-6
    assert r["reach_violation_m"] < 1e-9
    # Check it independently on a denser grid than the report's.
    sol = jump_fit.solution
    ch = jump_fit.character
    flight = ch.phases[1]
    t = np.linspace(flight.start, flight.end, 997)
    np.testing.assert_allclose(sol(t, 2), np.tile([0, -9.81, 0], (t.size, 1)), atol=EXACT)
    stance = np.linspace(0, ch.phases[0].end, 1999)
    F = ch.mass * (sol(stance, 2) - [0, -9.81, 0])
    assert F[:, 1].min() > -1e-6
    assert (np.hypot(F[:, 0], F[:, 2]) - F[:, 1]).max() < 1e-6 * ch.mass


def test_fit_reproduces_the_jump_and_reports_its_departures(jump_fit):
    r = jump_fit.residuals
    # The sample's flight is an exact parabola: the fit matches it there.
    flight = r["flights"][0]
    assert flight["fit_com_max_m"] < 2e-3
    assert abs(flight["input_vertical_error"]) < 1e-3
    # The sample is generated inside the model's physics (a ballistic flight, ground
    # forces needing at most a friction coefficient of 0.57), so the fit reproduces it
    # to well under a centimetre everywhere: measured 0.26 mm rms, 1.7 mm at worst.
    assert r["com_rms_m"] < 5e-4
    assert r["com_max_m"] < 3e-3


def _physical_target():
    """A COM spline that satisfies every constraint of a flight-in-the-middle problem."""
    s = CubicSpline(breakpoints([0.0, 0.5, 0.9, 1.4], 0.03))
    t = np.linspace(0, 1.4, 141)
    rng = np.random.default_rng(0)
    target = np.stack([0.1 * np.sin(3 * t), 1.0 + 0.05 * rng.normal(size=t.size).cumsum() * 0.1,
                       1.5 * t], axis=1)
    problem = ComProblem(s, ((0.0, 0.5, False), (0.5, 0.9, True), (0.9, 1.4, False)), 9.81, 1,
                         70.0, terms=(Term(t, 0, target, np.full((t.size, 3), 1 / t.size)),))
    sol = solve_com(problem)
    assert sol.converged
    return s, t, problem, sol


def test_resolving_a_physical_trajectory_returns_it():
    s, t, problem, sol = _physical_target()
    exact = sol(t)
    again = ComProblem(s, problem.phases, 9.81, 1, 70.0,
                       terms=(Term(t, 0, exact, np.full((t.size, 3), 1 / t.size)),))
    sol2 = solve_com(again)
    np.testing.assert_allclose(sol2(t), exact, atol=1e-6)


def test_reach_linearization_is_the_analytic_gradient():
    s, t, problem, sol = _physical_target()
    sel = t < 0.5
    anchor = np.zeros((int(sel.sum()), 3))
    offset = np.tile([0.0, -0.1, 0.0], (int(sel.sum()), 1))
    reach = Reach(t[sel], offset, anchor, np.full(int(sel.sum()), 0.5))
    prob = ComProblem(s, problem.phases, 9.81, 1, 70.0, reach=(reach,))
    rows, vals = _reach_constraints(prob, sol.coef)
    C = rows[0].toarray()                   # -d|v|/dx for every kept sample
    x = sol.coef.T.reshape(-1)
    eps = 1e-7

    def dist(xv):
        c = s.evaluate(xv.reshape(3, -1).T, t[sel])
        return np.linalg.norm(c + offset - anchor, axis=-1)

    kept = dist(x) > 0.5 - 0.05
    J = np.stack([(dist(x + eps * e) - dist(x - eps * e)) / (2 * eps)
                  for e in np.eye(x.size)], axis=1)
    np.testing.assert_allclose(-C, J[kept], atol=1e-6)


def test_reach_constraint_is_met_after_sequential_linearization():
    s, t, problem, _ = _physical_target()
    sel = t < 0.5
    n = int(sel.sum())
    reach = Reach(t[sel], np.zeros((n, 3)), np.tile([0.0, 0.0, 0.0], (n, 1)), np.full(n, 1.0))
    prob = ComProblem(s, problem.phases, 9.81, 1, 70.0, terms=problem.terms, reach=(reach,))
    sol = solve_com(prob)
    assert sol.converged and sol.sqp_iterations >= 2
    d = np.linalg.norm(sol(t[sel]), axis=-1)
    assert d.max() <= 1.0 + 1e-7


def test_residuals_catch_a_trajectory_that_breaks_the_physics():
    s, t, problem, sol = _physical_target()
    rng = np.random.default_rng(1)
    bad = ComSolution(problem, sol.coef + rng.normal(0, 0.05, sol.coef.shape), True, "", 0, 0,
                      0.0)
    r = com_residuals(bad, frame_time=0.01)
    assert r["flight_acceleration_error_m_s2"] > 1.0
    good = com_residuals(sol, frame_time=0.01)
    assert good["flight_acceleration_error_m_s2"] < EXACT


def test_flight_parabola_recovers_acceleration():
    t = np.linspace(0, 0.5, 31)
    pts = np.stack([1 + 2 * t, 1 + 3 * t - 0.5 * 1.62 * t * t, 0 * t], axis=1)
    acc, rms = flight_parabola(t, pts)
    np.testing.assert_allclose(acc, [0, -1.62, 0], atol=1e-10)
    assert rms < 1e-12


def test_fit_is_deterministic(jump_fit):
    m = sample("jump.bvh")
    again = fit(build_character(m, resolve_units(m)))
    assert again.solution.coef.tobytes() == jump_fit.solution.coef.tobytes()
