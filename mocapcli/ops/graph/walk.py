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
programming over (time, entry) states, the number of frames whose clip frame does not
carry the asked label plus the cost of its transitions. Frames within the label
tolerance of an asked switch are free, so the switch lands wherever the graph switches
most cheaply inside that window. Arikan et al. solve the same problem over blocks of
frames with a coarse-to-fine search; with plays of at least a fraction of a second and
a few thousand plays the exact dynamic programme over frames is cheap.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapcli.core.values import MAX_SECONDS
from mocapcli.errors import MotionError
from mocapcli.ops.graph.model import PIECE, TRANSITION, MotionGraph, Segment

__all__ = ["Plays", "plays", "random_walk", "label_walk", "LabelSpan", "parse_label_script",
           "label_switches", "frame_labels", "MIN_SEGMENT_S", "TRANSITION_FRAMES_PER_M",
           "TRANSITION_FRAMES", "DEFAULT_LABEL_TOLERANCE"]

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
    kind = graph.edge_kind
    # Each node's next node along its clip (a piece), -1 where the clip's pieces end.
    nxt = -np.ones(graph.n_nodes, dtype=np.int64)
    pieces = np.flatnonzero(kind == PIECE)
    nxt[graph.edge_from[pieces]] = graph.edge_to[pieces]
    trans = np.flatnonzero(kind == TRANSITION)
    out: dict[int, list[int]] = {}
    for e in trans:
        out.setdefault(int(graph.edge_from[e]), []).append(int(e))
    entries = sorted({int(graph.edge_to[e]) for e in trans})
    lengths = [c.n_frames for c in graph.clips]
    rows: list[tuple[int, int, int, int, int]] = []   # (entry node, edge, exit frame, len, dst)
    for v in entries:
        f0 = int(graph.node_frame[v])
        c = int(graph.node_clip[v])
        if f0 + B > lengths[c]:
            continue
        u, seen = v, set()
        while u >= 0 and u not in seen:
            seen.add(u)
            f = int(graph.node_frame[u])
            if f - f0 >= m and f + B <= lengths[c]:
                for e in out.get(u, ()):
                    rows.append((v, e, f, f - f0, int(graph.edge_to[e])))
            u = int(nxt[u])
    if not rows:
        raise MotionError(_no_walk_message(graph, m))
    r = np.array(rows, dtype=np.int64)
    # Prune entries without a play to a live entry, until none is left to prune.
    live = set(entries)
    while True:
        ok = np.array([a in live and b in live for a, b in zip(r[:, 0], r[:, 4])])
        has = set(r[ok, 0].tolist())
        if has == live:
            break
        live = has
        if not live:
            raise MotionError(_no_walk_message(graph, m))
    r = r[ok]
    order = np.lexsort((r[:, 2], r[:, 1], r[:, 0]))
    r = r[order]
    live_nodes = np.array(sorted(live), dtype=np.int64)
    index = {int(n): k for k, n in enumerate(live_nodes)}
    return Plays(live_nodes, graph.node_clip[live_nodes], graph.node_frame[live_nodes],
                 np.array([index[int(n)] for n in r[:, 0]], dtype=np.int64), r[:, 1], r[:, 2],
                 r[:, 3], np.array([index[int(n)] for n in r[:, 4]], dtype=np.int64),
                 np.asarray(graph.edge_cost[r[:, 1]], dtype=np.float64), m)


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

    Parameters
    ----------
    graph : MotionGraph
    script : sequence of LabelSpan
        Labels and how long each lasts; the walk lasts their sum.
    tolerance : float
        Seconds either side of each asked switch where either label is accepted.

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
    dt = graph.frame_time
    T = int(round(sum(s.seconds for s in script) / dt))
    if T < p.min_frames:
        raise MotionError(f"the script lasts {T * dt:.2f} s; a walk lasts at least "
                          f"{p.min_frames * dt:.2f} s")
    _check_reachable(graph, p, [s.label for s in script])
    # Desired label per output frame, and what a frame without it costs: 1, or
    # LABEL_SOFT within a switch's tolerance (there either label is fine, and the
    # small cost only breaks ties towards the asked time). A switch at a transition
    # shows in the middle of its blend, so the plays' boundaries aim half a blend early.
    want = np.empty(T, dtype=np.int64)
    weight = np.ones(T)
    t = 0
    ends = np.rint(np.cumsum([s.seconds for s in script]) / dt).astype(int)
    half = graph.blend_frames // 2
    for k, s in enumerate(script):
        stop = ends[k] - half if k + 1 < len(script) else T
        want[t:stop] = names.index(s.label)
        t = stop
    tol = int(np.floor(float(tolerance) / dt))
    for e in ends[:-1]:
        weight[max(0, e - half - tol):min(T, e - half + tol)] = LABEL_SOFT
    # Mismatch prefix sums over all clips laid end to end: miss[l][off[c] + f] counts
    # frames before frame f of clip c that lack label l.
    off = np.concatenate([[0], np.cumsum([c.n_frames + 1 for c in graph.clips])])
    L = len(names)
    miss = np.zeros((L, off[-1]))
    for c, lab in enumerate(graph.frame_labels):
        miss[:, off[c]:off[c + 1]] = np.concatenate(
            [np.zeros((L, 1)), np.cumsum(~lab, axis=0).T], axis=1)
    # Runs of constant desired label and weight.
    runs_ = []
    s0 = 0
    for t in range(1, T + 1):
        if t == T or want[t] != want[s0] or weight[t] != weight[s0]:
            runs_.append((s0, t, int(want[s0]), float(weight[s0])))
            s0 = t

    def mismatch(base: NDArray, t: NDArray, n: NDArray) -> NDArray:
        """Mismatched frames of plays starting at clip index ``base`` (flat), output
        time ``t``, ``n`` frames long."""
        total = np.zeros(np.broadcast(base, t, n).shape)
        for r0, r1, lab, w in runs_:
            a = np.clip(r0, t, t + n)
            b = np.clip(r1, t, t + n)
            total += w * (miss[lab][base + (b - t)] - miss[lab][base + (a - t)])
        return total

    Ne = p.n_entries
    best = np.full((T + 1, Ne), np.inf)
    back = -np.ones((T + 1, Ne), dtype=np.int64)
    best[0] = 0.0
    base_play = off[p.entry_clip[p.src]] + p.entry_frame[p.src]
    step_cost = TRANSITION_FRAMES + TRANSITION_FRAMES_PER_M * p.cost
    for t in range(T):
        here = best[t, p.src]
        ok = np.isfinite(here) & (t + p.length <= T - p.min_frames)
        if not ok.any():
            continue
        idx = np.flatnonzero(ok)
        cand = here[idx] + step_cost[idx] + mismatch(base_play[idx], t, p.length[idx])
        key = (t + p.length[idx]) * Ne + p.dst[idx]
        flat = best.reshape(-1)
        before = flat[key]
        np.minimum.at(flat, key, cand)
        # The play that set each improved state (of equal ones, the last listed).
        won = (cand == flat[key]) & (cand < before)
        back.reshape(-1)[key[won]] = idx[won]
    # The last segment: the frames left, from each reachable (time, entry).
    base_entry = off[p.entry_clip] + p.entry_frame
    room = np.array([graph.clips[int(c)].n_frames for c in p.entry_clip]) - p.entry_frame
    top = np.inf
    end = None
    for t in range(T - p.min_frames + 1):
        n = T - t
        ok = np.isfinite(best[t]) & (room >= n)
        if not ok.any():
            continue
        e = np.flatnonzero(ok)
        total = best[t, e] + mismatch(base_entry[e], t, np.full(e.size, n))
        k = int(np.argmin(total))
        if total[k] < top:
            top, end = float(total[k]), (t, int(e[k]))
    if end is None:
        raise MotionError(f"no walk of the graph lasts {T * dt:.2f} s with plays of at least "
                          f"{p.min_frames * dt:.2f} s")
    t, e = end
    walk = [_final(graph, p, e, T - t)]
    while t > 0:
        k = int(back[t, e])
        walk.append(p.segment(k))
        t -= int(p.length[k])
        e = int(p.src[k])
    walk.reverse()
    segs = [s for s in walk if s is not None]
    n_mis = 0
    t = 0
    for s in segs:
        n = s.last - s.first + (1 if s is segs[-1] else 0)
        lab = graph.frame_labels[s.clip][s.first:s.first + n]
        hard = weight[t:t + n] == 1.0
        n_mis += int(np.sum(hard & ~lab[np.arange(n), want[t:t + n]]))
        t += n
    return segs, {"frames": T, "cost": top, "mismatched_frames": n_mis}


def _check_reachable(graph: MotionGraph, p: Plays, labels: Sequence[str]) -> None:
    """Every label of the script is carried by some frame a walk can play."""
    names = list(graph.label_names)
    playable = np.zeros(len(names), dtype=bool)
    for k in range(len(p.src)):
        s = p.segment(k)
        playable |= graph.frame_labels[s.clip][s.first:s.last + 1].any(axis=0)
    bad = sorted({lab for lab in labels if not playable[names.index(lab)]})
    if bad:
        can = [n for n, ok in zip(names, playable, strict=True) if ok]
        raise MotionError(f"no walk of the graph reaches a frame labelled "
                          f"{', '.join(map(repr, bad))}: its walks play "
                          + (", ".join(can) if can else "no labelled frames")
                          + f" (labels present: {', '.join(names)})")
