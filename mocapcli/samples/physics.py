"""Centre-of-mass physics: stance under a bounded friction ratio, and the root solve.

In the run and the jump, the root is solved (Newton, per frame; :func:`solve_root`) so
that the whole-body centre of mass of :func:`mocapcli.core.kinematics.mass_model`
follows a designed C2 curve: an exact parabola under gravity while both feet are off
the ground, and in stance one whose ground reaction ``M (c'' - g)`` pushes up (never
pulls) and leans no further from the vertical than a designed friction ratio, well
inside a friction cone of mu = 1. The jump's stance curves are :class:`Stance`; the
run's come from :class:`mocapcli.samples.run.Bounce`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.kinematics import centre_of_mass, forward
from mocapcli.core.skeleton import Skeleton
from mocapcli.samples.body import Leg, solve_pose
from mocapcli.samples.conventions import GRAVITY
from mocapcli.samples.curves import QUINTIC_BASIS


class Stance:
    """Centre of mass on ``[t0, t1]`` while the feet push, under a bounded friction ratio.

    Vertically, the C2 quintic between the end states (position, velocity and
    acceleration), which fixes the vertical ground force per unit mass
    ``f(t) = c_y'' + g`` (a cubic). Horizontally, the acceleration is that force times a
    polynomial ratio, ``c_h'' = r(t) f(t)``, with ``r`` fixed at either end if given and
    its remaining coefficients solved (a small linear system) so that the curve meets
    the end positions and velocities. The ground reaction ``M (c'' - g)`` is then
    ``M f (r, 1)``: where ``f >= 0`` it pushes, never pulls, and its friction ratio is
    ``|r|`` exactly, so designing ``r`` designs the friction demand; and where ``f``
    vanishes (take-off, touch-down) the horizontal force vanishes with it, so the joins
    with the ballistic flight stay C2.

    ``start`` and ``end`` are ``(position (3,), velocity (3,), vertical acceleration)``;
    ``ratio_start`` / ``ratio_end`` are ``(2,)`` (x, z) ratios or ``None`` (free).
    """

    def __init__(self, t0: float, t1: float, start, end, ratio_start=None, ratio_end=None):
        P = np.polynomial.polynomial
        self.t0, self.t1 = t0, t1
        h = self.h = t1 - t0
        (p0, v0, a0), (p1, v1, a1) = start, end
        p0, v0, p1, v1 = (np.asarray(x, dtype=np.float64) for x in (p0, v0, p1, v1))
        vertical = QUINTIC_BASIS.T @ np.array([p0[1], v0[1] * h, a0 * h * h, a1 * h * h,
                                               v1[1] * h, p1[1]])
        force = P.polyder(vertical, 2) / (h * h)
        force[0] -= GRAVITY[1]
        self.force = force  # per unit mass, in s = (t - t0) / h
        fixed = [(x, r) for x, r in ((0.0, ratio_start), (1.0, ratio_end)) if r is not None]
        n = 2 + len(fixed)
        pushed = [P.polymul(np.eye(n)[k], force) for k in range(n)]  # s^k f(s)
        system = np.array([[P.polyval(1.0, P.polyint(q)) * h for q in pushed],
                           [P.polyval(1.0, P.polyint(q, 2)) * h * h for q in pushed]]
                          + [[x ** k for k in range(n)] for x, _ in fixed])
        coef = np.zeros((len(vertical) + n + 1, 3))
        coef[:len(vertical), 1] = vertical
        self.ratio = np.zeros((n, 3))
        for axis, k in ((0, 0), (2, 1)):
            wanted = [v1[axis] - v0[axis], p1[axis] - p0[axis] - v0[axis] * h]
            wanted += [float(np.asarray(r)[k]) for _, r in fixed]
            r = np.linalg.solve(system, np.array(wanted))
            self.ratio[:, axis] = r
            path = P.polyint(P.polymul(r, force), 2) * h * h
            coef[:len(path), axis] = path
            coef[0, axis] += p0[axis]
            coef[1, axis] += v0[axis] * h
        self.coef = coef

    def __call__(self, t, nu: int = 0) -> NDArray[np.float64]:
        """Position (``nu = 0``) or its ``nu``-th time derivative ``(len(t), 3)``."""
        P = np.polynomial.polynomial
        s = (np.asarray(t, dtype=np.float64) - self.t0) / self.h
        c = P.polyder(self.coef, nu) / self.h ** nu if nu else self.coef
        return P.polyval(s, c).T

    def demand(self, n: int = 2001) -> tuple[float, float]:
        """Smallest vertical ground force per unit mass and largest friction ratio
        ``|F_h| / F_v`` over the segment (sampled densely)."""
        P = np.polynomial.polynomial
        s = np.linspace(0.0, 1.0, n)
        ratio = P.polyval(s, self.ratio[:, [0, 2]]).T
        return float(P.polyval(s, self.force).min()), float(np.linalg.norm(ratio, axis=-1).max())


def posed_com(skeleton: Skeleton, model, root_pos, root_rot, local: dict, legs: list[Leg]):
    """Centre of mass ``(T, 3)``, local rotations and leg extension ratios of the pose
    of :func:`mocapcli.samples.body.solve_pose` with its root at ``root_pos``."""
    rot, ratios = solve_pose(skeleton, root_pos, root_rot, local, legs)
    tr = np.broadcast_to(skeleton.offsets, rot.shape[:2] + (3,)).copy()
    tr[:, 0] = root_pos
    return centre_of_mass(forward(skeleton.parents, rot, tr)[1], model), rot, ratios


def solve_root(com_of, target, root_pos, name: str):
    """Root positions ``(T, 3)`` that put the centre of mass on ``target (T, 3)``.

    ``com_of(root_pos)`` poses the body on a root path and returns its centre of mass
    ``(T, 3)`` followed by anything else of that pose; the solve is Newton's, per frame,
    from ``root_pos``, with a finite-difference Jacobian (the legs are re-solved for every
    root, so the map is close to, but not exactly, a translation). Returns the root and
    the rest of ``com_of``'s answer for it.
    """
    step = 1e-4  # cm, for the finite-difference Jacobian (it only steers the iteration)
    for _ in range(50):
        g, *rest = com_of(root_pos)
        residual = g - target
        # Converged to machine precision, so the result does not depend on the path
        # the iteration took (and the written digits not on the platform).
        if np.abs(residual).max() < 1e-12:
            return (root_pos, *rest)
        jac = np.stack([(com_of(root_pos + step * e)[0] - g) / step for e in np.eye(3)],
                       axis=-1)
        root_pos = root_pos - np.linalg.solve(jac, residual[..., None])[..., 0]
    raise RuntimeError(f"{name}: the root solve did not converge")
