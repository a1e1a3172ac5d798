"""Edit-file validation: every key checked, messages name the key path."""

from __future__ import annotations

import pytest

from mocapcli.errors import SpecError
from mocapcli.ops.spacetime.spec import EDIT_KEYS, parse_edit


def test_empty_edit_is_identity():
    for data in (None, {}):
        spec = parse_edit(data)
        assert spec.is_identity
        assert spec.gravity is None and spec.time_scale == 1.0


def test_full_edit_parses():
    spec = parse_edit({
        "gravity": 1.62, "input_gravity": 9.8, "flight_time": "keep", "time_scale": 1.2,
        "phases": [{"index": 2, "duration_scale": 1.5}, {"index": 4, "duration": 0.3}],
        "footprints": [{"index": 3, "move": [0.2, 0.0], "rotate_deg": 15},
                       {"index": 5, "move": [0.0, 0.1, 0.0]}],
        "widen": 0.1, "obstacle": {"handle": "com", "time": 0.8, "min_height": 1.2},
        "mass_scale": 1.3, "leg_scale": 1.1, "locked_joint": {"joint": "LeftLeg"},
        "balance": 1, "soft_landing": 0.5, "slippery": 2, "friction": 0.6,
        "exact_flights": True, "contacts": [{"foot": "left", "frames": [0, 40]}],
        "description": "everything"})
    assert spec.gravity == 1.62 and spec.flight_time == "keep"
    assert spec.phases[1].duration == 0.3 and spec.phases[0].duration_scale == 1.5
    assert spec.footprints[0].move == (0.2, 0.0) and spec.footprints[0].rotate_deg == 15
    assert len(spec.footprints[1].move) == 3
    assert spec.obstacles[0].handle == "com" and spec.obstacles[0].min_height == 1.2
    assert spec.locked_joint == "LeftLeg" and spec.locked_angle == "mean"
    assert spec.contacts[0].first == 0 and spec.contacts[0].last == 40
    assert not spec.is_identity
    assert set(spec.to_dict()) <= set(EDIT_KEYS)


@pytest.mark.parametrize("data, message", [
    ({"gravty": 1.62}, "edit.gravty: unknown key 'gravty'"),
    ({"gravity": -1.62}, "edit.gravity: must be positive, got -1.62"),
    ({"gravity": 0}, "edit.gravity: must be positive"),
    ({"gravity": "moon"}, "edit.gravity: expected a number, got 'moon'"),
    ({"gravity": True}, "edit.gravity: expected a number"),
    ({"time_scale": 0}, "edit.time_scale: must be positive"),
    ({"flight_time": "long"}, "edit.flight_time: expected 'scale' or 'keep'"),
    ({"footprints": [{"index": -1}]}, "edit.footprints[0].index: must be zero or positive"),
    ({"footprints": [{"index": 1.5}]}, "edit.footprints[0].index: expected an integer"),
    ({"footprints": [{"move": [1, 2]}]}, "edit.footprints[0]: missing required key 'index'"),
    ({"footprints": [{"index": 0, "move": [1, 2, 3, 4]}]},
     "edit.footprints[0].move: expected 2 or 3 numbers"),
    ({"footprints": [{"index": 0, "move": [1, "a"]}]}, "edit.footprints[0].move[1]: expected"),
    ({"footprints": [{"index": 0, "shift": [1, 2]}]}, "edit.footprints[0].shift: unknown key"),
    ({"footprints": [{"index": 0}, {"index": 0}]}, "edit.footprints[0]: footprint 0 is edited"),
    ({"footprints": [{"index": 0, "rotate_deg": 270}]}, "edit.footprints[0].rotate_deg: must"),
    ({"phases": [{"index": 1}]}, "edit.phases[0]: give exactly one of"),
    ({"phases": [{"index": 1, "duration": 0.2, "duration_scale": 2}]},
     "edit.phases[0]: give exactly one of"),
    ({"phases": "all"}, "edit.phases: expected a list of mappings"),
    ({"phases": [{"index": 2, "duration": 0.2}, {"index": 2, "duration_scale": 2}]},
     "edit.phases[0]: phase 2 is edited more than once"),
    ({"obstacle": {"time": 1.0}}, "edit.obstacle: missing required key 'min_height'"),
    ({"obstacle": [{"time": 1.0, "min_height": -1}]}, "edit.obstacle[0].min_height: must be"),
    ({"obstacle": {"time": 1.0, "until": 0.5, "min_height": 1}}, "edit.obstacle.until: must"),
    ({"mass_scale": 0}, "edit.mass_scale: must be positive"),
    ({"balance": -1}, "edit.balance: must be zero or positive"),
    ({"friction": -0.1}, "edit.friction: must be zero or positive"),
    ({"exact_flights": "yes"}, "edit.exact_flights: expected true or false"),
    ({"locked_joint": {"angle": "mean"}}, "edit.locked_joint: missing required key 'joint'"),
    ({"locked_joint": {"joint": "LeftLeg", "angle": "bent"}}, "edit.locked_joint.angle"),
    ({"contacts": [{"foot": "left", "frames": [5]}]}, "edit.contacts[0].frames: expected"),
    ({"contacts": [{"foot": "left", "frames": [5, 5]}]}, "edit.contacts[0].frames: a stance"),
    ([1, 2], "edit: expected a mapping"),
])
def test_bad_edits_name_the_key_path(data, message):
    with pytest.raises(SpecError) as err:
        parse_edit(data)
    assert message in str(err.value)
