"""The command line and the pipeline accept the same values, and give the same result.

Every typed (``data``) parameter of every operation is written both ways here: as a
command-line option (text or a YAML file) and as a pipeline step parameter (inline YAML,
text, or the same file). Both runs must succeed and write the same bytes. A new data
parameter without a case here fails :func:`test_every_data_parameter_has_a_case`.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import SAMPLES

from mocapcli.cli import main
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.registry import operations
from mocapcli.ops.retarget.correspondence import retarget_map

WALK = SAMPLES / "walk.bvh"
FAST = SAMPLES / "walk_fast.bvh"
TALL = SAMPLES / "target_tall.bvh"
JUMP = SAMPLES / "jump.bvh"


def _map_pairs() -> dict[str, str]:
    """The walk -> tall correspondence, written out as a user would."""
    src, tgt = read_bvh(WALK).skeleton, read_bvh(TALL).skeleton
    jm = retarget_map(src, tgt, "auto", False)
    return {src.names[s]: tgt.names[t] for s, t in jm.pairs}


def _identity_map() -> dict[str, str]:
    names = ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot",
             "Spine", "Head", "LeftArm", "RightArm")
    return {n: n for n in names}


def _yaml(data) -> str:
    # JSON is YAML: no dumper needed, and quoting is unambiguous.
    return json.dumps(data, indent=1)


def _points() -> dict:
    """Three points of a bending arm over 30 frames (the YAML form of positions)."""
    import math

    frames = range(30)
    elbow = [[10.0 * math.cos(0.05 * t), 10.0 * math.sin(0.05 * t), 0.0] for t in frames]
    wrist = [[e[0] + 8.0 * math.cos(0.1 * t), e[1] + 8.0 * math.sin(0.1 * t), 1.0]
             for t, e in zip(frames, elbow)]
    return {"frame_time": 1 / 30, "points": {"S": [[0.0, 0.0, 0.0]] * 30, "E": elbow,
                                             "W": wrist}}


_ARM_MAP = {"joints": {"shoulder": "S", "elbow": {"parent": "shoulder", "markers": "E"},
                       "wrist": {"parent": "elbow", "markers": ["W"]}}}

#: (case id, op, files {name: content}, CLI args after the op, step `with`, covers)
#: Paths in args and `with` may use {dir} for the test folder.
CASES = [
    ("solve-map-file", "solve", {"points.yaml": lambda: _yaml(_points()),
                                 "map.yaml": lambda: _yaml(_ARM_MAP)},
     ["{dir}/points.yaml", "--map", "{dir}/map.yaml"],
     {"positions": "points.yaml", "joint_map": "map.yaml"}, ("solve", "joint_map")),
    ("map-file-wrapped", "retarget-ik", {"map.yaml": lambda: _yaml({"map": _map_pairs()})},
     [str(WALK), "--to", str(TALL), "--map", "{dir}/map.yaml", "--no-contacts"],
     {"motion": "walk", "to": "tall", "joint_map": "map.yaml", "contacts": False},
     ("retarget-ik", "joint_map")),
    ("map-file-plain", "retarget-ik", {"map.yaml": lambda: _yaml(_map_pairs())},
     [str(WALK), "--to", str(TALL), "--map", "{dir}/map.yaml", "--no-contacts"],
     {"motion": "walk", "to": "tall", "joint_map": "map.yaml", "contacts": False}, None),
    ("map-inline-vs-file", "retarget-ik", {"map.yaml": lambda: _yaml({"map": _map_pairs()})},
     [str(WALK), "--to", str(TALL), "--map", "{dir}/map.yaml", "--no-contacts"],
     {"motion": "walk", "to": "tall", "joint_map": "INLINE_MAP", "contacts": False}, None),
    ("map-word", "retarget-ik", {},
     [str(WALK), "--to", str(TALL), "--map", "heuristic", "--no-contacts"],
     {"motion": "walk", "to": "tall", "joint_map": "heuristic", "contacts": False}, None),
    ("pins-and-bone-scales", "retarget-ik", {},
     [str(WALK), "--scale-bones", "*UpLeg=1.2", "--pin", "LeftHand:5-20", "--units", "cm"],
     {"motion": "walk", "scale_bones": "*UpLeg=1.2", "pins": ["LeftHand:5-20"],
      "units": "cm"},
     ("retarget-ik", "scale_bones", "pins", "units")),
    ("bone-scale-mapping", "retarget-ik", {},
     [str(WALK), "--scale-bones", "*UpLeg=1.2", "--target-units", "cm"],
     {"motion": "walk", "scale_bones": {"*UpLeg": 1.2}, "target_units": "cm"},
     ("retarget-ik", "target_units")),
    ("dtw-map-file", "dtw-align", {"map.yaml": lambda: _yaml({"map": _identity_map()})},
     [str(WALK), str(FAST), "--map", "{dir}/map.yaml", "--units", "0.01"],
     {"reference": "walk", "motion": "fast", "joint_map": "map.yaml", "units": 0.01},
     ("dtw-align", "joint_map", "units")),
    ("warp-keys-file", "warp", {"keys.yaml": lambda: textwrap.dedent("""\
        ease: 0.4
        keys:
          - {frame: 30, joint: LeftForeArm, rotate_deg: [0, 25, 0]}
        """)},
     [str(WALK), "--keys", "{dir}/keys.yaml", "--time", "1.5:1,2.5:2"],
     {"motion": "walk", "keys": "keys.yaml", "time_keys": "1.5:1,2.5:2"},
     ("warp", "keys", "time_keys")),
    ("warp-key-text", "warp", {},
     [str(WALK), "--key", "LeftFoot@40:move=0,5,0", "--key", "Head@1s:rot=0,20,0"],
     {"motion": "walk", "keys": ["LeftFoot@40:move=0,5,0", "Head@1s:rot=0,20,0"]}, None),
    ("convert-trim", "convert", {}, [str(WALK), "--trim", "10:100", "--fps", "30"],
     {"motion": "walk", "trim": "10:100", "fps": 30}, ("convert", "trim")),
    ("convert-trim-pair", "convert", {}, [str(WALK), "--trim", "10:100"],
     {"motion": "walk", "trim": [10, 100]}, None),
    ("blend-units-free", "fourier-style", {},
     [str(WALK), str(SAMPLES / "walk_tired.bvh"), "-s", "0.5", "--units", "cm"],
     {"a": "walk", "b": "tired", "s": 0.5, "units": "cm"}, ("fourier-style", "units")),
    ("blend-b-start-frame", "blend", {},
     [str(WALK), str(FAST), "--transition", "--at", "40", "--frames", "15", "--b-start", "12"],
     {"motions": ["walk", "fast"], "transition": True, "at": 40, "frames": 15, "b_start": 12},
     ("blend", "b_start")),
    ("blend-b-start-auto", "blend", {},
     [str(WALK), str(FAST), "--transition", "--at", "40", "--frames", "15", "--b-start", "auto"],
     {"motions": ["walk", "fast"], "transition": True, "at": 40, "frames": 15,
      "b_start": "auto"}, None),
    ("spacetime-edit-file", "spacetime-edit", {"edit.yaml": lambda: "time_scale: 1.0\n"},
     [str(JUMP), "--edit", "{dir}/edit.yaml", "--units", "auto"],
     {"motion": "jump", "edit": "edit.yaml", "units": "auto"},
     ("spacetime-edit", "edit", "units")),
    ("fix-feet-units", "fix-feet", {}, [str(WALK), "--units", "cm"],
     {"motion": "walk", "units": "cm"}, ("fix-feet", "units")),
    ("root-motion-units", "root-motion", {}, [str(WALK), "--mode", "extract", "--units", "cm"],
     {"motion": "walk", "mode": "extract", "units": "cm"}, ("root-motion", "units")),
    ("loop-frames-text", "loop", {}, [str(WALK), "--frames", "10:76", "--units", "cm"],
     {"motion": "walk", "frames": "10:76", "units": "cm"}, ("loop", "frames", "units")),
    ("loop-frames-pair", "loop", {}, [str(WALK), "--frames", "10:76"],
     {"motion": "walk", "frames": [10, 76]}, None),
    ("reduce-units", "reduce", {}, [str(WALK), "--tolerance-deg", "2", "--units", "0.01"],
     {"motion": "walk", "tolerance_deg": 2, "units": 0.01}, ("reduce", "units")),
    ("clean-filters", "clean", {},
     [str(WALK), "--smooth", "butterworth:6", "--floor", "0", "--despike", "--units", "cm"],
     {"motion": "walk", "smooth": "butterworth:6", "floor": 0, "despike": True, "units": "cm"},
     ("clean", "smooth", "floor", "units")),
    ("clean-smooth-mapping", "clean", {},
     [str(WALK), "--smooth", "one-euro:1,0.5", "--floor", "auto"],
     {"motion": "walk", "smooth": {"kind": "one-euro", "min_cutoff": 1, "beta": 0.5},
      "floor": "auto"}, None),
    ("clean-loop-frames", "clean", {}, [str(WALK), "--loop", "10:76", "--fix-feet"],
     {"motion": "walk", "loop": "10:76", "fix_feet": True}, ("clean", "loop")),
    ("smooth-savgol", "smooth", {}, [str(WALK), "--smooth", "savgol:31", "--units", "cm"],
     {"motion": "walk", "smooth": "savgol:31", "units": "cm"}, ("smooth", "smooth", "units")),
    ("despike-units", "despike", {}, [str(WALK), "--units", "cm", "--threshold", "8"],
     {"motion": "walk", "units": "cm", "threshold": 8}, ("despike", "units")),
    ("floor-height", "floor", {}, [str(JUMP), "--floor", "0.05", "--units", "cm"],
     {"motion": "jump", "floor": 0.05, "units": "cm"}, ("floor", "floor", "units")),
]

#: Data parameters whose both-ways case is a report, not a motion file.
REPORT_CASES = [
    ("contacts", {}, [str(WALK), "--units", "cm", "--json"], {"motion": "walk", "units": "cm"},
     ("contacts", "units")),
    ("dtw-search", {"map.yaml": lambda: _yaml({"map": _identity_map()})},
     [str(WALK), str(FAST), "--units", "cm", "--map", "{dir}/map.yaml", "--json"],
     {"query": "walk", "database": ["fast"], "units": "cm", "joint_map": "map.yaml"},
     ("dtw-search", "units", "joint_map")),
    ("check", {}, [str(WALK), "--max", "pop=20,jerk=3000", "--max", "skate_speed=0.3",
                   "--units", "cm", "--json"],
     {"motion": "walk", "max": ["pop=20,jerk=3000", "skate_speed=0.3"], "units": "cm"},
     ("check", "max", "units")),
    ("check", {}, [str(WALK), "--max", "pop=20", "--json"],
     {"motion": "walk", "max": {"pop": 20}}, ("check", "max")),
    ("graph-build", {"labels.yaml": lambda: _yaml({"clips": {"walk": ["walk", {"style": "calm"}]},
                                                   "forbid": [["walk", "fast"]]})},
     [str(WALK), str(FAST), "--threshold", "0.1", "--units", "cm", "--labels",
      "{dir}/labels.yaml", "-o", "{dir}/graph.npz", "--json"],
     {"clips": ["walk", "fast"], "threshold": 0.1, "units": "cm", "labels": "labels.yaml"},
     ("graph-build", "threshold", "units", "labels")),
]

INPUTS = {"walk": WALK, "fast": FAST, "tall": TALL, "jump": JUMP,
          "tired": SAMPLES / "walk_tired.bvh"}


def _fill(value, folder: Path):
    if isinstance(value, str):
        return value.replace("{dir}", str(folder))
    if isinstance(value, list):
        return [_fill(v, folder) for v in value]
    return value


def _spec(folder: Path, op: str, with_: dict, output: str) -> Path:
    inputs = {k: str(v) for k, v in INPUTS.items()}
    spec = {"version": 1, "inputs": inputs,
            "steps": [{"id": "result", "op": op, "with": with_}],
            "outputs": {"result": output}}
    path = folder / "spec.yaml"
    path.write_text(json.dumps(spec, indent=1))
    return path


def _run(*args: str):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_the_command_and_the_step_accept_it_and_agree(case, tmp_path):
    _, op, files, args, with_, _ = case
    for name, content in files.items():
        (tmp_path / name).write_text(content())
    if with_.get("joint_map") == "INLINE_MAP":
        with_ = {**with_, "joint_map": {"map": _map_pairs()}}
    cli_out = tmp_path / "cli.bvh"
    r = _run(op, *_fill(args, tmp_path), "-o", cli_out)
    assert r.exit_code in (0, 1), r.output   # 1: spacetime wrote its output, missed a check
    assert cli_out.exists(), r.output
    spec = _spec(tmp_path, op, with_, "step.bvh")
    r = _run("run", spec, "-C", tmp_path / "out")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "out" / "step.bvh").read_bytes() == cli_out.read_bytes()


@pytest.mark.parametrize("case", REPORT_CASES, ids=[c[0] for c in REPORT_CASES])
def test_report_operations_accept_the_same_values(case, tmp_path):
    op, files, args, with_, _ = case
    for name, content in files.items():
        (tmp_path / name).write_text(content())
    r = _run(op, *_fill(args, tmp_path))
    assert r.exit_code == 0, r.output
    spec = _spec(tmp_path, op, with_, "report.json")
    r = _run("run", spec, "-C", tmp_path / "out")
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "out" / "report.json").read_text())


def test_every_data_parameter_has_a_case():
    covered = set()
    for case in CASES:
        if case[5]:
            op, *names = case[5]
            covered |= {(op, n) for n in names}
    for case in REPORT_CASES:
        op, *names = case[4]
        covered |= {(op, n) for n in names}
    declared = {(op.name, p.name) for op in operations().values() for p in op.params
                if p.kind == "data" and p.cli}
    missing = declared - covered
    assert not missing, f"data parameters without a both-ways case: {sorted(missing)}"
