"""Warp speed on a long clip. No peer implements motion warping (see
shared/research/peers.md), so this prints mocapcli's own times, with the research
note's anchor for scale: a natural cubic displacement spline over 10k frames x 69 DOF
took 7-15 ms in a scratch script (it fits one spline; warp also validates keys, runs IK
and writes every frame).

    python benchmarks/bench_warp.py [FOLDER]   # FOLDER: $MOCAPCLI_REAL_DATA by default
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
from timing import best  # benchmarks/timing.py (scripts run from this folder)

from mocapcli.core.kinematics import world_positions
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.keys import parse_keys
from mocapcli.ops.timing import concatenate
from mocapcli.ops.warp import time_warp, warp

FILE = "fairmotion/01_01.bvh"   # CMU 01_01, 2752 frames at 120 Hz, 31 joints



def main() -> int:
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else os.environ.get("MOCAPCLI_REAL_DATA", ""))
    path = folder / FILE
    if not path.is_file():
        print(f"error: need {FILE} under {folder} (set MOCAPCLI_REAL_DATA)", file=sys.stderr)
        return 2
    m = read_bvh(str(path))
    m = concatenate([m] * 4).frames(slice(0, 10000))
    sk = m.skeleton
    p = world_positions(m.frames(slice(0, 10000, 500)))
    rot_keys = parse_keys([{"frame": int(f), "joint": sk.names[j], "rotate_deg": [5.0, -10.0, 8.0]}
                           for f in range(200, 10000, 400) for j in (2, 3, 8, 9, 15, 16)])
    world_keys = parse_keys([
        {"frame": int(k * 500), "joint": "RightHand",
         "world_position": (p[k, sk.joint_index("RightHand")] + [0.5, 0.8, 0]).tolist()}
        for k in range(1, 20, 2)])
    dur = m.duration
    t_rot = best(lambda: warp(m, rot_keys, ease=0.5))
    t_hold = best(lambda: warp(m, rot_keys, hold=True))
    t_ik = best(lambda: warp(m, world_keys, ease=0.5))
    t_time = best(lambda: time_warp(m, [[0, 0], [dur * 0.7, dur * 0.5], [dur * 1.3, dur]]))
    dof = sum(len(c) for c in sk.channels)
    print(f"clip: {m.n_frames} frames x {sk.n_joints} joints ({dof} channels)")
    print(f"{len(rot_keys.keys)} rotation keys, eased:         {t_rot * 1e3:8.1f} ms")
    print(f"{len(rot_keys.keys)} rotation keys, hold (all frames): {t_hold * 1e3:8.1f} ms")
    print(f"{len(world_keys.keys)} world-position keys (IK):      {t_ik * 1e3:8.1f} ms")
    print(f"time warp 3 keys:                     {t_time * 1e3:8.1f} ms")
    print(f"per frame and channel (hold): {t_hold / (m.n_frames * dof) * 1e9:.1f} ns")
    assert np.isfinite(t_rot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
