"""``warp``: motion warping to keyframe constraints, and time warps."""

from __future__ import annotations

import click

from mocapcli.cli.common import (
    echo_json,
    format_option,
    input_argument,
    json_option,
    load_motion,
    nonroot_option,
    output_option,
    precision_option,
    save_motion,
)
from mocapcli.errors import SpecError
from mocapcli.ops.warp import DEFAULT_CHAIN, DEFAULT_EASE, add_keys, parse_time_keys
from mocapcli.ops.warp import warp as warp_motion
from mocapcli.pipeline.spec import load_yaml_lines

_KEY_HELP = (
    "A keyframe constraint (repeatable): JOINT@WHEN:KIND=X,Y,Z, WHEN a frame (100) or "
    "seconds (1.5s), KIND world (where the joint should be, world coordinates, solved by "
    "IK), move (world offset from where it is, solved by IK), rot (local rotation offset, "
    "intrinsic XYZ degrees) or pos (local translation; _ leaves a component free). "
    f"Optional :ease=SECONDS and, for world/move, :chain=N (joints above it IK may turn, "
    f"default {DEFAULT_CHAIN}) or :chain=ANCESTOR.")


def _read_keys_file(path: str):
    """The parsed keys file and the line of each key (and of time_keys) for messages."""
    doc, lines = load_yaml_lines(path)
    base = ".keys" if isinstance(doc, dict) else ""
    key_lines = []
    while f"{base}[{len(key_lines)}]" in lines:
        key_lines.append(lines[f"{base}[{len(key_lines)}]"])
    return doc, key_lines, lines.get(".time_keys")


@click.command()
@input_argument()
@output_option()
@click.option("--key", "key_texts", multiple=True, metavar="JOINT@WHEN:KIND=X,Y,Z",
              help=_KEY_HELP)
@click.option("--keys", "keys_file", type=click.Path(dir_okay=False),
              help="YAML file of keys: {ease: SECONDS, hold: BOOL, time_keys: [[OUT_T, SRC_T], "
                   "...], keys: [{frame: F | time: S, joint: NAME, world_position | "
                   "world_offset | rotate_deg | position: [x, y, z], ease: S, chain: N}, "
                   "...]}. --key keys are added "
                   "to its keys; options override its settings.")
@click.option("--ease", type=click.FloatRange(min=0, min_open=True), default=None,
              help=f"Seconds over which each key fades in and out: frames farther than this "
                   f"from every key stay exactly as they were [default: the keys file's, "
                   f"else {DEFAULT_EASE}].")
@click.option("--hold", is_flag=True, default=False,
              help="Keep each channel's offset constant before its first and after its last "
                   "key instead of easing it to zero.")
@click.option("--time", "time_keys", metavar="OUT_T:SRC_T,...",
              help="Time warp, applied before the keys: output time -> source time in "
                   "seconds, strictly increasing (monotone PCHIP between keys; the map starts "
                   "at 0:0 unless the first key's OUT_T is 0). The output ends at the last "
                   "OUT_T.")
@json_option
@format_option
@precision_option
@nonroot_option
def warp(input, output, key_texts, keys_file, ease, hold, time_keys, as_json, fmt, precision,
         nonroot_positions):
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
    if hold and ease is not None:
        raise click.UsageError("--ease and --hold exclude each other")
    doc, key_lines, time_line = (None, [], None)
    if keys_file is not None:
        doc, key_lines, time_line = _read_keys_file(keys_file)
        if doc is None:
            doc = []
    try:
        keys = add_keys(doc, list(key_texts))
    except SpecError as err:
        raise err.located(keys_file) from None
    if time_keys is not None:
        time_keys = parse_time_keys(time_keys, where="--time")
    motion = load_motion(input, nonroot_positions, min_frames=1)
    try:
        result = warp_motion(motion, keys, time_keys=time_keys, ease=ease,
                             hold=True if hold else None)
    except SpecError as err:
        index = getattr(err, "key_index", None)
        if keys_file is not None and index is not None and index < len(key_lines):
            raise err.located(keys_file, key_lines[index]) from None
        if keys_file is not None and index is None and time_keys is None \
                and err.message.startswith("time_keys"):
            raise err.located(keys_file, time_line) from None
        if keys_file is not None and index is None and not err.message.startswith("--"):
            raise err.located(keys_file) from None
        raise
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions)
    report = result.report()
    if as_json:
        echo_json({"input": input, "output": output, **report})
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
