"""Small motion graphs for the synthesis tests, built without ``graph build``.

:func:`small_graph` cuts a few clips at the local minima of Kovar's point-cloud distance
(:func:`mocapcli.ops.framedist.window_distances`) to every other clip, keeps those under
a threshold, chains each clip's cut points with clip pieces, and keeps the largest
strongly connected component (scipy), as the issue's build does. It is deliberately
plain: the tests exercise the synthesis, not the build.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from mocapcli.core.motion import Motion
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.framedist import point_clouds, window_distances
from mocapcli.ops.graph.model import PIECE, TRANSITION, MotionGraph

DATASET2 = "bandai-namco/dataset-2"
#: Clips of the test library: straight walks, turns both ways, runs (one skeleton). The
#: runs are the slow ones (elderly, exhausted): they are within the threshold of the
#: walks; the faster runs join a walk only through transitions above it.
LIBRARY = ("dataset-2_walk_normal_001", "dataset-2_walk_youthful_001",
           "dataset-2_walk-turn-left_normal_002", "dataset-2_walk-turn-right_normal_001",
           "dataset-2_run_elderly_001", "dataset-2_run_exhausted_001")
#: Blend window of the test graphs (frames at 30 fps: a third of a second).
BLEND_FRAMES = 10
#: Transitions are kept below this point-cloud distance (metres RMS).
THRESHOLD_M = 0.12
#: Cut points are looked for on every STEP-th frame.
STEP = 3
#: Clips' first and last MARGIN frames are not cut (the walks start and end at rest).
MARGIN = 12


def label_of(name: str) -> str:
    return "run" if "_run_" in name else "walk"


def load_library(real_data: Path, names=LIBRARY) -> tuple[list[Motion], list[str]]:
    clips = [read_bvh(str(real_data / DATASET2 / f"{n}.bvh")) for n in names]
    return clips, list(names)


def small_graph(clips: list[Motion], names: list[str], *, blend_frames: int = BLEND_FRAMES,
                threshold: float = THRESHOLD_M, step: int = STEP,
                margin: int = MARGIN) -> MotionGraph:
    """A motion graph over ``clips`` (see the module docstring)."""
    B = blend_frames
    clouds = [point_clouds(c) for c in clips]
    cuts: list[tuple[int, int, int, int, float]] = []   # (a, i, b, j, cost)
    for a, pa in enumerate(clouds):
        rows = list(range(margin, clips[a].n_frames - B - margin, step))
        for b, pb in enumerate(clouds):
            best = []
            for i in rows:
                d = window_distances(pa, i, pb, length=B)
                lo, hi = margin, clips[b].n_frames - B - margin
                d[:lo] = np.inf
                d[hi:] = np.inf
                if a == b:
                    d[max(0, i - 30):i + 30] = np.inf     # no near self-loops
                j = int(np.argmin(d))
                best.append((float(d[j]), i, j))
            costs = np.array([c for c, _, _ in best])
            for k, (c, i, j) in enumerate(best):
                left = costs[k - 1] if k > 0 else np.inf
                right = costs[k + 1] if k + 1 < len(costs) else np.inf
                if c < threshold and c <= left and c <= right:
                    cuts.append((a, i, b, j, c))
    nodes = sorted({(a, i) for a, i, _, _, _ in cuts} | {(b, j) for _, _, b, j, _ in cuts})
    index = {n: k for k, n in enumerate(nodes)}
    ef, et, ek, ec = [], [], [], []
    for k in range(len(nodes) - 1):
        if nodes[k][0] == nodes[k + 1][0]:
            ef.append(k)
            et.append(k + 1)
            ek.append(PIECE)
            ec.append(0.0)
    for a, i, b, j, c in cuts:
        ef.append(index[(a, i)])
        et.append(index[(b, j)])
        ek.append(TRANSITION)
        ec.append(c)
    N = len(nodes)
    adj = coo_matrix((np.ones(len(ef)), (ef, et)), shape=(N, N))
    _, comp = connected_components(adj, directed=True, connection="strong")
    keep_comp = np.bincount(comp).argmax()
    keep = np.flatnonzero(comp == keep_comp)
    new = -np.ones(N, dtype=np.int64)
    new[keep] = np.arange(len(keep))
    ef, et = np.array(ef), np.array(et)
    ok = (new[ef] >= 0) & (new[et] >= 0)
    labels = tuple(sorted({label_of(n) for n in names}))
    frame_labels = tuple(np.tile([lab == label_of(n) for lab in labels], (c.n_frames, 1))
                         for c, n in zip(clips, names, strict=True))
    return MotionGraph(
        clips=tuple(clips), clip_names=tuple(names), clip_hashes=tuple("0" * 64 for _ in clips),
        label_names=labels, frame_labels=frame_labels,
        node_clip=np.array([nodes[k][0] for k in keep]),
        node_frame=np.array([nodes[k][1] for k in keep]),
        edge_from=new[ef[ok]], edge_to=new[et[ok]], edge_kind=np.array(ek)[ok],
        edge_cost=np.array(ec)[ok], blend_frames=B,
        params={"threshold_m": threshold, "built_by": "tests/graph_support.py"})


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
