"""A motion graph's summary (``graph info``): what it holds and how it was built.

Counts (clips, frames, nodes, edges), the threshold and how it was chosen, how much of
the library the kept strongly connected component covers (the frames its clip pieces
play), each label's coverage, and per clip its nodes, kept frames and transitions.
"""

from __future__ import annotations

import numpy as np

from mocapcli.ops.graph.model import PIECE, TRANSITION, MotionGraph
from mocapcli.ops.params import Operation, Param

__all__ = ["OPERATIONS", "graph_info"]


def _kept_frames(graph: MotionGraph) -> list[np.ndarray]:
    """Per clip, the (T_c,) mask of frames its kept pieces play (a piece plays its
    source node's frame up to, not including, its target node's)."""
    kept = [np.zeros(c.n_frames, dtype=bool) for c in graph.clips]
    for e in np.flatnonzero(graph.edge_kind == PIECE):
        a, b = graph.edge_from[e], graph.edge_to[e]
        kept[int(graph.node_clip[a])][graph.node_frame[a]:graph.node_frame[b]] = True
    return kept


def graph_info(graph: MotionGraph) -> dict:
    """The summary of ``graph`` as a report dict.

    Examples
    --------
    >>> from mocapcli.ops.graph.build import graph_build
    >>> from mocapcli.ops.graph.info import graph_info
    >>> from mocapcli.samples import walk
    >>> info = graph_info(graph_build({"walk": walk()}, threshold=0.1).graph)
    >>> info["clips"], info["threshold_chosen"], 0 < info["kept_frame_fraction"] <= 1
    (1, 'given', True)
    """
    t = graph.edge_kind == TRANSITION
    kept = _kept_frames(graph)
    frames = sum(c.n_frames for c in graph.clips)
    kept_total = int(sum(k.sum() for k in kept))
    ft = graph.frame_time
    labels = {}
    for n, name in enumerate(graph.label_names):
        tagged = sum(int(fl[:, n].sum()) for fl in graph.frame_labels)
        in_graph = sum(int((fl[:, n] & k).sum()) for fl, k in zip(graph.frame_labels, kept,
                                                                  strict=True))
        labels[name] = {"frames": tagged, "frames_in_graph": in_graph,
                        "seconds_in_graph": in_graph * ft,
                        "coverage": in_graph / tagged if tagged else 0.0}
    per_clip = []
    for c, clip in enumerate(graph.clips):
        nodes = np.flatnonzero(graph.node_clip == c)
        out_t = int(np.sum(t & np.isin(graph.edge_from, nodes)))
        in_t = int(np.sum(t & np.isin(graph.edge_to, nodes)))
        per_clip.append({"name": graph.clip_names[c], "frames": clip.n_frames,
                         "sha256": graph.clip_hashes[c], "nodes": int(len(nodes)),
                         "frames_in_graph": int(kept[c].sum()),
                         "transitions_out": out_t, "transitions_in": in_t})
    costs = graph.edge_cost[t]
    p = graph.params
    return {
        "clips": len(graph.clips), "frames": frames, "frame_time": ft,
        "duration_s": frames * ft,
        "nodes": graph.n_nodes, "edges": graph.n_edges,
        "pieces": int(np.sum(graph.edge_kind == PIECE)), "transitions": int(t.sum()),
        "threshold_m": p.get("threshold_m"), "threshold_chosen": p.get("threshold_chosen"),
        "window_frames": p.get("window_frames"), "blend_frames": graph.blend_frames,
        "kept_frames": kept_total, "kept_frame_fraction": kept_total / frames,
        "scc_node_fraction": p.get("scc_node_fraction"),
        "transition_cost_m": {"min": float(costs.min()), "median": float(np.median(costs)),
                              "max": float(costs.max())} if costs.size else None,
        "labels": labels,
        "clip_table": per_clip,
        "build": dict(p),
    }


OPERATIONS = (
    Operation("graph-info", graph_info, (
        Param("graph", "graph", help="the motion graph (a graph-build step or a .npz graph "
              "file)", argument=True),),
        "Summarize a motion graph: clips, frames, nodes, edges, the threshold and how it "
        "was chosen, the kept fraction and each label's coverage.",
        motion_param=None, produces="report",
        example="mocapcli graph info library.npz --json"),
)
