"""Learning a style machine from labelled clips (Brand & Hertzmann 2000).

1. **Features.** Each frame's pose is :mod:`mocapcli.ops.style.features`' vector (joint
   rotations as exponential maps about their means, the body root's tilt in the heading
   frame, its height; scaled per dimension); its root motion is three more numbers: the
   ground velocity in the heading frame (forward, sideways) and the turning rate, each
   scaled by its spread. Ground position and facing are not features (a walk is the
   same walk wherever it goes); synthesis integrates them back.
2. **PCA.** The pose vectors of all clips are projected on their principal components,
   as many as explain ``variance`` of the spread (Brand and Hertzmann model poses in a
   reduced space too). A frame's coordinates ``z`` are those and the root-motion numbers;
   its HMM output is ``x = [z, dz/dt]``: velocity is an output, as in the paper, so
   synthesis can match it (:mod:`.synth`).
3. **States from the gait phase.** The ring's states start as the gait phase
   (:func:`gait_phase`: cycles from one left-foot-ahead crossing to the next), so state
   ``k`` of every clip starts at the same part of the step, in every style.
4. **EM** with the styles as labels (:mod:`.em`): means linear in the style vector,
   variances and transitions shared.
5. **Dwell times** per style: each clip's expected occupancy of a state over its
   expected exits, fitted linear in the style vector (:mod:`.model`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapcli.core import quat
from mocapcli.core.heading import ground_axes, heading_frame, yaw_rotation
from mocapcli.core.kinematics import world_transforms
from mocapcli.core.motion import Motion
from mocapcli.core.rig import Rig
from mocapcli.core.units import resolve_units
from mocapcli.errors import MotionError, SpecError
from mocapcli.ops.graph.build import clip_name
from mocapcli.ops.params import Operation, Param, units_param, up_param
from mocapcli.ops.style.features import FeatureLayout, SkeletonMismatch, fit_layout
from mocapcli.ops.style.machine.em import DEFAULT_ITERATIONS, fit_em
from mocapcli.ops.style.machine.model import StyleMachine

__all__ = ["OPERATIONS", "StyleMachineLearn", "style_machine_learn", "parse_styles", "gait_phase",
           "crossings", "root_motion", "pose_coordinates", "TooFewFrames", "DEFAULT_STATES",
           "DEFAULT_VARIANCE", "MIN_CYCLES"]

Array = NDArray[np.float64]
#: States of the ring: a walk cycle at 30 fps is 30-40 frames, so each state holds
#: about two frames of the fastest style; more states give finer poses, fewer frames
#: per state to estimate them.
DEFAULT_STATES = 16
#: Most states and EM iterations a user may ask for (far beyond any use; keeps memory
#: and time bounded).
MAX_STATES = 1000
MAX_ITERATIONS = 10000
#: Fraction of the pose features' variance the PCA keeps.
DEFAULT_VARIANCE = 0.95
#: A clip needs this many whole gait cycles to learn from.
MIN_CYCLES = 2
#: Floor of an output variance, in scaled feature units squared: a dimension that never
#: moves in a state must not make the density infinitely sharp.
VARIANCE_FLOOR = 1e-4
#: Seconds of the moving average applied to the feet's separation before its zero
#: crossings are found: removes mocap jitter, far shorter than a step.
PHASE_SMOOTHING = 0.1
#: Floor of a root-motion number's spread (m/s or rad/s) before it becomes a scale.
MIN_ROOT_STD = 1e-3


class TooFewFrames(MotionError):
    """A training clip is too short (too few gait cycles) to learn from."""


@dataclass(frozen=True)
class StyleMachineLearn:
    """What :func:`style_machine_learn` returns: the model and the report."""

    style_machine: StyleMachine
    report: dict


def parse_styles(value: Any) -> tuple[str, ...] | dict[str, str]:
    """``--styles``: one style name per clip (``normal,tired,happy`` or a YAML list), or
    a YAML mapping ``clip name -> style``."""
    if isinstance(value, str):
        names = tuple(w.strip() for w in value.split(","))
        if not names or not all(names):
            raise SpecError(f"styles: {value!r}: give one style name per clip, comma-separated")
        return names
    if isinstance(value, list):
        if not all(isinstance(w, str) and w for w in value):
            raise SpecError("styles: a list of style names (strings), one per clip")
        return tuple(value)
    if isinstance(value, dict):
        for k, w in value.items():
            if not isinstance(w, str) or not w:
                raise SpecError(f"styles: clip {k!r}: the style must be a name", key=f".{k}")
        return {str(k): str(w) for k, w in value.items()}
    raise SpecError("styles: one style name per clip (a,b,c) or a mapping clip: style")


def _labels(names: Sequence[str], styles: Sequence[str] | Mapping[str, str]) -> list[str]:
    if isinstance(styles, Mapping):
        missing = [n for n in names if n not in styles]
        if missing:
            raise SpecError(f"styles: no style for clip {missing[0]!r}; the mapping names "
                            f"{', '.join(styles)}")
        return [styles[n] for n in names]
    if len(styles) != len(names):
        raise SpecError(f"styles: {len(styles)} style names for {len(names)} clips; give one "
                        "per clip, in order")
    return list(styles)


def crossings(motion: Motion, up: str) -> Array:
    """Fractional frames where the left ankle passes ahead of the right: the separation
    of the ankles along the facing direction (smoothed over :data:`PHASE_SMOOTHING`)
    crosses zero upwards, linearly interpolated between frames."""
    rig = Rig.from_skeleton(motion.skeleton)
    sides = {f.side: f.ankle for f in rig.feet}
    if "left" not in sides or "right" not in sides:
        raise MotionError("style machine: needs a left and a right foot (found by name)")
    _, pos = world_transforms(motion)
    frame = heading_frame(motion, up, world_positions=pos)
    a, b, _ = ground_axes(up)
    fwd = np.zeros((motion.n_frames, 3))
    fwd[:, a], fwd[:, b] = np.sin(frame.yaw), np.cos(frame.yaw)
    sep = np.sum((pos[:, sides["left"]] - pos[:, sides["right"]]) * fwd, axis=1)
    w = max(1, int(round(PHASE_SMOOTHING / motion.frame_time)))
    sep = np.convolve(np.pad(sep, w, mode="edge"), np.ones(2 * w + 1) / (2 * w + 1),
                      mode="same")[w:-w]
    ups = np.flatnonzero((sep[:-1] < 0) & (sep[1:] >= 0))
    return ups + sep[ups] / (sep[ups] - sep[ups + 1])


def gait_phase(motion: Motion, up: str) -> tuple[Array, int]:
    """The gait phase of every frame, in ``[0, 1)``, and the number of whole cycles.

    A cycle runs from one of :func:`crossings` (the left foot passes ahead of the
    right) to the next; the phase grows linearly between crossings and is extended at
    the clip's ends with the nearest cycle's length.
    """
    cross = crossings(motion, up)
    if len(cross) < 2:
        return np.zeros(motion.n_frames), 0
    t = np.arange(motion.n_frames, dtype=np.float64)
    phase = np.interp(t, cross, np.arange(len(cross), dtype=np.float64))
    lo, hi = t < cross[0], t > cross[-1]
    phase[lo] = -(cross[0] - t[lo]) / (cross[1] - cross[0])
    phase[hi] = len(cross) - 1 + (t[hi] - cross[-1]) / (cross[-1] - cross[-2])
    return phase % 1.0, len(cross) - 1


def root_motion(motion: Motion, up: str) -> Array:
    """(T, 3) root motion in the heading frame: forward and sideways ground velocity
    (file units per second) and turning rate (rad/s)."""
    frame = heading_frame(motion, up)
    vel = np.gradient(frame.origin, motion.frame_time, axis=0)
    local = quat.mul_vec(quat.inv(yaw_rotation(frame.yaw, up)), vel)
    a, b, _ = ground_axes(up)
    turn = np.gradient(frame.yaw, motion.frame_time)
    return np.stack([local[:, b], local[:, a], turn], axis=1)


def pose_coordinates(layout: FeatureLayout, motion: Motion, pca_mean: Array,
                     components: Array, root_scale: Array) -> Array:
    """(T, P + 3) coordinates ``z`` of every frame: PCA pose coordinates, scaled root
    motion."""
    y = layout.encode(motion)
    return np.concatenate([(y - pca_mean) @ components.T,
                           root_motion(motion, layout.up) * root_scale], axis=1)


def outputs(z: Array, frame_time: float) -> Array:
    """(T, 2 D) HMM outputs ``[z, dz/dt]`` (central differences)."""
    return np.concatenate([z, np.gradient(z, frame_time, axis=0)], axis=1)


def style_machine_learn(clips: Mapping[str, Motion] | Sequence[Motion], *,
                        styles: Sequence[str] | Mapping[str, str],
                        names: Sequence[str] | None = None,
                        hashes: Sequence[str] | None = None,
                        states: int = DEFAULT_STATES, variance: float = DEFAULT_VARIANCE,
                        iterations: int = DEFAULT_ITERATIONS, units: str | float = "auto",
                        up: str = "auto") -> StyleMachineLearn:
    """Learn a style machine from clips labelled with their styles.

    Parameters
    ----------
    clips : mapping name -> Motion, or sequence of Motion
        Locomotion clips on one skeleton and at one frame rate, each with at least
        :data:`MIN_CYCLES` whole gait cycles.
    styles : sequence of str, or mapping clip name -> str
        Each clip's style (the names become the style vector's components, in order of
        first appearance).
    names, hashes : sequence of str, optional
        Clip names (default: the mapping's keys, as file stems) and source hashes, for
        the model's provenance.
    states : int
        States of the ring (``K``).
    variance : float
        Fraction of the pose variance the PCA keeps.
    iterations : int
        EM iterations at most.
    units, up : str
        Length unit and up axis of the clips.

    Returns
    -------
    StyleMachineLearn
        ``.style_machine`` and ``.report`` (styles, states, PCA size, learning curve,
        each style's cycle period).

    Examples
    --------
    >>> from mocapcli.ops.style.machine.learn import style_machine_learn
    >>> from mocapcli.samples import walk, walk_tired
    >>> result = style_machine_learn({"walk": walk(), "tired": walk_tired()},
    ...                              styles=("calm", "tired"), states=8, iterations=5)
    >>> result.style_machine.style_names
    ('calm', 'tired')
    >>> p = result.report["cycle_period_s"]
    >>> bool(p["tired"] > p["calm"])
    True
    """
    if isinstance(clips, Mapping):
        keys = list(clips)
        motions = [clips[k] for k in keys]
        names = list(names) if names is not None else [clip_name(k) for k in keys]
    else:
        motions = list(clips)
        names = list(names) if names is not None else [f"clip{i}" for i in range(len(motions))]
    if not motions:
        raise MotionError("style machine: no clips to learn from")
    labels = _labels(names, styles)
    style_names = tuple(dict.fromkeys(labels))
    sk = motions[0].skeleton
    for n, m in zip(names, motions):
        if tuple(m.skeleton.names) != tuple(sk.names):
            raise SkeletonMismatch(f"clip {n!r} is on another skeleton than {names[0]!r}; "
                                   "retarget the clips to one first (mocapcli retarget-ik)")
        if abs(m.frame_time - motions[0].frame_time) > 1e-9 * motions[0].frame_time:
            raise MotionError(f"clip {n!r}: {1 / m.frame_time:.4g} fps, but {names[0]!r} has "
                              f"{1 / motions[0].frame_time:.4g} fps; resample first")
    u = resolve_units(motions[0], units, up)
    phases = []
    for n, m in zip(names, motions):
        phase, cycles = gait_phase(m, u.up)
        if cycles < MIN_CYCLES:
            raise TooFewFrames(f"clip {n!r}: too few frames to learn from ({m.n_frames} "
                               f"frames, {cycles} whole gait cycles; a style machine needs at "
                               f"least {MIN_CYCLES})")
        phases.append(phase)
    layout = fit_layout(motions, up=u.up)
    ys = [layout.encode(m) for m in motions]
    allv = np.concatenate(ys)
    pca_mean = allv.mean(axis=0)
    _, sv, vt = np.linalg.svd(allv - pca_mean, full_matrices=False)
    explained = np.cumsum(sv ** 2) / np.sum(sv ** 2)
    P = int(np.searchsorted(explained, variance) + 1)
    components = vt[:P]
    roots = [root_motion(m, u.up) for m in motions]
    root_scale = 1.0 / np.maximum(np.concatenate(roots).std(axis=0), MIN_ROOT_STD)
    frame_time = motions[0].frame_time
    xs = [outputs(pose_coordinates(layout, m, pca_mean, components, root_scale), frame_time)
          for m in motions]
    style_vectors = np.array([np.eye(len(style_names))[style_names.index(s)] for s in labels])
    init = [np.minimum((ph * states).astype(np.intp), states - 1) for ph in phases]
    fit = fit_em(xs, style_vectors, init, states, iterations=iterations,
                 variance_floor=VARIANCE_FLOOR)
    dwell_base, dwell_style = _fit_dwell(fit.posteriors, style_vectors, states)
    template = Motion(sk, motions[0].rotations[:1].copy(), motions[0].translations[:1].copy(),
                      frame_time)
    arrays = {**layout.to_arrays(), "root_scale": root_scale,
              "metres_per_unit": np.array(u.metres_per_unit)}
    frames = int(sum(len(x) for x in xs))
    info = {"clips": names, "styles": labels, "hashes": list(hashes or []),
            "states": states, "variance": variance, "pca_dims": P,
            "explained_variance": float(explained[P - 1]), "iterations": len(fit.curve),
            "log_likelihood": [float(c) for c in fit.curve], "frames": frames,
            "up": u.up, "units": u.unit}
    model = StyleMachine(style_names, fit.log_start, fit.transitions, fit.mean_base,
                         fit.mean_style, fit.variances, dwell_base, dwell_style, pca_mean,
                         components, frame_time, template, arrays, info)
    periods = {s: float(model.dwell(np.eye(len(style_names))[i]).sum() * frame_time)
               for i, s in enumerate(style_names)}
    report = {"styles": list(style_names), "clips": len(motions), "frames": frames,
              "states": states, "pca_dims": P, "explained_variance": info["explained_variance"],
              "iterations": len(fit.curve), "log_likelihood_per_frame":
              [c / frames for c in fit.curve],
              "cycle_period_s": periods}
    return StyleMachineLearn(model, report)


def _fit_dwell(posteriors, style_vectors: Array, K: int) -> tuple[Array, Array]:
    """Dwell (frames) per state linear in the style: weighted least squares over clips
    of each clip's expected occupancy over its expected exits; minimum norm."""
    C, S = style_vectors.shape
    U = np.concatenate([style_vectors, np.ones((C, 1))], axis=1)      # (C, S + 1)
    nxt = (np.arange(K) + 1) % K
    base = np.zeros(K)
    style = np.zeros((K, S))
    for k in range(K):
        occ = np.array([p.gamma[:, k].sum() for p in posteriors])
        exits = np.array([p.xi[k, nxt[k]] for p in posteriors])
        ok = exits > 0
        d = np.where(ok, occ / np.where(ok, exits, 1.0), 0.0)
        w = np.where(ok, exits, 0.0)
        G = (U * w[:, None]).T @ U
        W = np.linalg.pinv(G) @ ((U * w[:, None]).T @ d)
        style[k], base[k] = W[:S], W[S]
    return base, style


OPERATIONS = (
    Operation("style-machine-learn", style_machine_learn, (
        Param("clips", "named_motions", help="training clips on one skeleton and at one frame "
              "rate, each a few gait cycles", argument=True),
        Param("styles", "data", help="each clip's style: one name per clip in order "
              "(normal,tired,happy), or a mapping clip name -> style (a YAML file on the "
              "command line)", parse=parse_styles, metavar="LABELS"),
        Param("names", "strs", None, "clip names (default: the file stems)", cli=False),
        Param("hashes", "strs", None, "source hashes of the clips", cli=False),
        Param("states", "int", DEFAULT_STATES, "states of the ring (one gait cycle)",
              minimum=2, maximum=MAX_STATES),
        Param("variance", "float", DEFAULT_VARIANCE, "fraction of the pose variance the PCA "
              "keeps", minimum=0, open_minimum=True, maximum=1),
        Param("iterations", "int", DEFAULT_ITERATIONS, "EM iterations at most", minimum=1,
              maximum=MAX_ITERATIONS),
        units_param(of="the clips"), up_param(of="the clips")),
        "Learn a style machine (Brand & Hertzmann 2000): a stylistic HMM of a gait cycle whose "
        "output means move linearly with a style vector, from clips labelled with their "
        "styles; written to a .npz model.",
        motion_param=None, produces="style_machine",
        example="mocapcli style machine learn normal.bvh tired.bvh happy.bvh "
                "--styles normal,tired,happy -o walks.npz"),
)
