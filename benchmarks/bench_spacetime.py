"""spacetime-edit: time the fit and the edits of a 2-3 s jump; scipy's trust-constr
on the same fit problem side by side; the seed paper's figures for scale.

Input: CMU 13_32 (a broad jump, Daz rig, 120 Hz, 2.8 s, 337 frames) from
``$MOCAPCLI_REAL_DATA/jaanga-cookbook/bvh-cmu-daz/13_32.bvh``, else the project's own
``data-samples/jump.bvh`` (60 Hz, 3.2 s).

What is timed (wall clock, best of several runs; the machine may be shared)
  fit         contacts, the centroidal character and its fitted spacetime problem
              (``build_character`` + ``fit``: the QP with analytic sparse Jacobians,
              repeated while the legs' reach constraints are re-linearized)
  edit        one edit after the fit: plan (timing, footprints, nominal), the edited
              QP, the handle displacement and the full-body IK over all frames, and the
              report (``spacetime_edit`` minus the fit), for gravity 1.62 (moon),
              footprints moved 30 cm, an obstacle, a 30 % slower time scale
  total       ``spacetime_edit`` end to end (what the command runs)
  peer        scipy.optimize.minimize(method="trust-constr") on the same fit QP
              (the final linearization of the reach constraints), given the exact
              sparse Hessian and constraint Jacobians: same optimum, compared by
              objective value; the ratio is its time over our QP solve's.

The paper (Popovic & Witkin 1999, Figure 3) took 16-21 min to fit and 0.6-1.9 min per
edit on an SGI Octane; the issue's targets here are fit <= 60 s and edit <= 10 s.

Run: MOCAPCLI_REAL_DATA=/path/to/mocap python benchmarks/bench_spacetime.py
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from scipy.optimize import LinearConstraint, minimize  # noqa: E402

from mocapcli.core.units import resolve_units  # noqa: E402
from mocapcli.io.bvh import read_bvh  # noqa: E402
from mocapcli.ops.spacetime import fit as F  # noqa: E402
from mocapcli.ops.spacetime import spacetime_edit  # noqa: E402
from mocapcli.ops.spacetime.model import build_character  # noqa: E402
from mocapcli.ops.spacetime.qp import solve_qp  # noqa: E402

REPEAT = 5
PAPER_FIT_MIN = (16.0, 21.0)
PAPER_EDIT_MIN = (0.6, 1.9)
TARGET_FIT_S = 60.0
TARGET_EDIT_S = 10.0
EDITS = {
    "moon (gravity 1.62)": {"gravity": 1.62},
    "landing moved 30 cm": None,          # filled in from the clip's footprints
    "obstacle (COM +15 cm at the apex)": None,
    "time scale 1.3": {"time_scale": 1.3},
}


def clip():
    root = os.environ.get("MOCAPCLI_REAL_DATA")
    if root and (Path(root) / "jaanga-cookbook/bvh-cmu-daz/13_32.bvh").is_file():
        return "CMU 13_32 (real, 120 Hz)", read_bvh(str(Path(root) /
                                                      "jaanga-cookbook/bvh-cmu-daz/13_32.bvh"))
    here = Path(__file__).resolve().parent.parent / "data-samples" / "jump.bvh"
    return "data-samples/jump.bvh (synthetic, 60 Hz)", read_bvh(str(here))


def best(fn, repeat=REPEAT):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def fit_qp(fitted):
    """The fit's final QP (reach linearized at the solution): H, g, A, b, C, d."""
    prob = fitted.solution.problem
    H, g = F._assemble_objective(prob)
    A_rows, b_vals, C_dyn, d_dyn = F._dynamics_constraints(prob)
    kept = [np.zeros(r.times.size, dtype=bool) for r in prob.reach]
    C_r, d_r = F._reach_constraints(prob, fitted.solution.coef, kept)
    A = sp.vstack(A_rows).tocsr() if A_rows else None
    b = np.concatenate(b_vals) if b_vals else None
    C = sp.vstack(C_dyn + C_r).tocsr()
    d = np.concatenate(d_dyn + d_r)
    return H, g, A, b, C, d


def peer(H, g, A, b, C, d):
    n = H.shape[0]
    cons = [LinearConstraint(C, d, np.inf)]
    if A is not None:
        cons.append(LinearConstraint(A, b, b))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return minimize(lambda x: 0.5 * x @ (H @ x) + g @ x, np.zeros(n),
                        jac=lambda x: H @ x + g, hess=lambda x: H, method="trust-constr",
                        constraints=cons, options={"maxiter": 5000, "gtol": 1e-10,
                                                   "xtol": 1e-12})


def main() -> None:
    name, motion = clip()
    units = resolve_units(motion)
    print(f"input: {name}, {motion.n_frames} frames, {motion.duration:.2f} s")

    t_fit, fitted = best(lambda: F.fit(build_character(motion, units)))
    ch = fitted.character
    sol = fitted.solution
    print(f"fit:   {t_fit:8.3f} s   ({sol.spline.n_coef * 3} variables, "
          f"{sol.sqp_iterations} QPs, {sol.qp_iterations} interior-point iterations; "
          f"COM rms {fitted.residuals['com_rms_m'] * 1000:.2f} mm)")

    landing = [fp.index for fp in ch.footprints if fp.start > ch.phases[-1].start - 1e-9
               or any(p.kind == "flight" and fp.start * ch.frame_time > p.end
                      for p in ch.phases)]
    EDITS["landing moved 30 cm"] = {"footprints": [{"index": k, "move": [0, 0.3]}
                                                   for k in landing]}
    base = spacetime_edit(motion, {}, strict=False)
    up = units.up_index
    flight = max((p for p in ch.phases if p.kind == "flight"), key=lambda p: p.duration)
    com_t = base.fit.solution(np.array([0.5 * (flight.start + flight.end)]))[0]
    apex = float(base.report["output"]["flights"][0]["apex_height_m"])
    EDITS["obstacle (COM +15 cm at the apex)"] = {"obstacle": {
        "handle": "com", "time": float(0.5 * (flight.start + flight.end)),
        "min_height": apex + 0.15}}
    del com_t

    print("edit (after the fit; plan, QP, IK over all frames, report):")
    edit_times = []
    for label, edit in EDITS.items():
        t_total, res = best(lambda e=edit: spacetime_edit(motion, e, strict=False))
        t_edit = max(t_total - t_fit, 0.0)
        edit_times.append(t_edit)
        flights = [f for f in res.report["output"]["flights"] if f["frames"] >= 4]
        acc = max(flights, key=lambda f: f["frames"])["acceleration_m_s2"][up]
        print(f"  {label:36s} {t_edit:7.3f} s  (total {t_total:6.3f} s, "
              f"{res.motion.n_frames} frames, flight {acc:+.4f} m/s^2, "
              f"converged {res.converged})")

    H, g, A, b, C, d = fit_qp(fitted)
    t_ours, ours = best(lambda: solve_qp(H, g, A, b, C, d))
    t_peer, theirs = best(lambda: peer(H, g, A, b, C, d), repeat=2)
    rel = abs(theirs.fun - ours.objective) / (1 + abs(ours.objective))
    print(f"fit QP ({H.shape[0]} variables, {C.shape[0]} inequalities, "
          f"{0 if A is None else A.shape[0]} equalities):")
    print(f"  mocapcli interior point  {t_ours * 1000:9.1f} ms ({ours.iterations} iterations)")
    print(f"  scipy trust-constr       {t_peer * 1000:9.1f} ms ({theirs.nit} iterations, "
          f"objective differs by {rel:.1e} relative)  ratio x{t_peer / t_ours:.0f}")

    worst_edit = max(edit_times)
    print("against the paper (SGI Octane) and the targets:")
    print(f"  fit  {t_fit:.2f} s vs {PAPER_FIT_MIN[0]:g}-{PAPER_FIT_MIN[1]:g} min: "
          f"x{PAPER_FIT_MIN[0] * 60 / t_fit:.0f}-{PAPER_FIT_MIN[1] * 60 / t_fit:.0f} faster; "
          f"target <= {TARGET_FIT_S:g} s: {'met' if t_fit <= TARGET_FIT_S else 'MISSED'}")
    print(f"  edit {worst_edit:.2f} s (slowest) vs {PAPER_EDIT_MIN[0]:g}-{PAPER_EDIT_MIN[1]:g} "
          f"min: x{PAPER_EDIT_MIN[0] * 60 / worst_edit:.0f}-"
          f"{PAPER_EDIT_MIN[1] * 60 / worst_edit:.0f} faster; target <= {TARGET_EDIT_S:g} s: "
          f"{'met' if worst_edit <= TARGET_EDIT_S else 'MISSED'}")


if __name__ == "__main__":
    main()
