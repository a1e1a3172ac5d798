"""The ``mocapcli`` command group.

Exit codes: 0 success; 1 the command ran but its check failed (``diff`` found a
difference, a ``--strict`` tolerance was not met); 2 bad usage or bad input. Library
errors become one ``error: ...`` line on stderr here, in one place, and so do
operating-system errors (a full disk, standard output on ``/dev/full``).

SIGTERM is handled like SIGINT: it raises ``SystemExit(143)`` in the main thread, so the
clean-up of atomic writes and of a run's staging folder runs before the process ends.
"""

from __future__ import annotations

import errno
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import click

from mocapcli import __version__
from mocapcli.errors import CheckFailed, MocapError
from mocapcli.io.files import os_reason
from mocapcli.ops.registry import OPERATION_MODULES

__all__ = ["main"]


#: Command name -> module of this package that defines it (in its ``COMMANDS``).
#: Modules are imported only when their command runs, so ``mocapcli info`` does not
#: pay for scipy's interpolation or the spacetime solver. Registered operations that
#: are not here (``reverse``, ``trim``...) get a command made from their declaration
#: (:mod:`mocapcli.cli.generated`).
COMMAND_MODULES = {
    "blend": "blend",
    "contacts": "retarget",
    "convert": "convert",
    "diff": "inspect",
    "dtw-align": "dtw",
    "dtw-search": "dtw",
    "fourier-style": "fourier",
    "info": "inspect",
    "plot": "view",
    "retarget-ik": "retarget",
    "run": "run",
    "spacetime-edit": "spacetime",
    "view": "view",
    "warp": "warp",
}


class MocapGroup(click.Group):
    """A click group that loads commands lazily and turns library errors into one-line
    messages and exit codes."""

    def invoke(self, ctx: click.Context):
        with handle_sigterm():
            return self._invoke(ctx)

    def _invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except CheckFailed as err:
            click.echo(f"error: {err}", err=True)
            ctx.exit(1)
        except MocapError as err:
            _silence_failed_stdout()
            click.echo(f"error: {err}", err=True)
            ctx.exit(2)
        except MemoryError as err:
            # An option far out of scale (--fps 1e9, --harmonics 100000) asks for more
            # memory than there is: one line, not a traceback.
            detail = f": {err}" if str(err) else ""
            click.echo(f"error: not enough memory for this request{detail} (is an option "
                       "far too large?)", err=True)
            ctx.exit(2)
        except BrokenPipeError:
            # Output piped into a closed reader (e.g. `| head`): stop quietly.
            sys.stderr.close()
            ctx.exit(1)
        except OSError as err:
            # What the io layer did not turn into a MocapError: most often a report
            # printed on a standard output that cannot be written (`> /dev/full`).
            if err.filename is not None:
                where = f"{err.filename}: "
            elif err.errno in _WRITE_ONLY_ERRNOS:
                where = "cannot write standard output: "
            else:
                where = ""
            _silence_failed_stdout(always=err.filename is None)
            click.echo(f"error: {where}{os_reason(err)}", err=True)
            ctx.exit(2)

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(self.commands) | set(COMMAND_MODULES) | set(OPERATION_MODULES))

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in self.commands and name in COMMAND_MODULES:
            module = importlib.import_module(f"{__name__}.{COMMAND_MODULES[name]}")
            for command in module.COMMANDS:
                self.add_command(command)
        elif name not in self.commands and name in OPERATION_MODULES:
            # A registered operation without a command module of its own: its command is
            # made from its declaration.
            from mocapcli.cli.generated import command_for
            from mocapcli.ops.registry import operation

            self.add_command(command_for(operation(name)))
        return self.commands.get(name)


#: Exit status of a process ended by SIGTERM (128 + the signal number, as shells report).
SIGTERM_EXIT = 128 + signal.SIGTERM


def _terminate(signum, frame) -> None:
    raise SystemExit(SIGTERM_EXIT)


@contextmanager
def handle_sigterm() -> Iterator[None]:
    """For the duration, make SIGTERM raise SystemExit in the main thread, as SIGINT
    raises KeyboardInterrupt, so ``finally`` blocks (temporary files, staging folders)
    run. A SIGTERM that was ignored (``nohup``, a parent's choice) or that a host
    program handles stays as it was."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) != signal.SIG_DFL:
        yield
        return
    signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


#: Errors only writing can cause: without a file name they come from standard output.
_WRITE_ONLY_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


def _silence_failed_stdout(always: bool = False) -> bool:
    """If standard output cannot take what is buffered for it (or ``always``), point it
    at the null device, so that the interpreter's final flush neither prints a traceback
    nor turns the exit code into 120. Returns whether standard output had failed."""
    try:
        sys.stdout.flush()
        if not always:
            return False
        raise OSError(errno.EIO, "standard output failed before")
    except ValueError:                 # stdout closed, or not a file (tests)
        return False
    except OSError:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        except (OSError, ValueError):
            pass
        return True


@click.group(cls=MocapGroup, context_settings={"help_option_names": ["-h", "--help"],
                                                "max_content_width": 100})
@click.version_option(__version__, prog_name="mocapcli")
def main() -> None:
    """Edit BVH motion capture from the command line.

    Read any BVH dialect, edit it with the classic data-driven animation methods
    (warping, blending, Fourier style interpolation, dynamic time warping, IK
    retargeting, spacetime edits), write it back losslessly, and chain edits in
    reproducible YAML pipelines.

    Exit codes: 0 success, 1 a requested check failed, 2 bad usage or input.

    \b
    Example:
      mocapcli info walk.bvh
      mocapcli convert walk.bvh -o walk60.bvh --fps 60
    """
