"""IK with skeleton (ASF) limits: a solve whose free answer bends a knee past its limit
stays within it when given the limit, and still reaches its (reachable) target."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import real_file

from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.limits import joint_limits
from mocapcli.errors import MotionError
from mocapcli.io import acclaim
from mocapcli.io.bvh import read_bvh
from mocapcli.ops import ik

ASF = "formats/asf-amc/motioncapturepy/02.asf"
AMC = "formats/asf-amc/motioncapturepy/02_01.amc"
#: The knee's range in this test (deg): CMU's ltibia rx (-10 to 170) narrowed, so that
#: the target below (the ankle of an 80-degree knee) needs more than it allows.
KNEE_MOST_DEG = 45.0
TARGET_KNEE_DEG = 80.0
#: A clamped DOF sits on its limit, to float rounding of the angle read back (deg).
ON_LIMIT_DEG = 1e-9
FRAMES = 4


@pytest.fixture(scope="module")
def cmu(real_data):
    motion, asf = acclaim.read_acclaim(str(real_file(real_data, ASF)),
                                       str(real_file(real_data, AMC)))
    motion = motion.replace(rotations=motion.rotations[:FRAMES],
                            translations=motion.translations[:FRAMES])
    knee = next(lim for lim in asf.limits if lim.joint == "ltibia")
    return motion, asf, dataclasses.replace(knee, least=0.0, most=np.radians(KNEE_MOST_DEG))


def _target(motion, limit):
    """The ankle (lfoot's joint) where a knee bent TARGET_KNEE_DEG about its ASF axis
    puts it, everything else as in the clip: reachable, and the free answer nearest the
    clip is that knee."""
    (g,) = joint_limits([limit])
    kj = motion.skeleton.joint_index("ltibia")
    rot = motion.rotations.copy()
    rot[:, kj] = g.rotation(np.full((motion.n_frames, 1), np.radians(TARGET_KNEE_DEG)))
    return world_positions(motion.replace(rotations=rot))[:, motion.skeleton.joint_index("lfoot")]


def test_a_knee_limit_holds_and_the_target_is_still_reached(cmu):
    motion, asf, knee = cmu
    (g,) = joint_limits([knee])
    kj, fj = motion.skeleton.joint_index("ltibia"), motion.skeleton.joint_index("lfoot")
    target = _target(motion, knee)
    free = ik.solve(motion, [ik.Effector(fj, position=target)])
    assert free.converged.all()
    bent = np.degrees(g.angles(free.motion.rotations[:, kj]))[:, 0]
    assert (bent > KNEE_MOST_DEG + 20).all()          # the unconstrained answer: ~74 deg
    held = ik.solve(motion, [ik.Effector(fj, position=target)], limits=[knee])
    assert held.converged.all()
    assert (held.position_error <= held.tolerance).all()
    angle = np.degrees(g.angles(held.motion.rotations[:, kj]))[:, 0]
    assert (angle <= KNEE_MOST_DEG + ON_LIMIT_DEG).all()
    assert angle == pytest.approx(KNEE_MOST_DEG, abs=1e-6)    # it needs all it may have
    # A one-DOF ASF knee turns about its own axis only.
    about_axis = g.rotation(np.radians(angle)[:, None])
    assert np.degrees(quat.angle(about_axis, held.motion.rotations[:, kj])).max() < 1e-9
    # With the file's own limits (every bone's; the knee's 170 does not bind), the
    # solve meets the target and every free limited joint is within its range.
    own = ik.solve(motion, [ik.Effector(fj, position=target)], limits=asf.limits)
    assert own.converged.all()
    for jl in joint_limits(asf.limits):
        if jl.joint in ("lfemur", "ltibia"):
            j = motion.skeleton.joint_index(jl.joint)
            assert np.degrees(jl.excess(own.motion.rotations[:, j])).max() < ON_LIMIT_DEG


def test_limits_naming_joints_the_motion_lacks_are_refused(cmu):
    from conftest import SAMPLES

    walk = read_bvh(SAMPLES / "walk.bvh")
    with pytest.raises(MotionError, match="does not have: lfemur"):
        ik.solve(walk, [ik.Effector("LeftFoot", position=np.zeros(3))], limits=cmu[1].limits)


def test_warp_keys_solve_within_the_limits(cmu):
    """A world key at the ankle of an 80-degree knee, on the hip and knee chain: met
    without limits (the knee bends to ~80) and with the file's own (the knee may reach
    170); with the knee held to 45 the hip alone cannot make up the rest, and the warp
    says the key is out of reach rather than breaking the limit."""
    from mocapcli.errors import SpecError
    from mocapcli.ops.keys import parse_keys
    from mocapcli.ops.warp import warp

    motion, asf, knee = cmu
    (g,) = joint_limits([knee])
    kj = motion.skeleton.joint_index("ltibia")
    x, y, z = (float(v) for v in _target(motion, knee)[2])
    keys = parse_keys([f"lfoot@2:world={x!r},{y!r},{z!r}:chain=lfemur"])
    for limits in (None, asf.limits):
        out = warp(motion, keys, ease=0.01, limits=limits)
        assert out.report()["max_position_error"] < 1e-6
        assert np.degrees(g.angles(out.motion.rotations[2, kj]))[0] > KNEE_MOST_DEG + 20
    with pytest.raises(SpecError, match="out of reach"):
        warp(motion, keys, ease=0.01, limits=[knee])
