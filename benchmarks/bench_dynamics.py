"""Inverse-dynamics speed: mocapcli's batched recursive Newton-Euler against pinocchio's
compiled RNEA called once per frame, on the same clips, model and inputs.

Both compute the same thing (tests/ops/test_dynamics.py checks it to 1e-6 relative):
given the smoothed q, q', q'' of every frame and the ground reaction on the feet, every
joint's torque and the root's residual. mocapcli does the outward and inward passes
once for all frames (numpy, a loop over joints); pinocchio (``pin``, C++) is called per
frame from Python, as a user of it would on a clip, with the inputs already converted to
its layout (the conversion is not timed). The smoothing, contacts and ground-reaction
split are not timed either: only the two passes. Times are the best of three, CPU time
of this process; fps = frames per second; ratio = mocapcli fps / pinocchio fps.

    python benchmarks/bench_dynamics.py [FOLDER]   # FOLDER: $MOCAPCLI_REAL_DATA by default
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from dynamics_support import (  # noqa: E402
    pinocchio_external,
    pinocchio_inputs,
    pinocchio_model,
)

from mocapcli.io.bvh import read_bvh  # noqa: E402
from mocapcli.ops.dynamics import inverse_dynamics, rnea  # noqa: E402
from mocapcli.ops.dynamics.derivatives import fit_trajectory  # noqa: E402
from mocapcli.samples import jump  # noqa: E402

CLIPS = {
    "CMU 16_15 walk (Daz, 120 Hz, 57 joints)": ("jaanga-cookbook/bvh-cmu-daz/16_15.bvh", 5),
    "CMU 16_36 run (Daz, 120 Hz)": ("jaanga-cookbook/bvh-cmu-daz/16_36.bvh", 5),
    "CMU 13_32 jump (Daz, 120 Hz)": ("jaanga-cookbook/bvh-cmu-daz/13_32.bvh", 5),
}


def best(f, runs: int = 3):
    cpu, out = [], None
    for _ in range(runs):
        c = time.process_time()
        out = f()
        cpu.append(time.process_time() - c)
    return min(cpu), out


def bench(name: str, motion, tile: int = 1) -> None:
    """Time both on ``motion``'s frames (repeated ``tile`` times: a long clip)."""
    import pinocchio as pin

    res = inverse_dynamics(motion)
    state = fit_trajectory(motion, res.units.metres_per_unit).at()
    state = {k: np.concatenate([v] * tile) for k, v in state.items()}
    force = np.concatenate([res.ground.foot_force] * tile)
    cop = np.concatenate([res.ground.foot_cop] * tile)
    feet = [motion.skeleton.joint_index(foot) for foot in res.feet]
    g = res.gravity_vector

    def external(links):
        out = {}
        for k, j in enumerate(feet):
            p = np.where(np.isfinite(cop[:, k]), cop[:, k], links.position[:, j])
            out[j] = (force[:, k], np.cross(p - links.position[:, j], force[:, k]))
        return out

    def ours():
        links = rnea.link_motion(res.model, state["translation"], state["translation_rate"],
                                 state["translation_acceleration"], state["rotation"],
                                 state["rotation_rate"], state["rotation_acceleration"], g)
        return links, rnea.joint_wrenches(links, external(links))

    t_ours, (links, _) = best(ours)
    model = pinocchio_model(res.model, g)
    data = model.createData()
    ext = external(links)
    T = len(state["rotation"])
    inputs = [(*pinocchio_inputs(state, t), pinocchio_external(links, ext, t))
              for t in range(T)]

    def theirs():
        for q, v, a, f in inputs:
            pin.rnea(model, data, q, v, a, f)

    t_pin, _ = best(theirs)
    print(f"{name}: {T} frames, {motion.skeleton.n_joints} joints (nv = {model.nv})")
    print(f"  mocapcli  {T / t_ours:12,.0f} fps  ({t_ours * 1e3:8.2f} ms)")
    print(f"  pinocchio {T / t_pin:12,.0f} fps  ({t_pin * 1e3:8.2f} ms)")
    print(f"  ratio (mocapcli / pinocchio): {t_pin / t_ours:.2f}")


def main() -> None:
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else
                  os.environ.get("MOCAPCLI_REAL_DATA", "../shared/mocap"))
    bench("sample jump (60 Hz, 27 joints)", jump())
    for name, (rel, skip) in CLIPS.items():
        path = folder / rel
        if path.exists():
            bench(name, read_bvh(path).frames(slice(skip, None)))
            if "walk" in name:
                bench(name + ", tiled x20", read_bvh(path).frames(slice(skip, None)), 20)
        else:
            print(f"{name}: {path} not found, skipped")


if __name__ == "__main__":
    main()
