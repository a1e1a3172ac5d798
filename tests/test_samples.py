"""The generated sample motions in ``data-samples/``: reproducible and physically sound.

A fresh clone tries every command on these files, and the style, DTW, retargeting and
spacetime tests build on them, so their claims are checked on the committed files
themselves, with the project's own reader, kinematics, mass model and units. Nothing
here reads ``mocapcli.samples`` internals except the foot geometry (to locate the heel
contact point, which is not a joint) and the design constants the tests compare with.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mocapcli import samples
from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.heading import facing, heading_angles
from mocapcli.core.kinematics import centre_of_mass, world_positions, world_transforms
from mocapcli.core.motion import Motion
from mocapcli.io.bvh import DEFAULT_PRECISION, channel_values, read_bvh

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data-samples"
SCRIPT = REPO / "scripts" / "make_samples.py"
MOVING = ("walk.bvh", "walk_tired.bvh", "walk_fast.bvh", "run.bvh", "jump.bvh")
GAITS = ("walk.bvh", "walk_tired.bvh", "walk_fast.bvh", "run.bvh")

#: Joint positions after a round trip through the 6-decimal BVH text differ from the
#: design by well under 1e-4 cm; the floor is at exactly y = 0 in the design, so any
#: foot point lower than this is a real penetration (the brief allows 1 mm; we need 0.01).
FLOOR_TOL = 1e-3
#: A foot point counts as planted while it is within 1 mm of its resting height.
PLANT_BAND = 0.1
#: A planted point may wander at most 1 mm horizontally over a contact (the brief's bound).
SKATE_TOL = 0.1
#: Horizontal speed (cm/s) of a planted point away from touch-down and lift-off: the
#: design holds it still, so only rounding noise remains (1 cm/s is far above that and
#: far below any visible slide).
PLANT_SPEED_TOL = 1.0
#: Both feet count as off the floor when every foot point is this high (cm).
FLIGHT_CLEARANCE = 0.5
G = 9.81
GRAVITY = np.array([0.0, -G, 0.0])
#: The brief's bound on the fitted acceleration of every flight, per axis, as a fraction
#: of g (the design is exact).
GRAVITY_REL_TOL = 0.01
#: Flights are exact parabolas in the design; the written COM differs from one by the
#: 6-decimal rounding of the channels (~1e-8 m), so a micrometre is a real departure.
PARABOLA_TOL = 1e-6
#: Ground force per unit mass (m/s^2) from second differences of the written COM: the
#: rounding above, differenced twice at 60 fps, gives at most ~1e-4 m/s^2 (and 5e-5 in
#: the flights of these files); a thousandth of g is well above that and far below
#: any force that matters.
FORCE_NOISE = 0.01
#: The friction coefficient the brief holds the samples to ...
MU = 1.0
#: ... and the ratios |F_h| / F_v they should stay well inside, wherever the feet bear
#: a real load (above LOADED): the brief's 0.8 for the jump, half the cone for the run.
JUMP_FRICTION = 0.8
RUN_FRICTION = 0.5
LOADED = 0.05 * G
#: The change of a derivative over k samples grows k times with k where the next
#: derivative is bounded, and stays the same across a jump. Both changes (over 1 and 4
#: samples) are taken at every sample of one dense sampling, so neither can miss a
#: narrow peak the other sees (toe-off puts a step of ~350 m/s^2 into the knee's
#: acceleration); 0.45 lies well between the 0.25 of a smooth curve and the 1 of a jump.
C1_RATIO = 0.45

HUMAN_NAMES = (
    "Hips", "Spine", "Chest", "Neck", "Head", "Head_End",
    "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand", "LeftHand_End",
    "RightShoulder", "RightArm", "RightForeArm", "RightHand", "RightHand_End",
    "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "LeftToeBase_End",
    "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "RightToeBase_End",
)


@cache
def load(name: str) -> Motion:
    return read_bvh(str(DATA / name))


@cache
def transforms(name: str):
    return world_transforms(load(name))


def foot_points(name: str, side: str) -> dict[str, np.ndarray]:
    """World positions (T, 3) of a foot's contact points: the ankle joint, the ball
    (ToeBase), the toe tip (its End Site) and the heel, a point on the sole that is not
    a joint, placed from the ankle joint's world transform."""
    motion = load(name)
    sk = motion.skeleton
    rot, pos = transforms(name)
    foot = samples.Foot.of(sk, side)
    ankle = sk.joint_index(f"{side}Foot")
    heel_local = np.array([0.0, foot.heel[1] - foot.ankle[1], foot.heel[0] - foot.ankle[0]])
    return {"ankle": pos[:, ankle], "ball": pos[:, sk.joint_index(f"{side}ToeBase")],
            "tip": pos[:, sk.joint_index(f"{side}ToeBase_End")],
            "heel": pos[:, ankle] + quat.mul_vec(rot[:, ankle], heel_local)}


def rest_positions(skeleton) -> dict[str, np.ndarray]:
    """World joint positions of the rest pose with the root at its OFFSET."""
    rest = Motion.from_rotations(skeleton, quat.identity((1, skeleton.n_joints)), 1 / 60,
                                 root_positions=skeleton.offsets[:1])
    return dict(zip(skeleton.names, world_positions(rest)[0], strict=True))


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[start, stop)`` of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def contacts(points: np.ndarray, rest: float) -> list[tuple[int, int]]:
    return runs(points[:, 1] < rest + PLANT_BAND)


def lowest_foot_height(name: str) -> np.ndarray:
    """(T,) height of the lowest foot point of either foot."""
    heights = [p[:, 1] for side in ("Left", "Right") for p in foot_points(name, side).values()]
    return np.min(heights, axis=0)


def heel_strikes(name: str, side: str) -> list[int]:
    """Frames where the heel touches down (contacts that start inside the clip)."""
    return [a for a, _ in contacts(foot_points(name, side)["heel"], 0.0) if a > 0]


@cache
def com_m(name: str) -> np.ndarray:
    """(T, 3) whole-body centre of mass in metres, from the project's default mass model."""
    return centre_of_mass(load(name)) * 0.01


def airborne(name: str) -> np.ndarray:
    """(T,) True where nothing touches the floor: every foot point of both feet higher
    than a contact allows."""
    return lowest_foot_height(name) > PLANT_BAND


def ground_force(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Ground reaction per unit mass ``M (c'' - g) / M`` (T - 2, 3), m/s^2, by central
    differences of the written COM at frames 1..T-2, and which of them are in stance
    (some foot on the floor)."""
    com, dt = com_m(name), load(name).frame_time
    accel = (com[2:] - 2 * com[1:-1] + com[:-2]) / dt ** 2
    return accel - GRAVITY, ~airborne(name)[1:-1]


# ---------------------------------------------------------------------------
# Reproducibility and layout
# ---------------------------------------------------------------------------

def test_the_script_regenerates_the_committed_files_byte_for_byte(tmp_path):
    done = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path), "--quiet"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(samples.SAMPLES)
    assert sorted(p.name for p in DATA.glob("*.bvh")) == sorted(samples.SAMPLES)
    stale = [n for n in samples.SAMPLES
             if (tmp_path / n).read_bytes() != (DATA / n).read_bytes()]
    assert not stale, f"data-samples/ is out of date for {stale}: run `make samples`"


#: Other platforms' maths libraries may differ from ours in the last bits (a few ulps,
#: under 1e-13 for values below 1000); a value this close to halfway between two written
#: decimals could then be written differently.
TIE_MARGIN = 1e-11


@pytest.mark.parametrize("name", list(samples.SAMPLES))
def test_no_written_value_is_on_a_rounding_knife_edge(name):
    values = channel_values(samples.SAMPLES[name].make())
    scaled = values * 10.0 ** DEFAULT_PRECISION
    gap = np.abs(scaled - np.floor(scaled) - 0.5) * 10.0 ** -DEFAULT_PRECISION
    assert gap.min() > TIE_MARGIN


def test_the_script_rejects_unknown_names(tmp_path):
    done = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path), "nope.bvh"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert "unknown sample nope.bvh" in done.stderr
    assert not list(tmp_path.iterdir())


def test_the_readme_table_matches_the_files():
    readme = (DATA / "README.md").read_text()
    for name in samples.SAMPLES:
        row = re.search(rf"^\|\s*`{re.escape(name)}`\s*\|\s*(\d+)\s*\|\s*(\d+)\s*\|", readme,
                        re.MULTILINE)
        assert row, f"{name} is not in the README table"
        motion = load(name)
        assert (int(row[1]), int(row[2])) == (motion.n_frames, round(motion.fps))
    assert "CC0" in readme


@pytest.mark.parametrize("name", list(samples.SAMPLES))
def test_info_reports_centimetres_y_up_and_a_human_size(name):
    result = CliRunner().invoke(main, ["info", str(DATA / name), "--json"])
    assert result.exit_code == 0, result.output
    info = json.loads(result.output)
    assert (info["units"]["unit"], info["units"]["up"]) == ("cm", "y")
    # Extent of the joints (head joint to toes; End Sites excluded) of an adult.
    assert 1.4 < info["height_m"] < 1.8
    assert info["frames"] == load(name).n_frames


def test_the_character_is_a_175_cm_t_pose_facing_plus_z():
    sk = load("walk.bvh").skeleton
    assert sk.names == HUMAN_NAMES
    ends = {sk.names[sk.parents[j]] for j in np.flatnonzero(sk.end_sites)}
    assert ends == {"Head", "LeftHand", "RightHand", "LeftToeBase", "RightToeBase"}
    assert sk.channels[0] == ("Xposition", "Yposition", "Zposition",
                              "Zrotation", "Xrotation", "Yrotation")
    assert all(sk.channels[j] == ("Zrotation", "Xrotation", "Yrotation")
               for j in range(1, sk.n_joints) if not sk.end_sites[j])
    at = rest_positions(sk)
    pos = np.array(list(at.values()))
    assert at["Head_End"][1] == pytest.approx(175.0)
    assert at["LeftToeBase_End"][1] == 0.0 and at["RightToeBase_End"][1] == 0.0
    # Arms straight out along +-X at one height, legs straight down.
    for side, sign in (("Left", 1), ("Right", -1)):
        arm = np.array([at[f"{side}{n}"] for n in ("Arm", "ForeArm", "Hand", "Hand_End")])
        assert np.all(np.diff(sign * arm[:, 0]) > 0) and np.ptp(arm[:, 1:], axis=0).max() == 0
        leg = np.array([at[f"{side}{n}"] for n in ("UpLeg", "Leg", "Foot")])
        assert np.ptp(leg[:, [0, 2]], axis=0).max() == 0
    assert facing(pos[None], sk, "y")[0] == pytest.approx([0.0, 0.0, 1.0])
    # Every moving sample uses this very skeleton; only the root has positions, so
    # bone lengths cannot change.
    for name in MOVING:
        other = load(name).skeleton
        assert other.same_topology(sk) and np.array_equal(other.offsets, sk.offsets)
        assert not other.animated_translation[1:].any()


def test_the_retarget_target_is_a_taller_mixamo_t_pose():
    motion = load("target_tall.bvh")
    sk = motion.skeleton
    real = [n for j, n in enumerate(sk.names) if not sk.end_sites[j]]
    assert all(n.startswith("mixamorig:") for n in real)
    assert {"mixamorig:Spine1", "mixamorig:Spine2"} <= set(real)
    assert "mixamorig:Chest" not in real
    assert {n.removeprefix("mixamorig:") for n in real} - {"Spine1", "Spine2"} == \
        set(HUMAN_NAMES) - {"Chest"} - {n for n in HUMAN_NAMES if n.endswith("_End")}
    assert all(sk.rotation_order(sk.joint_index(n)) == "ZYX" for n in real)
    assert 2 <= motion.n_frames <= 10
    assert np.all(quat.angle(motion.rotations, quat.identity()) == 0)
    pos = world_positions(motion)[0]
    top = pos[sk.joint_index("mixamorig:Head_End"), 1]
    hip = pos[sk.joint_index("mixamorig:LeftUpLeg"), 1]
    assert top == pytest.approx(190.0)
    assert pos[:, 1].min() == 0.0
    human = rest_positions(load("walk.bvh").skeleton)
    human_top, human_hip = human["Head_End"][1], human["LeftUpLeg"][1]
    assert hip / top > human_hip / human_top + 0.015  # clearly longer legs


# ---------------------------------------------------------------------------
# Feet: on the floor, never through it, never sliding
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", MOVING)
def test_nothing_goes_below_the_floor(name):
    assert lowest_foot_height(name).min() >= -FLOOR_TOL
    assert transforms(name)[1][..., 1].min() >= -FLOOR_TOL


@pytest.mark.parametrize("name", MOVING)
@pytest.mark.parametrize("side", ["Left", "Right"])
def test_planted_points_do_not_skate(name, side):
    points = foot_points(name, side)
    rests = {"heel": 0.0, "ball": points["ball"][:, 1].min(), "tip": 0.0}
    for what, rest in rests.items():
        p = points[what]
        found = contacts(p, rest)
        # Every foot plants at least four times in a gait clip (twice in the jump),
        # so the check below is never vacuous.
        assert len(found) >= (2 if name == "jump.bvh" else 4), what
        for a, b in found:
            spot = p[(a + b) // 2, [0, 2]]
            drift = np.linalg.norm(p[a:b][:, [0, 2]] - spot, axis=-1).max()
            assert drift <= SKATE_TOL, f"{what} slides {drift * 10:.2f} mm in frames {a}-{b}"
            if b - a >= 5:
                # Away from touch-down and lift-off the point is at rest.
                inner = p[a + 2:b - 2, [0, 2]]
                speed = np.linalg.norm(inner[1:] - inner[:-1], axis=-1).max() * load(name).fps
                assert speed <= PLANT_SPEED_TOL, f"{what} moves at {speed:.3g} cm/s"
    # The ankle joint stays put while the whole foot is flat (heel and toe tip down).
    flat = (points["heel"][:, 1] < PLANT_BAND) & (points["tip"][:, 1] < PLANT_BAND)
    assert len(runs(flat)) >= 2
    for a, b in runs(flat):
        ankle = points["ankle"][a:b][:, [0, 2]]
        assert np.linalg.norm(ankle - ankle[(b - a) // 2], axis=-1).max() <= SKATE_TOL


@pytest.mark.parametrize("name", GAITS)
def test_heel_strike_then_toe_off(name):
    """Each stance begins on the heel, toes up, and ends on the toe tip, heel up."""
    for side in ("Left", "Right"):
        points = foot_points(name, side)
        heel, tip = contacts(points["heel"], 0.0), contacts(points["tip"], 0.0)
        whole = [(a, b) for a, b in heel if a > 0 and b < load(name).n_frames]
        assert len(whole) >= 3
        for a, b in whole:
            assert points["tip"][a, 1] > 1.0  # toes still up when the heel lands
            stance = [(c, d) for c, d in tip if c < b and d > a]
            assert len(stance) == 1
            c, d = stance[0]
            assert a < c and d > b  # the toes come down after the heel, and leave after it
            assert points["heel"][d - 1, 1] > 1.0  # heel well up at toe-off


# ---------------------------------------------------------------------------
# Timing, style and the special motions
# ---------------------------------------------------------------------------

@pytest.mark.parametrize(("name", "period", "stride"), [
    ("walk.bvh", samples.NORMAL.period, samples.NORMAL.stride),
    ("walk_tired.bvh", samples.TIRED.period, samples.TIRED.stride),
    ("run.bvh", samples.RUN.period, samples.RUN.stride),
])
def test_gait_period_and_stride_are_the_designed_ones(name, period, stride):
    motion = load(name)
    frames = round(period * motion.fps)
    left, right = heel_strikes(name, "Left"), heel_strikes(name, "Right")
    assert len(left) >= 4 and len(right) >= 4
    assert set(np.diff(left)) == {frames} and set(np.diff(right)) == {frames}
    # Steps alternate, half a cycle apart.
    assert {(r - l) % frames for l in left for r in right} == {frames // 2}
    heel = foot_points(name, "Left")["heel"]
    assert np.diff(heel[left, 2]) == pytest.approx(stride, abs=1e-4)
    # The clip repeats exactly: same local pose a cycle later, root a stride ahead.
    rot = motion.rotations
    assert quat.angle(rot[frames:], rot[:-frames]).max() < 1e-7
    step = motion.root_positions[frames:] - motion.root_positions[:-frames]
    assert step == pytest.approx(np.broadcast_to([0.0, 0.0, stride], step.shape), abs=1e-5)


def _in_heading(name: str, joint: str) -> np.ndarray:
    """(T,) forward offset of a joint from the hips, along the character's facing."""
    motion = load(name)
    pos = transforms(name)[1]
    fwd = facing(pos, motion.skeleton, "y")
    return np.sum((pos[:, motion.skeleton.joint_index(joint)] - pos[:, 0]) * fwd, axis=-1)


@pytest.mark.parametrize("name", GAITS)
def test_arms_swing_against_the_legs(name):
    for side, other in (("Left", "Right"), ("Right", "Left")):
        hand, same, opposite = (_in_heading(name, j) for j in
                                (f"{side}Hand", f"{side}Foot", f"{other}Foot"))
        # (Running feet move far from sinusoidally, hence the loose bound.)
        assert np.corrcoef(hand, same)[0, 1] < -0.5
        assert np.corrcoef(hand, opposite)[0, 1] > 0.5


def test_the_walking_pelvis_bobs_twice_and_sways_once_per_cycle():
    motion = load("walk.bvh")
    per_cycle = round(samples.NORMAL.period * motion.fps)
    root = motion.root_positions[:5 * per_cycle]  # whole cycles
    spectrum = {axis: np.abs(np.fft.rfft(root[:, axis] - root[:, axis].mean()))
                for axis in (0, 1)}
    assert np.argmax(spectrum[1]) == 2 * 5  # vertical: two bumps per cycle
    assert np.argmax(spectrum[0]) == 5      # lateral: once toward each stance foot
    assert 2.0 < np.ptp(root[:, 1]) < 5.0 and 3.0 < np.ptp(root[:, 0]) < 6.0


@pytest.mark.parametrize(("name", "low", "high"), [
    ("walk.bvh", 5.0, 30.0), ("walk_tired.bvh", 20.0, 45.0), ("walk_fast.bvh", 5.0, 30.0)])
def test_knees_flex_slightly_in_stance(name, low, high):
    motion = load(name)
    for side in ("Left", "Right"):
        points = foot_points(name, side)
        flat = (points["heel"][:, 1] < PLANT_BAND) & (points["tip"][:, 1] < PLANT_BAND)
        knee = np.degrees(quat.angle(
            motion.rotations[:, motion.skeleton.joint_index(f"{side}Leg")], quat.identity()))
        assert low < knee[flat].min() and knee[flat].max() < high
        assert knee.max() > 55.0  # and bend well in the swing


def test_the_jump_crouches_swings_the_arms_and_recovers():
    name = "jump.bvh"
    motion = load(name)
    airborne = runs(lowest_foot_height(name) > FLIGHT_CLEARANCE)[0]
    before = slice(0, airborne[0])
    pos = transforms(name)[1]
    sk = motion.skeleton
    height = motion.root_positions[:, 1]
    assert height[before].min() < height[0] - 20  # countermovement
    assert height[airborne[1]:].min() < height[-1] - 20  # landing absorbed, then up again
    assert height[-1] == pytest.approx(height[0], abs=0.5)
    # Upper-arm angle from hanging straight down, positive forward (in the heading).
    arm = pos[:, sk.joint_index("LeftForeArm")] - pos[:, sk.joint_index("LeftArm")]
    fwd = facing(pos, sk, "y")
    swing = np.degrees(np.arctan2(np.sum(arm * fwd, axis=-1), -arm[:, 1]))
    assert swing[before].min() < -40  # arms swung back in the countermovement
    assert swing[airborne[0]] > 100  # and thrown forward and up at take-off


def _trunk_flexion_deg(name: str) -> np.ndarray:
    """Forward lean of the Hips->Neck line from the vertical, per frame, in the
    character's own heading (positive forward)."""
    motion = load(name)
    pos = transforms(name)[1]
    sk = motion.skeleton
    trunk = pos[:, sk.joint_index("Neck")] - pos[:, 0]
    fwd = facing(pos, sk, "y")
    return np.degrees(np.arctan2(np.sum(trunk * fwd, axis=-1), trunk[:, 1]))


def _arm_swing_cm(name: str) -> float:
    """Peak-to-peak forward travel of the left hand relative to the hips, in heading."""
    motion = load(name)
    pos = transforms(name)[1]
    fwd = facing(pos, motion.skeleton, "y")
    hand = pos[:, motion.skeleton.joint_index("LeftHand")] - pos[:, 0]
    return float(np.ptp(np.sum(hand * fwd, axis=-1)))


def _local_range_deg(name: str, joint: str) -> float:
    q = load(name).rotations[:, load(name).skeleton.joint_index(joint)]
    return float(np.degrees(quat.angle(q, quat.average(q)).max()))


def _mean_angle_deg(name: str, joint: str) -> float:
    q = load(name).rotations[:, load(name).skeleton.joint_index(joint)]
    return float(np.degrees(quat.angle(q, quat.identity()).mean()))


def test_the_tired_walk_is_unmistakably_tired():
    normal, tired = "walk.bvh", "walk_tired.bvh"
    # Slumped: the trunk leans much further forward, the spine and head bend.
    assert _trunk_flexion_deg(tired).mean() > _trunk_flexion_deg(normal).mean() + 10
    for joint in ("Spine", "Chest", "Head"):
        assert _mean_angle_deg(tired, joint) > _mean_angle_deg(normal, joint) + 2, joint
    # Arms hardly swing.
    assert _arm_swing_cm(tired) < 0.5 * _arm_swing_cm(normal)
    assert _local_range_deg(tired, "LeftArm") < 0.5 * _local_range_deg(normal, "LeftArm")
    # Slower cadence, shorter strides, bent knees.
    period = {n: np.diff(heel_strikes(n, "Left")).mean() / load(n).fps for n in (normal, tired)}
    assert period[tired] > 1.1 * period[normal]
    travel = {n: load(n).root_positions[-1, 2] / load(n).duration for n in (normal, tired)}
    stride = {n: travel[n] * period[n] for n in (normal, tired)}
    assert stride[tired] < 0.8 * stride[normal]
    assert _mean_angle_deg(tired, "LeftLeg") > _mean_angle_deg(normal, "LeftLeg") + 5


def test_walk_fast_has_another_cadence_wobbling_timing_and_heading():
    name = "walk_fast.bvh"
    motion = load(name)
    cycles = np.concatenate([np.diff(heel_strikes(name, s)) for s in ("Left", "Right")])
    assert cycles.mean() / motion.fps == pytest.approx(samples.FAST.period, rel=0.03)
    assert np.ptp(cycles) >= 2  # the timing varies by a few frames from cycle to cycle
    # Steps alternate left, right, left...
    strikes = sorted((f, s) for s in ("Left", "Right") for f in heel_strikes(name, s))
    assert len(strikes) >= 8
    assert all(a[1] != b[1] for a, b in zip(strikes, strikes[1:], strict=False))
    pos = transforms(name)[1]
    yaw = np.degrees(heading_angles(facing(pos, motion.skeleton, "y"), "y"))
    assert yaw.mean() == pytest.approx(samples.FAST_HEADING, abs=0.5)
    travel = motion.root_positions[-1] - motion.root_positions[0]
    assert np.degrees(np.arctan2(travel[0], travel[2])) == pytest.approx(
        samples.FAST_HEADING, abs=0.5)
    # The normal style: arm swing and trunk posture as in walk.bvh, within a few degrees.
    assert _local_range_deg(name, "LeftArm") == pytest.approx(
        _local_range_deg("walk.bvh", "LeftArm"), abs=3)
    assert _trunk_flexion_deg(name).mean() == pytest.approx(
        _trunk_flexion_deg("walk.bvh").mean(), abs=2)


def test_the_run_has_flight_phases():
    name = "run.bvh"
    flights = [r for r in runs(lowest_foot_height(name) > FLIGHT_CLEARANCE) if r[1] - r[0] >= 3]
    assert len(flights) >= 6  # two per stride, five strides
    # In flight nothing touches: the lowest point of either foot is well off the floor.
    assert all(lowest_foot_height(name)[a:b].min() > FLIGHT_CLEARANCE for a, b in flights)
    duty = np.mean([b - a for a, b in contacts(foot_points(name, "Left")["ball"], 2.0)])
    assert duty < 0.5 * round(samples.RUN.period * load(name).fps)


def test_the_jump_flight_is_ballistic():
    name = "jump.bvh"
    motion = load(name)
    com = com_m(name)
    airborne = runs(lowest_foot_height(name) > FLIGHT_CLEARANCE)
    assert len(airborne) == 1
    a, b = airborne[0]
    assert (b - a) / motion.fps >= 0.3
    t = motion.times[a:b]
    height = np.polynomial.polynomial.Polynomial.fit(t, com[a:b, 1], 2).convert()
    assert 2 * height.coef[2] == pytest.approx(-G, rel=GRAVITY_REL_TOL)
    # Not just on average: the path is that parabola to a tenth of a millimetre.
    assert np.abs(height(t) - com[a:b, 1]).max() < 1e-4
    for axis in (0, 2):
        line = np.polynomial.polynomial.Polynomial.fit(t, com[a:b, axis], 1).convert()
        assert np.abs(line(t) - com[a:b, axis]).max() < 1e-4  # constant velocity
    speed = np.polynomial.polynomial.Polynomial.fit(t, com[a:b, 2], 1).convert().coef[1]
    assert speed > 1.0  # forward, as a broad jump goes
    # From standing to standing, about 1.5 m further on, feet flat at both ends.
    for frame in (0, -1):
        for side in ("Left", "Right"):
            points = foot_points(name, side)
            assert points["heel"][frame, 1] < PLANT_BAND and points["tip"][frame, 1] < PLANT_BAND
    moved = motion.root_positions[-1] - motion.root_positions[0]
    assert moved[2] == pytest.approx(samples.JUMP.distance, abs=0.5)
    assert moved[1] == pytest.approx(0.0, abs=0.5)


@pytest.mark.parametrize(("name", "count", "shortest"), [("run.bvh", 10, 5), ("jump.bvh", 1, 22)])
def test_every_flight_is_ballistic_on_every_axis(name, count, shortest):
    """Nothing but gravity acts while no foot touches the floor: a quadratic fit of the
    centre of mass over the flight's frames accelerates at -g vertically and 0 along
    both horizontal axes (to 1 % of g), and the path is that parabola."""
    motion, com = load(name), com_m(name)
    flights = runs(airborne(name))
    assert len(flights) == count
    for a, b in flights:
        assert b - a >= shortest
        t = motion.times[a:b] - motion.times[a:b].mean()
        for axis, expected in enumerate(GRAVITY):
            coef = np.polynomial.polynomial.polyfit(t, com[a:b, axis], 2)
            assert abs(2 * coef[2] - expected) <= GRAVITY_REL_TOL * G, (a, b, axis)
            fitted = np.polynomial.polynomial.polyval(t, coef)
            assert np.abs(fitted - com[a:b, axis]).max() < PARABOLA_TOL


@pytest.mark.parametrize(("name", "friction"), [("run.bvh", RUN_FRICTION),
                                                ("jump.bvh", JUMP_FRICTION)])
def test_the_floor_pushes_inside_the_friction_cone(name, friction):
    """In stance the ground reaction that moves the centre of mass, ``M (c'' - g)``,
    points up (the floor cannot pull) and no more sideways than friction allows
    (``|F_h| <= mu F_v``, mu = 1) in every frame, and where the feet bear a real load
    its friction ratio stays well inside that."""
    force, stance = ground_force(name)
    assert stance.sum() > 0.5 * len(stance)
    up = force[stance, 1]
    across = np.hypot(force[stance, 0], force[stance, 2])
    assert up.min() >= -FORCE_NOISE
    worst = np.argmax(across - MU * up)
    assert across[worst] <= MU * up[worst] + FORCE_NOISE, \
        f"|F_h| = {across[worst]:.3g} against F_v = {up[worst]:.3g} m/s^2 per kg"
    loaded = up > LOADED
    # Loaded are all but the frames at the very start and end of a contact.
    assert loaded.sum() >= 0.8 * len(up)
    assert (across[loaded] / up[loaded]).max() <= friction


@pytest.mark.parametrize("make", [samples.run, samples.jump])
def test_the_ground_force_never_jumps(make):
    """The centre of mass is C2: the ground force rises from zero at every touch-down
    and falls back to zero at every take-off, with no impulse. Sampled densely, its
    largest change over 1 sample is about a quarter of that over 4 (a jump in force
    would make them the same)."""
    com = centre_of_mass(dense(make)) * 0.01
    force = np.diff(com, n=2, axis=0) * dense(make).fps ** 2
    change = [np.abs(force[k:] - force[:-k]).max() for k in (1, 4)]
    assert change[0] < C1_RATIO * change[1]
    assert change[1] > 0.1  # (m/s^2: the force does change)


@cache
def dense(make) -> Motion:
    """A sample's curves sampled at 480 fps (the files are the same curves at 60)."""
    return make(fps=480)


def _velocity_change(positions: np.ndarray, fps: float, k: int) -> float:
    """Largest change of velocity (cm/s) over ``k`` samples, at any sample."""
    return float(np.abs(positions[2 * k:] - 2 * positions[k:-k] + positions[:-2 * k]).max()
                 * fps / k)


@pytest.mark.parametrize("make", [samples.walk, samples.walk_fast, samples.run, samples.jump])
def test_motion_is_c1(make):
    """Velocity never jumps: sampled densely, the largest change of velocity over one
    sample is about a quarter of that over four (a jump in velocity would make them
    the same, a jump in position the first four times larger). Also, the files are
    exactly these curves, sampled at 60 fps."""
    fine = dense(make)
    pos = world_positions(fine)
    kicks = [_velocity_change(pos, fine.fps, k) for k in (1, 4)]
    assert kicks[0] < C1_RATIO * kicks[1]
    assert kicks[0] < 100.0  # cm/s: no large kick anywhere either
    every = round(fine.fps / 60)
    written = transforms(f"{make.__name__}.bvh")[1]
    assert np.abs(pos[::every] - written).max() < 1e-3
