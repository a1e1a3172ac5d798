"""Unit and up-axis guesses on the real corpus; explicit units; bad values."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import N_REAL_FILES, all_real_files, chain_skeleton, real_file

from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.units import UNITS, body_height, guess_units, resolve_units
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh

HAND_ONLY = "jaanga-cookbook/bvh-truebones/7106.bvh"


def expected_unit(rel: str) -> str | None:
    """What the corpus notes (SOURCES.md) say each file's unit is."""
    name = rel.rsplit("/", 1)[-1]
    if rel.startswith("yuki-koyama-bvh11/scaled_"):
        return "m"
    if rel.startswith(("yuki-koyama-bvh11/", "deep-motion-editing-xia/", "fairmotion/", "pybvh/")):
        return "cmu"
    if name == "drunk1.bvh":
        return "inch"
    if rel.startswith(("bandai-namco/", "iclone-cmu-mocap/", "jaanga-cookbook/bvh-cmu-daz/",
                       "lafan1-resolved/", "20tab-bvh-python/test_freebvh")):
        return "cm"
    return None  # not stated precisely (MocapBank, Truebones): only checked to be a unit


def test_guesses_on_the_real_corpus(real_data):
    files = all_real_files(real_data)
    assert len(files) == N_REAL_FILES
    wrong = []
    for path in files:
        rel = path.relative_to(real_data).as_posix()
        u = resolve_units(read_bvh(path))
        assert u.unit_source == "guessed" and u.up_source == "guessed"
        want = expected_unit(rel)
        if want is not None and u.unit != want:
            wrong.append(f"{rel}: {u.unit} (want {want})")
        if rel != HAND_ONLY and u.up != "y":
            wrong.append(f"{rel}: up {u.up}")
        if rel != HAND_ONLY and want is not None:
            # the guess makes the body a plausible human size
            assert 1.0 < u.height * u.metres_per_unit < 2.0, rel
    assert not wrong, "\n".join(wrong)


def test_explicit_units_and_numbers(real_data):
    m = read_bvh(real_file(real_data, "bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh"))
    guessed = resolve_units(m)
    for name, scale in UNITS.items():
        u = resolve_units(m, name, "y")
        assert (u.unit, u.metres_per_unit, u.unit_source, u.up_source) == (name, scale, "given",
                                                                          "given")
        assert u.height == guessed.height
    for value in (0.01, "0.01", 0.0254):
        u = resolve_units(m, value)
        assert u.metres_per_unit == pytest.approx(float(value))
        assert u.unit_source == "given"
    assert resolve_units(m, "CM", "Y").unit == "cm"  # case-insensitive
    u = resolve_units(m, "cm")
    assert u.to_metres(150.0) == pytest.approx(1.5)
    assert u.from_metres(1.5) == pytest.approx(150.0)
    assert "units cm" in u.describe()
    assert set(u.to_dict()) == {"unit", "metres_per_unit", "up", "height", "unit_source",
                                "up_source"}
    z = resolve_units(m, "cm", "z")
    assert z.up == "z" and z.up_index == 2
    assert z.height == pytest.approx(body_height(m, "z"))


@pytest.mark.parametrize("units, up, message", [
    ("furlong", "auto", "unknown unit 'furlong'"),
    ("auto", "x", "unknown up axis 'x'"),
    (0.0, "auto", "metres per unit must be positive"),
    (-1.0, "auto", "metres per unit must be positive"),
    ("-0.5", "auto", "metres per unit must be positive"),
    ("nan", "auto", "metres per unit must be positive"),
    ("inf", "auto", "metres per unit must be positive"),
])
def test_bad_values(units, up, message):
    sk = chain_skeleton(3, length=50.0)
    m = Motion.from_rotations(sk, quat.identity((2, sk.n_joints)), 1 / 30)
    with pytest.raises(MotionError, match=message):
        resolve_units(m, units, up)


def test_guess_units_picks_the_nearest_human_size():
    assert guess_units(170.0) == "cm"
    assert guess_units(1.7) == "m"
    assert guess_units(1700.0) == "mm"
    assert guess_units(66.0) == "inch"
    assert guess_units(28.0) == "cmu"
    assert guess_units(0.0) == "m"


def test_up_axis_from_the_body():
    # a 150-unit standing chain along Y, then the same rotated to stand along Z
    sk = chain_skeleton(4, length=50.0)
    rest = Motion.from_rotations(sk, quat.identity((3, sk.n_joints)), 1 / 30)
    assert resolve_units(rest).up == "y"
    assert resolve_units(rest).unit == "cm"
    to_z = quat.from_axis_angle(np.array([1.0, 0, 0]), np.pi / 2)
    rot = np.array(rest.rotations)
    rot[:, 0] = to_z
    standing_z = rest.replace(rotations=rot)
    assert resolve_units(standing_z).up == "z"
    with pytest.raises(MotionError, match="no frames"):
        resolve_units(rest.frames(slice(0, 0)))


def test_parse_unit_and_up():
    from mocapcli.core.units import parse_unit, parse_up

    assert parse_unit("auto") is None and parse_up("AUTO") is None
    assert parse_unit("CM") == ("cm", 0.01)
    assert parse_unit("0.0254") == ("0.0254 m", 0.0254)
    assert parse_unit(2) == ("2 m", 2.0)
    assert parse_up("Z") == "z"
    for bad in ("parsec", "-1", "0", "nan", True):
        with pytest.raises(MotionError):
            parse_unit(bad)
    with pytest.raises(MotionError, match="unknown up axis 'x'"):
        parse_up("x")


def test_resolve_up_guesses_only_for_auto():
    from mocapcli.core.units import resolve_up

    sk = chain_skeleton(3, length=50.0)   # a vertical chain: Y up
    m = Motion.from_rotations(sk, quat.identity((2, sk.n_joints)), 1 / 30)
    assert resolve_up(m) == "y"
    assert resolve_up(m, "z") == "z"
