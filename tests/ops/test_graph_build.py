"""Motion graph construction (Kovar et al. 2002) on Bandai dataset-2 clips, cropped."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from mocapcli.errors import MotionError, SpecError
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.framedist import distance_matrix, point_clouds, window_distances
from mocapcli.ops.graph import build as build_module
from mocapcli.ops.graph.build import (
    AUTO_MAX,
    QUANTUM,
    graph_build,
    name_labels,
    parse_labels,
    parse_threshold,
)
from mocapcli.ops.graph.model import PIECE, TRANSITION

#: Frames kept of each clip: enough for two or three gait cycles at 30 fps, and a
#: library small enough that a build takes a second.
CROP = 120
CLIPS = ("dataset-2_walk_normal_001", "dataset-2_walk_normal_002", "dataset-2_walk_elderly_001",
         "dataset-2_walk-turn-left_normal_002", "dataset-2_run_normal_001",
         "dataset-2_run_elderly_001")
#: A threshold (m) that joins walks and runs of dataset-2 (their windows are >= 9 cm apart).
THRESHOLD = 0.13
#: Costs are stored rounded to the build's quantum; the direct distance agrees to that.
COST_TOL = QUANTUM


@pytest.fixture(scope="module")
def library(real_data):
    folder = real_data / "bandai-namco" / "dataset-2"
    out = {}
    for name in CLIPS:
        m = read_bvh(str(folder / f"{name}.bvh"))
        out[name] = m.frames(slice(0, CROP))
    return out


@pytest.fixture(scope="module")
def built(library):
    return graph_build(library, threshold=THRESHOLD)


def _components(g):
    adjacency = csr_matrix((np.ones(g.n_edges), (g.edge_from, g.edge_to)),
                           shape=(g.n_nodes, g.n_nodes))
    return connected_components(adjacency, directed=True, connection="strong")


def test_every_kept_node_lies_in_one_strongly_connected_component(built):
    g = built.graph
    n, _ = _components(g)
    assert n == 1
    assert set(np.unique(g.edge_from)) == set(range(g.n_nodes))   # no dead end
    assert set(np.unique(g.edge_to)) == set(range(g.n_nodes))


def test_pieces_join_consecutive_cut_points_of_one_clip(built):
    g = built.graph
    order = np.lexsort((g.node_frame, g.node_clip))
    assert np.array_equal(order, np.arange(g.n_nodes))           # nodes sorted
    for e in np.flatnonzero(g.edge_kind == PIECE):
        a, b = g.edge_from[e], g.edge_to[e]
        assert g.node_clip[a] == g.node_clip[b] and b == a + 1
        assert g.node_frame[b] > g.node_frame[a]
        assert g.edge_cost[e] == 0


def test_transition_costs_are_the_window_distances_under_the_threshold(built, library):
    g = built.graph
    clouds = [point_clouds(m) for m in library.values()]
    L = g.params["window_frames"]
    t = g.transitions()
    assert len(t) > 0
    assert np.all(g.edge_cost[t] <= THRESHOLD)
    for e in t[:: max(1, len(t) // 60)]:
        a, b = g.edge_from[e], g.edge_to[e]
        ca, cb = g.node_clip[a], g.node_clip[b]
        d = window_distances(clouds[ca], int(g.node_frame[a]), clouds[cb], length=L)
        assert abs(d[g.node_frame[b]] - g.edge_cost[e]) <= COST_TOL


def test_transitions_are_local_minima_of_the_distance(built, library):
    g = built.graph
    clouds = [point_clouds(m) for m in library.values()]
    L = g.params["window_frames"]
    walk_a, walk_b = 0, 1
    D = distance_matrix(clouds[walk_a], clouds[walk_b], length=L)
    t = g.transitions()
    pairs = [(g.node_frame[g.edge_from[e]], g.node_frame[g.edge_to[e]]) for e in t
             if g.node_clip[g.edge_from[e]] == walk_a and g.node_clip[g.edge_to[e]] == walk_b]
    assert pairs
    for i, j in pairs:
        around = D[max(i - 1, 0):i + 2, max(j - 1, 0):j + 2]
        assert D[i, j] <= around.min() + COST_TOL


def test_the_tiling_does_not_change_the_graph(library, monkeypatch, built):
    """Small tiles (many tile borders, minima on them) and two threads: the same graph."""
    monkeypatch.setattr(build_module, "TILE", 37)
    other = graph_build(library, threshold=THRESHOLD, jobs=2).graph
    g = built.graph
    for name in ("node_clip", "node_frame", "edge_from", "edge_to", "edge_kind", "edge_cost"):
        assert np.array_equal(getattr(g, name), getattr(other, name)), name


def test_feet_agree_across_every_transition_and_pruning_them_matters(built, library):
    g = built.graph
    feet = [build_module._feet(m, "auto", "auto") for m in library.values()]
    blend = g.blend_frames
    for e in g.transitions():
        a, b = g.edge_from[e], g.edge_to[e]
        fa, fb = feet[g.node_clip[a]], feet[g.node_clip[b]]
        i, j = g.node_frame[a], g.node_frame[b]
        assert np.array_equal(fa[i], fb[j])
        assert np.array_equal(fa[i + blend - 1], fb[j + blend - 1])
    assert built.report["dropped"]["foot_contacts"] > 0
    loose = graph_build(library, threshold=THRESHOLD, contacts=False)
    assert loose.report["candidates"] == built.report["candidates"]
    assert loose.report["before_scc"]["transitions"] > built.report["before_scc"]["transitions"]


def test_forbidden_labels_remove_those_transitions(library):
    labels = parse_labels({"clips": {"dataset-2_walk_normal_001": [
        {"frames": [0, 60], "tags": ["walk", "start"]}, {"frames": [60, None], "tags": "walk"}]},
        "forbid": [["walk", "run"]]})
    built = graph_build(library, threshold=THRESHOLD, labels=labels)
    g = built.graph
    names = list(g.label_names)
    walk, run, start = names.index("walk"), names.index("run"), names.index("start")
    assert built.report["dropped"]["labels"] > 0
    for e in g.transitions():
        a, b = g.edge_from[e], g.edge_to[e]
        la = g.frame_labels[g.node_clip[a]][g.node_frame[a]]
        lb = g.frame_labels[g.node_clip[b]][g.node_frame[b]]
        assert not (la[walk] and lb[run])
    first = g.frame_labels[0]
    assert first[:60, start].all() and not first[60:, start].any() and first[:, walk].all()
    # the other clips keep the words of their names
    assert g.frame_labels[4][:, run].all() and not g.frame_labels[4][:, walk].any()


def test_auto_threshold_is_reported_and_bounded(library):
    built = graph_build(library)
    r = built.report
    assert r["threshold_chosen"] == "auto"
    assert 0 < r["threshold_m"] <= AUTO_MAX
    assert r["threshold_m"] == min(r["percentile_m"], AUTO_MAX)
    assert built.graph.params["threshold_m"] == r["threshold_m"]
    stats = r["distance_statistics"]
    # the percentile from the strided sample lies near the full matrix's
    assert stats["p1_m"] <= r["percentile_m"] <= stats["p25_m"]


def test_clips_on_different_skeletons_are_refused_naming_them():
    walk = read_bvh(str(SAMPLES / "walk.bvh"))
    tall = read_bvh(str(SAMPLES / "target_tall.bvh"))
    with pytest.raises(MotionError, match=r"'walk' and 'target_tall' are on different "
                                          r"skeletons.*retarget-ik"):
        graph_build({"walk.bvh": walk, "target_tall.bvh": tall})
    # "first" is the first clip named: its own joints are the ones listed
    with pytest.raises(MotionError, match=r"only in first: Hips, Spine"):
        graph_build({"walk.bvh": walk, "target_tall.bvh": tall})


def test_different_frame_times_are_refused(library):
    a, b = list(library.values())[:2]
    with pytest.raises(MotionError, match="different frame times.*resample"):
        graph_build({"a": a, "b": b.replace(frame_time=b.frame_time / 2)})


def test_an_empty_graph_is_refused_with_the_distance_statistics(library):
    with pytest.raises(MotionError, match=r"empty motion graph.*threshold 0\.0001 m.*window "
                                          r"distances: min 0\.\d+ m, p1 .*p50 .*--threshold"):
        graph_build(library, threshold=1e-4)


def test_bad_values_are_refused():
    with pytest.raises(SpecError, match="threshold"):
        parse_threshold("far")
    with pytest.raises(SpecError, match="threshold"):
        parse_threshold(-1)
    with pytest.raises(SpecError) as err:
        parse_labels({"clips": {"a": [{"frames": "x", "tags": "walk"}]}})
    assert err.value.key == ".clips.a[0].frames"
    with pytest.raises(SpecError) as err:
        parse_labels({"forbid": [["walk"]]})
    assert err.value.key == ".forbid[0]"
    with pytest.raises(SpecError, match="unknown key"):
        parse_labels({"clip": {}})


def test_labels_naming_an_unknown_clip_are_refused(library):
    with pytest.raises(MotionError, match="labels name clip 'nope'"):
        graph_build(library, threshold=THRESHOLD, labels=parse_labels({"clips": {"nope": "x"}}))


def test_default_labels_are_the_words_of_the_name():
    assert name_labels("dataset-2_walk-turn-left_active_001") == (
        "dataset", "walk", "turn", "left", "active")


def test_the_report_counts_what_it_kept(built):
    r, g = built.report, built.graph
    assert r["nodes"] == g.n_nodes and r["edges"] == g.n_edges
    assert r["transitions"] == int(np.sum(g.edge_kind == TRANSITION))
    assert r["before_scc"]["nodes"] >= g.n_nodes
    assert 0 < r["scc_frame_fraction"] <= 1
    assert r["candidates"] == 2 * r["local_minima"]
