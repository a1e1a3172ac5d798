"""The ``mocapcli`` command group.

Exit codes: 0 success; 1 the command ran but its check failed (``diff`` found a
difference, a ``--strict`` tolerance was not met); 2 bad usage or bad input. Library
errors become one ``error: ...`` line on stderr here, in one place.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys

import click

from mocapcli import __version__
from mocapcli.errors import CheckFailed, MocapError

__all__ = ["main"]


class MocapGroup(click.Group):
    """A click group that turns library errors into one-line messages and exit codes."""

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
        return sorted(self.commands)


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


# Every module of this package that defines ``COMMANDS`` contributes its commands.
for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    _module = importlib.import_module(f"{__name__}.{_info.name}")
    for _command in getattr(_module, "COMMANDS", ()):
        main.add_command(_command)
