"""Left/right naming styles: which side a joint is on, its counterpart's name, pairs."""

from __future__ import annotations

import numpy as np
import pytest

from mocapcli.core.naming import mirror_pairs, side_of, swap_side
from mocapcli.core.skeleton import Skeleton


@pytest.mark.parametrize("name, side, other", [
    ("LeftArm", "left", "RightArm"),                      # CMU / Mixamo
    ("mixamorig:RightHand", "right", "mixamorig:LeftHand"),
    ("LHipJoint", "left", "RHipJoint"),                   # CMU ASF conversions
    ("CC_Base_L_Thigh", "left", "CC_Base_R_Thigh"),       # Reallusion CC3
    ("rThigh", "right", "lThigh"),                        # Daz
    ("Hand_L", "left", "Hand_R"),
    ("Hand.R", "right", "Hand.L"),
    ("leftFoot", "left", "rightFoot"),
    ("LEFT_FOOT", "left", "RIGHT_FOOT"),
])
def test_naming_styles(name, side, other):
    assert side_of(name) == side
    assert swap_side(name) == other
    assert swap_side(other) == name


@pytest.mark.parametrize("name", ["Hips", "Head", "Spine1", "Lumbar", "Root", "lhand"])
def test_centre_joints_have_no_side(name):
    assert side_of(name) is None


def test_mirror_pairs_swap_existing_counterparts_only():
    names = ("Hips", "LeftUpLeg", "LeftFoot", "RightUpLeg", "RightFoot", "LeftEye",
             "lhand", "rhand")
    parents = [-1, 0, 1, 0, 3, 0, 0, 0]
    rot = ("Zrotation", "Xrotation", "Yrotation")
    sk = Skeleton(names, parents, np.zeros((8, 3)), [rot] * 8)
    pairs = mirror_pairs(sk)
    assert [names[k] for k in pairs] == ["Hips", "RightUpLeg", "RightFoot", "LeftUpLeg",
                                         "LeftFoot", "LeftEye", "rhand", "lhand"]
