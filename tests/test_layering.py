"""Imports point one way (cli -> pipeline -> {io, ops, viz} -> core), and core/ops
(and samples) never print, open files, read the clock, or pull in click or yaml.

viz draws what it is given (contacts included: the caller detects them with ops), so it
uses core and io only; pipeline uses io, ops and viz but not cli. Only cli uses click,
and only io reads YAML (:mod:`mocapcli.io.yamlfile`): pipeline reads its specs through it.

``mocapcli.samples`` (the sample-clip generator of ``scripts/make_samples.py`` and the
tests) sits beside the runtime: it may use core, io and ops, and nothing of the runtime
imports it."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "mocapcli"

#: Which mocapcli subpackages each layer may import.
ALLOWED = {
    "core": {"core", "errors"},
    "ops": {"core", "ops", "errors"},
    "io": {"core", "io", "errors"},
    "viz": {"core", "io", "errors", "viz"},
    "pipeline": {"core", "io", "ops", "viz", "errors", "pipeline"},
    "samples": {"core", "io", "ops", "errors", "samples"},
}
#: Names a layer may take from the package root itself (``from mocapcli import X``);
#: any other X is a subpackage or module, checked as ``mocapcli.X``.
ROOT_NAMES = {"__version__"}
#: Outside libraries a layer may neither import nor load (through anything it imports):
#: click is the command line's, and io alone reads YAML (pipeline loads yaml only as
#: it imports io.yamlfile, which the static check sees: pipeline imports no yaml itself).
NOT_IMPORTED = {"core": {"click", "yaml"}, "ops": {"click", "yaml"}, "samples": {"click", "yaml"},
                "io": {"click"}, "viz": {"click", "yaml"}, "pipeline": {"click", "yaml"}}
NOT_LOADED = {**NOT_IMPORTED, "pipeline": {"click"}}
#: Modules that would let core/ops talk to the outside world or the clock.
FORBIDDEN_MODULES = {"click", "yaml", "time", "datetime", "builtins", "io", "sys", "subprocess",
                     "tempfile", "shutil", "pathlib", "os"}
FORBIDDEN_CALLS = {"print", "open", "input", "exec", "eval", "breakpoint"}


def python_files(layer: str) -> list[Path]:
    files = sorted((PACKAGE / layer).rglob("*.py"))
    assert files, layer
    return files


def imported_modules(tree: ast.AST) -> list[tuple[str, int]]:
    """``(module, line)`` of every import in ``tree``, function-level ones included;
    ``from mocapcli import X`` gives ``mocapcli.X`` (``X`` may be a subpackage)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module == "mocapcli":
            out += [(f"mocapcli.{a.name}", node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, node.lineno))
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            out.append(("<relative>", node.lineno))
    return out


def import_problems(tree: ast.AST, layer: str) -> list[tuple[int, str]]:
    """``(line, what)`` for every import in ``tree`` (a module of ``layer``) that points
    the wrong way, is relative, takes the package root, or is an outside library the
    layer may not import."""
    problems = []
    for module, line in imported_modules(tree):
        if module == "<relative>":
            problems.append((line, "relative import"))
        elif module == "mocapcli":
            problems.append((line, "imports the package root"))
        elif module.startswith("mocapcli."):
            sub = module.split(".")[1]
            if sub not in ALLOWED[layer] and module not in {f"mocapcli.{n}" for n in ROOT_NAMES}:
                problems.append((line, f"{layer} imports {module}"))
        elif module.split(".")[0] in NOT_IMPORTED[layer]:
            problems.append((line, f"{layer} imports {module}"))
    return problems


def loaded_by(layer: str, *, also: tuple[str, ...] = (), path: tuple[str, ...] = ()
              ) -> tuple[int, set[str], set[str]]:
    """Import every module of ``layer`` (and the modules ``also``, found on ``path`` too)
    in a fresh interpreter: how many mocapcli modules that loads, which subpackages,
    and which of click and yaml."""
    code = (
        "import importlib, pkgutil, sys\n"
        f"sys.path[:0] = {list(path)!r}\n"
        f"pkg = importlib.import_module('mocapcli.{layer}')\n"
        "for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "    importlib.import_module(info.name)\n"
        f"for name in {list(also)!r}:\n"
        "    importlib.import_module(name)\n"
        "loaded = [m for m in sys.modules if m.startswith('mocapcli.')]\n"
        "print(len(loaded))\n"
        "print(' '.join(sorted({m.split('.')[1] for m in loaded})))\n"
        "print(' '.join(m for m in ('click', 'yaml') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split("\n")
    return int(out[0]), set(out[1].split()), set(out[2].split())


#: Fewest mocapcli modules importing each layer loads (its own and what they import):
#: a check that the modules really were imported, well below today's counts.
MIN_LOADED = {"core": 8, "ops": 20, "io": 8, "viz": 8, "pipeline": 30, "samples": 15}


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_a_layer_loads_only_what_it_may(layer):
    # Catches what the static check cannot see (importlib, __import__, an import made
    # by a module of another layer).
    count, subpackages, libraries = loaded_by(layer)
    assert count >= MIN_LOADED[layer]
    assert subpackages <= ALLOWED[layer], f"{layer} loads {sorted(subpackages - ALLOWED[layer])}"
    assert not libraries & NOT_LOADED[layer], f"{layer} loads {sorted(libraries)}"


def test_the_load_check_can_fail(tmp_path):
    # a made-up module that viz would not be allowed to import
    (tmp_path / "madeup_viz_module.py").write_text("import click\nimport mocapcli.ops.contacts\n")
    _, subpackages, libraries = loaded_by("viz", also=("madeup_viz_module",),
                                          path=(str(tmp_path),))
    assert "ops" in subpackages - ALLOWED["viz"]
    assert "click" in libraries & NOT_LOADED["viz"]
    # and pipeline does load yaml, through io.yamlfile (which is why only the static
    # check can say pipeline imports no yaml itself)
    assert "yaml" in loaded_by("pipeline")[2]


# samples too: the clips must be the same bytes on every machine.
@pytest.mark.parametrize("layer", ["core", "ops", "samples"])
def test_core_ops_and_samples_do_no_io_and_read_no_clock(layer):
    problems = []
    for path in python_files(layer):
        tree = ast.parse(path.read_text(), filename=str(path))
        rel = path.relative_to(PACKAGE.parent)
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(
                    f, ast.Attribute) else None
                if name in FORBIDDEN_CALLS:
                    problems.append(f"{rel}:{node.lineno}: calls {name}(")
                if name in ("loadtxt", "savez", "save", "load", "genfromtxt", "savetxt",
                            "fromfile", "tofile", "read_text", "write_text", "read_bytes",
                            "write_bytes"):
                    problems.append(f"{rel}:{node.lineno}: file access {name}(")
        for module, line in imported_modules(tree):
            if module.split(".")[0] in FORBIDDEN_MODULES:
                problems.append(f"{rel}:{line}: imports {module}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_imports_point_one_way(layer):
    problems = []
    for path in python_files(layer):
        tree = ast.parse(path.read_text(), filename=str(path))
        rel = path.relative_to(PACKAGE.parent)
        problems += [f"{rel}:{line}: {what}" for line, what in import_problems(tree, layer)]
    assert not problems, "\n".join(problems)


def test_import_check_can_fail_for_viz_and_pipeline():
    # made-up modules of viz and pipeline: every line but the allowed ones is caught
    viz_source = ("from mocapcli.core import quat\n"             # 1 allowed
                  "from mocapcli.io.files import write_bytes\n"  # 2 allowed
                  "from mocapcli.errors import MotionError\n"    # 3 allowed
                  "from mocapcli.ops import contacts\n"          # 4
                  "import mocapcli.pipeline.runner\n"            # 5
                  "from mocapcli import cli\n"                   # 6
                  "def f():\n"
                  "    from mocapcli.cli.view import view\n"     # 8 (inside a function)
                  "import click\n"                               # 9
                  "import yaml.composer\n"                       # 10
                  "from . import html\n"                         # 11
                  "import mocapcli\n"                            # 12
                  "from mocapcli.viz.html import PALETTE\n")     # 13 allowed
    assert sorted(line for line, _ in import_problems(ast.parse(viz_source), "viz")) == \
        [4, 5, 6, 8, 9, 10, 11, 12]
    pipeline_source = ("from mocapcli import __version__\n"         # 1 allowed
                       "from mocapcli.viz import html\n"            # 2 allowed
                       "from mocapcli.ops.params import Param\n"    # 3 allowed
                       "from mocapcli.io.yamlfile import compose\n"  # 4 allowed
                       "from mocapcli.cli import common\n"          # 5
                       "from mocapcli.samples import walk\n"        # 6
                       "import yaml\n"                              # 7
                       "from click import echo\n")                  # 8
    assert sorted(line for line, _ in import_problems(ast.parse(pipeline_source), "pipeline")) == \
        [5, 6, 7, 8]


def test_static_check_can_fail(tmp_path):
    # the checker finds what it is meant to find
    tree = ast.parse("import time\nfrom click import echo\nprint('x')\nopen('f')\n")
    mods = [m for m, _ in imported_modules(tree)]
    assert mods == ["time", "click"]
    calls = [n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call)]
    assert set(calls) <= FORBIDDEN_CALLS and len(calls) == 2


def imports_of_samples(tree: ast.AST, package: str) -> list[int]:
    """Lines of ``tree`` (a module of ``package``, e.g. ``mocapcli.cli``) that import
    ``mocapcli.samples`` or anything in it, by absolute or relative import."""
    def is_samples(module: str) -> bool:
        return module == "mocapcli.samples" or module.startswith("mocapcli.samples.")

    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            if any(is_samples(a.name) for a in node.names):
                lines.append(node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parent = parts[:len(parts) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            if is_samples(base) or any(is_samples(f"{base}.{a.name}") for a in node.names):
                lines.append(node.lineno)
    return lines


def runtime_files() -> list[Path]:
    """Every module of the package outside ``samples/``."""
    files = [f for f in sorted(PACKAGE.rglob("*.py"))
             if f.relative_to(PACKAGE).parts[0] != "samples"]
    assert {f.relative_to(PACKAGE).parts[0] for f in files} >= {
        "core", "ops", "io", "viz", "pipeline", "cli", "__main__.py"}
    return files


def test_nothing_in_the_runtime_imports_samples():
    problems = []
    for path in runtime_files():
        rel = path.relative_to(PACKAGE.parent)
        package = ".".join(rel.parent.parts)
        tree = ast.parse(path.read_text(), filename=str(path))
        problems += [f"{rel}:{line}: imports mocapcli.samples"
                     for line in imports_of_samples(tree, package)]
    assert not problems, "\n".join(problems)


def test_the_runtime_does_not_load_samples():
    # Also catches an import the static check cannot see (importlib, __import__).
    code = (
        "import importlib, pkgutil, sys\n"
        "import mocapcli\n"
        "for info in pkgutil.iter_modules(mocapcli.__path__, 'mocapcli.'):\n"
        "    if info.name == 'mocapcli.samples':\n"
        "        continue\n"
        "    mod = importlib.import_module(info.name)\n"
        "    if info.ispkg:\n"
        "        for sub in pkgutil.walk_packages(mod.__path__, info.name + '.'):\n"
        "            importlib.import_module(sub.name)\n"
        "loaded = sorted(m for m in sys.modules if m.startswith('mocapcli.'))\n"
        "print(len(loaded), ' '.join(m for m in loaded if m.startswith('mocapcli.samples')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert int(out[0]) >= 30  # the runtime modules really were imported
    assert out[1:] == [], f"loaded by the runtime: {out[1:]}"


def test_samples_import_check_can_fail():
    source = ("import mocapcli.samples\n"
              "from mocapcli.samples.walk import walk\n"
              "from mocapcli import samples\n"
              "from .. import samples\n"
              "from ..samples import SAMPLES\n"
              "from ..core import quat\n"
              "from mocapcli.core import samples_of_time\n"
              "import mocapcli.samplesque\n")
    assert imports_of_samples(ast.parse(source), "mocapcli.cli") == [1, 2, 3, 4, 5]
