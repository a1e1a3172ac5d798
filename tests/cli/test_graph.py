"""``mocapcli graph build|info|view`` and the graph pipeline steps."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES

from mocapcli.cli import main
from mocapcli.pipeline.graphs import read_graph

CLIPS = ("walk.bvh", "walk_fast.bvh", "walk_tired.bvh")
THRESHOLD = "0.1"
ARRAYS = ("node_clip", "node_frame", "edge_from", "edge_to", "edge_kind", "edge_cost")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lib")
    for name in CLIPS:
        shutil.copy(SAMPLES / name, folder / name)
    return folder


@pytest.fixture(scope="module")
def built(library, tmp_path_factory):
    out = tmp_path_factory.mktemp("out") / "g.npz"
    r = run("graph", "build", library, "-o", out, "--threshold", THRESHOLD, "--json")
    assert r.exit_code == 0, r.output
    return out, json.loads(r.stdout)


def test_build_takes_a_folder_a_glob_or_files_alike(library, built, tmp_path):
    out, report = built
    assert report["clips"] == 3 and report["threshold_m"] == float(THRESHOLD)
    by_glob = tmp_path / "glob.npz"
    r = run("graph", "build", f"{library}/*.bvh", "-o", by_glob, "--threshold", THRESHOLD)
    assert r.exit_code == 0, r.output
    assert "transitions (threshold 0.1 m, given)" in r.output
    by_files = tmp_path / "files.npz"
    r = run("graph", "build", *(library / n for n in CLIPS), "-o", by_files,
            "--threshold", THRESHOLD)
    assert r.exit_code == 0, r.output
    assert by_glob.read_bytes() == out.read_bytes() == by_files.read_bytes()


def test_the_graph_keeps_the_files_sha256(library, built):
    import hashlib

    g = read_graph(str(built[0]))
    assert g.clip_names == ("walk", "walk_fast", "walk_tired")
    assert g.clip_hashes == tuple(hashlib.sha256((library / n).read_bytes()).hexdigest()
                                  for n in CLIPS)


def test_info_summarizes_the_graph(built):
    r = run("graph", "info", built[0])
    assert r.exit_code == 0, r.output
    assert "clips: 3 (" in r.stdout and "threshold: 0.1 m (given)" in r.stdout
    assert "kept: " in r.stdout and "labels: " in r.stdout
    r = run("graph", "info", built[0], "--json")
    info = json.loads(r.stdout)
    assert info["transitions"] == built[1]["transitions"]
    assert set(info["labels"]) == {"walk", "fast", "tired"}
    assert 0 < info["labels"]["fast"]["coverage"] <= 1


def test_view_writes_a_self_contained_page(built, tmp_path):
    page = tmp_path / "g.html"
    r = run("graph", "view", built[0], "-o", page)
    assert r.exit_code == 0, r.output
    text = page.read_text()
    assert "default-src &#x27;none&#x27;" in text and "<script" not in text
    assert text.count('class="arc"') == built[1]["transitions"]
    assert "walk_fast frame" in text and "cost 0." in text
    again = tmp_path / "again.html"
    run("graph", "view", built[0], "-o", again)
    assert again.read_bytes() == page.read_bytes()


def test_a_file_that_is_not_a_graph_exits_2(tmp_path):
    for command in (("graph", "info", SAMPLES / "walk.bvh"),
                    ("graph", "view", SAMPLES / "walk.bvh", "-o", tmp_path / "x.html")):
        r = run(*command)
        assert r.exit_code == 2
        assert "walk.bvh: not a motion graph file" in r.output
    assert not (tmp_path / "x.html").exists()


def test_bad_input_exits_2_and_writes_nothing(tmp_path, real_data):
    out = tmp_path / "g.npz"
    r = run("graph", "build", SAMPLES / "walk.bvh", SAMPLES / "target_tall.bvh", "-o", out)
    assert r.exit_code == 2 and "different skeletons" in r.output and "retarget-ik" in r.output
    bandai = real_data / "bandai-namco" / "dataset-2"
    r = run("graph", "build", bandai / "dataset-2_run_normal_001.bvh",
            bandai / "dataset-2_walk-turn-left_normal_002.bvh", "-o", out,
            "--threshold", "0.0001")
    assert r.exit_code == 2 and "empty motion graph" in r.output and "p50" in r.output
    r = run("graph", "build", SAMPLES / "walk.bvh", "-o", out, "--threshold", "far")
    assert r.exit_code == 2 and "--threshold" in r.output
    r = run("graph", "build", tmp_path / "missing", "-o", out)
    assert r.exit_code == 2
    assert not out.exists()


def _spec(folder, steps, outputs, inputs=None):
    spec = {"version": 1, "inputs": inputs or {"walk": str(SAMPLES / "walk.bvh")},
            "steps": steps, "outputs": outputs}
    path = folder / "spec.yaml"
    path.write_text(json.dumps(spec))
    return path


def test_a_pipeline_builds_the_same_graph_and_reads_graph_files(built, tmp_path):
    clips = ["walk", str(SAMPLES / "walk_fast.bvh"), str(SAMPLES / "walk_tired.bvh")]
    spec = _spec(tmp_path, [{"id": "g", "op": "graph-build",
                             "with": {"clips": clips, "threshold": float(THRESHOLD)}},
                            {"id": "info", "op": "graph-info"}],
                 {"g": {"path": "g.npz", "view": True}, "info": "info.json",
                  "report": {"path": "build.json", "from": "g"}})
    r = run("run", spec, "-C", tmp_path / "out")
    assert r.exit_code == 0, r.output
    piped, cli = read_graph(str(tmp_path / "out" / "g.npz")), read_graph(str(built[0]))
    for name in ARRAYS:
        assert np.array_equal(getattr(piped, name), getattr(cli, name)), name
    assert piped.clip_names == cli.clip_names
    assert json.loads((tmp_path / "out" / "info.json").read_text())["clips"] == 3
    assert json.loads((tmp_path / "out" / "build.json").read_text())["transitions"] == \
        built[1]["transitions"]
    assert (tmp_path / "out" / "g.html").read_text().startswith("<!DOCTYPE html>")
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["outputs"]["g"]["graph"] is True
    # a graph file as a step's graph parameter
    shutil.copy(built[0], tmp_path / "lib.npz")
    spec = _spec(tmp_path, [{"id": "info", "op": "graph-info", "with": {"graph": "lib.npz"}}],
                 {"info": "info.json"})
    r = run("run", spec, "-C", tmp_path / "out2")
    assert r.exit_code == 0, r.output
    manifest = json.loads((tmp_path / "out2" / "manifest.json").read_text())
    assert "lib.npz" in manifest["files"]


@pytest.mark.parametrize("steps, outputs, message", [
    ([{"id": "info", "op": "graph-info", "with": {"graph": "walk"}}], {"info": "i.json"},
     "'walk' is an input \\(a motion\\), not a motion graph"),
    ([{"id": "g", "op": "graph-build", "with": {"clips": ["walk"], "threshold": 0.1}},
      {"id": "r", "op": "reverse", "with": {"motion": "g"}}], {"r": "r.bvh"},
     "step 'g' produces a motion graph, not a motion"),
    ([{"id": "g", "op": "graph-build", "with": {"clips": ["walk"], "threshold": 0.1}}],
     {"g": "g.bvh"}, "a motion graph is written as a .npz graph file, not .bvh"),
    ([{"id": "info", "op": "graph-info", "with": {"graph": "nothing"}}], {"info": "i.json"},
     "'nothing' is not a graph step or a .npz graph file"),
])
def test_graph_references_are_checked_before_anything_runs(tmp_path, steps, outputs, message):
    spec = _spec(tmp_path, steps, outputs)
    r = run("run", spec, "-C", tmp_path / "out")
    assert r.exit_code == 2
    assert re.search(message, r.output), r.output
    assert not (tmp_path / "out").exists()


def test_clips_may_be_urls_and_any_readable_format(library, built, tmp_path):
    # The command reads its clips as every other command does (the format table, URLs),
    # as the pipeline's graph-build step does: the same graph from npz copies named
    # by file:// URLs.
    names = []
    for name in CLIPS:
        npz = tmp_path / name.replace(".bvh", ".npz")
        assert run("convert", library / name, "-o", npz).exit_code == 0
        names.append(f"file://{npz}")
    out = tmp_path / "g.npz"
    r = run("graph", "build", *names, "-o", out, "--threshold", THRESHOLD, "--json")
    assert r.exit_code == 0, r.output
    report = json.loads(r.stdout)
    assert (report["nodes"], report["transitions"]) == \
        (built[1]["nodes"], built[1]["transitions"])
