"""fix-feet: footskate cleanup (Kovar et al. 2002) on real walks and on walks with slide added.

Every measure is computed here from the output's joint positions and rotations, on the
plants detected on the input (not from the operation's own report): plant drift, the
planted-foot speed, the largest joint angular speed (a pop raises it) and the knee
flexion. The report's figures are checked against the same computations.
"""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES, real_file

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.rig import Rig
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops import ik
from mocapcli.ops.clean.feet import DEFAULT_STRETCH, _stretch_legs, fix_feet
from mocapcli.ops.contacts import detect, runs
from mocapcli.ops.plants import blend_targets
from mocapcli.ops.registry import operation

#: The issue's criteria: a held plant moves at most 1 mm, and planted feet move at a
#: median speed of at most 1 cm/s.
DRIFT_MAX_M = 1e-3
SPEED_MAX_M_S = 0.01
#: Slide added to every heel plant of the synthetic skating walks (metres).
SLIDE_M = 0.03
#: The human knee: flexion up to about 150 degrees, hyperextension to about 10.
KNEE_FLEXION_MAX_DEG = 150.0
KNEE_HYPEREXTENSION_MAX_DEG = 10.0
#: Float slack on "not above the source's" angular speed (rad/s): equal rotations
#: give exactly equal speeds, so this only absorbs rounding.
SPEED_ROUNDING = 1e-9

#: (file, first frame, frames): the CMU, iClone-CMU and Bandai walks, a few seconds each.
WALKS = [
    ("pybvh/cmu_12_01_walk.bvh", 0, 480),
    ("iclone-cmu-mocap/002_01.bvh", 0, None),
    ("iclone-cmu-mocap/002_02.bvh", 0, None),
    ("iclone-cmu-mocap/007_01.bvh", 0, None),
    ("iclone-cmu-mocap/007_02.bvh", 0, None),
    ("bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh", 0, 150),
]


def _walk(real_data, name: str, first: int, frames: int | None) -> Motion:
    m = read_bvh(str(real_file(real_data, name)))
    stop = m.n_frames if frames is None else first + frames
    return m.frames(slice(first, stop))


def _hips_translation(m: Motion) -> int:
    """The joint whose position channels move the hips (the hips, else an ancestor)."""
    sk = m.skeleton
    for j in reversed(sk.chain(Rig.from_skeleton(sk).roles["Hips"])):
        if len(sk.position_axes(j)) == 3:
            return j
    raise AssertionError("no root translation")


def add_slide(m: Motion, slide_m: float = SLIDE_M) -> Motion:
    """``m`` with its root drifting forward by ``slide_m`` over every heel plant: each
    planted foot slides that far (more where two plants overlap)."""
    u = resolve_units(m)
    found = detect(m)
    tj = _hips_translation(m)
    assert m.skeleton.parents[tj] in (-1, 0), "the drift is added in the parent's frame"
    pos = world_positions(m)[:, tj]
    forward = pos[-1] - pos[0]
    forward[u.up_index] = 0.0
    forward /= np.linalg.norm(forward)
    rate = np.zeros(m.n_frames)
    for k, p in enumerate(found.points):
        if p.role == "heel":
            for a, b in runs(found.mask[:, k]):
                rate[a:b] += u.from_metres(slide_m) / (b - a)
    tr = np.array(m.translations)
    tr[:, tj] += np.cumsum(rate)[:, None] * forward
    return m.replace(translations=tr)


def plant_drifts(source: Motion, out: Motion) -> list[float]:
    """Largest distance (m) of each plant detected on ``source`` from its mean
    position in ``out``."""
    u = resolve_units(source)
    found = detect(source)
    pos = world_positions(out)
    out_drifts = []
    for k, p in enumerate(found.points):
        for a, b in runs(found.mask[:, k]):
            seg = pos[a:b, p.joint]
            out_drifts.append(float(u.to_metres(np.linalg.norm(seg - seg.mean(0), axis=-1)
                                                .max())))
    return out_drifts


def planted_speed(source: Motion, out: Motion) -> float:
    """Median horizontal speed (m/s) of ``out``'s contact points over the consecutive
    frames both planted on ``source``."""
    u = resolve_units(source)
    found = detect(source)
    horiz = [a for a in range(3) if a != u.up_index]
    pos = world_positions(out)[:, [p.joint for p in found.points]][..., horiz]
    v = np.linalg.norm(np.diff(pos, axis=0), axis=-1) / out.frame_time
    both = found.mask[1:] & found.mask[:-1]
    return float(u.to_metres(np.median(v[both])))


def largest_angular_speed(m: Motion) -> float:
    """Largest angle (rad/s) any joint's local rotation turns by between two frames."""
    return float((quat.angle(m.rotations[:-1], m.rotations[1:]) / m.frame_time).max())


def knee_flexion_deg(m: Motion, sign: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Signed knee flexion ``(T, 2)`` in degrees (positive bends the shank back, negative
    hyperextends) and the sign convention of each knee (from ``m`` unless given)."""
    sk = m.skeleton
    feet = Rig.from_skeleton(sk).feet
    pos = world_positions(m)
    lateral = pos[:, feet[0].hip] - pos[:, feet[1].hip]
    out = []
    for f in feet:
        thigh = pos[:, f.knee] - pos[:, f.hip]
        shank = pos[:, f.ankle] - pos[:, f.knee]
        cos = np.einsum("ti,ti->t", thigh, shank)
        side = np.einsum("ti,ti->t", np.cross(thigh, shank), lateral)
        side /= np.linalg.norm(lateral, axis=-1)
        out.append(np.degrees(np.arctan2(side, cos)))
    flex = np.stack(out, axis=1)
    if sign is None:
        sign = np.sign(np.median(flex, axis=0))
    return flex * sign, sign


@pytest.mark.parametrize("slide", [False, True], ids=["recorded", "slide3cm"])
@pytest.mark.parametrize("name,first,frames", WALKS, ids=[w[0].split("/")[-1] for w in WALKS])
def test_fix_feet_holds_plants_on_real_walks(real_data, name, first, frames, slide):
    src = _walk(real_data, name, first, frames)
    if slide:
        src = add_slide(src)
    result = fix_feet(src)
    out = result.motion
    assert out.n_frames == src.n_frames and out.frame_time == src.frame_time
    drifts = plant_drifts(src, out)
    assert max(drifts) <= DRIFT_MAX_M
    speed = planted_speed(src, out)
    assert speed <= SPEED_MAX_M_S
    # The source skates (more so with the slide); the report compares the two.
    before = planted_speed(src, src)
    report = result.report
    assert report["planted_speed_m_s"]["before"]["median"] > SPEED_MAX_M_S
    assert before > SPEED_MAX_M_S
    if slide:
        assert max(plant_drifts(src, src)) >= SLIDE_M / 2
    assert report["plants_held"] == len(drifts)
    assert report["drift_m"]["after"] <= DRIFT_MAX_M < report["drift_m"]["before"]
    # No new pop: no joint turns faster from one frame to the next than the fastest of
    # the source's.
    assert largest_angular_speed(out) <= largest_angular_speed(src) + SPEED_ROUNDING
    # Knees stay within the human range (where the source's are).
    flex_src, sign = knee_flexion_deg(src)
    flex_out, _ = knee_flexion_deg(out, sign)
    assert flex_out.max() <= max(KNEE_FLEXION_MAX_DEG, flex_src.max())
    assert flex_out.min() >= min(-KNEE_HYPEREXTENSION_MAX_DEG, flex_src.min())
    # Bones keep their lengths where the file has no position channels on the legs;
    # elsewhere they change by at most the stretch allowed.
    sk = src.skeleton
    legs = [j for f in Rig.from_skeleton(sk).feet for j in (f.knee, f.ankle)]
    stretchable = [j for j in legs if len(sk.position_axes(j)) == 3]
    fixed = [j for j in range(1, sk.n_joints) if j not in stretchable
             and j != _hips_translation(src)]
    np.testing.assert_array_equal(out.translations[:, fixed], src.translations[:, fixed])
    for j in stretchable:
        change = np.abs(np.linalg.norm(out.translations[:, j], axis=-1)
                        - np.linalg.norm(src.translations[:, j], axis=-1))
        leg = sum(sk.bone_lengths[k] for k in legs[:2])
        assert change.max() <= DEFAULT_STRETCH * leg * (1 + 1e-9)
        assert report["bones"][sk.names[j]]["max_m"] == pytest.approx(
            float(resolve_units(src).to_metres(change.max())), abs=1e-9)


def test_fix_feet_report_lists_each_plant_before_and_after():
    walk = read_bvh(str(SAMPLES / "walk.bvh")).frames(slice(0, 150))
    slid = add_slide(walk)
    report = fix_feet(slid).report
    found = detect(slid)
    phases = sorted((p.joint, a, b - 1) for k, p in enumerate(found.points)
                    for a, b in runs(found.mask[:, k]))
    names = slid.skeleton.names
    assert sorted((slid.skeleton.joint_index(p["joint"]), p["start"], p["end"])
                  for p in report["plants"]) == phases
    assert {names[j] for j, _, _ in phases} == {p.name for p in found.points}
    for p in report["plants"]:
        assert p["drift_m"]["after"] <= DRIFT_MAX_M < p["drift_m"]["before"]
        assert p["speed_median_m_s"]["after"] <= SPEED_MAX_M_S
    assert report["thresholds"]["height_m"] == pytest.approx(0.03)
    assert report["bones"] == {}          # the sample's legs have rotation channels only


def test_fix_feet_refuses_a_clip_without_feet(tmp_path):
    from bvh_template import TEMPLATE
    path = tmp_path / "nofeet.bvh"
    path.write_text(TEMPLATE)
    out = tmp_path / "out.bvh"
    r = CliRunner().invoke(main, ["fix-feet", str(path), "-o", str(out)])
    assert r.exit_code == 2, r.output
    assert "no foot joints found" in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not out.exists()


def test_fix_feet_refuses_a_clip_without_plants_naming_the_thresholds(tmp_path):
    out = tmp_path / "out.bvh"
    r = CliRunner().invoke(main, ["fix-feet", str(SAMPLES / "walk.bvh"), "-o", str(out),
                                  "--speed", "0", "--height", "0.02"])
    assert r.exit_code == 2, r.output
    assert "no foot contact under the thresholds" in r.output
    assert "height 0.02 m" in r.output and "speed 0 m/s" in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not out.exists()
    with pytest.raises(MotionError, match="no foot contact"):
        fix_feet(read_bvh(str(SAMPLES / "walk.bvh")), speed=0.0)


def test_fix_feet_is_a_pipeline_step_and_a_command(tmp_path):
    op = operation("fix-feet")
    walk = read_bvh(str(SAMPLES / "walk.bvh")).frames(slice(0, 90))
    result = op.run(motion=walk)
    assert result.motion is not None and result.report["plants_held"] > 0
    path = tmp_path / "walk.bvh"
    out = tmp_path / "clean.bvh"
    from mocapcli.io.bvh import write_bvh
    write_bvh(walk, str(path))
    r = CliRunner().invoke(main, ["fix-feet", str(path), "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    assert out.exists() and '"plants_held"' in r.output


def test_stretch_lengthens_only_legs_with_position_channels(real_data):
    """Where IK leaves a planted heel short of its target, the thigh and shank are
    lengthened along themselves by that distance (split by their lengths, spread over
    neighbouring frames, capped); bones without position channels never change."""
    m = _walk(real_data, "bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh", 0, 60)
    u = resolve_units(m)
    found = detect(m)
    sk = m.skeleton
    rig = Rig.from_skeleton(sk)
    foot = next(f for f in rig.feet if f.side == "left")
    k = next(i for i, p in enumerate(found.points) if p.joint == foot.ankle)
    a, b = runs(found.mask[:, k])[0]
    pos = world_positions(m)
    plan = [(0, a, b - 1, pos[(a + b) // 2, foot.ankle])]
    goal, weight = blend_targets(pos[:, foot.ankle], plan, 0, m.n_frames, 3)
    effectors = [ik.Effector(foot.ankle, goal, weight)]
    short = float(u.from_metres(0.01))                   # 1 cm short on the plant
    error = np.full((m.n_frames, 1), np.nan)
    error[a:b, 0] = short
    res = ik.IKResult(m, error, np.full_like(error, np.nan), None,
                      np.zeros(m.n_frames, dtype=np.intp), np.ones(m.n_frames, dtype=bool),
                      (sk.names[foot.ankle],), 1e-5, 1e-4)
    stretched, bones = _stretch_legs(m, res, rig, effectors, found, u, DEFAULT_STRETCH)
    thigh, shank = foot.knee, foot.ankle
    L0 = {j: np.linalg.norm(m.translations[:, j], axis=-1) for j in (thigh, shank)}
    L1 = {j: np.linalg.norm(stretched.translations[:, j], axis=-1) for j in (thigh, shank)}
    gain = {j: L1[j] - L0[j] for j in (thigh, shank)}
    total = gain[thigh] + gain[shank]
    # The full shortfall on the plant, never less; split by length; along the bone.
    np.testing.assert_allclose(total[a:b], short, rtol=1e-9)
    assert np.all(total >= -1e-12)
    np.testing.assert_allclose(gain[thigh][a:b] / gain[shank][a:b],
                               np.median(L0[thigh]) / np.median(L0[shank]), rtol=1e-9)
    for j in (thigh, shank):
        unit0 = m.translations[:, j] / L0[j][:, None]
        unit1 = stretched.translations[:, j] / L1[j][:, None]
        np.testing.assert_allclose(unit1, unit0, atol=1e-12)
        assert bones[sk.names[j]]["max_m"] == pytest.approx(
            float(u.to_metres(gain[j].max())), rel=1e-9)
    others = [j for j in range(sk.n_joints) if j not in (thigh, shank)]
    np.testing.assert_array_equal(stretched.translations[:, others], m.translations[:, others])
    # Capped at the stretch allowed.
    error[a:b, 0] = float(u.from_metres(1.0))
    _, capped = _stretch_legs(m, res, rig, effectors, found, u, DEFAULT_STRETCH)
    leg = sk.bone_lengths[thigh] + sk.bone_lengths[shank]
    assert sum(capped[sk.names[j]]["max_m"] for j in (thigh, shank)) == pytest.approx(
        float(u.to_metres(DEFAULT_STRETCH * leg)), rel=1e-6)
    # No stretch allowed, or no position channels: nothing changes.
    same, _ = _stretch_legs(m, res, rig, effectors, found, u, 0.0)
    assert same is m
