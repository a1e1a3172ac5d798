"""Whole-body momentum, joint power, mechanical work and the cost of transport.

* linear momentum ``P = sum m_j v_c,j``; angular momentum about the whole-body centre
  of mass ``L = sum (I_j w_j + m_j (c_j - C) x (v_c,j - V))`` over the links (spin plus
  orbit), kg m/s and kg m^2/s;
* the power of joint ``j`` is its torque times its angular velocity relative to its
  parent, both in the joint's frame: ``P_j = tau_j . w_rel,j`` (W). The root is not a
  joint: its residual does no work that a muscle could do;
* mechanical work: the time integral of the joints' positive power, and separately of
  their negative power (``work_J`` is the positive work, the work muscles must do;
  negative work is absorbed). Joint by joint, so one joint's absorption does not pay
  for another's production: Winter's (2009, ch. 6) "sum of joint work", which counts
  co-contraction-free muscle work better than the whole-body energy;
* cost of transport ``COT = W / (m g d)``, dimensionless, with ``d`` the horizontal
  path length of the centre of mass (Tucker 1975). A clip that goes nowhere (``d``
  below :data:`MIN_DISTANCE_M`) has none.

Tucker, V. A. (1975). The energetic cost of moving about. American Scientist 63(4),
413-419. Winter, D. A. (2009). Biomechanics and Motor Control of Human Movement, 4th ed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mocapcli.ops.dynamics.rnea import LinkMotion

__all__ = ["momentum", "joint_power", "work", "path_length", "cost_of_transport",
           "MIN_DISTANCE_M"]

#: Below this horizontal distance (m) a clip has no cost of transport (a jump in place).
MIN_DISTANCE_M = 0.5


def momentum(links: LinkMotion) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """``(com (T, 3), com_velocity (T, 3), P (T, 3), L (T, 3))`` of the whole body: its
    centre of mass, that point's velocity, linear momentum and angular momentum about
    it."""
    m = links.model.mass
    total = float(m.sum())
    P = np.einsum("j,tji->ti", m, links.com_velocity)
    C = np.einsum("j,tji->ti", m, links.com) / total
    V = P / total
    orbit = np.cross(links.com - C[:, None], links.com_velocity - V[:, None])
    L = links.spin.sum(axis=1) + np.einsum("j,tji->ti", m, orbit)
    return C, V, P, L


def joint_power(torque: ArrayLike, omega_relative: ArrayLike) -> NDArray[np.float64]:
    """(T, J) joint powers, W, from torques and relative angular velocities (T, J, 3)
    in the same frames (the root's column is zero)."""
    p = np.einsum("tji,tji->tj", np.asarray(torque), np.asarray(omega_relative))
    p[:, 0] = 0.0
    return p


def work(power: ArrayLike, frame_time: float) -> tuple[NDArray, NDArray]:
    """``(positive (J,), negative (J,))`` work of each joint, J: the trapezoidal time
    integral of its positive and its negative power (negative work is <= 0)."""
    p = np.asarray(power, dtype=np.float64)
    if p.shape[0] < 2:
        return np.zeros(p.shape[1:]), np.zeros(p.shape[1:])
    pos, neg = np.maximum(p, 0.0), np.minimum(p, 0.0)
    return (np.trapezoid(pos, dx=frame_time, axis=0), np.trapezoid(neg, dx=frame_time, axis=0))


def path_length(com: ArrayLike, up: int) -> float:
    """Horizontal path length (m) of a (T, 3) trajectory."""
    c = np.delete(np.asarray(com, dtype=np.float64), up, axis=1)
    return float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())


def cost_of_transport(work_j: float, mass: float, gravity: float, distance: float,
                      ) -> float | None:
    """``work / (m g d)``, or None when ``distance < MIN_DISTANCE_M``.

    Examples
    --------
    >>> from mocapcli.ops.dynamics.energetics import cost_of_transport
    >>> round(cost_of_transport(343.35, 70.0, 9.81, 10.0), 6)
    0.05
    >>> cost_of_transport(100.0, 70.0, 9.81, 0.1) is None
    True
    """
    if distance < MIN_DISTANCE_M:
        return None
    return float(work_j / (mass * gravity * distance))
