"""Feet: the rocker model, planar in each foot's vertical plane.

A planted foot rolls over three pivots, as real feet do (the heel, forefoot and toe
rockers of clinical gait analysis, with the flat foot in between): a point on the sole
under the back of the heel from heel strike to foot flat, the ball (the ``ToeBase``
joint) from heel-off, and the toe tip (the toe End Site) at the end of push-off. A pivot
does not move while it carries the foot, and the pivot changes hands only where the
rotation about it has stopped, so nothing skates and nothing pops. (The rockers: J.
Perry, *Gait Analysis: Normal and Pathological Function*, 1992.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.skeleton import Skeleton
from mocapcli.samples.conventions import Y
from mocapcli.samples.rotations import rx, ry


def rot2(theta, v):
    """2-D vectors ``v (2,)`` turned by ``theta (N,)`` counter-clockwise -> (N, 2).

    Foot coordinates are (forward, up), so a positive angle lifts the toes."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)


@dataclass(frozen=True)
class Foot:
    """Rest geometry of a flat foot in its own (forward, up) plane.

    The origin is the floor point under the ankle. ``heel`` is the floor point under
    the back of the heel (not a skeleton joint), ``ball`` the ToeBase joint and ``tip``
    the toe End Site. Pitch angles are measured from this flat pose: the foot's
    ``pitch`` is positive with the toes up, the toe segment's ``toe`` likewise.
    """

    ankle: NDArray[np.float64]
    heel: NDArray[np.float64]
    ball: NDArray[np.float64]
    tip: NDArray[np.float64]

    @classmethod
    def of(cls, skeleton: Skeleton, side: str = "Left", heel_back: float = 5.0) -> Foot:
        toe = skeleton.offsets[skeleton.joint_index(f"{side}ToeBase")]
        end = skeleton.offsets[skeleton.joint_index(f"{side}ToeBase_End")]
        height = -(toe[1] + end[1])  # the toe tip touches the floor when the foot is flat
        return cls(ankle=np.array([0.0, height]), heel=np.array([-heel_back, 0.0]),
                   ball=np.array([toe[2], height + toe[1]]),
                   tip=np.array([toe[2] + end[2], 0.0]))

    def planted(self, pitch, dpitch, toe, dtoe):
        """Ankle position and its derivative ``(N, 2)`` for a foot on the floor.

        The pivot follows from the angles: the heel while the toes are up
        (``pitch > 0``), the toe tip while the toe segment is lifted at the back
        (``toe < 0``), the ball otherwise (this includes the flat foot). The formulas
        agree where the mode changes (the angle there is 0), and the curves reach those
        points with zero angular velocity, so position and velocity are continuous.
        """
        pitch, dpitch = np.asarray(pitch), np.asarray(dpitch)
        quarter = 0.5 * np.pi
        lever = self.ankle - self.ball
        ankle = self.ball + rot2(pitch, lever)
        vel = dpitch[:, None] * rot2(pitch + quarter, lever)
        heel = pitch > 0
        if heel.any():
            lever_h = self.ankle - self.heel
            ankle = np.where(heel[:, None], self.heel + rot2(pitch, lever_h), ankle)
            vel = np.where(heel[:, None], dpitch[:, None] * rot2(pitch + quarter, lever_h), vel)
        tip = toe < 0
        if tip.any():
            lever_t = self.ball - self.tip
            ball = self.tip + rot2(toe, lever_t)
            ankle = np.where(tip[:, None], ball + rot2(pitch, lever), ankle)
            vel = np.where(tip[:, None], dtoe[:, None] * rot2(toe + quarter, lever_t)
                           + dpitch[:, None] * rot2(pitch + quarter, lever), vel)
        return ankle, vel

    def points(self, ankle, pitch, toe):
        """Heel, ball and tip ``(N, 2)`` of a foot posed by its ankle and angles."""
        ball = ankle + rot2(pitch, self.ball - self.ankle)
        return (ankle + rot2(pitch, self.heel - self.ankle), ball,
                ball + rot2(toe, self.tip - self.ball))


def rot2_accel(theta, dtheta, ddtheta, v):
    """Second derivative of ``rot2(theta(t), v)``: ``theta'' J R v - theta'^2 R v``."""
    return (ddtheta[:, None] * rot2(theta + 0.5 * np.pi, v)
            - (dtheta ** 2)[:, None] * rot2(theta, v))


def to_world(origin, yaw, planar):
    """Planar foot coordinates (forward, up) -> 3-D points of a footprint."""
    fwd = np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], axis=-1)
    return origin + planar[..., :1] * fwd + planar[..., 1:] * Y


def foot_rotation(yaw, pitch):
    """World rotation of a foot segment turned ``yaw`` about Y, toes up by ``pitch``."""
    return quat.mul(ry(yaw), rx(-pitch))


def check_feet(foot: Foot, legs, feet, name: str, *, tol: float = 1e-9) -> None:
    """Raise if a designed foot point (including the virtual heel) goes below the floor."""
    for leg, (pitch, toe) in zip(legs, feet, strict=True):
        # Heights do not depend on the foot's place or heading, only on the ankle height.
        ankle = np.stack([np.zeros(len(pitch)), leg.ankle[:, 1]], axis=-1)
        lowest = min(float(np.min(pt[:, 1])) for pt in foot.points(ankle, pitch, toe))
        if lowest < -tol:
            raise RuntimeError(f"{name}: the {leg.side.lower()} foot goes {-lowest:.3g} cm "
                               "below the floor; adjust the design")
