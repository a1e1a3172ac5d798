"""Imports point one way (cli -> pipeline -> {io, ops, viz} -> core), and core/ops
never print, open files, read the clock, or pull in click or yaml."""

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


def test_core_ops_io_do_not_load_click_or_yaml():
    code = (
        "import importlib, pkgutil, sys\n"
        "import mocapcli.core, mocapcli.io, mocapcli.ops\n"
        "for pkg in (mocapcli.core, mocapcli.io, mocapcli.ops):\n"
        "    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "        importlib.import_module(info.name)\n"
        "loaded = sorted(m for m in sys.modules if m.startswith('mocapcli.'))\n"
        "bad = [m for m in ('click', 'yaml') if m in sys.modules]\n"
        "print(len(loaded), ' '.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert int(out[0]) >= 15  # the modules really were imported
    assert out[1:] == [], f"imported by core/io/ops: {out[1:]}"


@pytest.mark.parametrize("layer", ["core", "ops"])
def test_core_and_ops_do_no_io_and_read_no_clock(layer):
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
