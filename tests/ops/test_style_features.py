"""Pose features of learned style models: forward and inverse maps, saved layouts."""

from __future__ import annotations

import numpy as np
import pytest

from mocapcli.core.kinematics import world_positions
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.style.features import FeatureLayout, SkeletonMismatch, fit_layout
from tests.conftest import chain_skeleton, real_file

WALK = "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh"
#: Decoding the encoded clip must give back the same joint positions: float round-off of
#: log/exp and the heading-frame rotations only (file units, cm here).
ROUND_TRIP_TOL = 1e-8


@pytest.fixture(scope="module")
def walk(real_data):
    return read_bvh(str(real_file(real_data, WALK)))


@pytest.mark.parametrize("rotation", ["expmap", "6d"])
@pytest.mark.parametrize("velocities", [False, True])
def test_round_trip_and_scaling(walk, rotation, velocities):
    layout = fit_layout([walk], rotation=rotation, velocities=velocities)
    y = layout.encode(walk)
    assert y.shape == (walk.n_frames, layout.dim)
    assert np.allclose(y.mean(axis=0), 0.0, atol=1e-9)
    back = layout.decode(y, like=walk)
    assert np.abs(world_positions(back) - world_positions(walk)).max() < ROUND_TRIP_TOL


def test_yaw_and_ground_position_are_left_out(walk):
    from mocapcli.core import quat
    from mocapcli.core.heading import yaw_rotation
    layout = fit_layout([walk])
    turn = yaw_rotation(np.array(0.7), "y")
    rot = np.array(walk.rotations)
    rot[:, 0] = quat.mul(turn, rot[:, 0])          # turn the whole clip about the up axis
    tr = np.array(walk.translations)
    tr[:, 0] = quat.mul_vec(turn, tr[:, 0]) + [50.0, 0.0, -20.0]
    moved = walk.replace(rotations=rot, translations=tr)
    assert np.allclose(layout.encode(moved), layout.encode(walk), atol=1e-8)


def test_layout_saved_as_plain_arrays(walk):
    layout = fit_layout([walk], velocities=True, scaling="joint")
    arrays = layout.to_arrays()
    assert all(a.dtype != object for a in arrays.values())
    again = FeatureLayout.from_arrays(arrays)
    assert again.names == layout.names and np.array_equal(again.joints, layout.joints)
    assert np.allclose(again.encode(walk), layout.encode(walk))


def test_other_skeleton_is_refused(walk):
    from mocapcli.core import quat
    from mocapcli.core.motion import Motion
    layout = fit_layout([walk])
    sk = chain_skeleton(4)
    other = Motion.from_rotations(sk, quat.identity((3, sk.n_joints)), 1 / 30)
    with pytest.raises(SkeletonMismatch, match="retarget-ik"):
        layout.encode(other)
