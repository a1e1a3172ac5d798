"""Imports point one way (cli -> pipeline -> {io, ops, viz} -> core), and core/ops
(and samples) never print, open files, read the clock, or pull in click or yaml.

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
    "samples": {"core", "io", "ops", "errors", "samples"},
}
#: Modules that would let core/ops talk to the outside world or the clock.
FORBIDDEN_MODULES = {"click", "yaml", "time", "datetime", "builtins", "io", "sys", "subprocess",
                     "tempfile", "shutil", "pathlib", "os"}
FORBIDDEN_CALLS = {"print", "open", "input", "exec", "eval", "breakpoint"}


def python_files(layer: str) -> list[Path]:
    files = sorted((PACKAGE / layer).rglob("*.py"))
    assert files, layer
    return files


def imported_modules(tree: ast.AST) -> list[tuple[str, int]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, node.lineno))
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            out.append(("<relative>", node.lineno))
    return out


def _loaded_by(packages: tuple[str, ...], skip: tuple[str, ...] = ()) -> tuple[int, list[str]]:
    """Import every module of ``packages`` (but ``skip``) in a fresh interpreter: how many
    mocapcli modules loaded, and which of click and yaml came with them."""
    code = (
        "import importlib, pkgutil, sys\n"
        f"pkgs = [importlib.import_module(p) for p in {list(packages)!r}]\n"
        "for pkg in pkgs:\n"
        "    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        f"        if info.name not in {list(skip)!r}:\n"
        "            importlib.import_module(info.name)\n"
        "loaded = sorted(m for m in sys.modules if m.startswith('mocapcli.'))\n"
        "bad = [m for m in ('click', 'yaml') if m in sys.modules]\n"
        "print(len(loaded), ' '.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    return int(out[0]), out[1:]


def test_core_ops_io_and_samples_do_not_load_click_or_yaml():
    # io is the text layer: its YAML reader (io.yamlfile) is the one module that uses yaml.
    count, bad = _loaded_by(("mocapcli.core", "mocapcli.io", "mocapcli.ops", "mocapcli.samples"),
                            skip=("mocapcli.io.yamlfile",))
    assert count >= 15  # the modules really were imported
    assert bad == [], f"imported by core/io/ops/samples: {bad}"
    _, bad = _loaded_by(("mocapcli.io",))
    assert bad == ["yaml"], f"io.yamlfile reads YAML with PyYAML, and io loads nothing else: {bad}"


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
        for module, line in imported_modules(tree):
            if module == "<relative>":
                problems.append(f"{path.name}:{line}: relative import")
            elif module.startswith("mocapcli."):
                sub = module.split(".")[1]
                if sub not in ALLOWED[layer]:
                    problems.append(f"{path.name}:{line}: {layer} imports {module}")
            elif module == "mocapcli":
                problems.append(f"{path.name}:{line}: imports the package root")
    assert not problems, "\n".join(problems)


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
