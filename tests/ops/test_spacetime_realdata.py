"""spacetime_edit on recorded motion: CMU 13_32 (broad jump, Daz rig, cm, 120 Hz),
Bandai dataset-2 runs (30 Hz, cm, 5-6 flights each) and CMU 01_01 hops (CMU units).

The must-shows of the issue, measured on the output motion: its COM is recomputed
from its joints with the report's mass model.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from conftest import real_file
from spacetime_support import com_from_report, flight_acceleration, stance_drift, up_index

from mocapcli.core.kinematics import world_positions
from mocapcli.io.bvh import format_bvh, read_bvh
from mocapcli.ops.spacetime import spacetime_edit

pytestmark = pytest.mark.realdata

EMPTY_EDIT_POS = 0.01          # m (issue)
GRAVITY_REL = 0.02             # (issue)
FOOT_DRIFT = 0.01              # m (issue)
FOOTPRINT_POS = 0.01           # m (issue)

JUMP = "jaanga-cookbook/bvh-cmu-daz/13_32.bvh"
RUNS = ("bandai-namco/dataset-2/dataset-2_run_normal_001.bvh",
        "bandai-namco/dataset-2/dataset-2_run_active_001.bvh")
HOPS = "fairmotion/01_01.bvh"


@cache
def _motion(path: str, frames: tuple[int, int] | None = None):
    m = read_bvh(path)
    return m if frames is None else m.frames(slice(*frames))


@cache
def _edit(path: str, edit: str, frames: tuple[int, int] | None = None):
    import yaml

    return spacetime_edit(_motion(path, frames), yaml.safe_load(edit), strict=False)


def _moon_checks(res):
    assert res.converged, res.problems
    rep = res.report
    up = up_index(rep)
    flights = [f for f in rep["output"]["flights"] if f["resynthesized"] and f["frames"] >= 4]
    assert flights
    for fl in flights:
        acc = flight_acceleration(res.motion, rep, fl)
        assert abs(-acc[up] / 1.62 - 1) < GRAVITY_REL, fl
        assert np.abs(np.delete(acc, up)).max() < 0.02 * 1.62
    assert stance_drift(res.motion, res) < FOOT_DRIFT
    for fp in rep["output"]["footprints"]:
        assert fp["error_m"] < FOOTPRINT_POS
    return flights


def test_broad_jump_empty_edit_and_fit_residuals(real_data):
    path = str(real_file(real_data, JUMP))
    res = _edit(path, "{}")
    assert res.converged, res.problems
    src = _motion(path)
    mpu = res.report["units"]["metres_per_unit"]
    d = np.linalg.norm(world_positions(res.motion) - world_positions(src), axis=-1) * mpu
    assert d.max() < EMPTY_EDIT_POS
    fit = res.report["fit"]
    # The fit is within about a centimetre of the input; the input's flight, measured
    # with the core mass model over the detected flight, is close to ballistic.
    assert fit["com_rms_m"] < 0.006 and fit["com_max_m"] < 0.03
    flight = max(fit["flights"], key=lambda f: f["frames"])
    assert flight["frames"] > 50
    assert -10.5 < flight["input_acceleration_m_s2"][1] < -8.5


def test_broad_jump_on_the_moon(real_data):
    path = str(real_file(real_data, JUMP))
    res = _edit(path, "{gravity: 1.62}")
    flights = _moon_checks(res)
    assert max(f["duration_s"] for f in flights) > 2.5          # was 0.48 s
    # The landing footprints move on by the longer flight's extra travel.
    moved = [fp["moved_m"] for fp in res.report["output"]["footprints"]]
    assert moved[0] == 0 and min(moved[-2:]) > 2.0


def test_broad_jump_obstacle_and_longer_jump(real_data):
    path = str(real_file(real_data, JUMP))
    base = _edit(path, "{}")
    com = com_from_report(base.motion, base.report)
    j = int(np.argmax(com[:, 1]))
    apex = com[j, 1] - base.character.floor
    t = j * base.motion.frame_time
    res = _edit(path, f"{{obstacle: {{handle: com, time: {t}, min_height: {apex + 0.2}}}}}")
    assert res.converged, res.problems
    out = com_from_report(res.motion, res.report)
    jn = int(round(float(res.plan.timing.to_new(t)) / res.motion.frame_time))
    assert out[jn, 1] - res.character.floor >= apex + 0.2 - 1e-3
    assert stance_drift(res.motion, res) < FOOT_DRIFT

    landing = [k for k, fp in enumerate(base.character.footprints)
               if fp.start > 200]
    edit = "{footprints: [" + ", ".join(f"{{index: {k}, move: [0, 0.25]}}"
                                         for k in landing) + "]}"
    far = _edit(path, edit)
    assert far.converged, far.problems
    for k in landing:
        assert far.report["output"]["footprints"][k]["error_m"] < FOOTPRINT_POS
        assert far.report["output"]["footprints"][k]["moved_m"] == pytest.approx(0.25)
    fl = max(far.report["output"]["flights"], key=lambda f: f["frames"])
    acc = flight_acceleration(far.motion, far.report, fl)
    # The same flight time and gravity, now covering 25 cm more: the displacement
    # added to the flight is itself ballistic (linear in time), so the flight keeps
    # the input's own acceleration (its departure from 9.81 is the recording's).
    src = max(base.report["output"]["flights"], key=lambda f: f["frames"])
    assert not fl["resynthesized"]
    assert acc[1] == pytest.approx(flight_acceleration(base.motion, base.report, src)[1],
                                   rel=1e-3)


def test_broad_jump_edit_is_deterministic(real_data):
    path = str(real_file(real_data, JUMP))
    a = spacetime_edit(_motion(path), {"gravity": 1.62}, strict=False)
    b = _edit(path, "{gravity: 1.62}")
    assert format_bvh(a.motion) == format_bvh(b.motion)


@pytest.mark.parametrize("run", RUNS)
def test_bandai_run_on_the_moon(real_data, run):
    path = str(real_file(real_data, run))
    res = _edit(path, "{gravity: 1.62}")
    flights = _moon_checks(res)
    assert len(flights) >= 5
    src = _motion(path)
    assert res.motion.duration > 3 * src.duration


def test_bandai_run_moved_footprint(real_data):
    path = str(real_file(real_data, RUNS[0]))
    res = _edit(path, "{footprints: [{index: 3, move: [0.1, 0.2]}]}")
    assert res.converged, res.problems
    out = res.report["output"]["footprints"]
    assert out[3]["moved_m"] == pytest.approx(np.hypot(0.1, 0.2))
    assert out[3]["error_m"] < FOOTPRINT_POS
    assert stance_drift(res.motion, res) < FOOT_DRIFT
    for fl in res.report["output"]["flights"]:
        if fl["frames"] >= 4 and fl["resynthesized"]:
            acc = flight_acceleration(res.motion, res.report, fl)
            assert abs(-acc[1] / 9.81 - 1) < GRAVITY_REL


def test_cmu_hops_on_the_moon(real_data):
    path = str(real_file(real_data, HOPS))
    res = _edit(path, "{gravity: 1.62}", (180, 480))
    flights = _moon_checks(res)
    assert len(flights) == 2
    assert res.report["units"]["unit"] == "cmu"
