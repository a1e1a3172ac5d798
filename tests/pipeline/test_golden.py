"""Every configs/*.yaml pipeline, re-run on data-samples/, matches tests/golden/.

Comparisons use ``mocapcli diff`` tolerances, not bytes, so a change in any op's
results fails here while harmless last-digit differences between machines do not.
Regenerate deliberately with ``make golden`` (scripts/update_golden.py).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import REPO, SAMPLES
from pipeline_support import body_motion

from mocapcli.cli import main
from mocapcli.core.motion import Motion
from mocapcli.core.skeleton import Skeleton
from mocapcli.io import bvh
from mocapcli.io.export import motion_bytes
from mocapcli.ops.compare import DEFAULT_TOL_DEG, default_position_tolerance, diff

CONFIGS = sorted((REPO / "configs").glob("*.yaml"))
GOLDEN = REPO / "tests" / "golden"
NOT_GOLDEN = ("manifest.json", "*.html")

#: `mocapcli diff` defaults (0.01 degree of local rotation, 1e-4 of the body height):
#: small enough for any real change of an op's result, above cross-machine rounding.
TOL_DEG = DEFAULT_TOL_DEG
#: Numbers in text exports (CSV/JSON channel values in degrees, positions in file units,
#: step reports): configs write 4+ decimals, so rounding flips are <= 1e-4; a real
#: regression moves values by far more.
TOL_TEXT = 1e-3
TOL_TEXT_REL = 1e-7


def results(folder: Path) -> dict[str, Path]:
    files = [p for p in sorted(folder.rglob("*")) if p.is_file()]
    return {p.relative_to(folder).as_posix(): p for p in files
            if not any(p.match(pattern) for pattern in NOT_GOLDEN)}


# --------------------------------------------------------------------- comparing

def _npz_motion(path: Path) -> Motion:
    with np.load(path) as z:
        sk = Skeleton(tuple(z["names"].tolist()), z["parents"], z["offsets"],
                      tuple(tuple(c) for c in json.loads(str(z["channels"]))), z["end_sites"])
        return Motion(sk, z["rotations"], z["translations"], float(z["frame_time"]))


def _motion_problem(a: Motion, b: Motion) -> str | None:
    d = diff(a, b)
    tol_pos = default_position_tolerance(b)
    if d.within(TOL_DEG, tol_pos):
        return None
    if not d.comparable or d.problems:
        return "; ".join(d.problems)
    return (f"max rotation difference {d.max_rotation_deg:.6g} deg (tolerance {TOL_DEG}), "
            f"max position difference {d.max_position:.6g} (tolerance {tol_pos:.6g})")


def _close(a, b, where: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        if list(a) != list(b):
            return f"{where or 'top'}: keys {list(a)} != {list(b)}"
        for k in a:
            problem = _close(a[k], b[k], f"{where}.{k}")
            if problem:
                return problem
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{where}: {len(a)} items != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            problem = _close(x, y, f"{where}[{i}]")
            if problem:
                return problem
        return None
    numbers = (int, float)
    if isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool) \
            and not isinstance(b, bool):
        if math.isclose(a, b, rel_tol=TOL_TEXT_REL, abs_tol=TOL_TEXT):
            return None
        return f"{where}: {a!r} != {b!r}"
    return None if a == b else f"{where}: {a!r} != {b!r}"


def _csv_rows(path: Path) -> tuple[str, np.ndarray]:
    header, *rows = path.read_text().splitlines()
    return header, np.array([[float(v) for v in r.split(",")] for r in rows]).reshape(
        len(rows), -1)


#: Transition costs (metres) are stored rounded to the build's quantum (1e-6 m).
TOL_COST = 1e-5
_GRAPH_ARRAYS = ("node_clip", "node_frame", "edge_from", "edge_to", "edge_kind")


def _graph_problem(got: Path, golden: Path) -> str | None:
    """Graphs: the same nodes and edges exactly, costs within TOL_COST, clips within the
    motion tolerances, the same names and labels."""
    from mocapcli.pipeline.graphs import read_graph

    a, b = read_graph(str(got)), read_graph(str(golden))
    if (a.clip_names, a.label_names, a.blend_frames) != \
            (b.clip_names, b.label_names, b.blend_frames):
        return "graph clips, labels or blend differ"
    for name in _GRAPH_ARRAYS:
        if not np.array_equal(getattr(a, name), getattr(b, name)):
            return f"graph {name} differs"
    if not np.allclose(a.edge_cost, b.edge_cost, rtol=0, atol=TOL_COST):
        return f"graph costs differ by up to {np.abs(a.edge_cost - b.edge_cost).max():.3g} m"
    for ca, cb, la, lb in zip(a.clips, b.clips, a.frame_labels, b.frame_labels, strict=True):
        problem = _motion_problem(ca, cb)
        if problem or not np.array_equal(la, lb):
            return problem or "graph frame labels differ"
    return None


def compare_file(got: Path, golden: Path) -> str | None:
    """None if ``got`` matches ``golden`` within tolerance, else what differs."""
    from mocapcli.io.graphfile import is_graph_file

    suffix = golden.suffix.lower()
    if suffix == ".bvh":
        return _motion_problem(bvh.read_bvh(str(got)), bvh.read_bvh(str(golden)))
    if suffix == ".npz" and is_graph_file(golden.read_bytes()):
        return _graph_problem(got, golden)
    if suffix == ".npz":
        return _motion_problem(_npz_motion(got), _npz_motion(golden))
    if suffix == ".csv":
        (ha, a), (hb, b) = _csv_rows(got), _csv_rows(golden)
        if ha != hb:
            return "CSV headers differ"
        if a.shape != b.shape:
            return f"CSV shapes differ: {a.shape} vs {b.shape}"
        worst = np.abs(a - b).max(initial=0.0)
        ok = np.allclose(a, b, rtol=TOL_TEXT_REL, atol=TOL_TEXT)
        return None if ok else f"CSV values differ by up to {worst:.6g}"
    if suffix == ".json":
        return _close(json.loads(got.read_text()), json.loads(golden.read_text()))
    return None if got.read_bytes() == golden.read_bytes() else "bytes differ"


# ------------------------------------------------------------------------- tests

def test_there_are_configs():
    assert CONFIGS, "configs/ holds no pipelines"


@pytest.mark.parametrize("config", CONFIGS, ids=[c.stem for c in CONFIGS])
def test_config_matches_golden(config: Path, tmp_path: Path):
    assert SAMPLES.is_dir(), "data-samples/ is missing (make samples)"
    golden = GOLDEN / config.stem
    assert golden.is_dir(), f"no golden outputs for {config.name}: run `make golden`"
    result = CliRunner().invoke(main, ["run", str(config), "-C", str(tmp_path)])
    assert result.exit_code == 0, result.output
    got, expected = results(tmp_path), results(golden)
    assert sorted(got) == sorted(expected), "the config writes other files than its golden"
    problems = {rel: compare_file(got[rel], expected[rel]) for rel in expected}
    problems = {rel: p for rel, p in problems.items() if p}
    assert not problems, f"{config.name} differs from tests/golden (make golden if meant): " \
                         f"{problems}"


def test_every_golden_folder_has_a_config():
    assert GOLDEN.is_dir(), "tests/golden/ is missing (make golden)"
    stale = [p.name for p in GOLDEN.iterdir() if p.is_dir() and
             not (REPO / "configs" / f"{p.name}.yaml").is_file()]
    assert not stale, f"golden outputs without a config (make golden removes them): {stale}"


# ------------------------------------------------- the comparison can fail

@pytest.fixture
def pair(tmp_path: Path):
    motion = body_motion(30, seed=31)

    def write(name: str, m: Motion, fmt: str, **kw) -> Path:
        path = tmp_path / f"{name}.{fmt}"
        path.write_bytes(motion_bytes(m, fmt, **kw))
        return path

    return motion, write


def _nudged(motion: Motion, degrees: float, frame: int = 7, joint: int = 5) -> Motion:
    from mocapcli.core import quat

    rot = motion.rotations.copy()
    rot[frame, joint] = quat.mul(rot[frame, joint],
                                 quat.from_axis_angle(np.array([1.0, 0, 0]),
                                                      np.radians(degrees)))
    return motion.replace(rotations=rot)


@pytest.mark.parametrize("fmt", ["bvh", "npz"])
def test_motion_comparison_uses_diff_tolerances(pair, fmt):
    motion, write = pair
    golden = write("golden", motion, fmt)
    assert compare_file(write("same", motion, fmt), golden) is None
    assert compare_file(write("tiny", _nudged(motion, 0.001), fmt), golden) is None
    problem = compare_file(write("moved", _nudged(motion, 0.5), fmt), golden)
    assert problem is not None and "max rotation difference" in problem
    shorter = compare_file(write("short", motion.frames(slice(0, 29)), fmt), golden)
    assert shorter == "frame counts differ: 29 vs 30"


def test_text_comparison(pair):
    motion, write = pair
    golden = write("golden", motion, "csv", precision=5, positions=True)
    assert compare_file(write("same", motion, "csv", precision=5, positions=True), golden) is None
    tr = motion.translations.copy()
    tr[:, 0, 0] += 0.01  # the root's position channels
    moved = motion.replace(translations=tr)
    problem = compare_file(write("moved", moved, "csv", precision=5, positions=True), golden)
    assert problem is not None and problem.startswith("CSV values differ by up to 0.01")
    gj = write("golden", motion, "json", precision=4)
    assert compare_file(write("same", motion, "json", precision=4), gj) is None
    assert compare_file(write("moved", _nudged(motion, 0.5), "json", precision=4), gj)


def test_json_report_comparison(tmp_path: Path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"cost": 1234.5, "path": [[0, 0], [1, 2]], "name": "x"}))
    b.write_text(json.dumps({"cost": 1234.5000001, "path": [[0, 0], [1, 2]], "name": "x"}))
    assert compare_file(a, b) is None
    b.write_text(json.dumps({"cost": 1234.6, "path": [[0, 0], [1, 2]], "name": "x"}))
    assert compare_file(a, b) == ".cost: 1234.5 != 1234.6"
    b.write_text(json.dumps({"cost": 1234.5, "path": [[0, 0], [1, 3]], "name": "x"}))
    assert compare_file(a, b) == ".path[1][1]: 2 != 3"


def test_graph_comparison_sees_a_changed_cost_or_edge(tmp_path):
    from dataclasses import replace as dc_replace

    from mocapcli.ops.graph.build import graph_build
    from mocapcli.pipeline.graphs import write_graph

    walk = bvh.read_bvh(str(REPO / "data-samples" / "walk.bvh"))
    g = graph_build({"walk": walk.frames(slice(0, 150))}, threshold=0.1).graph
    write_graph(g, str(tmp_path / "golden.npz"))
    write_graph(g, str(tmp_path / "same.npz"))
    assert compare_file(tmp_path / "same.npz", tmp_path / "golden.npz") is None
    cost = g.edge_cost.copy()
    cost[g.transitions()[0]] += 1e-3
    write_graph(dc_replace(g, edge_cost=cost), str(tmp_path / "cost.npz"))
    assert compare_file(tmp_path / "cost.npz", tmp_path / "golden.npz").startswith(
        "graph costs differ")
    to = g.edge_to.copy()
    t = g.transitions()[0]
    to[t] = (to[t] + 1) % g.n_nodes
    write_graph(dc_replace(g, edge_to=to), str(tmp_path / "edge.npz"))
    assert compare_file(tmp_path / "edge.npz", tmp_path / "golden.npz") == "graph edge_to differs"
