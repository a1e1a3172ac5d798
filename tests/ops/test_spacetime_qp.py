"""The sparse interior-point QP solver: optimality conditions, equality-only and
unconstrained problems, infeasibility, determinism."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.optimize import minimize

from mocapcli.ops.spacetime.qp import solve_qp

#: KKT residuals the solver promises (relative tolerance 1e-9 on O(1) data).
KKT_TOL = 1e-7


def random_qp(seed: int, n=30, m=5, p=40):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    H = M @ M.T / n + 0.1 * np.eye(n)
    g = rng.normal(size=n)
    A = rng.normal(size=(m, n))
    b = rng.normal(size=m)
    C = rng.normal(size=(p, n))
    d = rng.normal(size=p) - 1.0
    return H, g, A, b, C, d


def test_kkt_conditions_hold_at_the_solution():
    H, g, A, b, C, d = random_qp(1)
    r = solve_qp(sp.csr_matrix(H), g, sp.csr_matrix(A), b, sp.csr_matrix(C), d)
    assert r.converged and r.status == "converged"
    x, y, z = r.x, r.y, r.z
    np.testing.assert_allclose(H @ x + g - A.T @ y - C.T @ z, 0, atol=KKT_TOL)
    np.testing.assert_allclose(A @ x, b, atol=KKT_TOL)
    slack = C @ x - d
    assert slack.min() > -KKT_TOL and z.min() > -KKT_TOL
    assert np.abs(slack * z).max() < KKT_TOL
    # Some constraints are active and some are not: a real inequality problem.
    assert 0 < np.sum(slack < 1e-6) < len(d)


def test_agrees_with_slsqp():
    H, g, A, b, C, d = random_qp(2, n=12, m=2, p=15)
    r = solve_qp(H, g, A, b, C, d)
    ref = minimize(lambda x: 0.5 * x @ H @ x + g @ x, np.zeros(12), jac=lambda x: H @ x + g,
                   method="SLSQP", options={"ftol": 1e-14, "maxiter": 500},
                   constraints=[{"type": "eq", "fun": lambda x: A @ x - b, "jac": lambda x: A},
                                {"type": "ineq", "fun": lambda x: C @ x - d,
                                 "jac": lambda x: C}])
    assert ref.success
    assert abs(r.objective - ref.fun) < 1e-6 * (1 + abs(ref.fun))
    np.testing.assert_allclose(r.x, ref.x, atol=1e-4)


def test_equality_only_is_the_linear_kkt_solution():
    H, g, A, b, _, _ = random_qp(3)
    r = solve_qp(H, g, A, b)
    K = np.block([[H, A.T], [A, np.zeros((A.shape[0], A.shape[0]))]])
    want = np.linalg.solve(K, np.concatenate([-g, b]))[:H.shape[0]]
    assert r.converged
    np.testing.assert_allclose(r.x, want, atol=1e-8)


def test_unconstrained_minimizer():
    H, g, *_ = random_qp(4)
    r = solve_qp(H, g)
    np.testing.assert_allclose(r.x, np.linalg.solve(H, -g), atol=1e-8)


def test_infeasible_constraints_do_not_converge():
    H, g, *_ = random_qp(5, n=4)
    C = np.array([[1.0, 0, 0, 0], [-1.0, 0, 0, 0]])
    d = np.array([1.0, 0.0])            # x0 >= 1 and x0 <= 0
    r = solve_qp(H, g, C=C, d=d)
    assert not r.converged
    assert r.primal_residual > 0.1


def test_deterministic():
    H, g, A, b, C, d = random_qp(6)
    r1 = solve_qp(H, g, A, b, C, d)
    r2 = solve_qp(H, g, A, b, C, d)
    assert r1.x.tobytes() == r2.x.tobytes() and r1.iterations == r2.iterations
