"""The motion graph: clips, the frames where a walk may leave or enter them, and edges.

A motion graph (Kovar, Gleicher & Pighin, "Motion graphs", SIGGRAPH 2002) is a directed
graph over a library of clips on one skeleton. Its **nodes** are cut points: a frame of a
clip where a walk may leave the clip for another or arrive from one. Its **edges** are of
two kinds:

* a **clip piece** (``kind == PIECE``) plays the clip's own frames from its source node's
  frame up to its target node's frame, both in the same clip;
* a **transition** (``kind == TRANSITION``) leaves clip ``a`` at frame ``i`` (the source
  node) and enters clip ``b`` at frame ``j`` (the target node), blended over
  ``blend_frames`` frames: the frames ``a[i : i + blend_frames]`` are blended with
  ``b[j : j + blend_frames]``, and the walk goes on in ``b`` after that window. Its cost
  is the point-cloud distance (metres, :mod:`mocapcli.ops.framedist`) between the two
  windows.

A **walk** is a sequence of :class:`Segment` (clip, first frame, last frame, inclusive):
consecutive segments are joined by a transition. Building the graph (:mod:`.build`) keeps
only the largest strongly connected component, so every node has an out-edge and no walk
dead-ends.

Everything here is plain data: arrays with one row per node or edge, so a graph saves to
and loads from an ``.npz`` file (:mod:`mocapcli.io.graphfile`) exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.errors import MotionError

__all__ = ["PIECE", "TRANSITION", "MotionGraph", "Segment"]

#: ``edge_kind`` of an edge that plays a clip's own frames.
PIECE = 0
#: ``edge_kind`` of an edge that jumps from one clip (or place in a clip) to another.
TRANSITION = 1


@dataclass(frozen=True)
class Segment:
    """Frames ``first .. last`` (inclusive) of clip ``clip`` of a graph, played in order."""

    clip: int
    first: int
    last: int


def _readonly(a: NDArray, dtype: type) -> NDArray:
    out: NDArray = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class MotionGraph:
    """A motion graph over ``clips`` (one skeleton, one frame time).

    Parameters
    ----------
    clips : tuple of Motion
        The library, on one skeleton and at one frame time.
    clip_names : tuple of str
        One name per clip (the file's stem by default), used in reports.
    clip_hashes : tuple of str
        SHA-256 (hex) of each clip's source bytes, for provenance.
    label_names : tuple of str
        The labels used anywhere in the library (``walk``, ``run``, ``style:tired``).
    frame_labels : tuple of (T_c, L) bool ndarray
        Per clip, which labels each frame carries.
    node_clip, node_frame : (N,) int ndarray
        Each node's clip and frame, sorted by (clip, frame).
    edge_from, edge_to : (E,) int ndarray
        Each edge's source and target node.
    edge_kind : (E,) int ndarray
        :data:`PIECE` or :data:`TRANSITION`.
    edge_cost : (E,) float ndarray
        A transition's point-cloud distance (metres); 0 for clip pieces.
    blend_frames : int
        Length of every transition's blend window (frames).
    params : dict
        How the graph was built (window, threshold and how it was chosen, weights, ...),
        for ``graph info`` and reports; JSON-serialisable values only.
    """

    clips: tuple[Motion, ...]
    clip_names: tuple[str, ...]
    clip_hashes: tuple[str, ...]
    label_names: tuple[str, ...]
    frame_labels: tuple[NDArray[np.bool_], ...]
    node_clip: NDArray[np.int64]
    node_frame: NDArray[np.int64]
    edge_from: NDArray[np.int64]
    edge_to: NDArray[np.int64]
    edge_kind: NDArray[np.int64]
    edge_cost: NDArray[np.float64]
    blend_frames: int
    params: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        C = len(self.clips)
        if C == 0:
            raise MotionError("a motion graph needs at least one clip")
        if not (len(self.clip_names) == len(self.clip_hashes) == len(self.frame_labels) == C):
            raise MotionError("a motion graph needs one name, hash and label table per clip")
        for name in ("node_clip", "node_frame", "edge_from", "edge_to", "edge_kind"):
            object.__setattr__(self, name, _readonly(getattr(self, name), np.int64))
        object.__setattr__(self, "edge_cost", _readonly(self.edge_cost, np.float64))
        object.__setattr__(self, "frame_labels",
                           tuple(_readonly(f, np.bool_) for f in self.frame_labels))
        N, E = len(self.node_clip), len(self.edge_from)
        if len(self.node_frame) != N:
            raise MotionError("node_clip and node_frame differ in length")
        if not (len(self.edge_to) == len(self.edge_kind) == len(self.edge_cost) == E):
            raise MotionError("edge arrays differ in length")
        if N and (self.node_clip.min() < 0 or self.node_clip.max() >= C):
            raise MotionError("a node names a clip the graph does not have")
        if E and (min(self.edge_from.min(), self.edge_to.min()) < 0
                  or max(self.edge_from.max(), self.edge_to.max()) >= N):
            raise MotionError("an edge names a node the graph does not have")
        for c, (clip, labels) in enumerate(zip(self.clips, self.frame_labels)):
            if labels.shape != (clip.n_frames, len(self.label_names)):
                raise MotionError(f"clip {self.clip_names[c]}: frame labels must have shape "
                                  f"({clip.n_frames}, {len(self.label_names)})")
            frames = self.node_frame[self.node_clip == c]
            if frames.size and (frames.min() < 0 or frames.max() >= clip.n_frames):
                raise MotionError(f"clip {self.clip_names[c]}: a node lies outside its frames")
        if self.blend_frames < 1:
            raise MotionError("blend_frames must be at least 1")

    @property
    def n_nodes(self) -> int:
        return len(self.node_clip)

    @property
    def n_edges(self) -> int:
        return len(self.edge_from)

    @property
    def frame_time(self) -> float:
        return self.clips[0].frame_time

    @property
    def skeleton(self) -> Skeleton:
        return self.clips[0].skeleton

    def out_edges(self, node: int) -> NDArray[np.int64]:
        """Indices of the edges leaving ``node``, in edge order."""
        return np.flatnonzero(self.edge_from == node)

    def transitions(self) -> NDArray[np.int64]:
        """Indices of the transition edges."""
        return np.flatnonzero(self.edge_kind == TRANSITION)
