"""Every number parameter of every operation refuses NaN and infinity on the command
line, as pipeline steps do: a NaN passes every bound comparison (``nan < 0`` is false),
so a bound it stood for (a tolerance, a rate limit) would silently go."""

from __future__ import annotations

import shutil

import click
import pytest
from conftest import SAMPLES

from mocapcli.cli.options import _number_type
from mocapcli.errors import MocapError
from mocapcli.ops.registry import operations
from mocapcli.pipeline import spec as spec_module

FLOAT_PARAMS = [(op.name, p) for op in operations().values() for p in op.params
                if p.kind == "float"]


def test_there_are_float_parameters():
    assert len(FLOAT_PARAMS) > 20


@pytest.mark.parametrize("text", ["nan", "inf", "-inf"])
@pytest.mark.parametrize("name, param", FLOAT_PARAMS, ids=[f"{n}.{p.name}" for n, p in
                                                          FLOAT_PARAMS])
def test_the_command_line_refuses_non_finite_numbers(name, param, text):
    with pytest.raises(click.BadParameter, match="finite"):
        _number_type(param).convert(text, None, None)


def test_the_pipeline_refuses_infinity(tmp_path):
    # (NaN was refused already; .inf reached graph-synth's facing and broke it.)
    (tmp_path / "s.yaml").write_text(
        "version: 1\noutput_dir: out\ninputs: {walk: walk.bvh}\nsteps:\n"
        "  - {id: g, op: graph-build, with: {clips: [walk]}}\n"
        "  - {id: a, op: graph-synth, with: {graph: g, to: [3, 2], facing: .inf}}\n"
        "outputs: {a: a.bvh}\n")
    shutil.copy(SAMPLES / "walk.bvh", tmp_path / "walk.bvh")
    with pytest.raises(MocapError, match=r"s\.yaml:6: .*facing must be a (finite )?number"):
        spec_module.load_spec(str(tmp_path / "s.yaml"))
