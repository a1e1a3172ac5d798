"""Ranking clips (or segments of clips) by DTW distance to a query (``dtw-search``).

The Examples section of :func:`search` runs as a doctest (``tests/test_doctests.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from mocapcli.core.motion import Motion
from mocapcli.errors import MotionError
from mocapcli.ops.dtw.align import DEFAULT_ALPHA, cost_provider, slope_pattern
from mocapcli.ops.dtw.core import STEP_PATTERNS, dtw, lb_keogh
from mocapcli.ops.dtw.features import FEATURE_KINDS, frame_features, match_joints

__all__ = ["Match", "SearchResult", "search"]


@dataclass(frozen=True)
class Match:
    """One ranked clip or segment.

    ``cost``: normalized DTW cost (whole clips: as in :func:`~.align.align`;
    subsequences: total / (w n), ``w`` the diagonal step weight and ``n`` the query
    length, i.e. per query frame). ``start``/``end``: first and last matched frame of
    the clip (inclusive). ``lower_bound``: the LB_Keogh bound it had, normalized alike.
    """

    rank: int
    name: str
    index: int
    cost: float
    start: int
    end: int
    frames: int
    lower_bound: float


@dataclass(frozen=True, eq=False)
class SearchResult:
    """Result of :func:`search`: the matches (best first) and pruning statistics."""

    matches: tuple[Match, ...]
    clips: int
    dtw_runs: int
    pruned: int
    abandoned: int
    details: dict
    #: ``(name, reason)`` of clips left out: no counterpart for a feature joint, or
    #: too short or long for the slope limit.
    skipped: tuple[tuple[str, str], ...] = ()

    #: A search produces a report, not a motion (pipelines: a report-only step).
    motion = None

    def report(self) -> dict:
        return {
            **self.details,
            "clips": self.clips,
            "dtw_runs": self.dtw_runs,
            "pruned_by_lower_bound": self.pruned,
            "abandoned_early": self.abandoned,
            "skipped": [{"name": n, "reason": r} for n, r in self.skipped],
            "matches": [asdict(m) for m in self.matches],
        }


def _named(database) -> list[tuple[str, Motion]]:
    if isinstance(database, Mapping):
        items = list(database.items())
    else:
        items = []
        for k, item in enumerate(database):
            if isinstance(item, Motion):
                items.append((f"#{k}", item))
            else:
                name, motion = item
                items.append((str(name), motion))
    for name, motion in items:
        if not isinstance(motion, Motion):
            raise MotionError(f"database entry {name!r} is not a motion")
    return items


def search(query: Motion, database, *, subsequence: bool = False, top: int = 10,
           per_clip: int = 1, features: str = "positions", alpha: float = DEFAULT_ALPHA,
           joints: Sequence[str] | None = None, joint_map: Mapping[str, str] | None = None,
           step_pattern: str = "symmetric2", band: float | None = None,
           max_slope: float | None = None, rotation_metric: str = "chordal",
           units: str | float = "auto", up: str = "auto", prune: bool = True,
           progress: Callable[[int, int], None] | None = None) -> SearchResult:
    """Rank the clips of ``database`` by DTW distance to ``query``.

    Parameters
    ----------
    query : Motion
    database : mapping name -> Motion, or sequence of Motion or (name, Motion)
    subsequence : bool
        Match the query to the best segment of each clip (free start and end) instead
        of the whole clip.
    top : int
        Number of matches returned.
    per_clip : int
        With ``subsequence``: up to this many non-overlapping segments per clip (ends at
        least half a query length apart and outside earlier matches).
    prune : bool
        Skip clips whose lower bound cannot beat the current ``top``-th match and
        abandon DPs that exceed it. The result is the same as without pruning.
    Clips whose skeleton has no counterpart for a feature joint, or whose length the
    slope limit cannot align with the query's, are left out and listed in
    ``SearchResult.skipped`` (an error if no clip is left).
    Other parameters are those of :func:`~.align.align`.

    Notes
    -----
    Clips are visited in order of their LB_Keogh lower bound (on the same features and
    band); once the bound of the next clip exceeds the ``top``-th best cost, the rest
    cannot enter the ranking. Each DP also prunes cells above that cost (early
    abandoning). For the geodesic rotation metric the bound uses the chordal features,
    which are never larger.

    Examples
    --------
    One second cut from the fast walk of :mod:`mocapcli.samples` (its cycles vary, so
    that second happens once) is found where it was cut, at a cost of zero:

    >>> from mocapcli.ops.dtw import search
    >>> from mocapcli.ops.timing import resample, trim
    >>> from mocapcli.samples import walk, walk_fast, walk_tired
    >>> clips = {"normal": walk(), "tired": walk_tired(), "fast": walk_fast()}
    >>> found = search(trim(clips["fast"], 100, 160), clips, subsequence=True, top=3)
    >>> [m.name for m in found.matches]
    ['fast', 'normal', 'tired']
    >>> best = found.matches[0]
    >>> best.start, best.end, best.cost < 1e-12
    (100, 159, True)

    Whole clips: the tired walk at 50 fps is nearest the tired walk; pruning changes
    nothing but the work done:

    >>> query = resample(clips["tired"], 50)
    >>> ranked = search(query, clips, top=2)
    >>> [m.name for m in ranked.matches]
    ['tired', 'normal']
    >>> full = search(query, clips, top=2, prune=False)
    >>> [m.cost for m in full.matches] == [m.cost for m in ranked.matches]
    True
    """
    if features not in FEATURE_KINDS:
        raise MotionError(f"unknown features {features!r}: use {' or '.join(FEATURE_KINDS)}")
    if step_pattern not in STEP_PATTERNS:
        raise MotionError(f"unknown step pattern {step_pattern!r}: use "
                          f"{' or '.join(STEP_PATTERNS)}")
    top = int(top)
    per_clip = int(per_clip)
    if top < 1 or per_clip < 1:
        raise MotionError("top and per-clip counts must be at least 1")
    if subsequence and band is not None:
        raise MotionError("a band does not apply to subsequence search (free start and end)")
    items = _named(database)
    fq = frame_features(query, kind=features, joints=joints, units=units, up=up)
    idx_q = [query.skeleton.joint_index(j) for j in fq.joints]
    n = query.n_frames
    wd = 2 if step_pattern == "symmetric2" else 1
    xq = fq.stacked(alpha)

    prepared = []
    skipped: list[tuple[str, str]] = []
    for index, (name, motion) in enumerate(items):
        try:
            idx = match_joints(query.skeleton, motion.skeleton, idx_q, joint_map=joint_map)
        except MotionError as err:
            skipped.append((name, str(err)))
            continue
        fc = frame_features(motion, kind=features, joints=idx, units=units, up=up)
        m = motion.n_frames
        # The same slope limit as dtw-align's, as played: a clip at another frame rate
        # may advance more of its frames per query frame.
        pattern = slope_pattern(max_slope, query.frame_time, motion.frame_time)
        runs_limit, diagonals = pattern if pattern is not None else (None, 1)
        lb = lb_keogh(xq, fc.stacked(alpha), band=band, max_slope=runs_limit,
                      subsequence=subsequence)
        # Most weight a path can carry: the normalizer of its cost, at its largest.
        if subsequence:
            weight = wd * n
        else:
            weight = n + m if wd == 2 else n + m - 1
        prepared.append((lb / weight if subsequence or wd == 2 else lb / weight, index, name,
                         fc, m, weight, runs_limit, diagonals))
    prepared.sort(key=lambda p: (p[0], p[1]))

    found: list[tuple[float, int, int, str, int, int, float]] = []
    runs = pruned = abandoned = 0
    total_clips = len(prepared)
    for done, entry in enumerate(prepared):
        lb_norm, index, name, fc, m, weight, runs_limit, diagonals = entry
        kth = found[top - 1][0] if len(found) >= top else np.inf
        if prune and lb_norm > kth:
            pruned = total_clips - done
            break
        cost = cost_provider(fq, fc, alpha=alpha, rotation_metric=rotation_metric)
        # Early abandoning: paths dearer than the current top-th cannot enter the ranking
        # (with round-off room, so exact ties are kept as in the brute-force search).
        bound = (kth * weight * (1 + 1e-9) + 4.0 * (n + m) * cost.scale
                 if prune and np.isfinite(kth) else None)
        runs += 1
        try:
            res = dtw(cost, step_pattern=step_pattern, band=band, max_slope=runs_limit,
                      min_diagonals=diagonals, subsequence=subsequence,
                      path=not subsequence and wd == 1, bound=bound)
        except MotionError as err:
            # Lengths the slope limit cannot align: this clip cannot match at all.
            skipped.append((name, str(err)))
            runs -= 1
            continue
        if not np.isfinite(res.total):
            abandoned += 1
        elif subsequence:
            _segments(res, found, index, name, m, lb_norm, wd * n, per_clip, n)
        else:
            found.append((res.cost, index, 0, name, 0, m - 1, lb_norm))
        found.sort(key=lambda f: (f[0], f[1], f[2]))
        del found[top:]
        if progress is not None:
            progress(done + 1, total_clips)
    if progress is not None:
        progress(total_clips, total_clips)
    frames = {p[1]: p[4] for p in prepared}
    matches = tuple(Match(rank + 1, f[3], f[1], float(f[0]), int(f[4]), int(f[5]),
                          frames[f[1]], float(f[6])) for rank, f in enumerate(found))
    details = {
        "query_frames": n, "subsequence": bool(subsequence), "top": top,
        "per_clip": per_clip, "features": features, "feature_units": fq.units,
        "joints": list(fq.joints), "alpha": float(alpha), "step_pattern": step_pattern,
        "band": band, "max_slope": max_slope,
        "rotation_metric": rotation_metric if features == "rotations" else None,
        "cost_normalization": (f"total / ({wd} x query frames)" if subsequence else
                               "n + m" if wd == 2 else "path length"),
        "pruning": bool(prune),
    }
    if not prepared and items:
        raise MotionError("no clip could be compared with the query: " + skipped[0][1])
    return SearchResult(matches, len(items), runs, pruned, abandoned, details, tuple(skipped))


def _segments(res, found, index, name, m, lb_norm, weight, per_clip, n) -> None:
    """Up to ``per_clip`` best non-overlapping segment ends of one clip."""
    costs = res.last_row / weight
    blocked = np.zeros(m, dtype=bool)
    gap = max(1, n // 2)
    for k in range(per_clip):
        masked = np.where(blocked, np.inf, costs)
        end = int(np.argmin(masked))
        if not np.isfinite(masked[end]):
            break
        start = int(res.trace(end)[0, 1])
        found.append((float(masked[end]), index, k, name, start, end, lb_norm))
        blocked[max(0, start - gap):min(m, end + gap + 1)] = True
