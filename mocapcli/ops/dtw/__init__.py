"""Dynamic time warping for motions: alignment (``dtw-align``) and search (``dtw-search``).

Library entry points
--------------------
:func:`align` (``align(reference, motion, ...) -> AlignResult``)
    Retime a clip onto a reference's timeline; the result holds the aligned motion,
    the raw DTW path, the smooth strictly increasing warp curve (reference frame ->
    source frame position) and the costs. ``blend --align dtw`` uses it.
:func:`search` (``search(query, database, ...) -> SearchResult``)
    Rank clips, or segments of clips (``subsequence=True``), by DTW distance, with
    exact lower-bound pruning.
:func:`frame_features`, :func:`dtw`, :func:`warp_curve`, :func:`lb_keogh`
    The pieces: heading-invariant features, the vectorized DP on any frame-distance
    provider, path -> warp curve, lower bounds.
"""

from mocapcli.ops.dtw.align import (
    DEFAULT_ALPHA,
    AlignResult,
    align,
    cost_matrix,
    cost_provider,
    feature_pair,
    warp_curve,
)
from mocapcli.ops.dtw.core import (
    STEP_PATTERNS,
    DTWResult,
    GeodesicCost,
    SquaredEuclidean,
    band_limits,
    dtw,
    dtw_distance,
    lb_keogh,
    path_runs,
)
from mocapcli.ops.dtw.features import (
    FEATURE_KINDS,
    ROTATION_METRICS,
    FrameFeatures,
    frame_features,
    joint_roles,
    key_joints,
    lee_weights,
    match_joints,
)
from mocapcli.ops.dtw.search import Match, SearchResult, search

__all__ = [
    "align", "AlignResult", "cost_matrix", "search", "SearchResult", "Match", "warp_curve",
    "feature_pair",
    "cost_provider", "dtw", "dtw_distance", "DTWResult", "SquaredEuclidean", "GeodesicCost",
    "band_limits", "lb_keogh", "path_runs", "frame_features", "FrameFeatures", "joint_roles",
    "key_joints", "lee_weights", "match_joints", "FEATURE_KINDS", "ROTATION_METRICS",
    "STEP_PATTERNS", "DEFAULT_ALPHA",
]
