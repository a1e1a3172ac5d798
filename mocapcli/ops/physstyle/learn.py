"""Learning a style by nonlinear inverse optimization (Liu, Hertzmann & Popovic 2005,
section 5).

The target cycle ``X_T`` should be optimal: ``G(theta) = E(X_T; theta) - min_{X in C}
E(X; theta) >= 0`` is zero exactly when it is. ``G`` is minimized over ``theta`` with
``alpha >= alpha_min`` and ``sum alpha = 1``; by the envelope theorem its gradient
needs no derivative of the minimizer:

    dG/dtheta = dE/dtheta |_(X_T, f_T) - dE/dtheta |_(X_S, f_S),

where ``X_S = argmin E(.; theta)`` (:func:`.problem.solve_forward`, warm-started from
the previous one) and ``f_T`` the best contact forces for ``X_T`` (a QP,
:func:`.problem.force_only_effort`). The paper steps along ``-dG/dtheta`` with a line
search; here a quasi-Newton method (L-BFGS-B, scipy) takes the same gradient in the
learning box, with every parameter scaled by its typical size, and reaches a given ``G``
in fewer forward solves (docs/physics-style.md).

Initialization. Plain descent on ``G`` is slow from a poor start (``G`` is roughly
quadratic in ``X_T - X_S``). The first guess makes ``X_T`` stationary instead: the
gradient of the effort at ``X_T`` is linear in ``alpha_d``, ``alpha_d k_d``, ``alpha_d
k_d r0_d`` and ``alpha_d c_d`` (with the spring's side at each sample fixed), and the
Lagrange condition ``grad E + J_eq^T lambda = 0`` (the equality constraints' normals
``J_eq``) is then a linear least-squares problem in those products and ``lambda``,
solved with ``alpha >= alpha_min``, ``sum alpha = 1`` by the project's QP. The
products give ``theta``; a few rounds update the spring sides. The least squares hold
the springs' slopes in ``dQ_m/dz`` at the current style, so each round's proposal is
taken only as far as the true relative residual (:func:`stationarity_residual`) falls.
:func:`stationarity_fit` then solves the stationarity condition itself by Gauss-Newton
on its exact Jacobian in ``theta``, nothing held but the target's forces.
At 16 samples and 8 control points the first-order conditions are fewer than the
products (133 reduced conditions against 161 on the sample walk's legs), so they leave a
family of styles; the descent on ``G`` chooses among them.

Degenerate styles. ``E`` is linear in ``alpha``; all the weight on one DOF would
leave the other joints' torques free and the minimizer non-unique. The bound
``alpha_d >= ALPHA_FLOOR / D`` keeps every DOF in the effort; stiffness and damping
are bounded below by zero.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from mocapcli.ops.physstyle.problem import (
    Cycle,
    ForwardResult,
    PeriodicSpline,
    Theta,
    effort_weights,
    evaluate,
    force_only_effort,
    friction_rows,
    onto_constraints,
    passive,
    solve_forward,
    spring_sides,
    spring_step,
)
from mocapcli.ops.physstyle.style import DEFAULT_CURVATURE
from mocapcli.ops.spacetime.qp import solve_qp

__all__ = ["effort_gradient", "inverse_optimize", "InverseResult", "stationarity_guess",
           "stationarity_residual", "stationarity_fit", "initial_style",
           "project_theta", "theta_bounds", "ThetaBounds", "ALPHA_FLOOR"]

Array = NDArray[np.float64]

#: Every DOF keeps at least this fraction of a uniform muscle weight (1/D).
ALPHA_FLOOR = 0.05
#: Typical sizes of the parameters, for the scaled steps: stiffness (N m/rad), rest
#: angle (rad), damping (N m s/rad).
STIFFNESS_SCALE = 100.0
REST_SCALE = 0.2
DAMPING_SCALE = 5.0
#: The learning box (:func:`theta_bounds`): stiffness per (subtree weight x leg
#: length) per radian, rest-angle margin beyond the target's range (rad), damping
#: ceiling per unit stiffness ceiling (s).
STIFFNESS_FLOOR = 0.2
#: Friction rows with less slack than this (body weights) at the target are active.
ACTIVE_FORCE = 1e-6
#: Halvings of a stationarity round's step before the round is given up.
GUESS_HALVINGS = 6
#: Rounds of :func:`stationarity_fit` (the target's best forces are recomputed
#: between them) and residual evaluations per round.
FIT_ROUNDS = 3
FIT_EVALUATIONS = 200
#: The fit's least-squares tolerances: at rounding level, so the evaluation cap (or a
#: stalled trust region) ends a round, not a tolerance met early in a flat valley.
FIT_TOL = 1e-15
#: The starting style's springs are fitted from these multiples of themselves, and the
#: most stationary fit is kept (:func:`initial_style`): the fit's residual has long flat
#: valleys, and where one ends depends on the start (docs/physics-style.md, stop 25).
STIFFNESS_STARTS = (1.0, 3.0, 10.0)
#: A fit this stationary (relative residual) ends the search over starts.
STATIONARY_ENOUGH = 1e-9
#: Singular values of the binding constraints' normals below this fraction of the
#: largest are taken as dependent rows.
RANK_TOL = 1e-10
STIFFNESS_CEILING = 20.0
REST_MARGIN = 0.5
DAMPING_CEILING = 0.2


@dataclass(frozen=True, eq=False)
class ThetaBounds:
    """The box the style is learned in, arrays (D,): stiffness ``[k_min, k_max]``
    (N m/rad), rest angle ``[rest_low, rest_high]`` (rad), damping ``[0, c_max]``
    (N m s/rad)."""

    k_min: Array
    k_max: Array
    rest_low: Array
    rest_high: Array
    c_max: Array


def theta_bounds(cycle: Cycle, z_target: Array | None = None) -> ThetaBounds:
    """The learning box of a body (module docstring, "Degenerate styles"): per DOF a
    stiffness floor of :data:`STIFFNESS_FLOOR` of its subtree's weight times the leg
    length per radian (so a DOF cannot be free: a zero spring leaves the light
    joints' motion undetermined by the effort) and a ceiling of
    :data:`STIFFNESS_CEILING` times that; rest angles within the target's range of the
    coordinate widened by :data:`REST_MARGIN`; damping up to :data:`DAMPING_CEILING`
    times the stiffness ceiling (seconds)."""
    body = cycle.body
    load = body.torque_scale
    k_min = STIFFNESS_FLOOR * load
    k_max = STIFFNESS_CEILING * load
    D = body.n_dofs
    if z_target is None:
        lo, hi = np.full(D, -np.pi / 2), np.full(D, np.pi / 2)
    else:
        r = cycle.coords(z_target[:cycle.n_coef_vars].reshape(cycle.n_coef, -1))[0, :, 6:]
        lo, hi = r.min(axis=0) - REST_MARGIN, r.max(axis=0) + REST_MARGIN
    return ThetaBounds(k_min, k_max, lo, hi, DAMPING_CEILING * k_max)


def project_theta(theta: Theta, bounds: ThetaBounds | None = None) -> Theta:
    """Clip stiffness, rest angle and damping into ``bounds`` (stiffness and damping at
    zero without); ``alpha`` onto ``{alpha >= floor, sum = 1}`` (Euclidean projection
    onto the shifted simplex)."""
    if bounds is not None:
        theta = Theta(np.clip(theta.stiffness_low, bounds.k_min, bounds.k_max),
                      np.clip(theta.stiffness_high, bounds.k_min, bounds.k_max),
                      np.clip(theta.rest_angle, bounds.rest_low, bounds.rest_high),
                      np.clip(theta.damping, 0.0, bounds.c_max), theta.muscle_weight)
    a = theta.muscle_weight
    D = a.size
    lo = ALPHA_FLOOR / D
    # project y = a - lo onto the simplex of size 1 - D lo
    y = a - lo
    s = 1.0 - D * lo
    u = np.sort(y)[::-1]
    css = np.cumsum(u) - s
    k = np.flatnonzero(u - css / (np.arange(D) + 1) > 0)[-1]
    tau = css[k] / (k + 1)
    alpha = np.maximum(y - tau, 0.0) + lo
    return Theta(np.maximum(theta.stiffness_low, 0.0), np.maximum(theta.stiffness_high, 0.0),
                 theta.rest_angle.copy(), np.maximum(theta.damping, 0.0), alpha)


def effort_gradient(cycle: Cycle, theta: Theta, z: Array) -> Array:
    """``dE/dtheta`` (5 D,) at fixed ``z``, in :meth:`Theta.vector`'s order."""
    ev = evaluate(cycle, theta, z, jacobian=False)
    N = cycle.n_samples
    WL2 = cycle.body.torque_scale ** 2
    Q = ev.Q
    r = ev.coords[0, :, 6:]
    rd = ev.coords[1, :, 6:]
    dev = r - theta.rest_angle
    low, high, _ = spring_sides(theta, dev)
    _, k, _ = passive(cycle, theta, ev.coords)
    a2 = 2.0 * theta.muscle_weight / (N * WL2)
    g_klow = a2 * np.sum(Q * dev * low, axis=0)
    g_khigh = a2 * np.sum(Q * dev * high, axis=0)
    g_rest = a2 * np.sum(-Q * k, axis=0)
    g_damp = a2 * np.sum(Q * rd, axis=0)
    g_alpha = np.sum(Q ** 2, axis=0) / (N * WL2)
    return np.concatenate([g_klow, g_khigh, g_rest, g_damp, g_alpha])


class _LearningBox:
    """The learning box in scaled variables ``x = theta / scale`` (every parameter by
    its typical size), with the preferences unnormalized (``beta``; ``alpha = beta /
    sum beta``: ``G`` and the relative stationarity residual do not change when all of
    ``alpha`` scales, so the simplex becomes a box)."""

    def __init__(self, bounds: ThetaBounds):
        D = bounds.k_min.size
        self.D = D
        self.scale = np.concatenate([np.full(D, STIFFNESS_SCALE), np.full(D, STIFFNESS_SCALE),
                                     np.full(D, REST_SCALE), np.full(D, DAMPING_SCALE),
                                     np.full(D, 1.0 / D)])
        self.lo = np.concatenate([bounds.k_min, bounds.k_min, bounds.rest_low, np.zeros(D),
                                  np.full(D, ALPHA_FLOOR / D)]) / self.scale
        self.hi = np.concatenate([bounds.k_max, bounds.k_max, bounds.rest_high,
                                  bounds.c_max, np.ones(D)]) / self.scale

    def x(self, theta: Theta) -> Array:
        return np.clip(theta.vector() / self.scale, self.lo, self.hi)

    def theta(self, x: Array, normalize: bool = True) -> Theta:
        v = x * self.scale
        beta = v[4 * self.D:]
        return Theta.from_vector(np.concatenate([v[:4 * self.D],
                                                 beta / beta.sum() if normalize else beta]))


def _active_friction(cycle: Cycle, z: Array) -> sp.csr_matrix:
    """The friction rows at their bound at ``z`` (slack below :data:`ACTIVE_FORCE`), as
    rows on the whole variable vector (m, n_vars)."""
    ncv = cycle.n_coef_vars
    Gf, Gfd = friction_rows(cycle)
    active = np.flatnonzero(Gf @ z[ncv:] - Gfd <= ACTIVE_FORCE)
    return sp.hstack([sp.csr_matrix((active.size, ncv)), Gf[active]], format="csr")


def stationarity_residual(cycle: Cycle, theta: Theta, z_target: Array) -> float:
    """How far ``X_T`` is from stationary under ``theta``: ``|grad E + J_eq' lambda -
    C_a' mu| / |grad E|`` at the target with its best forces (:func:`force_only_effort`),
    the multipliers the best in least squares (``mu >= 0`` on the friction rows at their
    bound, :data:`ACTIVE_FORCE`). Zero at a Lagrange point; relative, so a style whose
    springs take over the torques (and so shrink the gradient) does not read as
    stationary."""
    import scipy.optimize as so  # here: the start-up of every command stays scipy-free

    _, zT = force_only_effort(cycle, theta, z_target)
    ev = evaluate(cycle, theta, zT)
    JQ, Jeq = ev.jacobians()
    g = JQ.T @ (effort_weights(cycle, theta) * ev.Q.ravel())
    Ca = _active_friction(cycle, zT)
    A = sp.vstack([Jeq, -Ca]).T.toarray()
    lower = np.concatenate([np.full(Jeq.shape[0], -np.inf), np.zeros(Ca.shape[0])])
    fit = so.lsq_linear(A, -g, bounds=(lower, np.inf), method="bvls")
    norm = float(np.linalg.norm(g))
    return float(np.linalg.norm(g + A @ fit.x)) / norm if norm > 0 else 0.0


def stationarity_guess(cycle: Cycle, z_target: Array, theta: Theta, rounds: int = 3,
                       bounds: ThetaBounds | None = None) -> Theta:
    """The initialization of the module docstring: ``theta`` making ``X_T`` a
    stationary point of the effort under the constraints, in least squares."""
    body = cycle.body
    D = body.n_dofs
    N = cycle.n_samples
    WL2 = body.torque_scale ** 2
    drx, drdx = _coordinate_rows(cycle)
    bounds = theta_bounds(cycle, z_target) if bounds is None else bounds
    th = project_theta(theta, bounds)
    residual: float | None = None
    for _ in range(rounds):
        # the target's forces are the best ones under the current style (a fixed
        # point with the style, as the spring sides are)
        zero = Theta(np.zeros(D), np.zeros(D), th.rest_angle, np.zeros(D), th.muscle_weight)
        _, zT = force_only_effort(cycle, th, z_target)
        ev = evaluate(cycle, zero, zT)               # Q_id and its Jacobian, no springs
        J, Jeq = ev.jacobians()                      # J (N D, n_vars): dQ_id / dz
        Qid = ev.Q                                   # (N, D)
        r = ev.coords[0, :, 6:]
        rd = ev.coords[1, :, 6:]
        # friction rows at their bound bind too, with multipliers >= 0
        Ca = _active_friction(cycle, zT)
        side_low, side_high, kcur = spring_sides(th, r - th.rest_angle)
        # grad E = (2/(N WL2)) sum_{t,d} Q_m,d(t) dQ_m,d(t)/dz, with
        # Q_m = Q_id + kl*dev*low + kh*dev*high + c*rd,  dev = r - r0.
        # dQ_m/dz = J_id + k dr/dz + c drd/dz.
        # Linear unknowns per DOF: u=alpha, v=alpha kl, w=alpha kh, o=alpha k r0 (one per
        # side: ol, oh), e=alpha c; the products alpha k^2 etc. make it bilinear, so the
        # spring-derivative factors k, c in dQ_m/dz use the current theta (a fixed point).
        cols = []
        # dQ_m/dz as a sparse matrix for the current k, c
        Jm = (J + sp.diags(kcur.ravel()) @ drx + sp.diags(np.broadcast_to(
            th.damping, (N, D)).ravel()) @ drdx).tocsc()
        # Q_m(t,d) = Qid + v_d/u_d * dev_low... in products:
        #   u Q_m = u Qid + v r low + w r high - ol low - oh high + e rd
        basis = [Qid, r * side_low, r * side_high, -side_low, -side_high, rd]
        for b in basis:
            # column block: for each DOF d, the vector Jm^T (b[:, d] on rows (t, d))
            cols.append((Jm.T @ _per_dof(b)).toarray() * (2.0 / N) / WL2)
        A_theta = np.hstack(cols)                        # (n_vars, 6 D)
        # with the multipliers: grad E - J_eq' lambda - C_active' mu = 0
        A = np.hstack([A_theta, Jeq.T.toarray(), -Ca.T.toarray()])
        # least squares |A y|^2 with sum u = 1, u >= floor (other products free but
        # v, w, e >= 0), y = [u, v, w, ol, oh, e, lambda]
        n_y = A.shape[1]
        H = A.T @ A
        H += 1e-12 * np.trace(H) / n_y * np.eye(n_y)
        Aeq = np.zeros((1, n_y))
        Aeq[0, :D] = 1.0
        C, dvec = _product_box(bounds, n_y)
        n_mu = Ca.shape[0]
        mu_rows = sp.hstack([sp.csr_matrix((n_mu, n_y - n_mu)), sp.identity(n_mu)],
                            format="csr")
        C = sp.vstack([C, mu_rows], format="csr")
        dvec = np.concatenate([dvec, np.zeros(n_mu)])
        qp = solve_qp(sp.csr_matrix(H), np.zeros(n_y), sp.csr_matrix(Aeq), np.ones(1),
                      C, dvec)
        y = qp.x
        u, v, w, ol, oh, e = (y[i * D:(i + 1) * D] for i in range(6))
        kl, kh, c = v / u, w / u, e / u
        # rest angle: o = alpha k r0 on each side; combine weighted by stiffness
        den = v + w
        r0 = np.where(den > 1e-12, (ol + oh) / np.where(den > 1e-12, den, 1.0),
                      th.rest_angle)
        proposal = project_theta(Theta(kl, kh, r0, c, u), bounds)
        # the least squares hold the springs' own slopes in dQ_m/dz at the current
        # style, so a large change of stiffness is not a fixed point: the proposal is
        # taken only as far as the true residual falls (halving from the whole step; a
        # convex combination stays in the box and on the simplex)
        if residual is None:
            residual = stationarity_residual(cycle, th, z_target)
        step = 1.0
        for _ in range(GUESS_HALVINGS):
            trial = Theta.from_vector((1 - step) * th.vector() + step * proposal.vector())
            trial_residual = stationarity_residual(cycle, trial, z_target)
            if trial_residual < residual:
                th, residual = trial, trial_residual
                break
            step *= 0.5
        else:
            break
    return th


def _coordinate_rows(cycle: Cycle) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """``dr/dz`` and ``dr'/dz`` (N D, n_vars): the joint coordinates at the samples, rows
    in :class:`.problem.Evaluation`'s ``(t, d)`` order (linear in the spline's
    coefficients; zero on the forces)."""
    D = cycle.body.n_dofs
    N = cycle.n_samples
    n_c = cycle.body.n_coords
    spl = PeriodicSpline(cycle.n_coef, cycle.period)
    sel = (np.arange(N)[:, None] * n_c + 6 + np.arange(D)).ravel()
    pad = sp.csr_matrix((N * D, cycle.n_vars - cycle.n_coef_vars))
    return tuple(sp.hstack([sp.kron(spl.matrix(cycle.times, order), sp.identity(n_c),
                                    format="csr")[sel], pad], format="csr")
                 for order in (0, 1))


def _per_dof(values: Array) -> sp.csr_matrix:
    """(N D, D): ``values (N, D)`` on rows ``(t, d)``, column ``d``; ``J' @`` it sums a
    DOF's rows of ``J`` weighted by its values."""
    N, D = values.shape
    return sp.csr_matrix((values.ravel(), (np.arange(N * D), np.tile(np.arange(D), N))),
                         shape=(N * D, D))


@dataclass(frozen=True, eq=False)
class _Stationarity:
    """What the effort's gradient at a fixed target depends on besides ``theta``: the
    inverse-dynamics torques ``Q_id (N, D)`` and their Jacobian ``J_id``, the
    coordinates' rows ``dr/dz``, ``dr'/dz`` and values; an orthonormal basis ``U`` of
    the equality constraints' normals, and the normals ``C (n_vars, m)`` of the friction
    rows at their bound (their multipliers are signed)."""

    z: Array
    Q_id: Array
    J_id: sp.csr_matrix
    dr: sp.csr_matrix
    drd: sp.csr_matrix
    r: Array
    rd: Array
    U: Array
    C: Array

    def project(self, v: Array) -> Array:
        """``v`` off the equality normals."""
        return v - self.U @ (self.U.T @ v)


def _stationarity_parts(cycle: Cycle, theta: Theta, z_target: Array) -> _Stationarity:
    D = cycle.body.n_dofs
    _, zT = force_only_effort(cycle, theta, z_target)
    zero = Theta(np.zeros(D), np.zeros(D), theta.rest_angle, np.zeros(D),
                 theta.muscle_weight)
    ev = evaluate(cycle, zero, zT)
    J_id, Jeq = ev.jacobians()
    C = _active_friction(cycle, zT).T.toarray()
    U, s, _ = np.linalg.svd(Jeq.T.toarray(), full_matrices=False)
    U = U[:, s > RANK_TOL * (s[0] if s.size else 1.0)]
    dr, drd = _coordinate_rows(cycle)
    return _Stationarity(zT, ev.Q, J_id, dr, drd, ev.coords[0, :, 6:], ev.coords[1, :, 6:],
                         U, C)


def _effort_gradient_z(cycle: Cycle, parts: _Stationarity, theta: Theta,
                       derivative: bool = True) -> tuple[Array, Array | None]:
    """``grad_z E (n_vars,)`` at the fixed target of ``parts`` under ``theta`` and,
    with ``derivative``, its Jacobian in ``theta`` (n_vars, 5 D), :meth:`Theta.vector`'s
    order: ``grad E = J_m' (w Q_m)`` with ``Q_m = Q_id + k(r)(r - r0) + c r'`` and
    ``J_m = J_id + k'(r) dr/dz + c dr'/dz`` (:func:`.problem.passive`), all of it
    explicit in ``theta``."""
    dev = parts.r - theta.rest_angle
    low, high, slope = spring_sides(theta, dev)
    kl, kh, c = theta.stiffness_low, theta.stiffness_high, theta.damping
    Q = parts.Q_id + (kl * low + kh * high) * dev + c * parts.rd
    N, D = Q.shape
    Jm = (parts.J_id + sp.diags(slope.ravel()) @ parts.dr
          + sp.diags(np.broadcast_to(c, (N, D)).ravel()) @ parts.drd).tocsc()
    w = effort_weights(cycle, theta).reshape(N, D)
    u = w * Q
    g = Jm.T @ u.ravel()
    if not derivative:
        return g, None
    _, s1, s2 = spring_step(dev)
    dslope_ddev = (kh - kl) * (2 * s1 + dev * s2)
    JmT = Jm.T.tocsr()
    drT = parts.dr.T.tocsr()
    blocks = [
        JmT @ _per_dof(w * low * dev) + drT @ _per_dof(u * (low - dev * s1)),     # k_low
        JmT @ _per_dof(w * high * dev) + drT @ _per_dof(u * (high + dev * s1)),   # k_high
        JmT @ _per_dof(-w * slope) + drT @ _per_dof(-u * dslope_ddev),           # rest
        JmT @ _per_dof(w * parts.rd) + parts.drd.T.tocsr() @ _per_dof(u),        # damping
        JmT @ _per_dof(u / theta.muscle_weight),                                  # alpha
    ]
    return g, np.hstack([b.toarray() for b in blocks])


def _projected_residual(y: Array, cycle: Cycle, parts: _Stationarity,
                        box: _LearningBox) -> Array:
    """``P (grad E / |grad E| - C m)`` at ``y = [x, m]``: the scaled style ``x`` and
    the friction rows' relative multipliers ``m >= 0`` (:func:`stationarity_fit`)."""
    n_x = box.scale.size
    g, _ = _effort_gradient_z(cycle, parts, box.theta(y[:n_x], normalize=False), False)
    # the residual does not change when all of alpha scales; the last row holds sum
    # alpha at 1 (so the floor on each alpha is the box's)
    alpha_sum_error = float(y[4 * box.D:n_x] @ box.scale[4 * box.D:]) - 1.0
    return np.append(parts.project(g / np.linalg.norm(g) - parts.C @ y[n_x:]),
                     alpha_sum_error)


def _projected_jacobian(y: Array, cycle: Cycle, parts: _Stationarity,
                        box: _LearningBox) -> Array:
    """The Jacobian of :func:`_projected_residual` in ``y``."""
    n_x = box.scale.size
    g, dg = _effort_gradient_z(cycle, parts, box.theta(y[:n_x], normalize=False))
    assert dg is not None
    n = np.linalg.norm(g)
    unit = g / n
    d_unit = (dg - np.outer(unit, unit @ dg)) / n * box.scale
    scale_row = np.zeros(y.size)
    scale_row[4 * box.D:n_x] = box.scale[4 * box.D:]
    return np.vstack([np.hstack([parts.project(d_unit), -parts.project(parts.C)]), scale_row])


def stationarity_fit(cycle: Cycle, z_target: Array, theta: Theta, *,
                     bounds: ThetaBounds | None = None, rounds: int = FIT_ROUNDS,
                     max_evaluations: int = FIT_EVALUATIONS) -> Theta:
    """``theta`` in the learning box minimizing the target's relative stationarity
    residual ``|P grad E| / |grad E|`` (``P`` the projection off the binding
    constraints' normals, so the multipliers are eliminated), by Gauss-Newton
    (scipy's trust-region reflective least squares) on the exact, analytic Jacobian
    of ``grad E`` in ``theta`` (:func:`_effort_gradient_z`). Unlike the products of
    :func:`stationarity_guess` nothing is held at the current style but the target's
    forces, which are made the best ones again each round. A target that is a
    minimizer under some style in the box is a zero of this residual, and
    Gauss-Newton converges to such a zero fast (the synthetic recovery of issue
    17); a round's result is kept only if the true residual
    (:func:`stationarity_residual`, multipliers of the friction rows signed) falls."""
    import scipy.optimize as so  # here: the start-up of every command stays scipy-free

    bounds = theta_bounds(cycle, z_target) if bounds is None else bounds
    box = _LearningBox(bounds)
    th = project_theta(theta, bounds)
    best = stationarity_residual(cycle, th, z_target)
    for _ in range(rounds):
        parts = _stationarity_parts(cycle, th, z_target)
        n_m = parts.C.shape[1]
        lo = np.concatenate([box.lo, np.zeros(n_m)])
        hi = np.concatenate([box.hi, np.full(n_m, np.inf)])
        fit = so.least_squares(_projected_residual, np.concatenate([box.x(th), np.zeros(n_m)]),
                               jac=_projected_jacobian, args=(cycle, parts, box),
                               bounds=(lo, hi), method="trf", xtol=FIT_TOL, ftol=FIT_TOL,
                               gtol=FIT_TOL, max_nfev=max_evaluations)
        trial = project_theta(box.theta(fit.x[:box.scale.size]), bounds)
        trial_residual = stationarity_residual(cycle, trial, z_target)
        if not trial_residual < best:
            break
        th, best = trial, trial_residual
    return th


def initial_style(cycle: Cycle, z_target: Array, theta: Theta, *,
                  bounds: ThetaBounds | None = None,
                  starts: tuple[float, ...] = STIFFNESS_STARTS) -> Theta:
    """The style the descent on ``G`` starts from: :func:`stationarity_fit` of
    :func:`stationarity_guess` from ``theta`` with its springs at each multiple in
    ``starts`` (in the box), the one with the least :func:`stationarity_residual`."""
    bounds = theta_bounds(cycle, z_target) if bounds is None else bounds
    best: tuple[float, Theta] | None = None
    for factor in starts:
        start = project_theta(Theta(theta.stiffness_low * factor,
                                    theta.stiffness_high * factor, theta.rest_angle,
                                    theta.damping, theta.muscle_weight), bounds)
        fit = stationarity_fit(cycle, z_target,
                               stationarity_guess(cycle, z_target, start, bounds=bounds),
                               bounds=bounds)
        residual = stationarity_residual(cycle, fit, z_target)
        if best is None or residual < best[0]:
            best = (residual, fit)
        if residual <= STATIONARY_ENOUGH:
            break
    assert best is not None, "initial_style needs at least one start"
    return best[1]


def _product_box(bounds: ThetaBounds, n_y: int) -> tuple[sp.csr_matrix, Array]:
    """Rows ``C y >= d`` of the learning box in the products ``y = [u, v, w, ol, oh,
    e, ...]`` of :func:`stationarity_guess` (linear in them: ``k_min u <= v <= k_max
    u``, ``rest_low v <= ol <= rest_high v``, ...)."""
    D = bounds.k_min.size
    lo = ALPHA_FLOOR / D
    eye = sp.identity(D, format="csr")
    zero = sp.csr_matrix((D, D))

    def block(**parts):
        names = ("u", "v", "w", "ol", "oh", "e")
        return sp.hstack([parts.get(n, zero) for n in names]
                         + [sp.csr_matrix((D, n_y - 6 * D))], format="csr")

    dg = sp.diags
    rows = [block(u=eye),
            block(v=eye, u=dg(-bounds.k_min)), block(v=-eye, u=dg(bounds.k_max)),
            block(w=eye, u=dg(-bounds.k_min)), block(w=-eye, u=dg(bounds.k_max)),
            block(e=eye), block(e=-eye, u=dg(bounds.c_max)),
            block(ol=eye, v=dg(-bounds.rest_low)), block(ol=-eye, v=dg(bounds.rest_high)),
            block(oh=eye, w=dg(-bounds.rest_low)), block(oh=-eye, w=dg(bounds.rest_high))]
    d = np.concatenate([np.full(D, lo)] + [np.zeros(D)] * 10)
    return sp.vstack(rows, format="csr"), d


class _Converged(Exception):
    """Raised from inside the quasi-Newton loop when ``G`` has reached its tolerance."""


@dataclass(frozen=True, eq=False)
class InverseResult:
    theta: Theta
    G: float
    z_target: Array
    forward: ForwardResult
    history: tuple[dict, ...]
    converged: bool
    effort_target: float


def _objective(cycle: Cycle, theta: Theta, z_target: Array, z_start: Array,
               max_forward: int, curvature: str = DEFAULT_CURVATURE,
               ) -> tuple[float, float, Array, ForwardResult]:
    e_t, zt = force_only_effort(cycle, theta, z_target)
    # the target with its best forces, on the constraints as the forward solve starts
    # (the forces' QP meets their rows only to its own tolerance; on a real walk the
    # restoration cost 1e-6 of effort, and G read negative): a descent from there ends
    # at or below E(X_T), so G >= 0 (from the target's own forces it need not)
    zr, ev_r, feasible = onto_constraints(cycle, theta, zt)
    if feasible:
        e_t, zt = ev_r.effort, zr
    start = zt if z_start is z_target else z_start
    fw = solve_forward(cycle, theta, start, max_iter=max_forward, curvature=curvature)
    if fw.evaluation.effort > e_t and start is not zt:
        # a warm start that ends above the target's effort missed the minimum the
        # target itself leads to
        fw = solve_forward(cycle, theta, zt, max_iter=max_forward, curvature=curvature)
    return e_t - fw.evaluation.effort, e_t, zt, fw


def inverse_optimize(cycle: Cycle, z_target: Array, theta0: Theta, *, max_iter: int = 30,
                     tol: float = 1e-9, max_forward: int = 30, initialize: bool = True,
                     progress: Callable[[dict], None] | None = None,
                     bounds: ThetaBounds | None = None,
                     curvature: str = DEFAULT_CURVATURE,
                     starts: tuple[float, ...] = STIFFNESS_STARTS) -> InverseResult:
    """Minimize ``G`` (module docstring) from ``theta0``.

    Parameters
    ----------
    cycle : Cycle
        The target's constraints.
    z_target : ndarray
        The target cycle's variables (its forces are re-optimized for each theta).
    theta0 : Theta
    max_iter : int
        Quasi-Newton iterations (L-BFGS-B on the envelope gradient, in the learning
        box; each evaluation is one forward solve, warm-started from the last one that
        ended below the target's effort). The paper steps along the gradient with a
        line search; the quasi-Newton model needs fewer forward solves for the same
        ``G`` (measured: docs/physics-style.md).
    tol : float
        Stop when ``G`` is below this.
    initialize : bool
        Start from :func:`initial_style` (from ``theta0``, its springs at each multiple
        in ``starts``).
    curvature : str
        The forward solves' model (:func:`.problem.solve_forward`).
    """
    bounds = theta_bounds(cycle, z_target) if bounds is None else bounds
    theta = project_theta(theta0, bounds)
    if initialize:
        theta = initial_style(cycle, z_target, theta, bounds=bounds, starts=starts)
    import scipy.optimize as so  # here: the start-up of every command stays scipy-free

    D = theta.muscle_weight.size
    box = _LearningBox(bounds)
    S = box.scale

    history: list[dict] = []
    best: dict = {}
    warm = {"z": z_target}

    def objective(x: Array) -> tuple[float, Array]:
        th = box.theta(x)
        Gx, etx, ztx, fwx = _objective(cycle, th, z_target, warm["z"], max_forward,
                                       curvature)
        if fwx.evaluation.effort <= etx:
            warm["z"] = fwx.z
        g = effort_gradient(cycle, th, ztx) - effort_gradient(cycle, th, fwx.z)
        beta = x[4 * D:] * S[4 * D:]
        a = beta / beta.sum()
        ga = g[4 * D:]
        g_beta = (ga - float(ga @ a)) / beta.sum()
        record = {"iteration": len(history), "G": float(Gx), "effort_target": float(etx),
                  "forward_iterations": fwx.iterations}
        history.append(record)
        if progress:
            progress(dict(record))
        if not best or Gx < best["G"]:
            best.update(G=float(Gx), theta=th, zt=ztx, fw=fwx, e_t=float(etx))
        if abs(Gx) <= tol and fwx.converged:
            raise _Converged
        return float(Gx), np.concatenate([g[:4 * D], g_beta]) * S

    try:
        so.minimize(objective, box.x(theta), jac=True, method="L-BFGS-B",
                    bounds=list(zip(box.lo, box.hi)), options={"maxiter": max_iter,
                                                       "maxfun": 2 * max_iter + 1})
    except _Converged:
        pass
    theta, G, zt, fw, e_t = best["theta"], best["G"], best["zt"], best["fw"], best["e_t"]
    converged = bool(abs(G) <= tol and fw.converged)
    return InverseResult(theta, G, zt, fw, tuple(history), bool(converged), e_t)
