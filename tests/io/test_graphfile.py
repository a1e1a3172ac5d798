"""Motion graph files: exact round trip, identical bytes for identical builds, clear
refusals of files that are not graphs."""

from __future__ import annotations

import io

import numpy as np
import pytest
from conftest import SAMPLES

from mocapcli.errors import MocapError
from mocapcli.io.bvh import read_bvh
from mocapcli.io.export import motion_bytes
from mocapcli.ops.graph.build import graph_build
from mocapcli.pipeline.graphs import graph_bytes, graph_from_bytes, read_graph, write_graph

#: Sample clips on one skeleton (60 fps), and a threshold that joins them.
SAMPLE_CLIPS = ("walk", "walk_fast", "walk_tired")
THRESHOLD = 0.1
ARRAYS = ("node_clip", "node_frame", "edge_from", "edge_to", "edge_kind", "edge_cost")


@pytest.fixture(scope="module")
def clips():
    return {f"{n}.bvh": read_bvh(str(SAMPLES / f"{n}.bvh")) for n in SAMPLE_CLIPS}


@pytest.fixture(scope="module")
def graph(clips):
    return graph_build(clips, threshold=THRESHOLD).graph


def test_a_loaded_graph_is_the_built_graph_exactly(graph, tmp_path):
    path = tmp_path / "g.npz"
    write_graph(graph, str(path))
    back = read_graph(str(path))
    for name in ARRAYS:
        assert np.array_equal(getattr(back, name), getattr(graph, name)), name
    assert back.clip_names == graph.clip_names and back.clip_hashes == graph.clip_hashes
    assert back.label_names == graph.label_names and back.params == graph.params
    assert back.blend_frames == graph.blend_frames
    for a, b, la, lb in zip(back.clips, graph.clips, back.frame_labels, graph.frame_labels,
                            strict=True):
        assert np.array_equal(a.rotations, b.rotations)
        assert np.array_equal(a.translations, b.translations)
        assert a.frame_time == b.frame_time
        assert a.skeleton.names == b.skeleton.names
        assert a.skeleton.channels == b.skeleton.channels
        assert np.array_equal(a.skeleton.offsets, b.skeleton.offsets)
        assert np.array_equal(la, lb)
    assert graph_bytes(back) == path.read_bytes()


def test_two_builds_give_identical_bytes(clips, graph):
    again = graph_build(dict(clips), threshold=THRESHOLD, jobs=2).graph
    assert graph_bytes(again) == graph_bytes(graph)


def test_the_bytes_change_with_the_graph(clips, graph):
    other = graph_build(clips, threshold=THRESHOLD * 0.8).graph
    assert graph_bytes(other) != graph_bytes(graph)


def test_files_that_are_not_graphs_are_refused_naming_them(clips):
    motion_npz = motion_bytes(clips["walk.bvh"], "npz")
    buf = io.BytesIO()
    np.savez(buf, graph=np.zeros(3))
    for data, why in ((b"HIERARCHY\nROOT Hips\n", "not an .npz archive"),
                      (motion_npz, "no graph header"),
                      (buf.getvalue(), "damaged"),
                      (b"PK\x03\x04broken", "not an .npz archive|no graph header")):
        with pytest.raises(MocapError, match=f"x.npz: not a motion graph file \\(({why})"):
            graph_from_bytes(data, source="x.npz")
