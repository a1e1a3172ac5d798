"""Physics-based style: the synthetic-recovery experiment of issue 17, as a probe.

theta* is the stationarity guess at the built-in sample walk (reduced to the pelvis, one
trunk link and both legs; 16 samples, 8 control points), ``X* = argmin E(.; theta*)`` is
solved from the sample walk, and the inverse optimization then learns from ``X*`` alone.
Prints, with CPU seconds: ``G(theta*)`` (how well ``X*`` is converged), ``G`` per
descent iteration (iteration 0: the style the stationarity fit starts the descent from),
and the joint-angle RMS between ``X*`` and the learned style's motion (from ``X*`` and
from the sample walk).

    python benchmarks/bench_physstyle_recovery.py [FORWARD] [DESCENT] [CURVATURE] [SPRINGS]

FORWARD iterations per forward solve, DESCENT iterations of learning; CURVATURE is the
forward solves' model (``solve_forward``'s ``curvature``: ``exact`` by
default, or ``secant``, ``gauss-newton``); SPRINGS the multiple of the default style's
springs the guess of theta* starts from (1 by default: another theta*, to check that the
recovery does not depend on the learning's starts happening to match theta*).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from physstyle_support import feasible_walk_cycle  # noqa: E402

from mocapcli.ops.physstyle.api import default_theta  # noqa: E402
from mocapcli.ops.physstyle.learn import (  # noqa: E402
    _objective,
    inverse_optimize,
    stationarity_guess,
    theta_bounds,
)
from mocapcli.ops.physstyle.problem import Theta, solve_forward  # noqa: E402


def main(forward: int, descent: int, curvature: str, springs: float) -> None:
    cycle, _, z0, _, _ = feasible_walk_cycle()
    D = cycle.body.n_dofs

    def rms(za, zb) -> float:
        ca = cycle.coords(za[:cycle.n_coef_vars].reshape(cycle.n_coef, -1))[0]
        cb = cycle.coords(zb[:cycle.n_coef_vars].reshape(cycle.n_coef, -1))[0]
        return float(np.degrees(np.sqrt(np.mean((ca[:, 3:] - cb[:, 3:]) ** 2))))

    print(f"unknowns {cycle.n_vars}, DOFs {D}")
    t = time.process_time()
    base = default_theta(D)
    start = Theta(base.stiffness_low * springs, base.stiffness_high * springs,
                  base.rest_angle, base.damping, base.muscle_weight)
    theta_star = stationarity_guess(cycle, z0, start, bounds=theta_bounds(cycle, z0))
    star = solve_forward(cycle, theta_star, z0, max_iter=forward, tol=1e-12,
                         curvature=curvature)
    print(f"theta*'s springs: median {np.median(theta_star.stiffness_low / base.stiffness_low):.2f}"
          " times the default style's")
    print(f"X*: {star.status} after {star.iterations} iterations, E {star.evaluation.effort:.6g},"
          f" {rms(z0, star.z):.2f} deg from the walk, {time.process_time() - t:.1f} s CPU")
    t = time.process_time()
    g_star, e_t, _, fw = _objective(cycle, theta_star, star.z, star.z, forward, curvature)
    print(f"G(theta*) {g_star:.3g} (E_T {e_t:.4g}), {time.process_time() - t:.1f} s CPU")
    t = time.process_time()
    inv = inverse_optimize(cycle, star.z, default_theta(D), max_iter=descent,
                           max_forward=forward, curvature=curvature,
                           progress=lambda h: print(f"  iteration {h['iteration']}: G {h['G']:.4g}"
                                                    f" E_T {h.get('effort_target', 0):.4g}"))
    cpu = time.process_time() - t
    print(f"learned: G {inv.G:.4g}, {cpu:.1f} s CPU; X_S {rms(inv.forward.z, star.z):.2f} deg"
          " from X*")
    rep = solve_forward(cycle, inv.theta, z0, max_iter=forward, tol=1e-12,
                        curvature=curvature)
    print(f"learned style's motion from the walk: {rms(rep.z, star.z):.2f} deg from X*")


if __name__ == "__main__":
    counts = [int(a) for a in sys.argv[1:3]]
    counts += [20, 12][len(counts):]
    main(counts[0], counts[1], sys.argv[3] if len(sys.argv) > 3 else "exact",
         float(sys.argv[4]) if len(sys.argv) > 4 else 1.0)
