"""Pinocchio's RNEA on mocapcli's body model: the independent check of the torques
(tests/ops/test_dynamics.py) and the peer of benchmarks/bench_dynamics.py.

The model is built from the same skeleton, masses and inertias (:mod:`mocapcli.ops.
dynamics.model`): a free-flyer root and a spherical joint at every other joint, each
placed at its bone offset in its parent's frame (pinocchio's joint ``j + 1`` is
mocapcli's joint ``j``). It is fed the same q, q', q'' and external forces:

* q: the root's position and quaternion, then each joint's quaternion (pinocchio's
  quaternions are x, y, z, w; mocapcli's w first);
* v: the root's velocity in its own frame ``R^T p'`` and angular velocity ``R^T w``,
  then each joint's angular velocity relative to its parent in its own frame;
* a: the time derivative of v: ``R^T p'' - w_b x R^T p'`` and ``R^T dw`` for the root,
  each joint's relative angular acceleration in its own frame;
* fext: each link's external wrench in its own frame, about its origin.

Its output, the root's six numbers (force and moment in the root's frame) then three
per joint, is mocapcli's root residual and joint torques in the same frames.
"""

from __future__ import annotations

import numpy as np

from mocapcli.core import quat
from mocapcli.ops.dynamics.derivatives import relative_rates
from mocapcli.ops.dynamics.model import BodyModel


def pinocchio_model(body: BodyModel, gravity):
    """The pinocchio Model of ``body`` under ``gravity`` (3,)."""
    import pinocchio as pin

    model = pin.Model()
    for j in range(body.n_links):
        parent = 0 if j == 0 else int(body.parents[j]) + 1
        joint = pin.JointModelFreeFlyer() if j == 0 else pin.JointModelSpherical()
        placement = pin.SE3(np.eye(3), np.zeros(3) if j == 0 else body.offsets[j])
        jid = model.addJoint(parent, joint, placement, f"j{j}")
        model.appendBodyToJoint(jid, pin.Inertia(float(body.mass[j]), body.com[j].copy(),
                                                 body.inertia[j].copy()), pin.SE3.Identity())
    model.gravity = pin.Motion(np.asarray(gravity, dtype=np.float64), np.zeros(3))
    return model


def pinocchio_inputs(state: dict, frame: int):
    """(q, v, a) of one frame of a :meth:`Trajectory.at` state (bones only: no
    translation channel below the root)."""
    q, q1, q2 = (state[k][frame] for k in ("rotation", "rotation_rate",
                                            "rotation_acceleration"))
    w_rel, a_rel = relative_rates(q, q1, q2)
    root_q = q[0]
    p1 = state["translation_rate"][frame, 0]
    p2 = state["translation_acceleration"][frame, 0]
    v_lin = quat.mul_vec(quat.inv(root_q), p1)
    w_b = w_rel[0]
    a_lin = quat.mul_vec(quat.inv(root_q), p2) - np.cross(w_b, v_lin)
    xyzw = np.concatenate([q[:, 1:], q[:, :1]], axis=1)
    config = np.concatenate([state["translation"][frame, 0], xyzw.reshape(-1)])
    velocity = np.concatenate([v_lin, w_b, w_rel[1:].reshape(-1)])
    acceleration = np.concatenate([a_lin, a_rel[0], a_rel[1:].reshape(-1)])
    return config, velocity, acceleration


def pinocchio_external(links, external: dict, frame: int):
    """pinocchio's StdVec_Force for one frame: each link's external wrench (world force
    and moment about its origin, :func:`mocapcli.ops.dynamics.rnea.joint_wrenches`'s
    ``external``) in the link's own frame."""
    import pinocchio as pin

    forces = pin.StdVec_Force()
    forces.append(pin.Force.Zero())          # the universe
    for j in range(links.model.n_links):
        if j in external:
            R = links.rotation[frame, j]
            f = quat.mul_vec(quat.inv(R), np.asarray(external[j][0])[frame])
            n = quat.mul_vec(quat.inv(R), np.asarray(external[j][1])[frame])
            forces.append(pin.Force(f, n))
        else:
            forces.append(pin.Force.Zero())
    return forces


def mocapcli_generalized(wrench, links, frame: int) -> np.ndarray:
    """mocapcli's answer in pinocchio's layout: the root's force and moment in its own
    frame, then each joint's torque."""
    R = links.rotation[frame, 0]
    root = np.concatenate([quat.mul_vec(quat.inv(R), wrench.force[frame, 0]),
                           wrench.torque[frame, 0]])
    return np.concatenate([root, wrench.torque[frame, 1:].reshape(-1)])
