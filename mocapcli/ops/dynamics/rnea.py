"""Full-body recursive Newton-Euler inverse dynamics, batched over frames.

The body is a tree of rigid links (:mod:`.model`): a free-floating root (six degrees of
freedom) and a ball joint (three) at every other joint. Given each joint's unit
quaternion ``q`` and its derivatives, the root's position and its derivatives and
gravity ``g``, the two passes of the recursive Newton-Euler algorithm (Luh, Walker &
Paul 1980; Featherstone 2008, ch. 5) give the wrench every joint transmits:

* outward (parents before children), kinematics: with ``R_j`` the link's world rotation,
  ``r_j = R_parent o_j`` its offset from the parent in world axes and ``w_rel``,
  ``a_rel`` its rotation rates relative to the parent (:func:`.derivatives.relative_rates`,
  turned to world axes)::

      w_j = w_p + w_rel          dw_j = dw_p + a_rel + w_p x w_rel
      x_j = x_p + r_j            v_j = v_p + w_p x r_j
      a_j = a_p + dw_p x r_j + w_p x (w_p x r_j)

  (a joint whose offset moves, a translation channel below the root, adds its rate
  ``R_p o'`` to ``v_j`` and ``2 w_p x R_p o' + R_p o''`` to ``a_j``);

* at each link, the force and the moment about its origin that its motion needs:
  ``f = m (a_c - g)``, ``n = I dw + w x I w + c x f`` (``c`` the centre of mass from
  the origin, ``I`` the inertia about it in world axes);
* inward (children before parents), the joint's wrench: ``F_j = f_j - f_ext,j + sum F_k``
  and ``N_j = n_j - n_ext,j + sum (N_k + (x_k - x_j) x F_k)`` over its children ``k``.

``N_j`` is the torque the parent applies to link ``j`` at the joint, here reported in
the joint's own frame (the child link's axes, ``R_j^T N_j``: the frame of the BVH
joint, and the frame of a spherical joint's torque in pinocchio). At the root, ``F_0``
and ``N_0`` are the *residual*: the wrench that would have to act on the pelvis from
nowhere; with the ground reaction among the external forces it is the measure of how
far the motion is from obeying Newton. Everything is in world axes, metres, kilograms
and seconds; every step is vectorized over frames, the loop is over joints.

Featherstone, R. (2008). Rigid Body Dynamics Algorithms. Springer.
Luh, J. Y. S., Walker, M. W., Paul, R. P. C. (1980). On-line computational scheme for
mechanical manipulators. J. Dyn. Sys., Meas., Control 102(2), 69-76.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.ops.dynamics.model import BodyModel

__all__ = ["LinkMotion", "link_motion", "joint_wrenches", "Wrenches"]


@dataclass(frozen=True, eq=False)
class LinkMotion:
    """World kinematics of every link over the frames (arrays (T, J, ...)), and the
    wrench each link's own motion needs (before external forces).

    ``rotation`` (T, J, 4) world quaternions; ``position``, ``velocity``,
    ``acceleration`` of the link origins; ``omega``, ``alpha`` world angular velocity
    and acceleration; ``omega_relative`` (T, J, 3) the rate relative to the parent in
    the link's own frame (the joint's velocity); ``com``, ``com_velocity`` the link's
    centre of mass; ``spin`` its angular momentum about its centre (``I w``);
    ``force``, ``moment`` ``f`` and ``n`` of the module docstring (moment about the
    origin). World axes, SI units.
    """

    model: BodyModel
    rotation: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    omega: NDArray[np.float64]
    alpha: NDArray[np.float64]
    omega_relative: NDArray[np.float64]
    com: NDArray[np.float64]
    com_velocity: NDArray[np.float64]
    spin: NDArray[np.float64]
    force: NDArray[np.float64]
    moment: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Wrenches:
    """Joint wrenches: ``force``, ``moment`` (T, J, 3) in world axes (moment about the
    joint), and ``torque`` (T, J, 3), the moment in the joint's own frame. Row 0 of
    each is the root's residual."""

    force: NDArray[np.float64]
    moment: NDArray[np.float64]
    torque: NDArray[np.float64]

    @property
    def residual_force(self) -> NDArray[np.float64]:
        """(T, 3) force on the root from nowhere, world axes, N."""
        return self.force[:, 0]

    @property
    def residual_moment(self) -> NDArray[np.float64]:
        """(T, 3) moment about the root joint from nowhere, world axes, N m."""
        return self.moment[:, 0]


# The passes run on component-major copies, (C, J, T) (as core.kinematics's forward
# does): every step is then a few operations on contiguous rows of frames, several times
# faster than strided (T, J, 3) slices on long clips.

def _xr(a: NDArray, b: NDArray) -> NDArray:
    """Cross product of component-major vectors (3, ...)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.subtract(a[1] * b[2], a[2] * b[1], out=out[0])
    np.subtract(a[2] * b[0], a[0] * b[2], out=out[1])
    np.subtract(a[0] * b[1], a[1] * b[0], out=out[2])
    return out


def _rot(q: NDArray, v: NDArray) -> NDArray:
    """Rotate component-major vectors (3, ...) by unit quaternions (4, ...)."""
    u = q[1:]
    t = _xr(u, v)
    t *= 2.0
    out = _xr(u, t)
    out += v
    out += q[0] * t
    return out


def _conj(q: NDArray) -> NDArray:
    """Conjugate of component-major quaternions (4, ...)."""
    out = -q
    out[0] = q[0]
    return out


def _qmul(a: NDArray, b: NDArray) -> NDArray:
    """Product of component-major quaternions (4, ...)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def _major(x: NDArray) -> NDArray:
    """(T, J, C) -> contiguous (C, J, T)."""
    return np.ascontiguousarray(np.transpose(x, (2, 1, 0)))


def _minor(x: NDArray) -> NDArray:
    """(C, J, T) -> (T, J, C) (a view)."""
    return np.transpose(x, (2, 1, 0))


def link_motion(model: BodyModel, translation: ArrayLike, translation_rate: ArrayLike,
                translation_acceleration: ArrayLike, rotation: ArrayLike,
                rotation_rate: ArrayLike, rotation_acceleration: ArrayLike,
                gravity: ArrayLike) -> LinkMotion:
    """The outward pass: world kinematics of every link and the wrench its motion needs.

    Parameters
    ----------
    model : BodyModel
    translation, translation_rate, translation_acceleration : (T, J, 3) array_like
        Each joint's origin in its parent's frame (the root's: its world position), m,
        and its derivatives: zero for a bone, non-zero for translation channels (a
        sliding joint, e.g. a BVH whose pelvis moves under a static root).
    rotation, rotation_rate, rotation_acceleration : (T, J, 4) array_like
        Local unit quaternions (the root's is its world rotation) and their first and
        second time derivatives.
    gravity : (3,) array_like
        Gravitational acceleration, m/s^2 (e.g. ``(0, -9.81, 0)`` for Y up).

    Returns
    -------
    LinkMotion
    """
    q = np.asarray(rotation, dtype=np.float64)
    T, J = q.shape[:2]
    g = np.asarray(gravity, dtype=np.float64)
    parents = model.parents
    o, do, ddo = (_major(np.broadcast_to(np.asarray(y, dtype=np.float64), (T, J, 3)))
                  for y in (translation, translation_rate, translation_acceleration))
    qm = _major(q)
    conj = _conj(qm)
    # rates relative to the parent, in the joint's frame (derivatives.relative_rates)
    w_rel = 2.0 * _qmul(conj, _major(np.asarray(rotation_rate, dtype=np.float64)))[1:]
    a_rel = 2.0 * _qmul(conj, _major(np.asarray(rotation_acceleration, dtype=np.float64)))[1:]
    # joints whose offset moves (translation channels below the root); the rest are bones
    sliding = np.any(do != 0, axis=(0, 2)) | np.any(ddo != 0, axis=(0, 2))
    R = np.empty((4, J, T))
    x = np.empty((3, J, T))
    v = np.empty((3, J, T))
    a = np.empty((3, J, T))
    w = np.empty((3, J, T))
    dw = np.empty((3, J, T))
    R[:, 0] = qm[:, 0]
    x[:, 0], v[:, 0], a[:, 0] = o[:, 0], do[:, 0], ddo[:, 0]
    w[:, 0] = _rot(qm[:, 0], w_rel[:, 0])
    dw[:, 0] = _rot(qm[:, 0], a_rel[:, 0])
    for j in range(1, J):
        p = parents[j]
        Rp, wp, dwp = R[:, p], w[:, p], dw[:, p]
        Rj = R[:, j] = _qmul(Rp, qm[:, j])
        wr = _rot(Rj, w_rel[:, j])
        w[:, j] = wp + wr
        dw[:, j] = dwp + _rot(Rj, a_rel[:, j]) + _xr(wp, wr)
        r = _rot(Rp, o[:, j])
        wxr = _xr(wp, r)
        x[:, j] = x[:, p] + r
        v[:, j] = v[:, p] + wxr
        a[:, j] = a[:, p] + _xr(dwp, r) + _xr(wp, wxr)
        if sliding[j]:
            # the offset's own rate, seen from the turning parent (Coriolis)
            dr = _rot(Rp, do[:, j])
            v[:, j] += dr
            a[:, j] += 2.0 * _xr(wp, dr) + _rot(Rp, ddo[:, j])
    # Every link's own needs at once (no recursion in them): vectorized over links too.
    c = _rot(R, model.com.T[:, :, None])
    wxc = _xr(w, c)
    com = x + c
    com_velocity = v + wxc
    com_acceleration = a + _xr(dw, c) + _xr(w, wxc)
    Rc = _conj(R)
    w_local = _rot(Rc, w)
    dw_local = _rot(Rc, dw)
    Iw = np.einsum("jab,bjt->ajt", model.inertia, w_local)
    Idw = np.einsum("jab,bjt->ajt", model.inertia, dw_local)
    spin = _rot(R, Iw)
    f = model.mass[None, :, None] * (com_acceleration - g[:, None, None])
    n = _rot(R, Idw + _xr(w_local, Iw)) + _xr(c, f)
    R, x, v, a, w, dw, w_rel, com, com_velocity, spin, f, n = (
        _minor(y) for y in (R, x, v, a, w, dw, w_rel, com, com_velocity, spin, f, n))
    return LinkMotion(model, R, x, v, a, w, dw, w_rel, com, com_velocity, spin, f, n)


def joint_wrenches(links: LinkMotion,
                   external: Mapping[int, tuple[ArrayLike, ArrayLike]] | None = None,
                   ) -> Wrenches:
    """The inward pass: the wrench every joint transmits, and the root's residual.

    Parameters
    ----------
    links : LinkMotion
        From :func:`link_motion`.
    external : mapping, optional
        Link index -> ``(force (T, 3), moment (T, 3))``: external forces on that link
        (world axes, N) and their moment about the link's origin (N m), e.g. the ground
        reaction on a foot.

    Returns
    -------
    Wrenches

    Examples
    --------
    A 2 kg point mass 1 m out along X on a pivot at the origin (the root held still),
    under gravity -Z: the pivot must carry its weight, 19.62 N up, and the moment
    ``c x f`` of that force, with ``c = (1, 0, 0)`` and ``f = (0, 0, 19.62)``:

    >>> from mocapcli.core import quat
    >>> from mocapcli.core.skeleton import Skeleton
    >>> from mocapcli.ops.dynamics.model import body_model
    >>> from mocapcli.ops.dynamics.rnea import joint_wrenches, link_motion
    >>> rod = Skeleton(("pivot", "tip"), parents=[-1, 0], offsets=[[0, 0, 0], [1, 0, 0]],
    ...                channels=((), ()))
    >>> body = body_model(rod, 1.0, total_mass=2.0)
    >>> body.com[0] = [1.0, 0.0, 0.0]; body.inertia[:] = 0.0
    >>> zero3, zero4 = np.zeros((1, 2, 3)), np.zeros((1, 2, 4))
    >>> links = link_motion(body, rod.offsets[None], zero3, zero3, quat.identity((1, 2)),
    ...                     zero4, zero4, [0, 0, -9.81])
    >>> wrench = joint_wrenches(links)
    >>> print(np.round(wrench.residual_force[0], 6) + 0.0)
    [ 0.    0.   19.62]
    >>> print(np.round(wrench.residual_moment[0], 6) + 0.0)
    [  0.   -19.62   0.  ]
    """
    model = links.model
    parents = model.parents
    # copies: the inward pass accumulates in place, and _major of a LinkMotion array
    # (a view of a component-major array) would be that array itself
    F = _major(links.force).copy()
    N = _major(links.moment).copy()
    for j, (fe, ne) in (external or {}).items():
        F[:, j] -= np.asarray(fe, dtype=np.float64).T
        N[:, j] -= np.asarray(ne, dtype=np.float64).T
    x = _major(links.position)
    for j in range(model.n_links - 1, 0, -1):
        p = parents[j]
        F[:, p] += F[:, j]
        N[:, p] += N[:, j]
        N[:, p] += _xr(x[:, j] - x[:, p], F[:, j])
    torque = _rot(_conj(_major(links.rotation)), N)
    return Wrenches(_minor(F), _minor(N), _minor(torque))
