"""The physics-based style on a real clip: learning on Bandai's walk_normal_001 and
synthesizing under its own constraints run end to end (one learning iteration and two
forward iterations: the full comparison with warping takes many minutes and is
``benchmarks/bench_physstyle.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from mocapcli.io.bvh import read_bvh
from mocapcli.ops.physstyle import learn_style, synthesize
from tests.conftest import real_file

pytestmark = [pytest.mark.realdata, pytest.mark.slow]

#: G is a difference of two efforts ~0.1-1 from solves held to 1e-9 feasibility: a
#: descent from the target can end a rounding above it.
G_ROUNDING = 1e-9


def test_real_walk_learns_and_synthesizes(real_data):
    path = real_file(real_data, "bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh")
    clip = read_bvh(path)
    # one start of the stationarity fit (three take three minutes on this 60-DOF body;
    # the choice among starts is tested on the reduced walk, test_physstyle_solve.py)
    learned = learn_style(clip, max_iter=1, n_samples=16, n_coef=8, forward_iterations=2,
                          stiffness_starts=(1.0,))
    assert np.isfinite(learned.objective_G) and learned.objective_G >= -G_ROUNDING
    assert learned.report["dofs"] == len(learned.style.dof_names)
    out = synthesize(learned.style, clip, n_samples=16, n_coef=8, max_iter=2)
    assert out.motion.n_frames == clip.n_frames
    assert np.isfinite(out.report["effort"])
