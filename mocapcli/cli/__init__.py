"""The ``mocapcli`` command group.

Exit codes: 0 success; 1 the command ran but its check failed (``diff`` found a
difference, a ``--strict`` tolerance was not met); 2 bad usage or bad input. Library
errors become one ``error: ...`` line on stderr here, in one place.
"""

from __future__ import annotations

import importlib
import sys

import click

from mocapcli import __version__
from mocapcli.errors import CheckFailed, MocapError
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
        try:
            return super().invoke(ctx)
        except CheckFailed as err:
            click.echo(f"error: {err}", err=True)
            ctx.exit(1)
        except MocapError as err:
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
