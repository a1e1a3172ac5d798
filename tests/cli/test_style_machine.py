"""``style machine learn`` / ``synth`` on the command line and as pipeline steps: the model
file round trip, a learn -> synth pipeline equal to the two commands, and bad input as one
line with exit 2 and nothing written."""

from __future__ import annotations

import json

import click
import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES

from mocapcli.cli import MocapGroup, main
from mocapcli.cli.style_machine import machine
from mocapcli.io.bvh import read_bvh
from mocapcli.pipeline.artifacts import read_artifact

WALK = SAMPLES / "walk.bvh"
TIRED = SAMPLES / "walk_tired.bvh"
#: Few states and iterations: these tests are about the front ends, not the model.
QUICK = ["--states", "8", "--iterations", "3", "--units", "cm"]


@click.group(cls=MocapGroup)
def _style():
    """A stand-in for the `style` group: `machine` under a group that maps errors."""


_style.add_command(machine)


def _run(group, *args):
    return CliRunner().invoke(group, [str(a) for a in args])


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    path = tmp_path_factory.mktemp("sm") / "sm.npz"
    r = _run(_style, "machine", "learn", WALK, TIRED, "--styles", "calm,tired", *QUICK,
             "-o", path)
    assert r.exit_code == 0, r.output
    assert "styles calm, tired" in r.output
    return path


def test_model_file_round_trip(model, tmp_path):
    from mocapcli.pipeline.artifacts import artifact_bytes

    sm = read_artifact("style_machine", str(model))
    assert sm.style_names == ("calm", "tired")
    assert artifact_bytes("style_machine", sm) == model.read_bytes()   # deterministic
    assert sm.info["clips"] == ["walk", "walk_tired"]


def test_synth_command_writes_a_walk(model, tmp_path):
    out = tmp_path / "mid.bvh"
    r = _run(_style, "machine", "synth", model, "--style", "calm:0.5,tired:0.5",
             "--duration", "2", "-o", out, "--json")
    assert r.exit_code == 0, r.output
    report = json.loads(r.output)
    assert report["style"] == {"calm": 0.5, "tired": 0.5}
    m = read_bvh(out)
    assert m.n_frames == report["frames"] and np.isfinite(m.rotations).all()


def test_pipeline_learn_then_synth_equals_the_commands(model, tmp_path):
    cli_out = tmp_path / "cli.bvh"
    r = _run(_style, "machine", "synth", model, "--style", "0.25,0.75", "--duration", "1.5",
             "-o", cli_out)
    assert r.exit_code == 0, r.output
    spec = {"version": 1, "inputs": {"walk": str(WALK), "walk_tired": str(TIRED)},
            "steps": [{"id": "sm", "op": "style-machine-learn",
                       "with": {"clips": ["walk", "walk_tired"], "styles": "calm,tired",
                                "states": 8, "iterations": 3, "units": "cm"}},
                      # The model defaults to the earlier style-machine-learn step.
                      {"id": "mid", "op": "style-machine-synth",
                       "with": {"style": "0.25,0.75", "duration": 1.5}}],
            "outputs": {"sm": "sm.npz", "mid": "mid.bvh", "report": {"from": "sm",
                                                                     "path": "sm.json"}}}
    path = tmp_path / "spec.yaml"
    path.write_text(json.dumps(spec))
    r = _run(main, "run", path, "-C", tmp_path / "out")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "out" / "mid.bvh").read_bytes() == cli_out.read_bytes()
    # The same model (its provenance differs: the pipeline has no source hashes).
    sm = read_artifact("style_machine", str(tmp_path / "out" / "sm.npz"))
    again = read_artifact("style_machine", str(model))
    assert sm.style_names == again.style_names
    np.testing.assert_array_equal(sm.mean_style, again.mean_style)
    assert json.loads((tmp_path / "out" / "sm.json").read_text())["styles"] == ["calm", "tired"]


@pytest.mark.parametrize("args, message", [
    (["synth", "{model}", "--style", "0.5,0.2,0.3"],
     "style vector has 3 weights but the model has 2 styles (calm, tired)"),
    (["synth", "{model}", "--style", "sad:1"], "unknown style 'sad'"),
    (["synth", str(WALK), "--style", "1,0"], "not a style machine file"),
    (["learn", str(WALK), str(TIRED), "--styles", "calm", "-o", "{dir}/x.npz"],
     "--styles: 1 style names for 2 clips"),
    (["learn", str(WALK), "--styles", "calm", "--units", "cm", "-o", "{dir}/x.npz",
      "--iterations", "2"], None),
])
def test_bad_input_is_one_line_exit_2(model, tmp_path, args, message):
    args = [a.replace("{model}", str(model)).replace("{dir}", str(tmp_path)) for a in args]
    out = tmp_path / "out.bvh"
    extra = ["-o", str(out)] if args[0] == "synth" else []
    r = _run(_style, "machine", *args, *extra)
    if message is None:          # one clip, one style: learning works
        assert r.exit_code == 0, r.output
        return
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], \
        r.output
    assert not out.exists() and not (tmp_path / "x.npz").exists()


def test_too_few_frames_and_another_skeleton(model, tmp_path):
    short = tmp_path / "short.bvh"
    text = WALK.read_text().split("MOTION")
    head, motion = text[0], text[1].strip().splitlines()
    short.write_text(head + "MOTION\nFrames: 30\n" + motion[1] + "\n"
                     + "\n".join(motion[2:32]) + "\n")
    r = _run(_style, "machine", "learn", short, TIRED, "--styles", "a,b", "-o",
             tmp_path / "x.npz")
    assert r.exit_code == 2 and "too few frames to learn from" in r.output, r.output
    r = _run(_style, "machine", "learn", WALK, SAMPLES / "target_tall.bvh", "--styles", "a,b",
             "-o", tmp_path / "x.npz")
    assert r.exit_code == 2, r.output
    assert "retarget" in r.output and len(r.output.strip().splitlines()) == 1, r.output
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize("synth_with, outputs, message", [
    ({"style_machine": "walk", "style": "1,0"}, {"mid": "mid.bvh"},
     "'walk' is an input (a motion), not a style machine; name a style-machine-learn step"),
    ({"style": "1,0"}, {"sm": "sm.bvh"}, "a style machine is written as a .npz style machine "
     "file, not .bvh"),
    ({"style": "1,0"}, {"sm": {"path": "sm.npz", "view": True}}, "a style machine has no view"),
    ({"style_machine": "sm", "style": "1,0"}, {"walk2": {"from": "sm2", "path": "x.bvh"}},
     "'sm2' is not a step or an input"),
])
def test_pipeline_artifact_errors(tmp_path, synth_with, outputs, message):
    spec = {"version": 1, "inputs": {"walk": str(WALK), "walk_tired": str(TIRED)},
            "steps": [{"id": "sm", "op": "style-machine-learn",
                       "with": {"clips": ["walk", "walk_tired"], "styles": "a,b"}},
                      {"id": "mid", "op": "style-machine-synth", "with": synth_with}],
            "outputs": outputs}
    path = tmp_path / "spec.yaml"
    path.write_text(json.dumps(spec, indent=1))
    r = _run(main, "run", path, "-C", tmp_path / "out")
    assert r.exit_code == 2 and message in r.output, r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
