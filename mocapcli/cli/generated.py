"""Commands made entirely from an operation's declaration.

An operation registered in :mod:`mocapcli.ops.registry` that no command module
defines gets this command: its motion parameters as arguments, its other parameters
as options (:mod:`mocapcli.cli.options`), ``-o`` for the result and the usual output
options, and ``--json`` for its report. ``mocapcli reverse walk.bvh -o back.bvh`` is
one.
"""

from __future__ import annotations

import click

from mocapcli.cli.common import (
    echo_json,
    format_option,
    json_option,
    nonroot_option,
    output_option,
    precision_option,
    save_motion,
)
from mocapcli.cli.options import collect_kwargs, operation_options, run_operation
from mocapcli.ops.params import Operation

__all__ = ["command_for"]


def command_for(op: Operation) -> click.Command:
    """The click command of ``op``: parse options, load, one library call, save."""
    makes_motion = op.produces == "motion"

    def run(output=None, as_json=False, fmt=None, precision=None, nonroot_positions="replace",
            **params):
        if as_json and output == "-":
            raise click.UsageError("--json prints on stdout; write the motion to a file with -o")
        kwargs = collect_kwargs(op, params, nonroot_positions=nonroot_positions)
        result = run_operation(op, kwargs)
        if makes_motion:
            assert result.motion is not None
            save_motion(result.motion, output, fmt=fmt, precision=precision,
                        nonroot_positions=nonroot_positions)
        if as_json or not makes_motion:
            echo_json({**{p.name: params.get(p.name) for p in op.params
                          if p.kind == "motion" and p.argument}, "output": output,
                       **result.report})
        elif result.motion is not None:
            m = result.motion
            click.echo(f"{op.name}: {m.n_frames} frames at {m.frame_time!r} s -> {output}",
                       err=True)

    doc = op.help
    if op.example:
        doc += "\n\n\b\nExample:\n" + "\n".join(f"  {line}" for line in op.example.splitlines())
    run.__doc__ = doc
    f = run
    for deco in ([nonroot_option, precision_option, format_option] if makes_motion else []):
        f = deco(f)
    f = json_option(f)
    if makes_motion:
        f = output_option()(f)
    f = operation_options(op)(f)
    return click.command(op.name, help=doc)(f)
