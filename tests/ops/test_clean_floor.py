"""Floor (``floor``, ``clean --floor``): nothing below the floor, planted feet on it."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import real_file

from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError, SpecError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.clean.floor import (
    FloorHeight,
    _body_points,
    _foot_points,
    lift_curve,
    parse_floor,
    place_on_floor,
)
from mocapcli.ops.contacts import detect, runs
from mocapcli.ops.timing import trim
from mocapcli.samples import jump, walk

#: Walks at 30, 60 and 120 fps from four sources, 3 s of each.
#: (CMU 12_01 is not one: its plants descend 3 cm over three seconds, a sloping floor
#: that no vertical move can level.)
CLIPS = ("bandai-namco/dataset-1/dataset-1_walk_normal_001.bvh", "iclone-cmu-mocap/007_01.bvh",
         "deep-motion-editing-xia/neutral_01_000.bvh", "jaanga-cookbook/bvh-cmu-daz/16_15.bvh")
CROP_S = 3.0
#: The floors tried (metres): on the ground, and raised.
FLOORS = ("0", "0.25", "auto")
#: Float rounding of a height after adding a shift (file units).
ROUNDING = 1e-9
#: Planted feet stand on the floor: each plant of the lower foot's toe touches it (its
#: lowest point over the plant), the median of those touches within 2 mm (a plant
#: lower than the median is lifted onto the floor, and the lift's blend raises the
#: plants next to it a little), and every one within the recording's own
#: plant-to-plant variation (CMU 16_15's plants differ by up to 1 cm in height).
PLANTED_MEDIAN_M = 0.002
PLANT_SPREAD_M = 0.015
#: How deep the test sinks a stretch of the clip into the floor (metres).
SINK_M = 0.04


def _clip(real_data, name) -> Motion:
    m = read_bvh(real_file(real_data, name))
    return trim(m, 0, min(m.n_frames, int(round(CROP_S / m.frame_time))))


def _check_on_floor(m: Motion, floor_height: float) -> None:
    """Nothing below ``floor_height`` (file units); planted feet on it."""
    u = resolve_units(m)
    height = world_positions(m)[..., u.up_index]
    assert height[:, _body_points(m.skeleton)].min() >= floor_height - ROUNDING
    found = detect(m)
    touches = [u.to_metres(np.array([height[a:b, joints].min()
                                     for a, b in runs(found.mask[:, k])]) - floor_height)
               for k, (p, joints) in enumerate(zip(found.points, _foot_points(m, found),
                                                   strict=True)) if p.role == "toe"]
    # The lower foot stands on the floor; the other keeps the height difference the
    # recording has between its feet (a vertical move cannot change it).
    lower = min((t for t in touches if t.size), key=lambda t: float(np.median(t)))
    assert abs(float(np.median(lower))) <= PLANTED_MEDIAN_M
    assert np.all(np.abs(lower) <= PLANT_SPREAD_M)


@pytest.mark.parametrize("name", CLIPS)
@pytest.mark.parametrize("floor", FLOORS)
def test_nothing_below_and_planted_feet_on_the_floor(real_data, name, floor):
    m = _clip(real_data, name)
    out = place_on_floor(m, parse_floor(floor))
    u = resolve_units(m)
    target = out.report["floor"]
    if floor != "auto":
        assert target == pytest.approx(float(u.from_metres(float(floor))))
    _check_on_floor(out.motion, target)
    # Only the root moved, and only along the up axis.
    assert np.array_equal(out.motion.rotations, m.rotations)
    moved = out.motion.translations - m.translations
    moved[:, 0, u.up_index] = 0.0
    assert not moved.any()


def test_a_stretch_sunk_into_the_floor_is_lifted_out(real_data):
    m = _clip(real_data, CLIPS[2])
    u = resolve_units(m)
    tr = m.translations.copy()
    T = m.n_frames
    bump = np.sin(np.pi * np.clip((np.arange(T) - T / 3) / (T / 3), 0, 1)) ** 2
    tr[:, 0, u.up_index] -= float(u.from_metres(SINK_M)) * bump
    sunk = m.replace(translations=tr)
    level = place_on_floor(m, FloorHeight(None)).report["floor"]
    out = place_on_floor(sunk, FloorHeight(float(u.to_metres(level))))
    assert out.report["shift_m"] + out.report["max_lift_m"] >= 0.5 * SINK_M
    _check_on_floor(out.motion, level)


def test_the_lift_covers_every_depth_and_has_no_step():
    depth = np.zeros(100)
    depth[[20, 21, 60]] = [1.0, 3.0, 2.0]
    lift = lift_curve(depth, 6)
    assert np.all(lift >= depth)
    assert lift[0] == 0 and lift[-1] == 0
    assert np.max(np.abs(np.diff(lift))) < 1.0        # steps of 3 are spread over 6 frames


def test_sample_clips():
    out = place_on_floor(jump(), FloorHeight(0.0))
    _check_on_floor(out.motion, 0.0)
    out = place_on_floor(walk(), FloorHeight(-0.5))
    assert out.report["floor"] == pytest.approx(-50.0)
    _check_on_floor(out.motion, -50.0)


@pytest.mark.parametrize("text", ["low", "1e5", "", "nan"])
def test_parse_errors(text):
    with pytest.raises(SpecError, match="^floor: "):
        parse_floor(text)


def test_a_root_without_a_vertical_channel_is_refused():
    m = walk()
    sk = m.skeleton
    channels = (tuple(c for c in sk.channels[0] if c[0] != "Y" or "rotation" in c),) \
        + sk.channels[1:]
    fixed = sk.with_channels(channels)
    tr = m.translations.copy()
    tr[:, 0, 1] = fixed.offsets[0, 1]
    with pytest.raises(MotionError, match="^floor: the root joint"):
        place_on_floor(Motion(fixed, m.rotations, tr, m.frame_time), FloorHeight(0.0))
