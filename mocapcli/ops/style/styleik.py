"""Style-based inverse kinematics (Grochow, Martin, Hertzmann & Popovic 2004).

Keyed frames are posed by :func:`mocapcli.ops.ik.solve` with a learned style as its
pose prior (:class:`mocapcli.ops.style.prior.StylePrior`): the constraints (world-position
keys, in ``warp``'s key syntax) are met to the tolerance, and the remaining freedom goes
to the pose the style finds most likely, jointly with its latent point. Several styles
with weights interpolate in the log domain (the weighted sum of their ``L_IK``).

* **Interactive posing**: one key poses one frame.
* **Trajectory keyframing**: keys on an end effector over many frames pose each of them;
  with ``warm_start="previous"`` every frame starts from the previous frame's solution
  (pose and latent point), so the motion follows the keys smoothly.

Frames without a key are returned as they are in the input.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.kinematics import world_positions
from mocapcli.core.motion import Motion
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError, SpecError
from mocapcli.ops import ik
from mocapcli.ops.keys import WarpKeys, add_texts, parse_keys
from mocapcli.ops.params import Operation, Param, motion_param, units_param
from mocapcli.ops.style.features import FeatureLayout
from mocapcli.ops.style.prior import PoseModel, StylePrior

__all__ = ["Style", "StyleIKResult", "style_ik", "OPERATIONS", "WARM_STARTS", "INITS",
           "DEFAULT_TOLERANCE_M", "DEFAULT_MAX_ITERATIONS"]

#: How keyed frames start: all at once from their own start pose, or in order, each from
#: the previous frame's solution.
WARM_STARTS = ("batch", "previous")
#: Start pose of a keyed frame: the input's pose at that frame, or the style's mean pose
#: placed where the input is.
INITS = ("input", "mean")
#: Constraint tolerance, metres: a tenth of a millimetre, ten times inside the 1 mm that
#: style IK promises.
DEFAULT_TOLERANCE_M = 1e-4
#: ik iterations per frame (as plain IK's): more iterations move the pose little further
#: (Grochow's test on Bandai: 4.5 deg at 30, 4.2 deg at 80) and cost in proportion.
DEFAULT_MAX_ITERATIONS = 30


@dataclass(frozen=True, eq=False)
class Style:
    """A learned style to pose with: its model, feature layout, weight and name."""

    model: PoseModel
    layout: FeatureLayout
    weight: float = 1.0
    name: str = "style"


@dataclass(frozen=True, eq=False)
class StyleIKResult:
    motion: Motion
    frames: NDArray[np.intp]
    energy: NDArray[np.float64]
    position_error_m: NDArray[np.float64]
    iterations: NDArray[np.intp]
    styles: tuple[Style, ...]

    def report(self) -> dict:
        return {"frames_posed": int(len(self.frames)),
                "styles": [{"name": s.name, "model": s.model.kind, "weight": s.weight}
                           for s in self.styles],
                "max_position_error_m": float(np.nanmax(self.position_error_m, initial=0.0)),
                "mean_energy": float(np.mean(self.energy)) if len(self.energy) else None,
                "mean_iterations": float(np.mean(self.iterations)) if len(self.iterations) else 0}


def style_ik(motion: Motion, styles: Sequence[Style], keys: WarpKeys, *,
             tolerance: float = DEFAULT_TOLERANCE_M, units: str = "auto",
             max_iterations: int = DEFAULT_MAX_ITERATIONS, warm_start: str = "batch",
             init: str = "input") -> StyleIKResult:
    """Pose the keyed frames of ``motion`` under learned styles.

    Parameters
    ----------
    motion : Motion
        The clip to pose (skeleton, frames, start poses).
    styles : sequence of Style
        One or more styles on ``motion``'s skeleton; their weights must be positive.
    keys : WarpKeys
        World-position keys (``world`` or ``move`` kinds) on any joints and frames.
    tolerance : float
        Constraint tolerance, metres.
    units : str
        The motion's length unit (``auto`` guesses it), for ``tolerance``.
    max_iterations : int
        ik iterations per frame.
    warm_start : {"batch", "previous"}
    init : {"input", "mean"}

    Returns
    -------
    StyleIKResult

    Examples
    --------
    >>> from mocapcli.ops.keys import parse_keys                     # doctest: +SKIP
    >>> out = style_ik(walk, [Style(model, layout)],
    ...                parse_keys(["Hand_R@40:move=0,20,0"]))         # doctest: +SKIP
    """
    from mocapcli.ops.warp import _resolve_key
    if not styles:
        raise MotionError("style IK needs at least one --style")
    if warm_start not in WARM_STARTS:
        raise MotionError(f"warm_start must be one of {', '.join(WARM_STARTS)}")
    if init not in INITS:
        raise MotionError(f"init must be one of {', '.join(INITS)}")
    for s in styles:
        s.layout.check_skeleton(motion.skeleton, f"style {s.name!r}")
        if not (np.isfinite(s.weight) and s.weight > 0):
            raise MotionError(f"style {s.name!r}: weight must be positive, got {s.weight}")
    resolved = [_resolve_key(i, k, motion) for i, k in enumerate(keys.keys)]
    for k in resolved:
        if k.kind != "world_position":
            raise SpecError(f"{k.label}: style IK takes world-position keys (world or move), "
                            f"not {k.kind}", key=k.where)
    if not resolved:
        raise SpecError("style IK needs at least one world-position key (--key)")
    frames = np.array(sorted({k.frame for k in resolved}), dtype=np.intp)
    where = {int(f): i for i, f in enumerate(frames)}
    joints = sorted({k.joint for k in resolved})
    F = len(frames)
    targets = {j: np.zeros((F, 3)) for j in joints}
    weights = {j: np.zeros(F) for j in joints}
    for k in resolved:
        targets[k.joint][where[k.frame]] = k.value
        weights[k.joint][where[k.frame]] = 1.0
    sk = motion.skeleton
    up = styles[0].layout.up
    scale = resolve_units(motion, units, up)
    tol = scale.from_metres(float(tolerance))
    sub = motion.frames(frames)
    start = sub
    if init == "mean":
        lay = styles[0].layout
        start = lay.decode(np.zeros((F, lay.dim)), like=sub)
    effectors = [ik.Effector(j, position=targets[j], weight=weights[j]) for j in joints]
    prior = StylePrior([(s.model, s.layout, float(s.weight)) for s in styles], sk, F)
    result = ik.solve(start, effectors, reference=start, init=start, prior=prior,
                      tolerance=tol, max_iterations=int(max_iterations),
                      warm_start="previous" if warm_start == "previous" else "init")
    # The prior's pulls may end a frame a few tolerances off (its reference moves every
    # iteration): a last task-only pass in ik's own metric meets the keys, moving the pose
    # by no more than that.
    posed = ik.solve(result.motion, effectors, reference=result.motion, reference_gain=0.0,
                     tolerance=tol, max_iterations=int(max_iterations)).motion
    rot = np.array(motion.rotations)
    tr = np.array(motion.translations)
    rot[frames] = posed.rotations
    tr[frames] = posed.translations
    out = Motion(sk, rot, tr, motion.frame_time)
    gp = world_positions(posed)
    err = np.zeros(F)
    for j in joints:
        d = np.linalg.norm(gp[:, j] - targets[j], axis=-1)
        err = np.maximum(err, np.where(weights[j] > 0, d, 0.0))
    return StyleIKResult(out, frames, prior.energy, scale.to_metres(err), result.iterations,
                         tuple(styles))


def _style_ik_operation(motion: Motion, keys: WarpKeys | None = None, *,
                        styles: Sequence[Style] = (), tolerance: float = DEFAULT_TOLERANCE_M,
                        units: str = "auto", max_iterations: int = DEFAULT_MAX_ITERATIONS,
                        warm_start: str = "batch", init: str = "input") -> StyleIKResult:
    """:func:`style_ik` with the keys optional (the declaration's signature)."""
    return style_ik(motion, styles, keys if keys is not None else WarpKeys(),
                    tolerance=tolerance, units=units, max_iterations=max_iterations,
                    warm_start=warm_start, init=init)


# The styles themselves are model files, which the command line reads (``--style
# PATH[:WEIGHT]``, mocapcli/cli/style.py) and passes in: there is no declaration kind for a
# style model yet, so this operation is not in the registry (no pipeline step).
OPERATIONS = (
    Operation("style-ik", _style_ik_operation, (
        motion_param("the clip to pose: its skeleton, frames and start poses"),
        Param("keys", "data", None, "world-position keys: a list of {frame | time, joint, "
              "world_position | world_offset} or command-line keys, or a keys document "
              "{keys}", parse=parse_keys, multiple=True, flag="--key", file_flag="--keys",
              merge=add_texts, metavar="JOINT@WHEN:KIND=X,Y,Z",
              cli_help="warp's key syntax; KIND world (world coordinates) or move (world "
                       "offset from where the joint is in the input). Repeatable; --key "
                       "keys are added to a --keys file's keys"),
        Param("tolerance", "float", DEFAULT_TOLERANCE_M, "how closely every key is met",
              unit="m", minimum=0, open_minimum=True),
        units_param(),
        Param("max_iterations", "int", DEFAULT_MAX_ITERATIONS, "IK iterations per frame",
              minimum=1),
        Param("warm_start", "choice", "batch", "batch: all keyed frames at once, each from "
              "its start pose; previous: in order, each from the previous keyed frame's "
              "pose and latent point (trajectory keyframing)", choices=WARM_STARTS),
        Param("init", "choice", "input", "start pose of a keyed frame: the input's, or the "
              "style's mean pose placed where the input is", choices=INITS)),
        "Style-based IK: pose keyed frames under learned styles (Grochow et al. 2004).",
        produces="motion"),
)
