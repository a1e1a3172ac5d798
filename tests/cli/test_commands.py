"""Every command: an Example in its help, and the same defaults as its library call."""

from __future__ import annotations

import inspect

import click
import pytest
from click.testing import CliRunner

from mocapcli.cli import main
from mocapcli.ops.dtw.align import DEFAULT_SMOOTHING_S
from mocapcli.pipeline.steps import STEPS

#: Library defaults of None that stand for a named constant the option shows.
NONE_MEANS = {("dtw-align", "smoothing"): DEFAULT_SMOOTHING_S}


def _commands(group: click.Group, prefix: str = ""):
    for name, cmd in sorted(group.commands.items()):
        yield f"{prefix}{name}", cmd
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, f"{prefix}{name} ")


COMMANDS = list(_commands(main))


@pytest.mark.parametrize("name", [n for n, _ in COMMANDS])
def test_help_ends_with_an_example(name):
    r = CliRunner().invoke(main, name.split() + ["--help"])
    assert r.exit_code == 0, r.output
    assert "Example:\n" in r.output and "mocapcli " + name.split()[0] in r.output


def _unset(value) -> bool:
    return value in (None, False, ()) or type(value).__name__ == "Sentinel"


def _compared_defaults(name: str) -> list[tuple[str, object, object]]:
    """``(option, its default, the library's)`` for the options of a command that are
    parameters of its library function with a default."""
    signature = inspect.signature(STEPS[name].function).parameters
    out = []
    for option in main.commands[name].params:
        fp = signature.get(option.name)
        if not isinstance(option, click.Option) or fp is None or fp.default is fp.empty:
            continue
        want = NONE_MEANS.get((name, option.name), fp.default)
        if not (_unset(option.default) and _unset(want)):
            out.append((option.name, option.default, want))
    return out


@pytest.mark.parametrize("name", sorted(n for n, _ in COMMANDS if n in STEPS))
def test_options_default_to_the_library_defaults(name):
    """The command and the pipeline step call the same function; an option named like
    one of its parameters must not default to something else."""
    for option, got, want in _compared_defaults(name):
        assert got == want, f"{name} --{option}: {got!r}, library {want!r}"


def test_the_default_comparison_sees_the_options():
    compared = sum(len(_compared_defaults(n)) for n, _ in COMMANDS if n in STEPS)
    assert compared >= 30
