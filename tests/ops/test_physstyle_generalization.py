"""Must-show of issue 17, "warping vs. ground truth" (Liu, Hertzmann & Popovic 2005):
a style learned from Bandai dataset-2 walk_normal_001 makes the motion of walk_normal_002
and 003 from their footprints and timing with a lower joint-angle RMS error against the
real takes than warping 001 onto the same footprints does.

The comparison (baseline, starting guess, error measure, phase alignment, and the body
and discretization it runs on: trunk and legs, 16 samples) is defined in
tests/physstyle_generalization.py; the benchmark (benchmarks/bench_physstyle.py) prints
the same figures with timings.
"""

from __future__ import annotations

import numpy as np
import pytest
from physstyle_generalization import (
    LEARN_ITERATIONS,
    SOLVER_OPTIONS,
    SOURCE,
    TARGETS,
    compare,
    comparison_window,
    read_take,
    stances,
    warp_onto,
)

from mocapcli.core.kinematics import forward
from mocapcli.core.rig import Rig
from mocapcli.ops.physstyle import learn_style, synthesize

pytestmark = [pytest.mark.realdata, pytest.mark.slow]

#: The warp puts the ankles on the target's footprints by IK at every stance frame: the
#: stance's mean ankle position within this (file units, cm: 1 mm), IK's accuracy.
FOOTPRINT_TOLERANCE_CM = 0.1
#: And its heel strikes where the target's are, within a frame (the contact detector
#: on the resampled clip sees the strike on a neighbouring frame).
STRIKE_TOLERANCE_FRAMES = 1


@pytest.fixture(scope="module")
def source(real_data):
    return read_take(real_data, SOURCE)


@pytest.fixture(scope="module")
def learned(source):
    return learn_style(source, max_iter=LEARN_ITERATIONS, **SOLVER_OPTIONS)


@pytest.mark.parametrize("name", TARGETS)
def test_the_warp_baseline_has_the_targets_footprints_and_timing(real_data, source, name):
    target = read_take(real_data, name)
    first, last, _ = comparison_window(target)
    warped, _ = warp_onto(source, target, (first, last))
    rig = Rig.from_skeleton(warped.skeleton)
    pos = forward(warped.skeleton.parents, warped.rotations, warped.translations)[1]
    inside = [s for s in stances(target) if s.start >= first and s.end <= last]
    assert len(inside) >= 4
    for s in inside:
        j = rig.roles["LeftFoot" if s.side == "left" else "RightFoot"]
        mean = pos[s.start - first:s.end - first, j].mean(axis=0)
        assert np.linalg.norm(mean - s.ankle) < FOOTPRINT_TOLERANCE_CM, (name, s)
    strikes = {(s.side, s.start) for s in stances(warped)}
    for s in inside[1:]:
        assert any(side == s.side and abs(f + first - s.start) <= STRIKE_TOLERANCE_FRAMES
                   for side, f in strikes), (name, s)


def test_the_style_is_learned(learned):
    assert learned.style.n_dofs > 0 and np.isfinite(learned.objective_G)


@pytest.mark.parametrize("name", TARGETS)
def test_the_learned_style_generalizes_better_than_warping(real_data, source, learned,
                                                           name):
    result = compare(learned.style, source, read_take(real_data, name), name, synthesize,
                     **SOLVER_OPTIONS)
    assert result.converged, result.report
    assert result.ours_rms_deg < result.warp_rms_deg, (
        f"{name}: ours {result.ours_rms_deg:.3f} deg RMS, warp {result.warp_rms_deg:.3f} deg "
        f"(frames {result.frames})")
