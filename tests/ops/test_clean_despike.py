"""Despiking (``despike``, ``clean --despike``): injected spikes found and removed, the
rest of the clip untouched."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import real_file

from mocapcli.core import quat
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.clean.despike import despike
from mocapcli.ops.timing import trim
from mocapcli.samples import run, walk

#: Recordings at 120 and 60 fps, 2 s of each: Xia's neutral walk, and a CC3 CMU walk
#: from 0.5 s on (its first half second has a glitch of its own in the head and thumb).
CLIPS = {"deep-motion-editing-xia/neutral_01_000.bvh": 0.0, "iclone-cmu-mocap/007_01.bvh": 0.5}
CROP_S = 2.0
#: Injected spikes: how many, how far (degrees) and how long (frames, 1 or 2).
N_SPIKES = 8
SPIKE_DEG = (15.0, 40.0)
#: A root position spike (metres, straight up).
ROOT_SPIKE_M = 0.05
#: A replaced frame is the slerp of its neighbours; at 60 fps a fast limb's pose lies
#: up to a few degrees off that arc, at 120 fps a fraction of a degree.
RESTORED_DEG = 5.0


def _clip(real_data, name):
    m = read_bvh(real_file(real_data, name))
    start = int(round(CLIPS[name] / m.frame_time))
    return trim(m, start, start + int(round(CROP_S / m.frame_time)))


def _spiked(m, rng):
    sk = m.skeleton
    rotating = [j for j in range(sk.n_joints) if sk.rotation_order(j)]
    rot = m.rotations.copy()
    tr = m.translations.copy()
    injected = set()
    frames = rng.choice(np.arange(5, m.n_frames - 8, 6), N_SPIKES, replace=False)
    for t in frames:
        j = int(rng.choice(rotating))
        length = int(rng.integers(1, 3))
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        turn = quat.from_axis_angle(axis, np.radians(rng.uniform(*SPIKE_DEG)))
        rot[t:t + length, j] = quat.mul(rot[t:t + length, j], turn)
        injected.add((sk.names[j], "rotation", int(t), int(t) + length - 1))
    t = m.n_frames // 2 + 1
    u = resolve_units(m)
    tr[t, 0, u.up_index] += float(u.from_metres(ROOT_SPIKE_M))
    injected.add((sk.names[0], "position", t, t))
    return m.replace(rotations=rot, translations=tr), injected


@pytest.mark.parametrize("name", CLIPS)
def test_a_clean_recording_has_no_spikes(real_data, name):
    m = _clip(real_data, name)
    out = despike(m)
    assert out.report["spikes"] == []
    assert out.motion is m


@pytest.mark.parametrize("name", CLIPS)
def test_injected_spikes_are_found_and_removed(real_data, name):
    clean = _clip(real_data, name)
    spiked, injected = _spiked(clean, np.random.default_rng(18))
    out = despike(spiked)
    found = {(s["joint"], s["channel"], s["start"], s["end"]) for s in out.report["spikes"]}
    assert found == injected
    err = np.degrees(quat.angle(out.motion.rotations, clean.rotations))
    assert err.max() < RESTORED_DEG
    # Every frame that was not a spike is exactly as it was.
    touched = np.zeros(err.shape, dtype=bool)
    sk = clean.skeleton
    for joint, channel, a, b in injected:
        if channel == "rotation":
            touched[a:b + 1, sk.joint_index(joint)] = True
    assert np.array_equal(out.motion.rotations[~touched], spiked.rotations[~touched])
    root_spike = next(s for s in injected if s[1] == "position")
    u = resolve_units(clean)
    gap = np.abs(out.motion.translations[root_spike[2], 0] - clean.translations[root_spike[2], 0])
    assert float(u.to_metres(gap.max())) < ROOT_SPIKE_M / 10


def test_the_sample_clips_flicks_are_not_spikes():
    """The sample walk's toes flick at push-off over a few frames: motion, not spikes."""
    assert despike(walk()).report["spikes"] == []
    assert despike(run()).report["spikes"] == []


def test_a_step_that_does_not_come_back_is_kept():
    """A joint that jumps and stays (a cut in the clip) is not a spike."""
    m = walk()
    j = m.skeleton.joint_index("LeftForeArm")
    rot = m.rotations.copy()
    rot[150:, j] = quat.mul(rot[150:, j], quat.from_axis_angle([1, 0, 0], 0.6))
    assert despike(m.replace(rotations=rot)).report["spikes"] == []


def test_threshold_is_checked():
    with pytest.raises(MotionError, match="^despike: threshold"):
        despike(walk(), threshold=0.0)
