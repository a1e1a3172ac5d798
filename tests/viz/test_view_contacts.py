"""The foot contacts ``view --contacts`` and ``plot contacts`` detect (with ops.contacts)
and pass to viz, which only draws them."""

from __future__ import annotations

import re

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import chain_skeleton
from vizkit import walk

from mocapcli.cli import main
from mocapcli.cli.view import foot_contacts
from mocapcli.core import quat
from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh, write_bvh
from mocapcli.viz.html import render_html

NO_FEET = "no feet found by name (foot/ankle joints) to mark contacts on"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture()
def files(tmp_path):
    """A walk, a clip without feet (a chain named like an arm) and a clip without frames."""
    paths = {name: tmp_path / f"{name}.bvh" for name in ("walk", "arm", "empty")}
    write_bvh(walk(40), str(paths["walk"]))
    sk = chain_skeleton(4, length=40.0)
    write_bvh(Motion.from_rotations(sk, quat.identity((5, sk.n_joints)), 1 / 30),
              str(paths["arm"]))
    write_bvh(walk(5).frames(slice(0, 0)), str(paths["empty"]))
    return paths


def test_foot_contacts_mark_planted_and_lifted_phases():
    # The whole body stands still for frames 0-19, then rises 15 cm and moves: the
    # masks come from ops.contacts (heel and toe of each foot).
    motion = walk(40)
    sk = motion.skeleton
    tr = motion.translations.copy()
    tr[:, 0] = [0.0, 95.0, 0.0]
    rot = np.tile([1.0, 0, 0, 0], (40, sk.n_joints, 1))
    tr[20:, 0, 1] += 15.0
    tr[20:, 0, 2] += np.linspace(0, 60, 20)
    still = Motion(sk, rot, tr, motion.frame_time)
    masks = foot_contacts(still, resolve_units(still))
    assert {"LeftFoot", "RightFoot"} <= set(masks)
    for name, mask in masks.items():
        assert mask.shape == (40,)
        assert mask[:15].all(), name     # planted while standing still
        assert not mask[22:].any(), name  # lifted 15 cm and moving


def test_foot_contacts_need_feet_by_name():
    sk = chain_skeleton(4, length=40.0)
    arm = Motion.from_rotations(sk, quat.identity((5, sk.n_joints)), 1 / 30)
    with pytest.raises(MotionError, match=f"^{re.escape(NO_FEET)}$"):
        foot_contacts(arm, resolve_units(arm))


def test_view_passes_the_detected_contacts(tmp_path, files):
    out = tmp_path / "v.html"
    r = run("view", files["walk"], "-o", out, "--contacts")
    assert r.exit_code == 0, r.output
    motion = read_bvh(str(files["walk"]))
    page = render_html([motion], ["walk"], contacts=[foot_contacts(motion, resolve_units(motion))])
    assert out.read_text(encoding="utf-8") == page
    assert '"showContacts":true' in page and '"runs":[[' in page  # contacts really drawn


@pytest.mark.parametrize("command", [("view",), ("plot", "contacts")])
def test_a_clip_without_feet_is_named(tmp_path, files, command):
    out = tmp_path / ("v.html" if command == ("view",) else "c.png")
    extra = ["--contacts"] if command == ("view",) else []
    r = run(*command, files["walk"], files["arm"], "-o", out, *extra)
    assert r.exit_code == 2 and f"error: arm: {NO_FEET}" in r.output, r.output
    assert not out.exists()


def test_view_without_contacts_takes_a_clip_without_feet(tmp_path, files):
    r = run("view", files["walk"], files["arm"], "-o", tmp_path / "v.html")
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("command", [("view",), ("plot", "contacts")])
def test_the_first_bad_clip_is_the_one_reported(tmp_path, files, command):
    # Clips are checked in order, whichever check fails: an empty clip before a clip
    # without feet is reported as empty, and the other way round.
    extra = ["--contacts"] if command == ("view",) else []
    out = tmp_path / ("v.html" if command == ("view",) else "c.png")
    r = run(*command, files["empty"], files["arm"], "-o", out, *extra)
    assert r.exit_code == 2 and "error: empty: the motion has no frames" in r.output, r.output
    r = run(*command, files["arm"], files["empty"], "-o", out, *extra)
    assert r.exit_code == 2 and f"error: arm: {NO_FEET}" in r.output, r.output
