"""reduce: greedy key selection, the reconstruction within tolerance, uniform keying."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES, real_file
from strategies import read_cached

from mocapcli.cli import main
from mocapcli.core import quat
from mocapcli.core.units import UNITS
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.clean import reduce as rd
from mocapcli.samples import walk

#: (file, its unit in metres): a Bandai walk (every joint has position channels) and a
#: CMU walk (only the root's), the latter cut to 240 frames to keep the test short.
REAL = [("bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh", UNITS["cm"]),
        ("pybvh/cmu_12_01_walk.bvh", UNITS["cmu"])]
#: Slack on a tolerance for float64 arithmetic in the check itself.
ROUNDING = 1e-9


def _line_fits(x, tol):
    def fits(a, b):
        t = (np.arange(a, b + 1) - a) / (b - a)
        return bool(np.abs(x[a] + t * (x[b] - x[a]) - x[a:b + 1]).max() <= tol)
    return fits


def _fewest_keys(n, fits):
    """The exact minimum by dynamic programming over every segment (small n only)."""
    best = np.full(n, np.inf)
    best[0] = 1
    for b in range(1, n):
        for a in range(b):
            if best[a] + 1 < best[b] and fits(a, b):
                best[b] = best[a] + 1
    return int(best[-1])


@pytest.mark.parametrize("seed", range(5))
def test_greedy_finds_the_corners_of_a_polyline(seed):
    rng = np.random.default_rng(seed)
    corners = np.unique(np.r_[0, rng.choice(np.arange(3, 197), 8, replace=False), 199])
    corners = corners[np.r_[True, np.diff(corners) > 2]]
    values = rng.normal(0, 10, corners.size)
    x = np.interp(np.arange(200), corners, values)
    keys = rd.greedy_keys(200, _line_fits(x, 1e-9))
    # A corner is a key unless the polyline happens to go straight through it.
    straight = [c for k, c in enumerate(corners[1:-1], 1)
                if abs(np.interp(c, corners[[k - 1, k + 1]], values[[k - 1, k + 1]])
                       - values[k]) <= 1e-9]
    assert set(keys) == set(corners) - set(straight)


@pytest.mark.parametrize("seed", range(4))
def test_greedy_is_near_the_fewest_keys_on_noisy_curves(seed):
    rng = np.random.default_rng(100 + seed)
    t = np.arange(120) / 30
    x = np.sin(2 * np.pi * rng.uniform(0.3, 1.5) * t) + rng.normal(0, 0.01, t.size)
    fits = _line_fits(x, 0.05)
    greedy = len(rd.greedy_keys(t.size, fits))
    fewest = _fewest_keys(t.size, fits)
    uniform = len(rd._uniform_keys(t.size, rd.uniform_step(t.size, fits)))
    assert fewest <= greedy <= fewest + 2, (greedy, fewest)
    assert greedy < uniform


def test_reconstruct_keeps_keys_and_interpolates_between():
    rng = np.random.default_rng(7)
    q = quat.normalize(rng.normal(size=(30, 3, 4)))
    keys = np.array([0, 7, 20, 29])
    out = rd.reconstruct(q, keys, rotations=True)
    assert np.array_equal(out[keys], q[keys])
    half = quat.slerp(q[7], q[20], np.full(3, 6 / 13))
    assert np.degrees(quat.angle(out[13], half)).max() < 1e-9


@pytest.fixture(scope="module", params=REAL, ids=["bandai", "cmu"])
def real(request, real_data):
    name, metres = request.param
    clip = read_cached(real_file(real_data, name))
    return clip.frames(slice(0, 240)), metres


@pytest.mark.parametrize("keying", rd.KEYINGS)
@pytest.mark.parametrize("tol", [0.5, 2.0])
def test_real_clips_are_reproduced_within_tolerance_with_fewer_keys(real, keying, tol):
    clip, metres = real
    ptol = 0.002
    result = rd.reduce_keys(clip, tol, position_tolerance=ptol, keying=keying)
    out, r = result.motion, result.report
    assert out.n_frames == clip.n_frames and out.frame_time == clip.frame_time
    rot_err = np.degrees(quat.angle(out.rotations, clip.rotations))
    pos_err = np.abs(out.translations - clip.translations) * metres
    assert rot_err.max() <= tol + ROUNDING
    assert pos_err.max() <= ptol + ROUNDING
    assert r["max_rotation_error_deg"] == pytest.approx(rot_err.max(), abs=1e-12)
    # Fewer keys than frames, and than naive uniform keying.
    assert r["keys"] < r["channel_frames"]
    assert r["keys"] < r["uniform"]["keys"]
    if keying == "pose":
        assert len(r["frames_kept"]) == r["keys"] < clip.n_frames
        assert rot_err[r["frames_kept"]].max() == 0.0          # keys are the recorded frames
    else:
        assert sum(r["joint_keys"].values()) == r["keys"]
        for name, frames in r["joint_key_frames"].items():
            j = clip.skeleton.joint_index(name)
            assert frames[0] == 0 and frames[-1] == clip.n_frames - 1
            assert rot_err[frames, j].max() == 0.0
        # Per-joint keys are fewer than whole-pose keys on every joint.
        assert r["keys"] < len(r["frames_kept"]) * r["keyed_joints"]


def test_a_looser_tolerance_keeps_fewer_keys(real):
    clip, _ = real
    counts = [rd.reduce_keys(clip, tol).report["keys"] for tol in (0.5, 1.0, 4.0)]
    assert counts[0] > counts[1] > counts[2]


def test_the_command_writes_the_motion_at_the_original_rate_and_the_keys(tmp_path):
    out = tmp_path / "keys.bvh"
    r = CliRunner().invoke(main, ["reduce", str(SAMPLES / "walk.bvh"), "-o", str(out),
                                  "--tolerance-deg", "1", "--json"])
    assert r.exit_code == 0, r.output
    report = json.loads(r.stdout)
    src, back = read_bvh(str(SAMPLES / "walk.bvh")), read_bvh(str(out))
    assert back.n_frames == src.n_frames and back.frame_time == src.frame_time
    # Within the tolerance, give or take the file's six decimals of a degree.
    assert np.degrees(quat.angle(back.rotations, src.rotations)).max() <= 1.0 + 1e-4
    assert report["keys"] < report["uniform"]["keys"] and report["frames_kept"][0] == 0


def test_the_synthetic_walk_needs_far_fewer_keys():
    r = rd.reduce_keys(walk(), 1.0).report
    assert r["key_fraction"] < 0.25


@pytest.mark.parametrize("kwargs, message", [
    ({"tolerance_deg": 0.0}, "tolerance-deg"), ({"tolerance_deg": -1.0}, "tolerance-deg"),
    ({"tolerance_deg": float("nan")}, "tolerance-deg"),
    ({"position_tolerance": 0.0}, "position-tolerance"),
    ({"keying": "frame"}, "keying"),
])
def test_bad_input_is_refused(kwargs, message):
    with pytest.raises(MotionError, match=message):
        rd.reduce_keys(walk(), **kwargs)


@pytest.mark.parametrize("args, option", [
    (["--tolerance-deg", "0"], "--tolerance-deg"), (["--tolerance-deg", "-2"], "--tolerance-deg"),
    (["--position-tolerance", "0"], "--position-tolerance"),
])
def test_the_command_refuses_bad_input_in_one_line(tmp_path, args, option):
    out = tmp_path / "out.bvh"
    r = CliRunner().invoke(main, ["reduce", str(SAMPLES / "walk.bvh"), "-o", str(out), *args])
    assert r.exit_code == 2, r.output
    assert option in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()
