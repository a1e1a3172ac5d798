"""``clean`` and its filters' commands: errors name the option the user typed.

``clean`` runs the selected filters in their fixed order and prints what each one did.
``despike``, ``smooth`` and ``floor`` are the commands made from their declarations
(:mod:`mocapcli.cli.generated`). A filter's error that starts with one of its
parameters' names (``smooth: butterworth:80: the cutoff ...``, found only once the
clip's frame rate is known) is shown with the option instead (``--smooth: ...``), as a
parse error of the value already is.
"""

from __future__ import annotations

import functools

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
from mocapcli.cli.generated import command_for
from mocapcli.cli.options import collect_kwargs, operation_options, run_operation
from mocapcli.errors import MocapError, MotionError, SpecError
from mocapcli.ops.clean import STAGES
from mocapcli.ops.params import Operation
from mocapcli.ops.registry import operation

CLEAN = operation("clean")
#: The filters whose commands this module makes (their errors name the option).
FILTER_COMMANDS = tuple(stage.op for stage in STAGES)


def with_option(err: MocapError, op: Operation) -> MocapError:
    """``err`` with a leading parameter name replaced by its command-line option."""
    if not isinstance(err, (MotionError, SpecError)):
        return err
    for p in op.params:
        if p.cli and not p.argument and err.message.startswith(f"{p.name}:"):
            return type(err)(p.option + err.message[len(p.name):], path=err.path,
                             line=err.line, key=err.key)
    return err


def _naming_options(command: click.Command, op: Operation) -> click.Command:
    callback = command.callback
    assert callback is not None

    @functools.wraps(callback)
    def run(**kwargs):
        try:
            return callback(**kwargs)
        except MocapError as err:
            raise with_option(err, op) from None
    command.callback = run
    return command


@click.command()
@operation_options(CLEAN)
@output_option()
@json_option
@format_option
@precision_option
@nonroot_option
def clean(output, as_json, fmt, precision, nonroot_positions, **params):
    """Clean a recording: the selected filters, always in the same order.

    Despike (--despike: frames where a joint jumps away and back, found by a robust
    z-score of its steps, replaced by slerp), smooth (--smooth butterworth:HZ,
    savgol:WINDOW or one-euro:MINCUTOFF,BETA: rotations in log-quaternion space
    relative to a moving reference, so nothing flips; positions separately), foot-skate
    clean-up (--fix-feet: each plant held at one place by root and leg IK, Kovar et al.
    2002), the floor (--floor auto|HEIGHT: planted feet on the floor, nothing below it),
    root motion (--root-motion extract|in-place|ground|apply), a loop (--loop
    auto|FIRST:END: the best loop window, its seam blended) and key reduction last
    (--reduce TOL_DEG: the fewest keys within the tolerance, written at the original
    rate). The order does not depend on the order of the options. Each filter is also
    its own command (mocapcli despike, smooth, fix-feet, floor, root-motion, loop,
    reduce) and pipeline step. Prints what each filter did (on stderr; --json prints
    the report on stdout).

    \b
    Example:
      mocapcli clean walk.bvh -o clean.bvh --despike --smooth butterworth:6
      mocapcli clean walk.bvh -o clean.bvh --smooth one-euro:1,0.5 --floor 0
      mocapcli clean walk.bvh -o clean.bvh --smooth savgol:31 --floor auto --json
      mocapcli clean walk.bvh -o game.bvh --fix-feet --root-motion extract --loop auto
    """
    if as_json and output == "-":
        raise click.UsageError("--json prints on stdout; write the motion to a file with -o")
    kwargs = collect_kwargs(CLEAN, params, nonroot_positions=nonroot_positions)
    try:
        result = run_operation(CLEAN, kwargs)
    except MocapError as err:
        raise with_option(err, CLEAN) from None
    assert result.motion is not None, "clean produces a motion"
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions)
    if as_json:
        echo_json({"input": params["motion"], "output": output, **result.report})
        return
    _print_report(result.report, output)


def _print_report(report: dict, output: str) -> None:
    err = lambda s: click.echo(s, err=True)  # noqa: E731
    if not report["order"]:
        options = ", ".join(CLEAN.param(stage.key).option  # type: ignore[union-attr]
                            for stage in STAGES)
        err(f"clean: no filter selected ({options}): the motion is unchanged -> {output}")
        return
    err(f"clean: {', '.join(report['order'])} -> {output}")
    for r in report["filters"]:
        name = r["filter"]
        if name == "despike":
            err(f"  despike: {len(r['spikes'])} spike{'s' if len(r['spikes']) != 1 else ''}, "
                f"{r['frames_replaced']} frames replaced")
        elif name == "smooth":
            err(f"  smooth: {r['filter_spec']}")
        elif name == "floor":
            err(f"  floor: at {r['floor_m']:.4g} m (moved {r['shift_m']:+.4g} m); "
                f"{r['frames_below']} frames were below it, lifted up to "
                f"{r['max_lift_m']:.3g} m")
        elif name == "fix-feet":
            drift = r["drift_m"]
            err(f"  fix-feet: {r['plants_held']} plants held, largest drift "
                f"{drift['before'] * 100:.3g} -> {drift['after'] * 100:.3g} cm")
        elif name == "root-motion":
            err(f"  root-motion: {r['mode']}")
        elif name == "loop":
            err(f"  loop: frames {r['first']}:{r['end']} ({r['frames']} frames)")
        elif name == "reduce":
            err(f"  reduce: {r['keys']} keys of {r['channel_frames']} "
                f"(max error {r['max_rotation_error_deg']:.3g} deg)")
        else:
            err(f"  {name}")


COMMANDS = (clean, *(_naming_options(command_for(operation(name)), operation(name))
                     for name in FILTER_COMMANDS))
