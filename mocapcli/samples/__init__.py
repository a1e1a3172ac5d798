"""Synthetic human motion: the generator behind ``data-samples/``.

Every clip is constructed, not recorded or simulated, so each physical claim holds by
construction and can be checked exactly on the written files:

* Legs are posed by analytic two-bone IK from designed ankle trajectories, so a planted
  foot stays exactly where it was put (:mod:`.body`).
* A planted foot rolls over three pivots, as real feet do (the heel, forefoot and toe
  rockers of clinical gait analysis, with the flat foot in between): a point on the
  sole under the back of the heel from heel strike to foot flat, the ball (the
  ``ToeBase`` joint) from heel-off, and the toe tip (the toe End Site) at the end of
  push-off. A pivot does not move while it carries the foot, and the pivot changes
  hands only where the rotation about it has stopped, so nothing skates and nothing
  pops (:mod:`.feet`). Swing feet leave and meet the floor steeply, never skimming
  along it (:mod:`.gait`).
* Designed curves are piecewise cubic or quintic Hermite through keys, so the motion is
  C1 with bounded acceleration, and gait curves are periodic in the gait phase, so
  cycle boundaries are seamless (:mod:`.curves`).
* In the run and the jump, the root is solved (Newton, per frame) so that the
  whole-body centre of mass of :func:`mocapcli.core.kinematics.mass_model` follows a
  designed C2 curve: an exact parabola under gravity while both feet are off the
  ground, and in stance one whose ground reaction ``M (c'' - g)`` pushes up (never
  pulls) and leans no further from the vertical than a designed friction ratio, well
  inside a friction cone of mu = 1 (:mod:`.physics`). The run's comes from the forces
  (a half-sine push per step, :class:`.run.Bounce`), the jump's from key poses
  (:class:`.physics.Stance`).

The clips: :mod:`.walk` (normal, tired and fast walks), :mod:`.run`, :mod:`.jump`, and
the retarget target of :mod:`.targets`; :mod:`.skeleton` has both rigs.

Lengths are centimetres, Y is up, the floor is ``y = 0``, and the rest pose is a T-pose
facing +Z with the character's left on +X (:mod:`.conventions`). Nothing here is random
and nothing reads the machine, so the same code gives the same numbers everywhere.
``scripts/make_samples.py`` writes the clips; :data:`SAMPLES` lists them. Only tests
and scripts use this package; the commands never import it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from numpy.typing import ArrayLike

from mocapcli.core.motion import Motion
from mocapcli.samples.conventions import FPS, GRAVITY
from mocapcli.samples.curves import Keys, quintic
from mocapcli.samples.feet import Foot
from mocapcli.samples.gait import GaitStyle, gait_clip
from mocapcli.samples.jump import JUMP, JumpDesign, jump
from mocapcli.samples.run import RUN, RunModel, run
from mocapcli.samples.skeleton import human_skeleton, tall_skeleton
from mocapcli.samples.targets import target_tall
from mocapcli.samples.walk import (
    FAST,
    FAST_HEADING,
    NORMAL,
    TIRED,
    WalkModel,
    walk,
    walk_fast,
    walk_tired,
)

# The names the scripts and tests use (FAST_HEADING: tests/test_samples.py checks the
# fast walk's heading against it).
__all__ = [
    "human_skeleton", "tall_skeleton", "Keys", "Foot", "GaitStyle", "NORMAL", "TIRED", "RUN",
    "gait", "walk", "walk_tired", "walk_fast", "run", "jump", "target_tall", "SAMPLES",
    "Sample", "FPS", "GRAVITY", "JumpDesign", "JUMP", "FAST", "FAST_HEADING", "quintic",
]


def gait(style: GaitStyle, phase: ArrayLike, *, fps: float = FPS, heading_deg: float = 0.0,
         name: str = "gait") -> Motion:
    """A gait clip sampled at the given gait phases (cycles; left heel strikes at
    integers), one frame per phase value at ``fps``, starting at the origin and turned
    ``heading_deg`` degrees left of +Z. A style with ``stance_knee`` walks
    (:class:`.walk.WalkModel`), one without runs (:class:`.run.RunModel`)."""
    model_type = RunModel if style.stance_knee is None else WalkModel
    return gait_clip(model_type, style, phase, fps=fps, heading_deg=heading_deg, name=name)


@dataclass(frozen=True)
class Sample:
    """One sample file: the function that makes its clip, and a one-line summary."""

    make: Callable[[], Motion]
    summary: str


#: File name -> generator and one-line summary, in the order they are written.
SAMPLES = {
    "walk.bvh": Sample(walk, "normal walk, 5 cycles of 1.1 s, 1.40 m strides"),
    "walk_tired.bvh": Sample(walk_tired, "tired walk, 5 cycles of 1.3 s, 1.00 m strides"),
    "walk_fast.bvh": Sample(walk_fast, "faster walk, 0.95 s cycles +-6 %, heading 20 deg"),
    "run.bvh": Sample(run, "run, 5 cycles of 0.7 s, 2.38 m strides, ballistic flights"),
    "jump.bvh": Sample(jump, "standing broad jump, 0.4 s ballistic flight"),
    "target_tall.bvh": Sample(target_tall, "1.90 m mixamorig: character, T-pose"),
}
