"""Bad numbers given to ``graph synth`` are one-line errors (exit 2, nothing written),
never tracebacks or silently dropped bounds. The graph is a small one over the sample
walks, so these run without the real corpus."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from mocapcli.cli import main
from mocapcli.errors import MocapError
from mocapcli.ops.graph.build import graph_build
from mocapcli.ops.graph.synth import graph_synth
from mocapcli.ops.graph.walk import parse_label_script
from mocapcli.pipeline.graphs import write_graph
from mocapcli.samples import walk, walk_tired

#: Threshold of the sample graph (metres): the doctest's, which connects the two walks.
THRESHOLD_M = 0.1


@pytest.fixture(scope="module")
def graph():
    return graph_build({"walk": walk(), "tired": walk_tired()}, threshold=THRESHOLD_M).graph


@pytest.fixture(scope="module")
def graph_file(graph, tmp_path_factory):
    path = tmp_path_factory.mktemp("graph") / "library.npz"
    write_graph(graph, str(path))
    return path


@pytest.mark.parametrize("args", [
    ["--random", "--seed", "-1"],
    ["--to", "3,2", "--facing", "nan"],
    ["--to", "3,2", "--facing", "inf"],
    ["--to", "1e308,1"],
    ["--path", "HUGE"],
    ["--labels", "walk:3", "--label-tolerance", "nan"],
    ["--to", "3,2", "--max-yaw-rate", "nan"],
    ["--to", "3,2", "--path-tolerance", "nan"],
])
def test_bad_numbers_are_one_line_errors(graph_file, tmp_path, args):
    (tmp_path / "huge.csv").write_text("x,z\n0,0\n1e300,0\n")
    args = [str(tmp_path / "huge.csv") if a == "HUGE" else a for a in args]
    out = tmp_path / "out.bvh"
    r = CliRunner().invoke(main, ["graph", "synth", str(graph_file), "-o", str(out), *args])
    assert r.exit_code == 2, r.output
    assert r.output.startswith("error: ") and r.output.count("\n") == 1, r.output
    assert not out.exists()


@pytest.mark.parametrize("kwargs", [
    dict(to=(3.0, 2.0), max_yaw_rate=float("nan")),
    dict(to=(3.0, 2.0), path_tolerance=float("nan")),
    dict(to=(3.0, 2.0), facing=float("inf")),
    dict(labels=parse_label_script("walk:3s"), label_tolerance=float("nan")),
])
def test_the_library_refuses_non_finite_bounds(graph, kwargs):
    # A NaN bound compares false with everything: the yaw rate would go unbounded, the
    # path tolerance would pass any deviation.
    with pytest.raises(MocapError):
        graph_synth(graph, **kwargs)
