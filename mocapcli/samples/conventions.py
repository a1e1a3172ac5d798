"""Units, axes and rates shared by every sample clip.

Lengths are centimetres, time is seconds, Y is up and the floor is ``y = 0``; the rest
pose is a T-pose facing +Z with the character's left on +X.
"""

from __future__ import annotations

import numpy as np

#: Frame rate of the generated clips (frames per second).
FPS = 60
#: Gravity in the clips' units (cm/s^2), pointing down -Y.
GRAVITY = np.array([0.0, -981.0, 0.0])
#: Radians per degree (designs are written in degrees).
DEG = np.pi / 180.0
#: The world axes as unit vectors.
X, Y, Z = np.eye(3)
