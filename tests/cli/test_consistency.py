"""Small inconsistencies of the front ends (issue 14, item 13).

Numbers are read the same way everywhere (``162e-2`` in an edit file too); a spec writes
only inside its output folder, even through a symbolic link; every error is one line
(usage errors, memory errors naming the file, no numpy warnings); a spec input that is a
folder or a device says so; a broken pipe always ends a command quietly with 0.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from conftest import REPO, SAMPLES

import mocapcli.cli.inspect as inspect_cli
from mocapcli.cli import main
from mocapcli.errors import SpecError
from mocapcli.ops.spacetime.spec import parse_edit

WALK = str(SAMPLES / "walk.bvh")


def run(*args, **kwargs):
    return CliRunner().invoke(main, [str(a) for a in args], **kwargs)


# ------------------------------------------------------------------ numbers

@pytest.mark.parametrize("text", ["gravity: 162e-2", "gravity: 1.62", "gravity: 1.62e0"])
def test_an_edit_file_reads_numbers_as_the_spec_checker_does(text):
    """YAML 1.1 reads ``162e-2`` (no dot) as a string; pipeline specs take it as a
    number, and edit files now do too."""
    assert parse_edit(yaml.safe_load(text)).gravity == pytest.approx(1.62)


@pytest.mark.parametrize("text", ["gravity: abc", "gravity: '1.6.2'", "gravity: inf"])
def test_an_edit_file_still_refuses_what_is_not_a_number(text):
    with pytest.raises(SpecError, match="gravity"):
        parse_edit(yaml.safe_load(text))


# ------------------------------------------------------------------ where a spec writes

def _spec(tmp_path, output: str, walk: str = WALK) -> str:
    path = tmp_path / "spec.yaml"
    path.write_text(textwrap.dedent(f"""\
        version: 1
        inputs:
          walk: {walk}
        steps:
          - id: back
            op: reverse
        outputs:
          back: {output}
        """))
    return str(path)


def test_a_symlinked_subfolder_cannot_carry_outputs_outside_the_output_folder(tmp_path):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "sub").symlink_to(elsewhere)
    r = run("run", _spec(tmp_path, "sub/back.bvh"), "-C", out)
    assert r.exit_code == 2, r.output
    assert "'sub'" in r.stderr and "symbolic link" in r.stderr
    assert len(r.stderr.splitlines()) == 1
    assert list(elsewhere.iterdir()) == []
    assert sorted(p.name for p in out.iterdir()) == ["sub"]


def test_a_symlinked_subfolder_that_stays_inside_is_allowed(tmp_path):
    out = tmp_path / "out"
    (out / "real").mkdir(parents=True)
    (out / "alias").symlink_to(out / "real")
    r = run("run", _spec(tmp_path, "alias/back.bvh"), "-C", out)
    assert r.exit_code == 0, r.output
    assert (out / "real" / "back.bvh").is_file()


@pytest.mark.parametrize(("walk", "said"), [
    (str(SAMPLES), "is a folder"),
    ("/dev/null", "not a regular file"),
    ("nowhere.bvh", "no such file"),
])
def test_a_spec_input_says_what_is_wrong_with_it(tmp_path, walk, said):
    r = run("run", _spec(tmp_path, "back.bvh", walk=walk), "-C", tmp_path / "out")
    assert r.exit_code == 2
    assert said in r.stderr and len(r.stderr.splitlines()) == 1


def test_a_data_file_that_is_a_folder_says_so(tmp_path):
    (tmp_path / "keys").mkdir()
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"version: 1\ninputs:\n  walk: {WALK}\nsteps:\n  - id: w\n    op: warp\n"
                    "    with: {keys: keys}\noutputs:\n  w: w.bvh\n")
    r = run("run", spec, "-C", tmp_path / "out")
    assert r.exit_code == 2 and "'keys' is a folder" in r.stderr


# ------------------------------------------------------------------ one line

USAGE_ERRORS = [
    (["fourier-style", WALK, WALK, "-s", "abc"], "'-s'"),
    (["info"], "'PATH'"),
    (["info", "--nope", WALK], "'--nope'"),
    (["no-such-command"], "'no-such-command'"),
    (["--no-such-option"], "'--no-such-option'"),
    (["retarget-ik", WALK, "--to", WALK, "--scale-bones", "LeftLeg=1.1", "-o", "x.bvh"],
     "--scale-bones"),
]


@pytest.mark.parametrize(("args", "named"), USAGE_ERRORS, ids=[n for _, n in USAGE_ERRORS])
def test_usage_errors_are_one_line(args, named):
    r = run(*args)
    assert r.exit_code == 2
    assert r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0], r.stderr


def test_help_without_a_command_is_still_the_help():
    r = run()
    assert "Commands:" in r.output


def test_numpy_warnings_do_not_reach_stderr(monkeypatch):
    original = inspect_cli.summarize

    def warns(*args, **kwargs):
        np.divide(np.ones(2), np.zeros(2))          # RuntimeWarning: divide by zero
        np.sqrt(-np.ones(2))                        # RuntimeWarning: invalid value
        return original(*args, **kwargs)

    monkeypatch.setattr(inspect_cli, "summarize", warns)
    r = run("info", WALK)
    assert r.exit_code == 0, r.output
    assert r.stderr == ""


def test_a_memory_error_names_the_file(monkeypatch):
    def huge(*args, **kwargs):
        raise MemoryError("Unable to allocate 5.0 GiB")

    monkeypatch.setattr(inspect_cli, "summarize", huge)
    r = run("info", WALK)
    assert r.exit_code == 2
    assert r.stderr.startswith(f"error: {WALK}: not enough memory")
    assert len(r.stderr.splitlines()) == 1


# ------------------------------------------------------------------ broken pipes

BROKEN_PIPES = {
    "info": ["info", WALK],
    "info --json": ["info", WALK, "--json"],
    "convert -o -": ["convert", WALK, "-o", "-"],
    "reverse -o -": ["reverse", WALK, "-o", "-"],
    "run --list-ops": ["run", "--list-ops"],
    "--help": ["--help"],
    "info --help": ["info", "--help"],
}


@pytest.mark.parametrize("args", list(BROKEN_PIPES.values()), ids=list(BROKEN_PIPES))
def test_a_closed_reader_ends_every_command_quietly_with_0(args):
    """The README's convention: a reader that stops early (``| head``) is not an
    error, whenever it stops."""
    proc = subprocess.Popen([sys.executable, "-m", "mocapcli", *args], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()          # before the command writes anything: EPIPE on its write
    stderr = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=120) == 0, stderr
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr and "Exception" not in stderr


# ------------------------------------------------------------------ required options

def _required_options():
    """Every registered operation's required option that is not a motion (a motion given
    as the command's argument is supplied in the test), nor supplied by its command
    (``cli=False``: solve's positions are its POSITIONS file argument)."""
    from mocapcli.ops.registry import operations
    for op in operations().values():
        for p in op.params:
            if p.required and p.cli and not p.argument and p.kind not in (
                    "motion", "motions", "named_motions"):
                yield op, p


@pytest.mark.parametrize("op, param", list(_required_options()),
                         ids=lambda v: getattr(v, "name", ""))
def test_a_missing_required_option_is_a_usage_error(op, param, tmp_path):
    """Click counts an explicit ``default=None`` as a value: a required option generated
    that way reached the function as None (``resample`` without ``--fps`` raised a
    TypeError). Every one must be one line, exit 2, nothing written."""
    args = [op.name]          # every operation is also a top-level command
    out = tmp_path / "out.bvh"
    # Every required argument is given (a motion, the clips of a library, a model file:
    # any existing path, since the option is checked before the file is read).
    motions = [WALK for p in op.params if p.argument and (p.kind == "motion" or p.required)]
    result = run(*args, *motions, "-o", out) if op.produces == "motion" else run(*args, *motions)
    assert result.exit_code == 2, (op.name, result.output)
    assert f"Missing option '{param.option}'" in result.output
    assert not out.exists()
