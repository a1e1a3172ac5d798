"""The spacetime problem of one gait cycle and its forward optimizer,
``X_S = argmin_{X in C} E(X; theta)`` (Liu, Hertzmann & Popovic 2005, section 4).

Unknowns. ``X`` is a cyclic uniform cubic B-spline of every coordinate of
:mod:`.body` (root position minus a constant drift ``v t``, root and joint rotation
vectors) over one period ``P``, ``n`` control points per coordinate, together with the
contact force (3 numbers, in units of body weight) of every contact point at every
sample where it is planted.

Effort. At ``N`` uniform samples the muscle torques are the inverse-dynamics
generalized forces minus the passive ones,

    Q_m = Q_id(X, f) + k(r) (r - r0) + c r',    k = k_low if r < r0 else k_high,

and ``E = (1/N) sum_{t,d} alpha_d (Q_m,d(t) / (m g l))^2`` (``l`` the leg length: the
paper's sum of ``alpha Q^2``, made dimensionless and per sample, so its size does not
depend on the body or the sampling).

Constraints ``C``: the root is unactuated, so at every sample its residual wrench is
zero (the contact forces supply it); a planted contact point stays on its footprint:
horizontally at the print, vertically sunk into the shoe by its force (the shoe is a
spring and damper along the ground normal: ``p_up + (c_s / k_s) p_up' + f_up / k_s =
ground``); contact forces push (``f_up >= 0``) inside the pyramid
``|f_h| <= mu f_up`` (the friction cone linearized along the ground axes); points off
the ground have no force.

Optimizer (sequential quadratic programming, Gauss-Newton). At ``z`` one jet pass
(:mod:`.dynamics`) gives ``Q_m``, the residual and the contact points with their exact
sparse Jacobians: coefficients ``i`` and ``i + 4`` of a coordinate never act on the
same sample, so seeding one tangent per (``i mod 4``, coordinate) gives the whole
Jacobian from ``4 x n_coords`` tangents instead of ``n x n_coords``. The subproblem
minimizes the Gauss-Newton model ``(1/N) sum alpha (Q_m + J dz)^2`` plus a
Levenberg-Marquardt term ``mu |dz|^2`` under the linearized constraints, solved by
:func:`mocapcli.ops.spacetime.qp.solve_qp`; the step is accepted by an l1 merit
function (effort plus ``rho`` times the constraint violation), backtracking, and
``mu`` grows on failure and shrinks on success (a trust region in all but name).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from mocapcli.ops.physstyle.body import Body
from mocapcli.ops.physstyle.dynamics import Pass, force_jacobians, run_pass
from mocapcli.ops.physstyle.style import CURVATURES, DEFAULT_CURVATURE
from mocapcli.ops.spacetime.qp import solve_qp

__all__ = ["PeriodicSpline", "Cycle", "Theta", "Evaluation", "evaluate", "solve_forward",
           "ForwardResult", "FRICTION", "N_COLOURS", "force_only_effort"]

Array = NDArray[np.float64]

#: Friction coefficient of the linearized cone (shoe on floor; generous, since the
#: pyramid is inside the cone).
FRICTION = 1.0
#: Coefficients i and i + N_COLOURS of a cubic B-spline never overlap (support of 4
#: spans), so this many colours give the whole Jacobian.
N_COLOURS = 4
#: Constraint rows are scaled to O(1): residual force per body weight, moment per
#: weight x leg, contact positions per centimetre.
CONTACT_SCALE_M = 0.01
#: Equality rows per planted pair of contact points (see :func:`contact_rows`).
CONTACT_ROWS = 5
#: Half-width of the blend between a spring's two stiffnesses (rad).
SPRING_BLEND = 0.05
#: Levenberg-Marquardt damping: initial, floor, growth and shrink factors (relative to
#: the largest diagonal of the Gauss-Newton Hessian).
LM_INITIAL = 1e-3
LM_FLOOR = 1e-12
LM_GROW = 10.0
LM_SHRINK = 0.3
#: Force variables get this ridge (relative) so the distribution among the contact
#: points is unique where the effort is flat in it.
FORCE_RIDGE = 1e-9
#: Fraction of the model's predicted decrease an accepted step must achieve.
ARMIJO = 1e-4
#: Damping beyond this (relative) means no step helps.
LM_CEILING = 1e8
#: Variables whose curvature is below this fraction of the largest get the ridge of
#: that fraction.
DIAG_FLOOR = 1e-10
#: Corrections back onto the constraints: Newton steps from a start, chord steps
#: (Jacobian held) after an optimization step.
RESTORE_NEWTON = 20
RESTORE_CHORD = 6
RESTORE_FALLBACK = 3
#: Halvings of a Newton restoration step before it is taken as it is.
RESTORE_HALVINGS = 8
#: Friction rows with less slack than this (body weights) count as active in a
#: restoration and are held.
ACTIVE_SLACK = 1e-7
#: Fractions of an exact-curvature step tried before its ridge grows.
BACKTRACK_FRACTIONS = (1.0, 0.5, 0.25)
#: :func:`convexify`: the smallest curvature along the constraints kept, relative to
#: the largest.
CONVEX_FLOOR = 1e-8


class PeriodicSpline:
    """Uniform cyclic cubic B-spline basis: ``n`` control points over period ``P``,
    ``B_i(t) = b(t / h - i)`` (``h = P / n``, ``b`` the cardinal cubic B-spline on
    [0, 4)), indices mod ``n``."""

    def __init__(self, n_coef: int, period: float):
        if n_coef < 2 * N_COLOURS or n_coef % N_COLOURS:
            raise ValueError(f"a cyclic spline needs a multiple of {N_COLOURS} control "
                             f"points, at least {2 * N_COLOURS}")
        self.n_coef = int(n_coef)
        self.period = float(period)
        self.h = self.period / self.n_coef

    def support(self, times: Array) -> tuple[NDArray[np.intp], Array]:
        """Indices (N, 4) and weights (3, N, 4) (value, first, second derivative) of
        the control points acting at ``times``."""
        u = np.mod(np.asarray(times, dtype=np.float64), self.period) / self.h
        s = np.floor(u).astype(np.intp)
        x = u - s
        idx = (s[:, None] + np.arange(-3, 1)) % self.n_coef
        one = np.ones_like(x)
        w0 = np.stack([(1 - x) ** 3, 3 * x ** 3 - 6 * x ** 2 + 4,
                       -3 * x ** 3 + 3 * x ** 2 + 3 * x + 1, x ** 3], -1) / 6.0
        w1 = np.stack([-3 * (1 - x) ** 2, 9 * x ** 2 - 12 * x,
                       -9 * x ** 2 + 6 * x + 3, 3 * x ** 2], -1) / 6.0 / self.h
        w2 = np.stack([6 * (1 - x), 18 * x - 12 * one, -18 * x + 6, 6 * x], -1) / 6.0 \
            / self.h ** 2
        return idx, np.stack([w0, w1, w2])

    def matrix(self, times: Array, order: int = 0) -> sp.csr_matrix:
        idx, w = self.support(times)
        N = idx.shape[0]
        return sp.csr_matrix((w[order].ravel(), (np.repeat(np.arange(N), 4), idx.ravel())),
                             shape=(N, self.n_coef))

    def evaluate(self, coef: Array, times: Array, order: int = 0) -> Array:
        return self.matrix(times, order) @ coef

    def fit(self, times: Array, values: Array, smooth: float = 1e-8) -> Array:
        """Least-squares control points (n, C) of ``values (N, C)`` at ``times``."""
        B = self.matrix(times).toarray()
        A = B.T @ B + smooth * np.eye(self.n_coef)
        return np.linalg.solve(A, B.T @ values)


@dataclass(frozen=True, eq=False)
class Theta:
    """The style parameters the effort depends on, as arrays (D,) (see
    :class:`~mocapcli.ops.physstyle.style.PhysicsStyle`)."""

    stiffness_low: Array
    stiffness_high: Array
    rest_angle: Array
    damping: Array
    muscle_weight: Array

    def vector(self) -> Array:
        return np.concatenate([self.stiffness_low, self.stiffness_high, self.rest_angle,
                               self.damping, self.muscle_weight])

    @classmethod
    def from_vector(cls, v: Array) -> Theta:
        return cls(*np.asarray(v, dtype=np.float64).reshape(5, -1).copy())


@dataclass(frozen=True, eq=False)
class Cycle:
    """The constraints of one cycle.

    ``period`` s; ``drift (3,)`` root velocity (m/s; the root advances ``drift P`` per
    cycle); ``times (N,)`` samples; ``planted (N, C)`` which contact point is on the
    ground at each sample; ``targets (N, C, 3)`` where (m; the ground point under a
    planted point, its up component the ground height); ``shoe_stiffness``,
    ``shoe_damping``; ``friction``; ``n_coef`` control points per coordinate.
    """

    body: Body
    period: float
    drift: Array
    times: Array
    planted: NDArray[np.bool_]
    targets: Array
    shoe_stiffness: float
    shoe_damping: float
    n_coef: int
    friction: float = FRICTION
    fixed_coords: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, np.intp))

    @property
    def spline(self) -> PeriodicSpline:
        return PeriodicSpline(self.n_coef, self.period)

    @property
    def n_samples(self) -> int:
        return int(self.times.size)

    @property
    def force_index(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(sample, contact) of every force variable."""
        samples, contacts = np.nonzero(self.planted)
        return samples, contacts

    @property
    def n_force(self) -> int:
        return int(self.planted.sum())

    @property
    def n_coef_vars(self) -> int:
        return self.n_coef * self.body.n_coords

    @property
    def n_vars(self) -> int:
        return self.n_coef_vars + 3 * self.n_force

    def split(self, z: Array) -> tuple[Array, Array]:
        """Control points (n, n_coords) and forces (N, C, 3) (N) of ``z``."""
        coef = z[:self.n_coef_vars].reshape(self.n_coef, self.body.n_coords)
        forces = np.zeros(self.planted.shape + (3,))
        forces[self.planted] = z[self.n_coef_vars:].reshape(-1, 3) * self.force_unit
        return coef, forces

    @property
    def force_unit(self) -> float:
        return self.body.total_mass * float(np.linalg.norm(self.body.gravity))

    def coords(self, coef: Array, times: Array | None = None) -> Array:
        """Coordinates (3, N, n_coords): values and two derivatives at ``times``."""
        t = self.times if times is None else times
        idx, w = self.spline.support(t)
        out = np.einsum("oni,nic->onc", w, coef[idx])
        out[0, :, 0:3] += self.drift * t[:, None]
        out[1, :, 0:3] += self.drift
        return out


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Values (and with ``jacobian``, sparse Jacobians in ``z``) at a point ``z``:
    ``Q`` (N, D) muscle torques (N m), ``effort``, equality residuals ``eq`` (scaled,
    see the module constants) and the pass."""

    Q: Array
    effort: float
    eq: Array
    JQ: sp.csr_matrix | None
    Jeq: sp.csr_matrix | None
    ps: Pass
    coords: Array

    def jacobians(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """``(JQ, Jeq)``, of an evaluation made with ``jacobian=True``."""
        if self.JQ is None or self.Jeq is None:
            raise RuntimeError("internal error: the Jacobians of an evaluation made "
                               "without them (evaluate(..., jacobian=False))")
        return self.JQ, self.Jeq


def _seeds(cycle: Cycle, values: Array) -> tuple[Array, NDArray[np.intp], NDArray[np.intp]]:
    """Coordinate jets (3, 1+K, N, n_c) of the coordinates ``values (3, N, n_c)`` with
    one tangent per (colour, coordinate); the spline supports ``idx (N, 4)`` of the
    samples and their colours ``(N, 4)``."""
    n_c = cycle.body.n_coords
    N = cycle.n_samples
    idx, w = cycle.spline.support(cycle.times)
    K = N_COLOURS * n_c
    jet = np.zeros((3, 1 + K, N, n_c))
    jet[:, 0] = values
    colour = idx % N_COLOURS                                   # (N, 4), all distinct
    for a in range(4):
        for c in range(n_c):
            jet[:, 1 + colour[:, a] * n_c + c, np.arange(N), c] = w[:, :, a]
    return jet, idx, colour


def _jacobian(Y: Array, idx: NDArray, colour: NDArray, n_c: int, n_cols: int,
              ) -> sp.csr_matrix:
    """Sparse Jacobian (N m, n_coef n_c) of a dual ``Y (1+K, N, m)``."""
    K1, N, m = Y.shape
    kk = colour[:, :, None] * n_c + np.arange(n_c)              # (N, 4, n_c)
    Yt = np.moveaxis(Y[1:], 0, 1)                               # (N, K, m)
    vals = Yt[np.arange(N)[:, None, None], kk]                  # (N, 4, n_c, m)
    rows = np.arange(N)[:, None, None, None] * m + np.arange(m)
    cols = idx[:, :, None, None] * n_c + np.arange(n_c)[:, None]
    rows, cols = np.broadcast_arrays(rows, cols)
    keep = vals != 0
    return sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(N * m, n_cols))


def contact_rows(cycle: Cycle, ps: Pass, forces: Array):
    """Contact equality rows, dual (1+K, P, CONTACT_ROWS), one block per planted
    (sample, pair of points across a foot): each point's height sunk by its shoe force,
    the pair's horizontal midpoint, and the pair's horizontal alignment across the print
    (two points of one rigid link fix five of its six freedoms; pinning both in full
    would repeat their fixed distance, a dependent and, with targets from means,
    inconsistent row). Also the samples ``tq (P,)`` and the force couplings (row,
    force column, coefficient per newton) of the shoe terms."""
    body = cycle.body
    up = body.up
    ground = [a for a in range(3) if a != up]
    ks, cs = cycle.shoe_stiffness, cycle.shoe_damping
    first = np.arange(0, len(body.contacts), 2)
    mask = cycle.planted[:, first]
    tq, qq = np.nonzero(mask)
    a_, b_ = first[qq], first[qq] + 1
    pa = ps.points[:, :, tq, a_]                         # (2, 1+K, P, 3)
    pb = ps.points[:, :, tq, b_]
    Ta, Tb = cycle.targets[tq, a_], cycle.targets[tq, b_]
    fidx = -np.ones(cycle.planted.shape, dtype=np.intp)
    fidx[cycle.planted] = np.arange(cycle.n_force)
    P = tq.size
    con = np.zeros((pa.shape[1], P, CONTACT_ROWS))
    con[:, :, 0] = pa[0, :, :, up] + (cs / ks) * pa[1, :, :, up]
    con[:, :, 1] = pb[0, :, :, up] + (cs / ks) * pb[1, :, :, up]
    con[0, :, 0] += forces[tq, a_, up] / ks - Ta[:, up]
    con[0, :, 1] += forces[tq, b_, up] / ks - Tb[:, up]
    mid = 0.5 * (pa[0] + pb[0])
    for r, ax in enumerate(ground):
        con[:, :, 2 + r] = mid[:, :, ax]
        con[0, :, 2 + r] -= 0.5 * (Ta[:, ax] + Tb[:, ax])
    across = Tb - Ta
    across[:, up] = 0.0
    perp = np.zeros_like(across)
    perp[:, ground[0]] = -across[:, ground[1]]
    perp[:, ground[1]] = across[:, ground[0]]
    perp /= np.maximum(np.linalg.norm(perp, axis=1, keepdims=True), 1e-12)
    con[:, :, 4] = np.einsum("kpi,pi->kp", pb[0] - pa[0], perp)
    con /= CONTACT_SCALE_M
    rows = np.concatenate([np.arange(P) * CONTACT_ROWS, np.arange(P) * CONTACT_ROWS + 1])
    fcols = np.concatenate([3 * fidx[tq, a_] + up, 3 * fidx[tq, b_] + up])
    coef = np.full(2 * P, 1.0 / ks / CONTACT_SCALE_M)
    return con, tq, (rows, fcols, coef)


def spring_step(dev: Array) -> tuple[Array, Array, Array]:
    """The blend ``s`` between a spring's two stiffnesses at deviation ``dev`` and its
    first and second derivatives in ``dev``: the quintic smooth step over ``|dev| <=
    SPRING_BLEND``, C2, so the spring's slope (:func:`spring_sides`) is C1 and the
    Jacobians built on it are continuous (with the cubic step, the slope's derivative
    jumps at the blend's edges; the stationarity fit of learning stalled on them, a
    sample's deviation pinned at an edge)."""
    t = np.clip((dev + SPRING_BLEND) / (2 * SPRING_BLEND), 0.0, 1.0)
    w = 2 * SPRING_BLEND
    return (t ** 3 * (10 - 15 * t + 6 * t * t), 30 * (t * (1 - t)) ** 2 / w,
            60 * t * (1 - t) * (1 - 2 * t) / w ** 2)


def spring_sides(theta: Theta, dev: Array) -> tuple[Array, Array, Array]:
    """How much of each side's stiffness acts at deviation ``dev = r - r0`` (N, D):
    weights ``(1 - s, s)`` with ``s`` the smooth step of :func:`spring_step` (the
    paper's two stiffnesses meet in a kink, which no Newton-type solver can cross), and
    the spring's slope ``d tau / d dev``."""
    high, slope_s, _ = spring_step(dev)
    kl, kh = theta.stiffness_low, theta.stiffness_high
    slope = kl * (1 - high) + kh * high + (kh - kl) * dev * slope_s
    return 1 - high, high, slope


def passive(cycle: Cycle, theta: Theta, coords: Array) -> tuple[Array, Array, Array]:
    """Minus the passive generalized forces, ``k(r)(r - r0) + c r'`` (N, D), and its
    derivatives with respect to ``r`` and ``r'`` (``k`` blends the two stiffnesses,
    :func:`spring_sides`)."""
    r = coords[0, :, 6:]
    rd = coords[1, :, 6:]
    dev = r - theta.rest_angle
    low, high, slope = spring_sides(theta, dev)
    value = (theta.stiffness_low * low + theta.stiffness_high * high) * dev \
        + theta.damping * rd
    return value, slope, np.broadcast_to(theta.damping, r.shape)


def evaluate(cycle: Cycle, theta: Theta, z: Array, *, jacobian: bool = True) -> Evaluation:
    """Effort, muscle torques and constraint residuals at ``z`` (see module docstring)."""
    body = cycle.body
    coef, forces = cycle.split(z)
    values = cycle.coords(coef)
    # without Jacobians the jets carry no tangents (K = 0)
    seeds = _seeds(cycle, values) if jacobian else None
    jet = values[:, None] if seeds is None else seeds[0]
    ps = run_pass(body, jet, forces)
    coords = jet[:, 0]
    p_val, k, c = passive(cycle, theta, coords)
    Qd = ps.Q.copy()
    Qd[0] += p_val
    if jacobian:
        Qd[1:] += k * jet[0, 1:, :, 6:] + c * jet[1, 1:, :, 6:]
    N, D = Qd.shape[1:]
    WL = body.torque_scale
    alpha = theta.muscle_weight
    Q = Qd[0]
    effort = float(np.sum(alpha * (Q / WL) ** 2) / N)
    # equality constraints: root residual, contact positions
    unit = cycle.force_unit
    res_scale = np.array([1.0 / unit] * 3 + [1.0 / (unit * body.leg_length)] * 3)
    res = ps.residual * res_scale
    ts, cs = cycle.force_index
    con, tq, fcoup = contact_rows(cycle, ps, forces)
    eq = np.concatenate([res[0].ravel(), con[0].ravel()])
    JQ = Jeq = None
    if seeds is not None:
        _, idx, colour = seeds
        n_c = body.n_coords
        ncv = cycle.n_coef_vars
        nf = cycle.n_force
        JQx = _jacobian(Qd, idx, colour, n_c, ncv)
        JRx = _jacobian(res, idx, colour, n_c, ncv)
        # contacts: CONTACT_ROWS rows per planted (sample, pair), on the sample's supports
        P = tq.size
        R = CONTACT_ROWS
        if P:
            kk = colour[tq][:, :, None] * n_c + np.arange(n_c)  # (P, 4, n_c)
            vals = con[1:][kk, np.arange(P)[:, None, None]]      # (P, 4, n_c, R)
            rows = np.arange(P)[:, None, None, None] * R + np.arange(R)
            cols = idx[tq][:, :, None, None] * n_c + np.arange(n_c)[:, None]
            rows, cols = np.broadcast_arrays(rows, cols)
            keep = vals != 0
            JCx = sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(R * P, ncv))
        else:
            JCx = sp.csr_matrix((0, ncv))
        JQf_d, JRf_d = force_jacobians(body, ps)
        # force columns: variable v = (ts[v], cs[v]) scaled by unit
        fcols = np.arange(3 * nf).reshape(nf, 3)
        JQf = sp.csr_matrix((
            (JQf_d[ts, :, cs, :] * unit).transpose(1, 0, 2).ravel(),
            (np.repeat((ts[None, :] * D + np.arange(D)[:, None])[:, :, None], 3, 2).ravel(),
             np.broadcast_to(fcols[None], (D, nf, 3)).ravel())), shape=(N * D, 3 * nf))
        JRf_s = JRf_d[ts, :, cs, :] * unit * res_scale[None, :, None]       # (nf, 6, 3)
        JRf = sp.csr_matrix((
            JRf_s.transpose(1, 0, 2).ravel(),
            (np.repeat((ts[None, :] * 6 + np.arange(6)[:, None])[:, :, None], 3, 2).ravel(),
             np.broadcast_to(fcols[None], (6, nf, 3)).ravel())), shape=(N * 6, 3 * nf))
        JCf = sp.csr_matrix((fcoup[2] * unit, (fcoup[0], fcoup[1])),
                            shape=(CONTACT_ROWS * P, 3 * nf))
        JQ = sp.hstack([JQx, JQf], format="csr")
        Jeq = sp.vstack([sp.hstack([JRx, JRf]), sp.hstack([JCx, JCf])], format="csr")
    return Evaluation(Q, effort, eq, JQ, Jeq, ps, coords)


def effort_weights(cycle: Cycle, theta: Theta) -> Array:
    """``w (N D,)`` with ``E = 1/2 sum_i w_i Q_i^2`` over the muscle torques in
    :class:`Evaluation`'s order, so ``grad E = J_Q' (w Q)`` and Gauss-Newton's
    Hessian is ``J_Q' diag(w) J_Q``."""
    N = cycle.n_samples
    per_dof = theta.muscle_weight / cycle.body.torque_scale ** 2
    return np.repeat(per_dof[None, :], N, 0).ravel() * (2.0 / N)


def friction_rows(cycle: Cycle) -> tuple[sp.csr_matrix, Array]:
    """Rows ``G`` of the linearized cone, ``G phi >= 0`` on the force variables."""
    up = cycle.body.up
    ground = [a for a in range(3) if a != up]
    nf = cycle.n_force
    mu = cycle.friction
    rows, cols, vals = [], [], []
    r = 0
    for v in range(nf):
        base = 3 * v
        rows.append(r)
        cols.append(base + up)
        vals.append(1.0)
        r += 1
        for a in ground:
            for sgn in (1.0, -1.0):
                rows += [r, r]
                cols += [base + up, base + a]
                vals += [mu, sgn]
                r += 1
    return sp.csr_matrix((vals, (rows, cols)), shape=(r, 3 * nf)), np.zeros(r)


@dataclass(frozen=True, eq=False)
class ForwardResult:
    """``z`` the solution, its ``evaluation``, and how the solve went."""

    z: Array
    evaluation: Evaluation
    converged: bool
    iterations: int
    history: tuple[dict, ...]
    status: str


class _MinNorm:
    """``d = -J' (J J')^-1 c``, the smallest ``d`` with ``c + J d = 0``, with ``J J'``
    factored once (a tiny ridge keeps it definite where rows are dependent)."""

    def __init__(self, J: sp.csr_matrix, metric: Array | None = None):
        import scipy.sparse.linalg as spla
        # with a diagonal metric M the correction is the smallest in |d|_M:
        # d = -M^-1 J' (J M^-1 J')^-1 c
        self.Jw = J if metric is None else (J @ sp.diags(1.0 / metric)).tocsr()
        self.J = J
        JJ = (self.Jw @ J.T).tocsc()
        ridge = 1e-12 * max(float(JJ.diagonal().max(initial=0.0)), 1.0)
        self.lu = spla.splu((JJ + ridge * sp.identity(JJ.shape[0], format="csc")).tocsc())

    def correction(self, c: Array) -> Array:
        return -(self.Jw.T @ self.lu.solve(np.asarray(c, dtype=np.float64)))


def _restore(cycle: Cycle, theta: Theta, z: Array, Jeq: sp.csr_matrix | None,
             Cin: sp.csr_matrix, Gd: Array, tol: float, rounds: int,
             metric: Array | None = None) -> tuple[Array, Evaluation, bool]:
    """Move ``z`` back onto ``c(z) = 0`` by minimum-norm corrections (a QP: ``min |d|^2``
    with ``c + J d = 0`` and the friction pyramid). With ``Jeq`` given the Jacobian is
    held (a chord method, cheap: values only); else it is re-evaluated (Newton)."""
    n = z.size
    eye = sp.identity(n, format="csr")
    # inequality rows at (or within a hair of) their bound are held where they are
    active = (Cin @ z - Gd) <= ACTIVE_SLACK
    Ca = Cin[np.flatnonzero(active)]
    held = None if Jeq is None else _MinNorm(sp.vstack([Jeq, Ca], format="csr"), metric)
    for _ in range(rounds):
        ev = evaluate(cycle, theta, z, jacobian=Jeq is None)
        if float(np.abs(ev.eq).max(initial=0.0)) <= tol:
            return z, ev, True
        J = ev.jacobians()[1] if Jeq is None else Jeq
        # chord rounds: the minimum-norm correction by one factorization held across
        # them, the QP with the friction pyramid only when that correction would leave
        # it; Newton rounds (far from the constraints, as from a recorded cycle) take
        # the QP, whose pyramid keeps the forces pushing on the way
        d = None
        if held is not None:
            d = held.correction(np.concatenate([ev.eq, np.zeros(Ca.shape[0])]))
        if d is None or float((Cin @ (z + d) - Gd).min(initial=0.0)) < -tol:
            qp = solve_qp(eye, np.zeros(n), J, -ev.eq, Cin, Gd - Cin @ z)
            if not qp.converged:
                return z, ev, False
            d = qp.x
        if Jeq is None:
            # Newton rounds from far away (a recorded cycle) overshoot: the step is
            # halved until the violation falls (the pyramid holds on every fraction)
            norm0 = float(np.linalg.norm(ev.eq))
            for _ in range(RESTORE_HALVINGS):
                trial = evaluate(cycle, theta, z + d, jacobian=False)
                if float(np.linalg.norm(trial.eq)) < norm0:
                    break
                d = 0.5 * d
        z = z + d
    ev = evaluate(cycle, theta, z, jacobian=False)
    return z, ev, float(np.abs(ev.eq).max(initial=0.0)) <= tol


def onto_constraints(cycle: Cycle, theta: Theta, z: Array, constraint_tol: float = 1e-9,
                     ) -> tuple[Array, Evaluation, bool]:
    """Where :func:`solve_forward` starts from ``z``: vertical forces clipped at zero,
    then moved onto the equality constraints to ``constraint_tol`` by minimum-norm
    Newton steps. Returns ``(z, evaluation, feasible)``."""
    G, Gd = friction_rows(cycle)
    Cin = sp.hstack([sp.csr_matrix((G.shape[0], cycle.n_coef_vars)), G], format="csr")
    z = np.asarray(z, dtype=np.float64).copy()
    zf = z[cycle.n_coef_vars:].reshape(-1, 3)
    zf[:, cycle.body.up] = np.maximum(zf[:, cycle.body.up], 0.0)
    return _restore(cycle, theta, z, None, Cin, Gd, constraint_tol, RESTORE_NEWTON)


def solve_forward(cycle: Cycle, theta: Theta, z0: Array, *, max_iter: int = 60,
                  tol: float = 1e-9, constraint_tol: float = 1e-9,
                  track: tuple[Array, float] | None = None,
                  curvature: str = DEFAULT_CURVATURE,
                  ) -> ForwardResult:
    """``argmin_z E(z; theta)`` subject to the cycle's constraints, from ``z0``.

    A feasible sequential QP: ``z0`` is first moved onto the constraints (Newton steps
    of minimum norm). Each iteration solves the Gauss-Newton model of the effort with a
    Levenberg-Marquardt ridge under the linearized constraints and the friction pyramid
    (:func:`~mocapcli.ops.spacetime.qp.solve_qp`), then restores the constraints at the
    trial point by minimum-norm corrections with the Jacobian held (the step's error in
    ``c`` is second order, so a few cheap corrections take it below ``constraint_tol``);
    the step is taken when the effort falls by a fair fraction of the model's
    prediction (the iterates stay feasible, so the effort is the merit function: no
    Maratos effect), and the ridge shrinks after good steps and grows after bad ones.

    Parameters
    ----------
    cycle : Cycle
    theta : Theta
    z0 : (n_vars,) ndarray
    max_iter : int
        Iterations (each one Jacobian pass and one QP, plus cheap corrections).
    tol : float
        Converged when a step lowers the objective by less than this (relative).
    constraint_tol : float
        Largest scaled equality residual of a feasible iterate.
    track : (z_ref, weight), optional
        Add ``weight |coef - coef_ref|^2 / N`` to the objective (the projection of a
        recorded cycle onto the constraints, :mod:`.cycle`).
    curvature : {"secant", "exact", "gauss-newton"}
        What the model adds to Gauss-Newton's ``J_Q' W J_Q``: a structured secant
        estimate of the rest of the Lagrangian's Hessian (:func:`_secant_update`), or
        the rest itself (:func:`.hessian.second_order_part`, made convex by
        :func:`convexify`; ~5 s an iteration on the reduced sample walk against ~1.5 s,
        docs/physics-style.md), or nothing.
    """
    nv = cycle.n_vars
    ncv = cycle.n_coef_vars
    N = cycle.n_samples
    G, Gd = friction_rows(cycle)
    Cin = sp.hstack([sp.csr_matrix((G.shape[0], ncv)), G], format="csr")
    wq = effort_weights(cycle, theta)
    track_d = np.zeros(nv)
    if track is not None:
        track_d[:ncv] = 2.0 * track[1] / N

    def objective(ev: Evaluation, zz: Array) -> float:
        extra = 0.0 if track is None else 0.5 * float(track_d @ (zz - track[0]) ** 2)
        return ev.effort + extra

    z, ev, ok = onto_constraints(cycle, theta, z0, constraint_tol)
    history: list[dict[str, float | str]] = [
        {"iteration": 0, "effort": ev.effort,
         "violation": float(np.abs(ev.eq).max(initial=0.0))}]
    if not ok:
        return ForwardResult(z, evaluate(cycle, theta, z), False, 0, tuple(history),
                             "the constraints could not be met (infeasible footprints?)")
    ev = evaluate(cycle, theta, z)
    phi = objective(ev, z)
    converged = False
    status = "iteration limit"
    lm = None
    it = 0
    if curvature not in CURVATURES:
        raise ValueError(f"curvature must be one of {', '.join(CURVATURES)}, not {curvature!r}")
    secant = np.zeros((nv, nv)) if curvature == "secant" else None
    multipliers: Array | None = None
    exact_model: sp.csr_matrix | None = None
    for it in range(1, max_iter + 1):
        JQ, Jc = ev.jacobians()
        H = (JQ.T @ sp.diags(wq) @ JQ).tocsr()
        g = JQ.T @ (wq * ev.Q.ravel())
        # the ridge's and the corrections' metric: the model's own diagonal (with the
        # exact curvature, Gauss-Newton's: the convexified model holds a stand-in of the
        # largest curvature across the constraints, which would damp every step)
        diagonal = H.diagonal()
        if secant is not None:
            H = sp.csr_matrix(H.toarray() + secant)
            diagonal = H.diagonal()
        elif curvature == "exact":
            from mocapcli.ops.physstyle.hessian import second_order_part
            if exact_model is None:
                # (held while z is: a rejected step changes only the ridge)
                if multipliers is None:
                    multipliers = _least_squares_multipliers(g, Jc)
                S = second_order_part(cycle, theta, z,
                                      (wq * ev.Q.ravel()).reshape(ev.Q.shape), multipliers)
                exact_model = sp.csr_matrix(convexify(H.toarray() + S, Jc))
            H = exact_model
        if track is not None:
            H = H + sp.diags(track_d)
            g = g + track_d * (z - track[0])
            diagonal = diagonal + track_d
        scale = float(diagonal.max())
        if lm is None:
            lm = LM_INITIAL
        # Marquardt's ridge, relative to each variable's own curvature (the effort
        # weighs a toe's torque like a hip's, so the diagonal spans decades)
        ridge = lm * np.maximum(diagonal, DIAG_FLOOR * scale)
        ridge[ncv:] += FORCE_RIDGE * scale
        qp = solve_qp(H + sp.diags(ridge), g, Jc, -ev.eq, Cin, Gd - Cin @ z)
        if not qp.converged:
            lm *= LM_GROW
            history.append({"iteration": it, "effort": ev.effort, "status": qp.status})
            if lm > LM_CEILING:
                status = f"step subproblem failed: {qp.status}"
                break
            continue
        dz = qp.x
        # corrections measured in the step's own metric (the diagonal of the model's
        # Hessian): an identity metric dumps them into the cheap force variables,
        # undoing the step's force distribution
        metric = diagonal + ridge
        # with the exact curvature the model is right and a failed step is a long
        # one: it is shortened along the same direction (no new Hessian or QP) before
        # the ridge grows
        fractions = BACKTRACK_FRACTIONS if curvature == "exact" else (1.0,)
        for fraction in fractions:
            step_dz = fraction * dz
            pred = -float(g @ step_dz + 0.5 * step_dz @ (H @ step_dz))
            zt, evt, ok = _restore(cycle, theta, z + step_dz, Jc, Cin, Gd, constraint_tol,
                                   RESTORE_CHORD, metric)
            if not ok and pred > 0:
                # a long step: Newton corrections (fresh Jacobians) may still bring it
                # back
                zt, evt, ok = _restore(cycle, theta, zt, None, Cin, Gd, constraint_tol,
                                       RESTORE_FALLBACK, metric)
            phit = objective(evt, zt) if ok else np.inf
            gain = (phi - phit) / pred if pred > 0 else (1.0 if phit <= phi else -1.0)
            if ok and gain > ARMIJO:
                break
        if not (ok and gain > ARMIJO):
            lm *= LM_GROW
            history.append({"iteration": it, "effort": ev.effort, "step": 0.0,
                            "restored": bool(ok), "gain": float(gain), "lm": lm})
            if lm > LM_CEILING:
                status = "no descent"
                converged = pred <= tol * max(abs(phi), 1e-300)
                break
            continue
        decrease = phi - phit
        step = zt - z
        z = zt
        ev_old = ev
        ev = evaluate(cycle, theta, z)
        if secant is not None:
            secant = _secant_update(secant, step, ev_old, ev, wq, qp.y)
        multipliers = qp.y
        exact_model = None
        phi = objective(ev, z)
        lm = max(lm * (LM_SHRINK if gain > 0.75 else 1.0), LM_FLOOR)
        history.append({"iteration": it, "effort": ev.effort,
                        "violation": float(np.abs(ev.eq).max(initial=0.0)),
                        "dz": float(np.abs(dz).max(initial=0.0)),
                        "lm": lm, "gain": gain})
        if decrease <= tol * max(abs(phi), 1e-300):
            converged = True
            status = "converged"
            break
    return ForwardResult(z, ev, converged, it, tuple(history), status)


def _least_squares_multipliers(g: Array, Jc: sp.csr_matrix) -> Array:
    """The equality rows' multipliers that best meet ``g = Jc' y`` (before the first
    QP has given any)."""
    return np.linalg.lstsq(Jc.T.toarray(), g, rcond=None)[0]


def convexify(H: Array, Jc: sp.csr_matrix) -> Array:
    """A positive definite model with ``H``'s step along the constraints where ``H`` is
    positive along them.

    In an orthonormal basis ``[Z R]`` (``Z`` spanning the null space of ``Jc``, ``R``
    its row space) a step from a feasible point lies in ``Z`` (``Jc d = -c`` with ``c``
    at the solver's tolerance), so only ``Z'HZ`` shapes it. That block has its negative
    eigenvalues mirrored (``|lambda|``, at least :data:`CONVEX_FLOOR` of the largest
    curvature: a saddle's direction keeps the size of its curvature, so the step along
    it is not long); across the constraints the model is the largest curvature times
    the identity. Keeping ``H``'s cross block instead would need the Schur complement
    across, which the floor makes ill-conditioned (the QP then failed)."""
    J = Jc.toarray()
    _, sv, Vt = np.linalg.svd(J, full_matrices=True)
    rank = int(np.sum(sv > 1e-12 * (sv[0] if sv.size else 1.0)))
    R, Z = Vt[:rank].T, Vt[rank:].T
    scale = float(np.abs(np.diag(H)).max(initial=0.0)) or 1.0
    lam, W = np.linalg.eigh(Z.T @ H @ Z)
    lam = np.maximum(np.abs(lam), CONVEX_FLOOR * scale)
    ZW = Z @ W
    out = (ZW * lam) @ ZW.T + scale * (R @ R.T)
    return 0.5 * (out + out.T)


def _secant_update(A: Array, s: Array, old: Evaluation, new: Evaluation, wq: Array,
                   multipliers: Array) -> Array:
    """Structured secant update (Dennis, Gay & Welsch 1981) of the second-order part of
    the Lagrangian's Hessian that Gauss-Newton leaves out, ``sum (W Q)_i grad^2 Q_i +
    sum lambda_k grad^2 c_k``: its change along the step ``s`` is measured by the
    Jacobians' change, ``y = (J_Q+ - J_Q)' W Q+ + (J_c+ - J_c)' lambda``, and folded in
    by a damped BFGS update (Powell), which keeps it positive semidefinite."""
    r = wq * new.Q.ravel()
    new_JQ, new_Jeq = new.jacobians()
    old_JQ, old_Jeq = old.jacobians()
    # the QP's Lagrangian is E - y'c (solve_qp: H x + g - A'y - C'z = 0)
    y = (new_JQ.T @ r - old_JQ.T @ r) - (new_Jeq.T @ multipliers - old_Jeq.T @ multipliers)
    As = A @ s
    sAs = float(s @ As)
    sy = float(s @ y)
    if sAs > 0:
        if sy < 0.2 * sAs:
            t = 0.8 * sAs / (sAs - sy)
            y = t * y + (1 - t) * As
            sy = float(s @ y)
        A = A - np.outer(As, As) / sAs
    if sy > 1e-12 * float(s @ s) ** 0.5 * float(y @ y) ** 0.5:
        A = A + np.outer(y, y) / sy
    return A


def force_only_effort(cycle: Cycle, theta: Theta, z: Array) -> tuple[float, Array]:
    """``min_f E(X, f; theta)`` with the kinematics of ``z`` held (a QP in the forces,
    exact: the torques are linear in them) and the residual constraint as equalities
    (least squares where they cannot all hold). Returns the effort and ``z`` with the
    optimal forces."""
    ncv = cycle.n_coef_vars
    ev = evaluate(cycle, theta, z)
    JQ, Jeq = ev.jacobians()
    JQf = JQ[:, ncv:]
    Wq = sp.diags(effort_weights(cycle, theta))
    H = (JQf.T @ Wq @ JQf).tocsr()
    g = JQf.T @ (Wq @ ev.Q.ravel())
    # the rows the forces enter: the root residual, and the shoe rows (a planted
    # point's sinking is its vertical force over the shoe stiffness, so the kinematics
    # fix those forces; leaving the rows out would price X_T with forces it cannot have)
    Jf = Jeq[:, ncv:].tocsr()
    rows = np.flatnonzero(np.diff(Jf.indptr) > 0)
    Jr = Jf[rows]
    G, Gd = friction_rows(cycle)
    zf = z[ncv:]
    scale = float(H.diagonal().max()) if H.shape[0] else 1.0
    qp = solve_qp(H + sp.diags(np.full(H.shape[0], FORCE_RIDGE * scale)), g, Jr,
                  -ev.eq[rows], G, Gd - G @ zf)
    out = z.copy()
    out[ncv:] = zf + qp.x
    return evaluate(cycle, theta, out, jacobian=False).effort, out


def with_theta_shoe(cycle: Cycle, stiffness: float | None, damping: float | None) -> Cycle:
    return replace(cycle, shoe_stiffness=stiffness or cycle.shoe_stiffness,
                   shoe_damping=cycle.shoe_damping if damping is None else damping)
