"""Walks of a motion graph: random walks, and walks that follow a label script.

**Entries and plays.** A walk arrives in a clip at a transition's target node
(``(clip, j)``, an *entry*), plays the clip's frames forward along its pieces, and
leaves by a transition from a node ``(clip, i)`` further on. Searching over those
*plays* (entry -> exit transition -> next entry) instead of single edges makes each
step of a search one :class:`~mocapcli.ops.graph.model.Segment`, and lets every play
last at least :data:`MIN_SEGMENT_S` seconds, so one transition's blend and plant hold
are over before the next begins. Entries that cannot go on under that rule (all their
exits come too soon, or lead only to such entries) are pruned the way the build keeps a
strongly connected component, so a walk over the rest never dead-ends.

**Random walks** (:func:`random_walk`) pick each play uniformly with an explicit
``numpy.random.Generator``, so a seed gives the same walk on every machine.

**Label scripts** (:func:`label_walk`) follow Arikan, Forsyth & O'Brien ("Motion
synthesis from annotations", SIGGRAPH 2003): the user asks for labels over time
(``walk:4s,run:3s,walk:4s``) and the walk is the one that minimizes, by dynamic
programming over output frames, the number of frames whose clip frame does not carry
the asked label plus the cost of its transitions. Frames within the label tolerance of
an asked switch cost little, so the switch lands wherever the graph switches most
cheaply inside that window. Arikan et al. solve the same problem over blocks of frames
with a coarse-to-fine search; here the states are the library's frames (with the frames
played since the last transition, up to the shortest play), so the exact programme
costs (script frames) x (library frames x shortest play + transitions): about a second
for all of Bandai dataset-2 (4521 frames, 22764 transitions) and an 11 s script.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.values import MAX_SECONDS
from mocapcli.errors import MotionError
from mocapcli.ops.graph.model import PIECE, TRANSITION, MotionGraph, Segment

__all__ = ["Plays", "plays", "played_frames", "random_walk", "label_walk", "LabelSpan",
           "parse_label_script", "label_switches", "frame_labels", "MIN_SEGMENT_S",
           "TRANSITION_FRAMES_PER_M", "TRANSITION_FRAMES", "DEFAULT_LABEL_TOLERANCE"]

#: Shortest play between two transitions (seconds): longer than a blend window, so one
#: transition's blend and plant hold end before the next begins.
MIN_SEGMENT_S = 0.6
#: A transition costs as many mismatched label frames as its point-cloud distance in
#: metres times this (a 0.1 m transition weighs as much as 0.1 s of a wrong label at
#: 30 fps)...
TRANSITION_FRAMES_PER_M = 30.0
#: ... plus this, so that of two equal walks the one with fewer transitions wins.
TRANSITION_FRAMES = 1.0
#: What a frame without the asked label costs within a switch's tolerance (outside:
#: 1): either label is fine there, and this only breaks ties towards the asked time.
LABEL_SOFT = 0.05
#: Default tolerance of a label switch (seconds either side of where it is asked).
DEFAULT_LABEL_TOLERANCE = 0.25


@dataclass(frozen=True, eq=False)
class Plays:
    """The plays of a graph: from each entry, the transitions a walk may leave by.

    Attributes
    ----------
    entry_node : (N_e,) int ndarray
        The graph node of each live entry (a transition's target).
    entry_clip, entry_frame : (N_e,) int ndarray
    src : (A,) int ndarray
        Entry index each play starts from (plays sorted by it).
    edge : (A,) int ndarray
        The transition edge the play leaves by.
    exit_frame : (A,) int ndarray
        Frame of the entry's clip where it leaves (the edge's source node frame).
    length : (A,) int ndarray
        Frames the play contributes (``exit_frame - entry_frame``).
    dst : (A,) int ndarray
        Entry index the play arrives at.
    cost : (A,) float ndarray
        The transition's distance (metres).
    min_frames : int
        The shortest play allowed.
    """

    entry_node: NDArray[np.int64]
    entry_clip: NDArray[np.int64]
    entry_frame: NDArray[np.int64]
    src: NDArray[np.int64]
    edge: NDArray[np.int64]
    exit_frame: NDArray[np.int64]
    length: NDArray[np.int64]
    dst: NDArray[np.int64]
    cost: NDArray[np.float64]
    min_frames: int

    @property
    def n_entries(self) -> int:
        return len(self.entry_node)

    def of(self, entry: int) -> NDArray[np.int64]:
        """Indices of the plays from ``entry``."""
        lo, hi = np.searchsorted(self.src, [entry, entry + 1])
        return np.arange(lo, hi)

    def segment(self, play: int) -> Segment:
        e = int(self.src[play])
        return Segment(int(self.entry_clip[e]), int(self.entry_frame[e]),
                       int(self.exit_frame[play]))


def min_segment_frames(graph: MotionGraph) -> int:
    return max(graph.blend_frames + 1, int(round(MIN_SEGMENT_S / graph.frame_time)))


def plays(graph: MotionGraph, *, min_frames: int | None = None) -> Plays:
    """The live plays of ``graph`` (see the module docstring).

    Raises :class:`MotionError` when no entry can go on (the graph has no walk whose
    plays are all at least ``min_frames`` long).
    """
    m = min_segment_frames(graph) if min_frames is None else int(min_frames)
    B = graph.blend_frames
    N = graph.n_nodes
    node_clip, node_frame = graph.node_clip, graph.node_frame
    lengths = np.array([c.n_frames for c in graph.clips])
    # Chains: runs of nodes (sorted by clip and frame) joined one to the next by pieces;
    # a walk that enters a chain can leave from any later node of it.
    pieces = np.flatnonzero(graph.edge_kind == PIECE)
    if np.any(graph.edge_to[pieces] != graph.edge_from[pieces] + 1) or np.any(
            np.diff(node_clip * (lengths.max() + 1) + node_frame) <= 0):
        raise MotionError("the graph's nodes must be sorted by clip and frame, and its clip "
                          "pieces join consecutive nodes")
    linked = np.zeros(N, dtype=bool)
    linked[graph.edge_from[pieces]] = True                 # node k -> k + 1
    chain = np.concatenate([[0], np.cumsum(~linked[:-1])]) if N else np.zeros(0, np.int64)
    trans = np.flatnonzero(graph.edge_kind == TRANSITION)
    # Exits: transitions whose blend fits after their source frame, by (chain, frame).
    src = graph.edge_from[trans]
    ex = trans[node_frame[src] + B <= lengths[node_clip[src]]]
    big = int(lengths.max()) + 1
    key = chain[graph.edge_from[ex]] * big + node_frame[graph.edge_from[ex]]
    order = np.lexsort((ex, key))
    ex, key = ex[order], key[order]
    # Entries: transition targets with a blend window after them.
    entries = np.unique(graph.edge_to[trans])
    entries = entries[node_frame[entries] + B <= lengths[node_clip[entries]]]
    lo = np.searchsorted(key, chain[entries] * big + node_frame[entries] + m, side="left")
    hi = np.searchsorted(key, chain[entries] * big + big, side="left")
    counts = np.maximum(hi - lo, 0)
    total = int(counts.sum())
    if total == 0:
        raise MotionError(_no_walk_message(graph, m))
    first = np.repeat(lo, counts) + (np.arange(total)
                                     - np.repeat(np.cumsum(counts) - counts, counts))
    r_entry = np.repeat(entries, counts)
    r_edge = ex[first]
    r_exit = node_frame[graph.edge_from[r_edge]]
    r_dst = graph.edge_to[r_edge]
    # Prune entries without a play to a live entry, until none is left to prune.
    live = np.zeros(N, dtype=bool)
    live[entries] = True
    while True:
        ok = live[r_entry] & live[r_dst]
        has = np.zeros(N, dtype=bool)
        has[r_entry[ok]] = True
        if np.array_equal(has, live):
            break
        live = has
        if not live.any():
            raise MotionError(_no_walk_message(graph, m))
    r_entry, r_edge, r_exit, r_dst = r_entry[ok], r_edge[ok], r_exit[ok], r_dst[ok]
    order = np.lexsort((r_exit, r_edge, r_entry))
    r_entry, r_edge, r_exit, r_dst = (x[order] for x in (r_entry, r_edge, r_exit, r_dst))
    live_nodes = np.flatnonzero(live).astype(np.int64)
    index = -np.ones(N, dtype=np.int64)
    index[live_nodes] = np.arange(len(live_nodes))
    return Plays(live_nodes, node_clip[live_nodes], node_frame[live_nodes], index[r_entry],
                 r_edge.astype(np.int64), r_exit.astype(np.int64),
                 (r_exit - node_frame[r_entry]).astype(np.int64), index[r_dst],
                 np.asarray(graph.edge_cost[r_edge], dtype=np.float64), m)


def _no_walk_message(graph: MotionGraph, m: int) -> str:
    return (f"the graph has no walk that plays at least {m} frames "
            f"({m * graph.frame_time:.2f} s) between transitions: it has "
            f"{len(graph.transitions())} transitions over {len(graph.clips)} clips; build it "
            "with a higher threshold")


def _final(graph: MotionGraph, p: Plays, entry: int, frames: int) -> Segment | None:
    """The last segment: ``frames`` frames from ``entry``, if its clip has them."""
    c, f = int(p.entry_clip[entry]), int(p.entry_frame[entry])
    if f + frames > graph.clips[c].n_frames:
        return None
    return Segment(c, f, f + frames - 1)


def random_walk(graph: MotionGraph, duration: float, rng: np.random.Generator, *,
                min_frames: int | None = None) -> list[Segment]:
    """A random walk of ``duration`` seconds: its joined motion has ``round(duration /
    frame_time)`` frames (at least one play's worth; in the rare case where the last
    entry leaves fewer than a blend window, a blend window more).

    It starts at a uniformly chosen live entry and takes uniformly chosen plays among
    those that leave room for a last segment of at least ``min_frames``; when none
    does, it plays the rest from the entry it is at. ``rng`` is the only source of
    randomness, so a seed gives the same walk everywhere.
    """
    p = plays(graph, min_frames=min_frames)
    B = graph.blend_frames
    total = max(int(round(float(duration) / graph.frame_time)), p.min_frames)
    e = int(rng.integers(p.n_entries))
    walk: list[Segment] = []
    left = total
    while True:
        options = p.of(e)
        fit = options[p.length[options] <= left - p.min_frames]
        if fit.size == 0:
            last = _final(graph, p, e, max(left, B))
            if last is not None:
                walk.append(last)
                return walk
            # The clip ends before the walk should: one more play, one that leaves at
            # least a blend window if there is one.
            fit = options[p.length[options] <= left - B]
            if fit.size == 0:
                fit = options
        k = int(fit[rng.integers(fit.size)])
        walk.append(p.segment(k))
        left -= int(p.length[k])
        e = int(p.dst[k])


# ---------------------------------------------------------------------------
# Label scripts
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class LabelSpan:
    """One part of a label script: ``label`` for ``seconds``."""

    label: str
    seconds: float


def parse_label_script(value) -> tuple[LabelSpan, ...]:
    """``walk:4s,run:3s,walk:4s`` (or a YAML list of ``{label: seconds}`` /
    ``"walk:4s"`` items) -> LabelSpans. Seconds may omit the ``s``."""
    from mocapcli.errors import SpecError

    if isinstance(value, str):
        items = [t.strip() for t in value.split(",") if t.strip()]
    elif isinstance(value, (list, tuple)):
        items = list(value)
    else:
        raise SpecError(f"labels: expected LABEL:SECONDS,... got {value!r}")
    spans = []
    for k, item in enumerate(items):
        if isinstance(item, dict) and len(item) == 1:
            (label, secs), = item.items()
            text = f"{label}:{secs}"
        elif isinstance(item, str):
            text = item
        else:
            raise SpecError(f"labels[{k}]: expected LABEL:SECONDS, got {item!r}", key=f"[{k}]")
        label, sep, secs = str(text).rpartition(":")
        secs = secs.strip()
        if secs.lower().endswith("s"):
            secs = secs[:-1]
        try:
            s = float(secs)
        except ValueError:
            s = float("nan")
        if not sep or not label.strip() or not np.isfinite(s) or s <= 0:
            raise SpecError(f"labels[{k}]: expected LABEL:SECONDS with SECONDS > 0 "
                            f"(walk:4s), got {text!r}", key=f"[{k}]")
        spans.append(LabelSpan(label.strip(), s))
    if not spans:
        raise SpecError("labels: the script is empty (give LABEL:SECONDS,...)")
    if sum(s.seconds for s in spans) > MAX_SECONDS:
        raise SpecError(f"labels: the script lasts {sum(s.seconds for s in spans):g} s; at "
                        f"most {MAX_SECONDS:g} s")
    return tuple(spans)


def frame_labels(graph: MotionGraph, sources: NDArray) -> NDArray[np.bool_]:
    """``(T, L)``: the labels of each output frame (its source clip frame's)."""
    return np.stack([graph.frame_labels[int(c)][int(f)] for c, f in sources]) \
        if len(sources) else np.zeros((0, len(graph.label_names)), dtype=bool)


def label_switches(labels: NDArray[np.bool_], names: Sequence[str],
                   script: Sequence[LabelSpan], frame_time: float,
                   shift: NDArray | None = None) -> list[dict]:
    """Where each switch of ``script`` happened in frames labelled ``labels (T, L)``: the
    first frame after the previous switch that carries the next label and not the one
    before (``shift (T,)`` frames are added where the switch is a blend: its middle)."""
    out = []
    t = 0
    edges = np.cumsum([s.seconds for s in script])[:-1]
    for k, asked in enumerate(edges):
        new = list(names).index(script[k + 1].label)
        old = list(names).index(script[k].label)
        hit = np.flatnonzero(labels[t:, new] & ~labels[t:, old])
        if hit.size == 0:
            out.append({"label": script[k + 1].label, "asked_s": float(asked), "at_s": None,
                        "error_s": None})
            continue
        f = t + int(hit[0])
        at = (f + (0.0 if shift is None else float(shift[f]))) * frame_time
        out.append({"label": script[k + 1].label, "asked_s": float(asked), "at_s": float(at),
                    "error_s": float(at - asked)})
        t = f
    return out


def label_walk(graph: MotionGraph, script: Sequence[LabelSpan], *,
               tolerance: float = DEFAULT_LABEL_TOLERANCE, min_frames: int | None = None,
               ) -> tuple[list[Segment], dict]:
    """The walk that best follows a label script (see the module docstring).

    The programme runs over output frames ``t`` and states ``(clip frame, k)``: the frame
    about to be played and ``k``, the frames played since the walk last entered a clip
    (capped at the shortest play ``m``). Playing a frame adds its label cost and moves
    to the next frame of the clip; a transition leaves frame ``i`` of a clip for frame
    ``j`` of another, without playing a frame, from ``k = m`` only, and lands at
    ``k = 0``. The walk starts at an entry (a transition's target) and ends after the
    script's frames, at least a blend window after its last transition. The work is
    (frames of the script) x (frames of the library x ``m`` + transitions), whatever the
    number of plays.

    Parameters
    ----------
    graph : MotionGraph
    script : sequence of LabelSpan
        Labels and how long each lasts; the walk lasts their sum.
    tolerance : float
        Seconds either side of each asked switch where either label costs little.

    Returns
    -------
    walk : list of Segment
    info : dict
        ``mismatched_frames`` (frames outside the tolerance windows whose clip frame
        lacks the asked label), ``cost`` (the minimized total), ``frames``.

    Raises :class:`MotionError` naming the labels the graph has when a label of the script
    is not in the graph, or no frame of the graph's walks carries it.
    """
    names = list(graph.label_names)
    missing = sorted({s.label for s in script} - set(names))
    if missing:
        raise MotionError(f"the graph has no label {', '.join(map(repr, missing))}: it has "
                          + (", ".join(names) if names else "no labels"))
    p = plays(graph, min_frames=min_frames)
    m = p.min_frames
    B = graph.blend_frames
    dt = graph.frame_time
    T = int(round(sum(s.seconds for s in script) / dt))
    if T < m:
        raise MotionError(f"the script lasts {T * dt:.2f} s; a walk lasts at least "
                          f"{m * dt:.2f} s")
    _check_reachable(graph, p, [s.label for s in script])
    # Desired label per output frame, and what a frame without it costs: 1, or
    # LABEL_SOFT within a switch's tolerance (there either label is fine, and the
    # small cost only breaks ties towards the asked time). A switch at a transition
    # shows in the middle of its blend, so transitions aim half a blend early.
    want = np.empty(T, dtype=np.int64)
    weight = np.ones(T)
    t = 0
    ends = np.rint(np.cumsum([s.seconds for s in script]) / dt).astype(int)
    half = B // 2
    for k, s in enumerate(script):
        stop = ends[k] - half if k + 1 < len(script) else T
        want[t:stop] = names.index(s.label)
        t = stop
    tol = int(np.floor(float(tolerance) / dt))
    for e in ends[:-1]:
        weight[max(0, e - half - tol):min(T, e - half + tol)] = LABEL_SOFT
    # The library's frames end to end, each clip followed by one slot past its end.
    sizes = np.array([c.n_frames + 1 for c in graph.clips])
    off = np.concatenate([[0], np.cumsum(sizes)])
    F = int(off[-1])
    lacks = np.ones((len(names), F), dtype=bool)          # slot past the end: unplayable
    playable = np.zeros(F, dtype=bool)
    for c, lab in enumerate(graph.frame_labels):
        lacks[:, off[c]:off[c + 1] - 1] = ~lab.T
        playable[off[c]:off[c + 1] - 1] = True
    # Transitions a walk may take: both blend windows inside their clips.
    trans = graph.transitions()
    src_c, src_f = graph.node_clip[graph.edge_from[trans]], graph.node_frame[graph.edge_from[trans]]
    dst_c, dst_f = graph.node_clip[graph.edge_to[trans]], graph.node_frame[graph.edge_to[trans]]
    n_frames = sizes - 1
    ok = (src_f + B <= n_frames[src_c]) & (dst_f + B <= n_frames[dst_c])
    trans, src_c, src_f, dst_c, dst_f = (x[ok] for x in (trans, src_c, src_f, dst_c, dst_f))
    g_from = off[src_c] + src_f
    g_to = off[dst_c] + dst_f
    step_cost = TRANSITION_FRAMES + TRANSITION_FRAMES_PER_M * np.asarray(
        graph.edge_cost[trans], dtype=np.float64)
    entries = off[p.entry_clip] + p.entry_frame
    # cost[g, k]: about to play frame g, k frames since the last entry (k = m: m or more).
    cost = np.full((F, m + 1), np.inf)
    cost[entries, 0] = 0.0
    jumped = np.full((T + 1, F), -1, dtype=np.int32)     # transition into (g, 0) at t
    stayed = np.zeros((T + 1, F), dtype=bool)            # (g, m) came from (g - 1, m)
    for t in range(T):
        if t > 0:
            # Transitions at t: from (i, m) to (j, 0), no frame played.
            cand = cost[g_from, m] + step_cost
            live = np.isfinite(cand)
            if live.any():
                idx = np.flatnonzero(live)
                flat = cost[:, 0].copy()
                before = flat[g_to[idx]]
                np.minimum.at(flat, g_to[idx], cand[idx])
                won = (cand[idx] == flat[g_to[idx]]) & (cand[idx] < before)
                jumped[t, g_to[idx[won]]] = idx[won]
                cost[:, 0] = flat
        # Play frame g at t: its label cost; move on to g + 1.
        lab = want[t]
        play = cost + (weight[t] * lacks[lab])[:, None]
        play[~playable] = np.inf
        nxt = np.full_like(cost, np.inf)
        nxt[1:, 1:m] = play[:-1, 0:m - 1]
        from_m = play[:-1, m]
        from_below = play[:-1, m - 1]
        nxt[1:, m] = np.minimum(from_below, from_m)
        stayed[t + 1, 1:] = from_m < from_below
        cost = nxt
    # The end: at least a blend window (and a frame) after the last transition.
    end_cost = cost[:, max(B, 1):].min(axis=1)
    end_k = cost[:, max(B, 1):].argmin(axis=1) + max(B, 1)
    if not np.isfinite(end_cost).any():
        raise MotionError(f"no walk of the graph lasts {T * dt:.2f} s with plays of at least "
                          f"{m * dt:.2f} s")
    g = int(np.argmin(end_cost))
    k = int(end_k[g])
    top = float(end_cost[g])
    # Back through the states: the frame played at each t, and the transitions.
    played = np.zeros(T, dtype=np.int64)
    entered_at: list[tuple[int, int]] = []              # (t, transition index)
    t = T
    while t > 0:
        # State (t, g, k) was reached by playing g - 1 at t - 1.
        if k >= m:
            prev_k = m if stayed[t, g] else m - 1
        else:
            prev_k = k - 1
        g, k, t = g - 1, prev_k, t - 1
        played[t] = g
        if k == 0 and jumped[t, g] >= 0:
            e = int(jumped[t, g])
            entered_at.append((t, e))
            g, k = int(g_from[e]), m
    entered_at.reverse()
    clip_of = np.searchsorted(off, played, side="right") - 1
    frame_of = played - off[clip_of]
    bounds = [0] + [te for te, _ in entered_at] + [T]
    segs = []
    for n in range(len(bounds) - 1):
        lo, hi = bounds[n], bounds[n + 1]
        c = int(clip_of[lo])
        last = int(src_f[entered_at[n][1]]) if n < len(entered_at) else int(frame_of[hi - 1])
        segs.append(Segment(c, int(frame_of[lo]), last))
    hard = weight == 1.0
    n_mis = int(np.sum(hard & lacks[want, played]))
    return segs, {"frames": T, "cost": top, "mismatched_frames": n_mis}


def played_frames(graph: MotionGraph, p: Plays) -> list[NDArray[np.bool_]]:
    """Per clip, ``(T_c,)``: the frames some play plays (entry to exit, inclusive)."""
    sizes = np.array([c.n_frames + 1 for c in graph.clips])
    off = np.concatenate([[0], np.cumsum(sizes)])
    mark = np.zeros(int(off[-1]) + 1, dtype=np.int64)
    first = off[p.entry_clip[p.src]] + p.entry_frame[p.src]
    np.add.at(mark, first, 1)
    np.add.at(mark, first + p.length + 1, -1)
    on = np.cumsum(mark)[:-1] > 0
    return [on[off[c]:off[c + 1] - 1] for c in range(len(graph.clips))]


def _check_reachable(graph: MotionGraph, p: Plays, labels: Sequence[str]) -> None:
    """Every label of the script is carried by some frame a walk can play."""
    names = list(graph.label_names)
    playable = np.zeros(len(names), dtype=bool)
    for lab, on in zip(graph.frame_labels, played_frames(graph, p), strict=True):
        playable |= lab[on].any(axis=0)
    bad = sorted({lab for lab in labels if not playable[names.index(lab)]})
    if bad:
        can = [n for n, ok in zip(names, playable, strict=True) if ok]
        raise MotionError(f"no walk of the graph reaches a frame labelled "
                          f"{', '.join(map(repr, bad))}: its walks play "
                          + (", ".join(can) if can else "no labelled frames")
                          + f" (labels present: {', '.join(names)})")
