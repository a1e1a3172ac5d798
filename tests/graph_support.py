"""Motion graphs and measures for the synthesis tests.

:func:`small_graph` builds a graph over a few Bandai dataset-2 clips with
:func:`mocapcli.ops.graph.build.graph_build` (a fixed threshold: walk and run windows are
9 cm and more apart, so the automatic one leaves the runs out). The measures below
(joint speeds, planted-foot speeds, the plants a join holds) read joined walks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mocapcli.core.motion import Motion
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.graph.build import graph_build
from mocapcli.ops.graph.model import MotionGraph

DATASET2 = "bandai-namco/dataset-2"
#: Clips of the test library: straight walks, turns both ways, runs (one skeleton). The
#: runs are the slow ones (elderly, exhausted): they are within the threshold of the
#: walks; the faster runs join a walk only through transitions above it.
LIBRARY = ("dataset-2_walk_normal_001", "dataset-2_walk_youthful_001",
           "dataset-2_walk-turn-left_normal_002", "dataset-2_walk-turn-right_normal_001",
           "dataset-2_run_elderly_001", "dataset-2_run_exhausted_001")
#: Transitions are kept below this point-cloud distance (metres RMS).
THRESHOLD_M = 0.12


def load_library(real_data: Path, names=LIBRARY) -> tuple[list[Motion], list[str]]:
    clips = [read_bvh(str(real_data / DATASET2 / f"{n}.bvh")) for n in names]
    return clips, list(names)


def small_graph(clips: list[Motion], names: list[str], *,
                threshold: float = THRESHOLD_M) -> MotionGraph:
    """The motion graph of ``clips`` (default build parameters, the test threshold)."""
    return graph_build(dict(zip(names, clips, strict=True)), threshold=threshold).graph


# ---------------------------------------------------------------------------
# Measures of joined walks
# ---------------------------------------------------------------------------

def joint_speeds(motion: Motion) -> np.ndarray:
    """``(T - 1, J)`` frame-to-frame world speed of every joint (metres per second)."""
    from mocapcli.core.kinematics import world_positions
    from mocapcli.core.units import resolve_units

    m_per = resolve_units(motion).metres_per_unit
    p = world_positions(motion) * m_per
    return np.linalg.norm(np.diff(p, axis=0), axis=-1) / motion.frame_time


def library_max_speed(graph: MotionGraph) -> np.ndarray:
    """``(J,)`` fastest frame-to-frame speed of each joint anywhere in the library."""
    return np.max([joint_speeds(c).max(axis=0) for c in graph.clips], axis=0)


def source_contacts(graph: MotionGraph, sources: np.ndarray):
    """The library clips' own plants (``ops.contacts.detect``) at each output frame's
    source frame: ``(mask (T, K), points, units)``."""
    from mocapcli.ops.contacts import detect

    found = [detect(c) for c in graph.clips]
    mask = np.stack([found[int(c)].mask[int(f)] for c, f in sources])
    return mask, found[0].points, found[0].units


def planted_speeds(motion: Motion, mask: np.ndarray, points, units, frames=None) -> np.ndarray:
    """Ground speeds (m/s) of contact points over the frame steps where they are planted
    on both frames (optionally only the steps starting at ``frames``)."""
    from mocapcli.core.kinematics import world_positions

    p = world_positions(motion)[:, [q.joint for q in points]] * units.metres_per_unit
    ground = [c for c in range(3) if c != units.up_index]
    v = np.linalg.norm(np.diff(p[..., ground], axis=0), axis=-1) / motion.frame_time
    both = mask[1:] & mask[:-1]
    if frames is not None:
        keep = np.zeros(len(both), dtype=bool)
        keep[np.asarray(frames)[np.asarray(frames) < len(both)]] = True
        both &= keep[:, None]
    return v[both]


def transition_plants(joined, graph: MotionGraph, mask: np.ndarray) -> np.ndarray:
    """``(T, K)``: the plants of ``mask`` that overlap a transition's blend window (the
    ones a join holds), whole."""
    from mocapcli.ops.contacts import runs

    B = graph.blend_frames
    out = np.zeros_like(mask)
    for k in range(mask.shape[1]):
        for s, e in runs(mask[:, k]):
            if any(s < t["at_frame"] + B and e > t["at_frame"] for t in joined.transitions):
                out[s:e, k] = True
    return out
