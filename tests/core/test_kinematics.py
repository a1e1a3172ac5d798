"""Forward kinematics against an independent loop, world-to-local, and the mass model."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import chain_skeleton, random_motion, random_parents, real_file
from numpy.testing import assert_allclose, assert_array_equal
from strategies import reference_fk, rotation_error

from mocapcli.core import kinematics as K
from mocapcli.core import quat
from mocapcli.core.naming import mirror_pairs
from mocapcli.core.skeleton import Skeleton
from mocapcli.io.bvh import read_bvh

#: FK is a chain of a few dozen float64 products: agreement to ~1e-12 of the
#: coordinates' size.
FK_RTOL = 1e-12


def random_skeleton(rng, n) -> Skeleton:
    parents = random_parents(rng, n)
    offsets = rng.normal(scale=20, size=(n, 3))
    chans = []
    for j in range(n):
        order = "".join(rng.permutation(list("XYZ")))
        pos = ("Xposition", "Yposition", "Zposition") if (j == 0 or rng.random() < 0.2) else ()
        chans.append(pos + tuple(f"{a}rotation" for a in order))
    return Skeleton(tuple(f"j{j}" for j in range(n)), parents, offsets, tuple(chans))


@pytest.mark.parametrize("seed", [101, 202, 303, 404])
def test_forward_matches_reference_on_random_skeletons(seed):
    rng = np.random.default_rng(seed)
    sk = random_skeleton(rng, int(rng.integers(2, 40)))
    m = random_motion(sk, 50, rng)
    grot, gpos = K.world_transforms(m)
    ref_pos, ref_mat = reference_fk(sk, m.rotations, m.translations)
    scale = np.abs(ref_pos).max()
    assert_allclose(gpos, ref_pos, atol=FK_RTOL * scale)
    assert_allclose(quat.to_matrix(grot), ref_mat, atol=1e-12)
    assert_array_equal(K.world_positions(m), gpos)
    assert_array_equal(K.world_rotations(m), grot)


def test_forward_broadcasts_without_frames():
    rng = np.random.default_rng(5)
    sk = random_skeleton(rng, 7)
    m = random_motion(sk, 3, rng)
    grot, gpos = K.forward(sk.parents, m.rotations[1], m.translations[1])
    assert grot.shape == (7, 4) and gpos.shape == (7, 3)
    all_rot, all_pos = K.world_transforms(m)
    assert_allclose(gpos, all_pos[1], atol=1e-12)
    assert_allclose(grot, all_rot[1], atol=1e-15)
    # rest translations broadcast against per-frame rotations
    grot2, gpos2 = K.forward(sk.parents, m.rotations, sk.offsets)
    assert gpos2.shape == (3, 7, 3)


def test_forward_does_not_mutate():
    rng = np.random.default_rng(6)
    sk = random_skeleton(rng, 5)
    rot = quat.from_euler(rng.normal(size=(4, 5, 3)), "ZXY")
    tr = rng.normal(size=(4, 5, 3))
    copies = rot.copy(), tr.copy()
    K.forward(sk.parents, rot, tr)
    assert_array_equal(rot, copies[0])
    assert_array_equal(tr, copies[1])


def test_local_from_world_inverts_forward():
    rng = np.random.default_rng(7)
    sk = random_skeleton(rng, 25)
    m = random_motion(sk, 40, rng)
    grot, gpos = K.world_transforms(m)
    lrot, lpos = K.local_from_world(sk.parents, grot, gpos)
    assert rotation_error(lrot, m.rotations).max() < 1e-12
    assert_allclose(lpos, m.translations, atol=1e-10 * np.abs(m.translations).max())
    # and the other way round
    grot2, gpos2 = K.forward(sk.parents, lrot, lpos)
    assert rotation_error(grot2, grot).max() < 1e-12
    assert_allclose(gpos2, gpos, atol=1e-10 * np.abs(gpos).max())


REAL_FK_FILES = [
    "fairmotion/01_01.bvh",
    "yuki-koyama-bvh11/131_01.bvh",
    "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh",
    "iclone-cmu-mocap/002_01.bvh",
    "lafan1-resolved/Geno_bind.bvh",
]


@pytest.mark.parametrize("rel", REAL_FK_FILES)
def test_forward_matches_reference_on_real_files(real_data, rel):
    m = read_bvh(real_file(real_data, rel))
    grot, gpos = K.world_transforms(m)
    ref_pos, ref_mat = reference_fk(m.skeleton, m.rotations, m.translations)
    assert_allclose(gpos, ref_pos, atol=FK_RTOL * np.abs(ref_pos).max())
    assert_allclose(quat.to_matrix(grot), ref_mat, atol=1e-12)
    lrot, lpos = K.local_from_world(m.skeleton.parents, grot, gpos)
    assert rotation_error(lrot, m.rotations).max() < 1e-12
    assert_allclose(lpos, m.translations, atol=1e-9 * np.abs(gpos).max())


# ----------------------------------------------------------------------------- mass model

def test_de_leva_table_fractions():
    total = sum(f for f, _ in K.DE_LEVA_1996.values())
    # head + trunk + 2 x (upper arm, forearm, hand, thigh, shank, foot) = 1 in de Leva
    singles = K.DE_LEVA_1996["head"][0] + K.DE_LEVA_1996["trunk"][0]
    assert singles + 2 * (total - singles) == pytest.approx(1.0, abs=1e-3)


MASS_RIGS = {
    "CMU": "fairmotion/01_01.bvh",
    "CMU 131": "yuki-koyama-bvh11/131_01.bvh",
    "Bandai": "bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh",
    "Daz": "jaanga-cookbook/bvh-cmu-daz/16_15.bvh",
    "CC3": "iclone-cmu-mocap/002_01.bvh",
    "Mixamo": "20tab-bvh-python/test_freebvh.bvh",
    "MocapBank": "20tab-bvh-python/test_mocapbank.bvh",
}
ALL_CLASSES = {"thigh", "shank", "foot", "upper_arm", "forearm", "hand", "head", "trunk"}


@pytest.mark.parametrize("rig", sorted(MASS_RIGS))
def test_mass_model_finds_de_leva_classes(real_data, rig):
    m = read_bvh(real_file(real_data, MASS_RIGS[rig]))
    model = K.mass_model(m.skeleton, total_mass=80.0)
    assert set(model.segment_class) == ALL_CLASSES
    assert model.method.startswith("de Leva")
    assert model.fraction.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(model.fraction > 0)
    assert model.masses().sum() == pytest.approx(80.0)
    limbs = K.limb_chains(m.skeleton)
    assert len(limbs.feet) == 2 and len(limbs.hands) == 2 and limbs.head >= 0
    # each class carries its de Leva share: a pair of legs gets two thighs' worth
    frac = {c: model.fraction[[s == c for s in model.segment_class]].sum() for c in ALL_CLASSES}
    table = K.DE_LEVA_1996
    norm = table["head"][0] + table["trunk"][0] + 2 * sum(
        table[c][0] for c in ALL_CLASSES - {"head", "trunk"})
    for c in ALL_CLASSES:
        n = 1 if c in ("head", "trunk") else 2
        assert frac[c] == pytest.approx(n * table[c][0] / norm, abs=1e-12)
    d = model.to_dict(m.skeleton)
    assert sum(s["mass_kg"] for s in d["segments"]) == pytest.approx(80.0)


def _symmetrized(skeleton, pairs, flip):
    offsets = 0.5 * (skeleton.offsets + skeleton.offsets[pairs] * flip)
    return skeleton.with_offsets(offsets)


@pytest.mark.parametrize("rig", ["CMU", "Daz", "Mixamo", "CC3"])
def test_com_of_mirror_symmetric_pose_lies_on_the_plane(real_data, rig):
    m = read_bvh(real_file(real_data, MASS_RIGS[rig]))
    pairs = np.array(mirror_pairs(m.skeleton))
    assert (pairs != np.arange(m.n_joints)).sum() >= 8
    flip = np.array([-1.0, 1.0, 1.0])  # mirror plane x = 0
    sk = _symmetrized(m.skeleton, pairs, flip)
    model = K.mass_model(sk)
    pos = K.world_positions(m)[::10]
    sym = 0.5 * (pos + pos[:, pairs] * flip)  # a pose equal to its own mirror image
    assert_allclose(sym[:, pairs] * flip, sym, atol=1e-12)
    com = K.centre_of_mass(sym, model)
    height = np.ptp(sym[..., 1], axis=1).max()
    assert np.abs(com[:, 0]).max() < 1e-12 * height
    # an asymmetric pose is (generally) off the plane: the check can fail
    assert np.abs(K.centre_of_mass(pos, model)[:, 0]).max() > 1e-3 * height


@pytest.mark.parametrize("rel", ["pybvh/cmu_12_01_walk.bvh",
                                 "bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh",
                                 "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh"])
def test_com_height_of_walking_is_plausible(real_data, rel):
    m = read_bvh(real_file(real_data, rel))
    pos = K.world_positions(m)
    com = K.centre_of_mass(m)
    sk = m.skeleton
    limbs = K.limb_chains(sk)
    hips = [sk.chain(f)[-3] for f in limbs.feet]          # upper joint of each thigh
    neck = sk.parents[limbs.head]                           # lower joint of the neck bone
    hip_h = pos[:, hips, 1].mean(axis=1)
    neck_h = pos[:, neck, 1]
    # An adult's centre of mass lies a little above the hip joints (about S2), well
    # below the middle of the trunk; a stature ratio would depend on where each rig
    # puts its head and toe End Sites (Bandai's head End Site has zero length).
    assert np.median(com[:, 1] - hip_h) > 0
    assert np.median((com[:, 1] - hip_h) / (neck_h - hip_h)) < 0.5


def test_mass_model_falls_back_to_bone_length():
    sk = chain_skeleton(4, length=2.0)
    sk = sk.with_offsets(sk.offsets * [[1, 1, 1], [1, 1, 1], [1, 2, 1], [1, 3, 1], [1, 1, 1]])
    model = K.mass_model(sk)
    assert model.method == "bone length"
    assert set(model.segment_class) == {"bone length"}
    lengths = sk.bone_lengths[1:]
    assert_allclose(model.fraction, lengths / lengths.sum())
    # straight chain along +Y at rest: centre of mass at the length-weighted bone middles
    m = random_motion(sk, 1, np.random.default_rng(0)).replace(
        rotations=quat.identity((1, sk.n_joints)), translations=np.broadcast_to(
            sk.offsets, (1,) + sk.offsets.shape).copy())
    y = np.cumsum(sk.offsets[:, 1])
    mids = 0.5 * (y[:-1] + y[1:])
    expected = np.sum(mids * lengths) / lengths.sum()
    assert K.centre_of_mass(m)[0, 1] == pytest.approx(expected)


def test_mass_model_single_joint_and_positions_need_model():
    sk = Skeleton(("only",), [-1], np.zeros((1, 3)), (("Xrotation",),))
    model = K.mass_model(sk)
    assert model.method == "single point"
    assert_array_equal(model.fraction, [1.0])
    with pytest.raises(ValueError):
        K.centre_of_mass(np.zeros((2, 1, 3)))


def test_limb_chains_on_cmu(real_data):
    m = read_bvh(real_file(real_data, "fairmotion/01_01.bvh"))
    limbs = K.limb_chains(m.skeleton)
    names = m.skeleton.names
    assert sorted(names[j] for j in limbs.feet) == ["LeftFoot", "RightFoot"]
    assert sorted(names[j] for j in limbs.hands) == ["LeftHand", "RightHand"]
    assert names[limbs.head] == "Head"
    assert sorted(names[j] for j in limbs.toes) == ["LeftToeBase", "RightToeBase"]


@pytest.mark.parametrize("rel", ["bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh",
                                 "iclone-cmu-mocap/002_01.bvh"])
def test_reference_roots_and_helper_bones_carry_no_mass(real_data, rel):
    sk = read_bvh(real_file(real_data, rel)).skeleton
    model = K.mass_model(sk)
    # the root only carries the body (joint_Root, RL_BoneRoot): its bone is no segment
    assert sk.body_root != 0
    assert 0 not in set(model.proximal.tolist())
    # CC3's twist and share bones hang off the limb segments and carry nothing
    massive = {sk.names[j] for j in set(model.proximal.tolist()) | set(model.distal.tolist())}
    assert not any("Twist" in n and ("Thigh" in n or "Calf" in n or "arm" in n) for n in massive)
    assert not any("ShareBone" in n and ("Knee" in n or "Elbow" in n) for n in massive)


def test_zero_length_hands_get_a_point_mass_each(real_data):
    # Bandai's hand End Sites have zero length: each hand is a point mass at its wrist.
    sk = read_bvh(real_file(real_data, "bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh")
                  ).skeleton
    model = K.mass_model(sk)
    hands = [(sk.names[p], f) for p, c, f in zip(model.proximal, model.segment_class,
                                                 model.fraction) if c == "hand"]
    assert sorted(n for n, _ in hands) == ["Hand_L", "Hand_R"]
    assert_allclose([f for _, f in hands], K.DE_LEVA_1996["hand"][0], rtol=0.15)
