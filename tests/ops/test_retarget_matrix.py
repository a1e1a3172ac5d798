"""Retargeting between every ordered pair of rig families in the real corpus.

Issue 14 item 1: a Bandai source bent a toe through the floor, a Bandai target dropped
a shoulder onto the spine, and a Z-up copy of a clip came out turned by -90 degrees.
Each retarget here is measured against its source at the same times
(:mod:`retarget_measures`): toe asymmetry at plants, floor penetration, shoulder-line
tilt and right/left arm distance from the chest. One short clip stands for each
family; every file of the corpus must belong to a listed family, so none is left out
without a reason.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
import retarget_measures as measures
from conftest import all_real_files, real_file

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.rig import humanoid_rig
from mocapcli.core.skeleton import Skeleton
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops import retarget as rt
from mocapcli.ops.contacts import detect
from mocapcli.ops.timing import resample

#: One short clip per rig family (a walk where the corpus has one).
FAMILY_CLIPS = {
    "bandai": "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh",
    "cmu": "pybvh/cmu_12_01_walk.bvh",
    "cmu-3dsmax": "yuki-koyama-bvh11/131_01.bvh",
    "cmu-daz": "jaanga-cookbook/bvh-cmu-daz/16_15.bvh",
    "mixamo": "20tab-bvh-python/test_freebvh.bvh",
    "mocapbank": "20tab-bvh-python/test_mocapbank.bvh",
    "cc3": "iclone-cmu-mocap/002_01.bvh",
    "geno": "lafan1-resolved/Geno_bind.bvh",
    "asf-imusim": "formats/asf-amc/imusim/16_15.bvh",
    "h-anim": "jaanga-cookbook/bvh-truebones/1754.bvh",
}
#: Families that are never a source here, and why.
NOT_SOURCES = {
    "geno": "the corpus has only its 2-frame bind pose: no motion and no plants to "
            "compare (it is a target)",
    "hand-only": "Truebones 7106 is a hand rooted at rForeArm: no legs and no hips, so "
                 "not a humanoid source or target",
}
#: Clips whose first frame is a converter's T-pose, not motion.
TPOSE_FIRST = ("pybvh/",)
#: The rig families the built-in tables do not name, by (table, joint count).
HEURISTIC_FAMILIES = {("heuristic", 36): "asf-imusim", ("heuristic", 75): "h-anim"}
#: Seconds of each clip: a few steps, so the whole matrix runs in well under a minute.
CLIP_SECONDS = 2.0

#: The issue's limits against the source at the same times.
TOE_ASYMMETRY_SLACK_DEG = 15.0
TILT_TOLERANCE_DEG = 6.0
ARM_RATIO_TOLERANCE = 0.20
#: Floor penetration beyond the source's (metres): the feet are lifted onto the floor
#: the target file stands on, estimated as the source's is (5th percentile of the
#: lowest foot point); a millimetre covers the two estimates' rounding.
PENETRATION_SLACK_M = 0.005
#: Facing of a Z-up copy against the Y-up original (degrees): the same up to round-off.
FACING_TOL_DEG = 1e-6


def family_of(skeleton: Skeleton) -> str:
    """The family name of a skeleton: its built-in rig table, a named heuristic rig,
    or ``hand-only`` for a skeleton without hips."""
    try:
        rig = humanoid_rig(skeleton)
    except MotionError:
        return "hand-only"
    if rig.family != "heuristic":
        return rig.family
    return HEURISTIC_FAMILIES.get((rig.family, skeleton.n_joints),
                                  f"unlisted heuristic rig of {skeleton.n_joints} joints")


@cache
def _clip(root: str, family: str) -> Motion:
    """The family's clip, trimmed to :data:`CLIP_SECONDS` (read once per session)."""
    rel = FAMILY_CLIPS[family]
    m = read_bvh(real_file(Path(root), rel))
    if rel.startswith(TPOSE_FIRST):
        m = m.frames(slice(1, None))
    n = int(round(CLIP_SECONDS / m.frame_time))
    return m.frames(slice(0, min(n, m.n_frames)))


SOURCES = [f for f in FAMILY_CLIPS if f not in NOT_SOURCES]
PAIRS = [(s, t) for s in SOURCES for t in FAMILY_CLIPS if t != s]


def test_every_corpus_file_belongs_to_a_listed_family(real_data):
    listed = set(FAMILY_CLIPS) | set(NOT_SOURCES)
    for path in all_real_files(real_data):
        family = family_of(read_bvh(path).skeleton)
        assert family in listed, (path, family)
    for family, rel in FAMILY_CLIPS.items():
        assert family_of(read_bvh(real_file(real_data, rel)).skeleton) == family


def test_a_rig_without_hips_cannot_be_retargeted(real_data):
    hand = read_bvh(real_file(real_data, "jaanga-cookbook/bvh-truebones/7106.bvh"))
    assert family_of(hand.skeleton) == "hand-only"
    with pytest.raises(MotionError, match="cannot find the hips"):
        rt.retarget(hand, _clip(str(real_data), "mixamo"))


@pytest.mark.parametrize("source, target", PAIRS, ids=[f"{s}->{t}" for s, t in PAIRS])
def test_retarget_keeps_toes_floor_and_shoulders_of_the_source(real_data, source, target):
    src, tgt = _clip(str(real_data), source), _clip(str(real_data), target)
    su, tu = resolve_units(src), resolve_units(tgt)
    out = rt.retarget(src, tgt).motion
    # The source at the output's times, as the retarget reads it.
    same = src if np.isclose(src.frame_time, tgt.frame_time, rtol=1e-9, atol=0) else \
        resample(src, 1.0 / tgt.frame_time)
    assert same.n_frames == out.n_frames
    plants = measures.toe_plants(detect(same, units=su.metres_per_unit, up=su.up))
    c = measures.compare(same, su.up, measures.floor_height(same, su.up), su.metres_per_unit,
                         out, tu.up, measures.floor_height(tgt, tu.up), tu.metres_per_unit,
                         plants)
    assert c.toe_asymmetry_deg[1] <= c.toe_asymmetry_deg[0] + TOE_ASYMMETRY_SLACK_DEG, c
    assert c.penetration_m[1] <= c.penetration_m[0] + PENETRATION_SLACK_M, c
    assert c.tilt_difference_deg <= TILT_TOLERANCE_DEG, c
    assert c.arm_ratio_change <= ARM_RATIO_TOLERANCE, c


def z_up_copy(motion: Motion) -> Motion:
    """``motion`` with its root turned +90 degrees about X: Y up becomes Z up."""
    turn = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi / 2)
    rot, trans = motion.rotations.copy(), motion.translations.copy()
    rot[:, 0] = quat.mul(turn, rot[:, 0])
    trans[:, 0] = quat.mul_vec(turn, trans[:, 0])
    return Motion(motion.skeleton, rot, trans, motion.frame_time)


@pytest.mark.parametrize("source, target", [("cmu", "bandai"), ("bandai", "mixamo")])
def test_a_z_up_copy_comes_out_facing_as_the_y_up_original(real_data, source, target):
    src, tgt = _clip(str(real_data), source), _clip(str(real_data), target)
    copy = z_up_copy(src)
    assert resolve_units(copy).up == "z" and resolve_units(src).up == "y"
    a = rt.retarget(src, tgt).motion
    b = rt.retarget(copy, tgt).motion
    turned = np.degrees(measures.angle_difference(measures.facing(b, "y"),
                                                  measures.facing(a, "y")))
    assert np.abs(turned).max() <= FACING_TOL_DEG
