"""Style machines on real walks (Bandai dataset-1: normal, tired and happy, one clip each):
synthesis between two styles lies between them in style and in timing, does not pop, and
keeps its planted feet still; bad input is one clear error."""

from __future__ import annotations

import numpy as np
import pytest

from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MocapError
from mocapcli.io import bvh
from mocapcli.ops.clean.feet import angular_speeds
from mocapcli.ops.contacts import detect, skating
from mocapcli.ops.style.features import SkeletonMismatch
from mocapcli.ops.style.machine.learn import TooFewFrames, style_machine_learn
from mocapcli.ops.style.machine.measures import cycle_period, style_measures
from mocapcli.ops.style.machine.model import StyleVectorError
from mocapcli.ops.style.machine.synth import glide, state_path, style_machine_synth
from tests.conftest import real_file

STYLES = ("normal", "tired", "happy")
CLIP = "bandai-namco/dataset-1/dataset-1_walk_{}_001.bvh"
#: Bandai files are in centimetres.
METRES_PER_UNIT = 0.01
#: Seconds synthesized per case: about seven cycles.
DURATION = 8.0
#: The issue's bound on the median speed of planted feet (m/s).
PLANTED_SPEED_MAX = 0.01
#: Pairs and weights tested (weight of the second style).
PAIRS = [("normal", "tired"), ("normal", "happy"), ("tired", "happy")]
WEIGHTS = (0.25, 0.5, 0.75)


@pytest.fixture(scope="module")
def clips(real_data) -> dict[str, Motion]:
    return {s: bvh.read_bvh(str(real_file(real_data, CLIP.format(s)))) for s in STYLES}


@pytest.fixture(scope="module")
def learned(clips):
    return style_machine_learn(clips, styles=STYLES)


@pytest.fixture(scope="module")
def training_measures(clips):
    return {s: {**style_measures(m, "y", METRES_PER_UNIT), "period": cycle_period(m, "y")}
            for s, m in clips.items()}


def _between(x, a, b):
    return min(a, b) <= x <= max(a, b)


def test_learning_report(learned):
    r = learned.report
    assert r["styles"] == list(STYLES)
    ll = np.array(r["log_likelihood_per_frame"])
    assert np.all(np.diff(ll) >= -1e-9)
    # The learned dwell times keep the styles' order of speed: tired slowest, happy fastest.
    p = r["cycle_period_s"]
    assert p["happy"] < p["normal"] < p["tired"]


@pytest.mark.parametrize("pair", PAIRS)
@pytest.mark.parametrize("w", WEIGHTS)
def test_interpolated_style_lies_between(learned, training_measures, pair, w):
    a, b = pair
    out = style_machine_synth(learned.style_machine, style=f"{a}:{1 - w},{b}:{w}",
                              duration=DURATION)
    got = {**style_measures(out.motion, "y", METRES_PER_UNIT),
           "period": cycle_period(out.motion, "y")}
    for key in ("arm_swing_m", "trunk_lean_deg", "period"):
        assert _between(got[key], training_measures[a][key], training_measures[b][key]), \
            (key, got[key], training_measures[a][key], training_measures[b][key])


@pytest.mark.parametrize("style", ["normal:0.5,tired:0.5", "tired:0.5,happy:0.5", "1,0,0"])
def test_no_pop_and_planted_feet_still(learned, clips, style):
    out = style_machine_synth(learned.style_machine, style=style, duration=DURATION).motion
    # Pops: the fastest joint rotation and the fastest root move stay within the
    # training clips' own.
    train_ang = max(angular_speeds(m).max() for m in clips.values())
    assert angular_speeds(out).max() <= train_ang

    def root_speed(m):
        p = m.translations[:, m.skeleton.body_root]
        return np.linalg.norm(np.diff(p, axis=0), axis=1).max() / m.frame_time

    assert root_speed(out) <= max(root_speed(m) for m in clips.values())
    # Planted feet: contacts detected afresh on the output, their median speed.
    u = resolve_units(out, METRES_PER_UNIT, "y")
    found = detect(out, units=METRES_PER_UNIT, up="y")
    assert found.mask.any(axis=0).all()          # every contact point plants somewhere
    assert skating(out, found.mask, found.joints, u)["median"] <= PLANTED_SPEED_MAX


def test_glide_matches_means_and_velocities():
    # Constant velocity means and loose pose variances: the glide is the straight line.
    T = 50
    h = 0.1
    pose_mean = np.zeros((T, 1))
    out = glide(pose_mean, np.full((T, 1), 1e6), np.full((T, 1), 2.0), np.full((T, 1), 1e-3),
                h)
    assert np.allclose(np.diff(out[:, 0]) / h, 2.0, atol=1e-3)
    # Tight pose variances: it is the means.
    m = np.sin(np.arange(T) / 5.0)[:, None]
    out = glide(m, np.full((T, 1), 1e-8), np.zeros((T, 1)), np.ones((T, 1)), h)
    assert np.allclose(out, m, atol=1e-5)


def test_state_path_follows_dwell():
    path = state_path(np.array([2.0, 1.0, 3.0]), 12, 1)
    assert path.tolist() == [1, 2, 2, 2, 0, 0, 1, 2, 2, 2, 0, 0]


def test_bad_input(clips, learned):
    with pytest.raises(TooFewFrames, match="too few frames"):
        style_machine_learn({"short": clips["normal"].frames(slice(0, 40)),
                             "tired": clips["tired"]}, styles=("normal", "tired"))
    with pytest.raises(StyleVectorError, match="2 weights but the model has 3 styles"):
        style_machine_synth(learned.style_machine, style="0.5,0.5")
    with pytest.raises(StyleVectorError, match="unknown style 'sad'"):
        style_machine_synth(learned.style_machine, style="sad:1")
    sk = clips["tired"].skeleton
    other = clips["tired"].replace(skeleton=sk.with_names(
        tuple("Pelvis" if n == "Hips" else n for n in sk.names)))
    with pytest.raises(SkeletonMismatch, match="retarget-ik"):
        style_machine_learn({"a": clips["normal"], "b": other}, styles=("x", "y"))
    with pytest.raises(MocapError, match="2 style names for 3 clips"):
        style_machine_learn(clips, styles=("normal", "tired"))
