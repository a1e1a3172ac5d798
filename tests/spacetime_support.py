"""Helpers for the spacetime-edit tests: independent checks on an output motion.

Everything here recomputes what it checks from the output motion and the report's
mass model (segment endpoints, COM ratios and masses), not from the library's own
intermediate results, so a test fails if the report and the motion disagree.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.spacetime import spacetime_edit

SAMPLES = Path(__file__).resolve().parent.parent / "data-samples"


@cache
def sample(name: str) -> Motion:
    return read_bvh(str(SAMPLES / name))


def com_from_report(motion: Motion, report: dict) -> np.ndarray:
    """(T, 3) COM in metres, from the output's joints and the report's mass model."""
    sk = motion.skeleton
    mpu = report["units"]["metres_per_unit"]
    pos = world_positions(motion) * mpu
    total = 0.0
    acc = np.zeros((motion.n_frames, 3))
    for seg in report["mass_model"]["segments"]:
        a = pos[:, sk.joint_index(seg["from"])]
        b = pos[:, sk.joint_index(seg["to"])]
        acc += seg["mass_kg"] * (a + seg["com_ratio"] * (b - a))
        total += seg["mass_kg"]
    return acc / total


def up_index(report: dict) -> int:
    return 1 if report["units"]["up"] == "y" else 2


def flight_acceleration(motion: Motion, report: dict, phase: dict) -> np.ndarray:
    """Acceleration (3,) of a per-axis quadratic fit of the recomputed COM over the
    output frames of a flight phase (from the report's output flight entry)."""
    com = com_from_report(motion, report)
    t = np.arange(motion.n_frames) * motion.frame_time
    sel = (t >= phase["start_s"] - 1e-6) & (t <= phase["end_s"] + 1e-6)
    tt = t[sel] - t[sel].mean()
    V = np.stack([np.ones_like(tt), tt, tt * tt], axis=1)
    coef, *_ = np.linalg.lstsq(V, com[sel], rcond=None)
    return 2.0 * coef[2]


def stance_drift(motion: Motion, result) -> float:
    """Largest distance (m) of a planted foot point from where its edited footprint
    puts it, recomputed from the output motion."""
    ch = result.character
    mpu = ch.units.metres_per_unit
    pos = world_positions(motion) * mpu
    worst = 0.0
    for fi, foot in enumerate(ch.feet):
        sel = result.targets.planted[:, fi]
        if sel.any():
            pts = pos[sel][:, list(foot.points)]
            worst = max(worst, float(np.linalg.norm(pts - result.targets.feet[sel, fi],
                                                    axis=-1).max()))
    return worst


@cache
def edited(name: str, edit_text: str = "{}"):
    """spacetime_edit of a sample with an edit given as (hashable) YAML-ish text."""
    import yaml

    return spacetime_edit(sample(name), yaml.safe_load(edit_text), strict=False)
