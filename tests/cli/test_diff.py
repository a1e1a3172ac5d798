"""``mocapcli diff``: exit 0 within tolerance, 1 beyond, 2 on trouble; --json."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import real_file
from strategies import read_cached

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.units import resolve_units
from mocapcli.io.bvh import write_bvh

WALK = "pybvh/cmu_12_01_walk.bvh"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture
def files(real_data, tmp_path):
    """The walk, a copy with LeftForeArm turned 0.5 degrees at frame 200, and one 1e-4
    units off in the root position at frame 17."""
    src = real_file(real_data, WALK)
    m = read_cached(src)
    rot = np.array(m.rotations)
    j = m.skeleton.joint_index("LeftForeArm")
    rot[200, j] = quat.mul(rot[200, j], quat.from_axis_angle(np.array([1.0, 0, 0]),
                                                             np.radians(0.5)))
    bent = tmp_path / "bent.bvh"
    write_bvh(m.replace(rotations=rot), str(bent), precision=10)
    tr = np.array(m.translations)
    tr[17, 0, 2] += 1e-4
    moved = tmp_path / "moved.bvh"
    write_bvh(m.replace(translations=tr), str(moved), precision=10)
    return src, bent, moved


def test_identical_exit_0(files):
    src, _, _ = files
    r = run("diff", src, src)
    assert r.exit_code == 0, r.output
    assert "max rotation difference: 0 deg" in r.stdout
    assert r.stdout.rstrip().endswith("same within tolerance")


def test_rotation_beyond_tolerance_exit_1(files):
    src, bent, _ = files
    r = run("diff", src, bent)
    assert r.exit_code == 1, r.output
    assert "max rotation difference: 0.5 deg (LeftForeArm, frame 200); tolerance 0.01" in r.stdout
    assert "worst joints by position: " in r.stdout
    assert r.stdout.rstrip().endswith("differ")
    assert r.stderr == ""
    # within a looser tolerance (positions move by the bend too)
    r = run("diff", src, bent, "--tol-deg", "0.6", "--tol-pos", "1")
    assert r.exit_code == 0, r.output


def test_position_tolerance(files):
    src, _, moved = files
    height = resolve_units(read_cached(src)).height
    # the default position tolerance is 1e-4 of A's body height (~2.4e-3 units here)
    assert 1e-4 * height > 1e-4
    assert run("diff", src, moved).exit_code == 0
    r = run("diff", src, moved, "--tol-pos", "5e-5")
    assert r.exit_code == 1
    # every joint moves with the root, so any of them may be named as the worst
    assert re.search(r"max position difference: 0\.0001 units \(\S+, frame 17\)", r.stdout)


def test_json_report(files):
    src, bent, _ = files
    r = run("diff", src, bent, "--json", "--tol-deg", "0.1")
    assert r.exit_code == 1
    doc = json.loads(r.stdout)
    assert doc["a"] == str(src) and doc["b"] == str(bent)
    assert doc["within"] is False and doc["comparable"] is True
    assert doc["tol_deg"] == 0.1
    assert doc["max_rotation_deg"] == pytest.approx(0.5, abs=1e-6)
    worst = max(doc["joints"], key=lambda j: j["max_rotation_deg"])
    assert (worst["name"], worst["rotation_frame"]) == ("LeftForeArm", 200)
    doc = json.loads(run("diff", src, src, "--json").stdout)
    assert doc["within"] is True and doc["max_position"] == 0.0


def test_incomparable_clips_exit_1(real_data, tmp_path):
    src = real_file(real_data, WALK)
    m = read_cached(src)
    short = tmp_path / "short.bvh"
    write_bvh(m.frames(slice(0, 10)), str(short))
    r = run("diff", src, short)
    assert r.exit_code == 1
    assert "difference: frame counts differ: 524 vs 10" in r.stdout
    other = real_file(real_data, "jaanga-cookbook/bvh-cmu-daz/16_15.bvh")
    r = run("diff", src, other, "--json")
    assert r.exit_code == 1
    doc = json.loads(r.stdout)
    assert doc["comparable"] is False and "skeletons differ" in doc["problems"][0]


def test_trouble_exit_2(real_data, tmp_path):
    src = real_file(real_data, WALK)
    r = run("diff", src, tmp_path / "missing.bvh")
    assert r.exit_code == 2 and r.stderr.startswith("error: ")
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT\n")
    r = run("diff", bad, src)
    assert r.exit_code == 2
    assert r.stderr == f"error: {bad}:2: ROOT without a name\n"
    r = run("diff", src, src, "--tol-deg", "-1")
    assert r.exit_code == 2 and "Traceback" not in r.output


@pytest.mark.parametrize("option", ["--tol-deg", "--tol-pos"])
@pytest.mark.parametrize("value", ["nan", "inf"])
def test_tolerance_must_be_a_number(files, option, value):
    # A NaN tolerance would make every comparison false and report "differ" (exit 1)
    # for identical clips; an infinite one would pass anything.
    src, _, _ = files
    r = run("diff", src, src, option, value)
    assert r.exit_code == 2, r.output
    assert "tolerance must be a non-negative number" in r.stderr
