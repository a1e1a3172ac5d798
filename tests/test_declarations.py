"""Every command option and every pipeline step parameter comes from one declaration.

An operation's parameters are declared once, beside its function
(:mod:`mocapcli.ops.params`); its command's options and its pipeline step are made
from that declaration. These tests hold the two front ends to it: the same names,
defaults and choices, the same operation object, and no repeated default literals or
choice lists in the source.
"""

from __future__ import annotations

import ast
import re
from collections import Counter
from pathlib import Path

import click
import pytest

import mocapcli.cli as cli
from mocapcli.ops.params import REFERENCE_KINDS, REQUIRED
from mocapcli.ops.registry import OPERATION_MODULES, operation
from mocapcli.pipeline.steps import STEPS

PACKAGE = Path(cli.__file__).resolve().parents[1]
OPS = sorted(OPERATION_MODULES)


def _command(name: str) -> click.Command:
    command = cli.main.get_command(click.Context(cli.main), name)
    assert command is not None, name
    return command


def _unset(value) -> bool:
    """click's own 'no default' (a sentinel in click 8.3, None before)."""
    return value is None or type(value).__name__ == "Sentinel"


def _click_param(command: click.Command, p) -> click.Parameter | None:
    """The click parameter made for declared parameter ``p``: by its option string, or
    for an argument by its name."""
    for c in command.params:
        if isinstance(c, click.Option) and p.option in c.opts + c.secondary_opts:
            return c
        if isinstance(c, click.Argument) and p.argument and c.name == p.name:
            return c
        if isinstance(c, click.Option) and p.kind == "bool" and p.default is True \
                and f"--no-{p.option.removeprefix('--')}" in c.secondary_opts:
            return c
    return None


@pytest.mark.parametrize("name", OPS)
def test_the_pipeline_step_is_the_declared_operation(name):
    assert STEPS[name] is operation(name)


@pytest.mark.parametrize("name", OPS)
def test_every_declared_parameter_is_an_option_with_its_default_and_choices(name):
    op = operation(name)
    command = _command(name)
    for p in op.params:
        c = _click_param(command, p)
        if not p.cli:
            assert c is None or c.name != p.name, (name, p.name)
            continue
        assert c is not None, f"{name}: {p.option} is declared but the command has no such " \
                              "option"
        if isinstance(c, click.Argument):
            continue
        if p.kind in REFERENCE_KINDS or p.kind == "data":
            # Paths and text, parsed by the declaration's parse function: a default is
            # the declared text, or none.
            allowed = (None, (), p.default if isinstance(p.default, str) else None)
            assert _unset(c.default) or c.default in allowed, (name, p.name, c.default)
            continue
        want = None if p.default is REQUIRED else p.default
        if p.kind in ("floats", "ints", "strs") and want is not None:
            want = ",".join(str(v) for v in want)
        got = None if _unset(c.default) else c.default
        if p.kind == "bool" and want is None:
            want = False  # a flag that leaves the choice to the operation when not given
        assert got == want, f"{name} {p.option}: default {got!r}, declared {want!r}"
        if p.kind == "choice":
            assert isinstance(c.type, click.Choice)
            assert tuple(c.type.choices) == p.choices, (name, p.name)
        if p.kind in ("float", "int") and (p.minimum is not None or p.maximum is not None):
            assert isinstance(c.type, (click.FloatRange, click.IntRange)), (name, p.name)
            assert c.type.min == p.minimum and c.type.max == p.maximum, (name, p.name)


@pytest.mark.parametrize("name", OPS)
def test_options_that_name_a_parameter_are_declared(name):
    """No command option mirrors a library parameter by hand: an option whose name is a
    keyword of the operation's function must be the declared one."""
    op = operation(name)
    declared = {p.name for p in op.params}
    import inspect

    keywords = set(inspect.signature(op.function).parameters) - {"progress"}
    for c in _command(name).params:
        if c.name in keywords:
            assert c.name in declared, f"{name}: option {c.name!r} is not declared"


def test_the_comparison_can_fail():
    """A hand-written option with another default is caught."""
    op = operation("warp")
    bad = click.command()(click.option("--ease", type=float, default=0.7)(lambda ease: None))
    p = op.param("ease")
    c = _click_param(bad, p)
    assert c is not None and c.default != p.default


# --------------------------------------------------------- no repeated literals

def _sources() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "samples" not in p.parts)


def _string_tuples() -> Counter:
    """Tuples and lists of two or more string literals (choice lists), by value."""
    found: Counter = Counter()
    for path in _sources():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Tuple, ast.List)) and len(node.elts) >= 2 and all(
                    isinstance(e, ast.Constant) and isinstance(e.value, str)
                    for e in node.elts):
                found[tuple(e.value for e in node.elts)] += 1
    return found


#: Choice lists the declarations use: each must be written once.
CHOICE_LISTS = [("auto", "y", "z"), ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"), ("x", "y", "z"),
                ("auto", "heuristic", "names"), ("length", "dtw"), ("smoothstep", "quintic"),
                ("crossfade", "inertialize")]


@pytest.mark.parametrize("choices", CHOICE_LISTS)
def test_no_choice_list_is_written_twice(choices):
    assert _string_tuples()[choices] <= 1, f"{choices} is written out more than once"


def test_the_up_and_order_choices_come_from_core():
    from mocapcli.core.quat import TAIT_BRYAN_ORDERS
    from mocapcli.core.units import UP_CHOICES

    for op in STEPS.values():
        for p in op.params:
            if p.name in ("up", "target_up"):
                assert p.choices is UP_CHOICES, (op.name, p.name)
            if p.name == "order":
                assert p.choices is TAIT_BRYAN_ORDERS, (op.name, p.name)


def _click_defaults() -> list[tuple[str, int, str]]:
    """``default=<number literal>`` in click options of the modules that hold the
    operations' commands."""
    modules = {cli.COMMAND_MODULES[n] for n in OPERATION_MODULES if n in cli.COMMAND_MODULES}
    out = []
    for path in sorted(PACKAGE / "cli" / f"{m}.py" for m in modules):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "option":
                for kw in node.keywords:
                    if kw.arg == "default" and isinstance(kw.value, ast.Constant) and \
                            isinstance(kw.value.value, (int, float)) and \
                            not isinstance(kw.value.value, bool):
                        out.append((path.name, node.lineno, repr(kw.value.value)))
    return out


def test_commands_write_no_default_numbers_of_their_own():
    """Defaults live in the declarations (or the constants they name), not in click."""
    assert _click_defaults() == []


#: Defaults that were once written in several places: each literal is written once.
DEFAULT_LITERALS = [r"tolerance: float = 1e-4\b", r"max_iterations: int = 30\b",
                    r"= 70\.0\b", r"\bdefault=1e-4\b", r"\bdefault=30\b"]


@pytest.mark.parametrize("pattern", DEFAULT_LITERALS)
def test_no_default_literal_is_repeated(pattern):
    hits = [(p.name, n) for p in _sources()
            for n, line in enumerate(p.read_text().splitlines(), 1)
            if re.search(pattern, line) and not line.lstrip().startswith("#")]
    assert len(hits) <= 1, f"{pattern} written in several places: {hits}"
