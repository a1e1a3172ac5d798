"""``warp``: motion warping to keyframe constraints, and time warps."""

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
from mocapcli.ops.registry import operation

WARP = operation("warp")


@click.command()
@operation_options(WARP)
@output_option()
@json_option
@format_option
@precision_option
@nonroot_option
def warp(output, as_json, fmt, precision, nonroot_positions, **params):
    """Warp a motion to keyframe constraints (Witkin & Popovic motion warping).

    Each key asks for a joint's world position, a local rotation offset, or a local
    translation at one frame. The offset each key needs is spread over time by a C2
    cubic spline (rotations in the exponential map, never Euler angles) and added to
    the motion, so its detail survives. With --ease (the default) every key is a
    local edit; keys on one channel whose windows overlap share one smooth curve.
    A --time warp is applied first, and keys then refer to output frames and times.
    Prints how closely every key was met (on stderr; --json prints the report on
    stdout).

    \b
    Example:
      mocapcli warp walk.bvh -o reach.bvh --key 'RightHand@60:world=-30,150,160'
      mocapcli warp walk.bvh -o lift.bvh --key 'LeftFoot@1.2s:move=0,15,0'
      mocapcli warp walk.bvh -o w.bvh --key 'LeftForeArm@40:rot=0,30,0' --ease 0.3
      mocapcli warp walk.bvh -o slow.bvh --time '2:1,4:3.5'
      mocapcli warp walk.bvh -o w.bvh --keys configs/keys/walk_edits.yaml
    """
    if as_json and output == "-":
        raise click.UsageError("--json prints on stdout; write the motion to a file with -o")
    if params["hold"] and params["ease"] is not None:
        raise click.UsageError("--ease and --hold exclude each other")
    kwargs = collect_kwargs(WARP, params, nonroot_positions=nonroot_positions)
    result = run_operation(WARP, kwargs)
    assert result.motion is not None, "WARP produces a motion"
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions)
    report = result.report
    if as_json:
        echo_json({"input": params["motion"], "output": output, **report})
        return
    _print_report(report)


def _print_report(report: dict) -> None:
    err = lambda s: click.echo(s, err=True)  # noqa: E731
    tw = report["time_warp"]
    if tw is not None:
        err(f"time warp: {tw['frames_in']} -> {tw['frames_out']} frames "
            f"({tw['duration_in_s']:.4g} s -> {tw['duration_out_s']:.4g} s)")
    keys = report["keys"]
    if not keys:
        if tw is None:
            err("warp: no keys and no time warp: the motion is unchanged")
        return
    mode = f"ease {report['ease_s']:g} s" if report["mode"] == "ease" else "hold"
    err(f"warp: {len(keys)} key{'s' if len(keys) != 1 else ''} ({mode}); worst miss "
        f"{report['max_position_error']:.3g} units, {report['max_rotation_error_rad']:.3g} rad")
    for k in keys:
        unit = "rad" if k["error_units"] == "rad" else "units"
        line = (f"  {k['key']}: {k['joint']} frame {k['frame']} {k['kind']}, "
                f"error {k['error']:.3g} {unit}")
        if "moved_by" in k:
            line += f" (moved by {k['moved_by']})"
        if "ik_chain" in k:
            line += f" (IK on {', '.join(k['ik_chain'])}, {k['ik_iterations']} iterations)"
        if "time_asked_s" in k:
            line += f" (time {k['time_asked_s']:g} s moved to the nearest frame)"
        err(line)


COMMANDS = (warp,)
