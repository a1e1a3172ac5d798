"""``blend``: weighted blends, blends to a target, transitions."""

from __future__ import annotations

import click

from mocapcli.cli.common import (
    echo_json,
    format_option,
    json_option,
    load_motion,
    nonroot_option,
    output_option,
    precision_option,
    save_motion,
)
from mocapcli.ops.blend import ALIGNS, METHODS
from mocapcli.ops.blend import blend as blend_motions
from mocapcli.ops.curves import CURVES


def _floats(ctx, param, value, count: int | None = None):
    if value is None:
        return None
    try:
        out = [float(v) for v in value.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise click.BadParameter(f"expected comma-separated numbers, got {value!r}") from None
    if count is not None and len(out) != count:
        raise click.BadParameter(f"expected {count} numbers X,Y,Z, got {value!r}")
    if not out:
        raise click.BadParameter("expected at least one number")
    return out


@click.command()
@click.argument("inputs", nargs=-1, required=True, type=click.Path(dir_okay=False))
@output_option()
@click.option("--weight", type=float, default=None,
              help="Two clips: 0 gives the first, 1 the second (per-joint slerp; values "
                   "outside 0..1 extrapolate).")
@click.option("--weights", metavar="W1,W2,...", callback=_floats, default=None,
              help="One non-negative weight per clip, normalized to sum 1 (Markley average "
                   "for more than two).")
@click.option("--align", type=click.Choice(ALIGNS), default="length", show_default=True,
              help="Put clips of different lengths in correspondence by phase (length) or by "
                   "dynamic time warping against the first clip (dtw).")
@click.option("--target-joint", metavar="JOINT",
              help="Blend to a target: weights by inverse distance from each clip's JOINT "
                   "position at --at-frame to --target-pos (printed).")
@click.option("--target-pos", metavar="X,Y,Z",
              callback=lambda c, p, v: _floats(c, p, v, 3), default=None,
              help="The target, world coordinates in the files' units.")
@click.option("--at-frame", type=click.IntRange(min=0), default=None,
              help="Frame at which each clip's joint position is measured.")
@click.option("--power", type=click.FloatRange(min=0, min_open=True), default=1.0,
              show_default=True,
              help="Exponent of the inverse distance: w_i ~ 1/|p_i - target|^POWER.")
@click.option("--transition", is_flag=True,
              help="Join two clips: the first up to --at, then the second, moved to start "
                   "where the first is and facing the same way.")
@click.option("--at", type=click.IntRange(min=1), default=None,
              help="Frame of the first clip where the transition starts.")
@click.option("--frames", type=click.IntRange(min=1), default=None,
              help="Length of the transition in frames.")
@click.option("--curve", type=click.Choice(CURVES), default="quintic", show_default=True,
              help="Crossfade weight: smoothstep (C1) or quintic (C2).")
@click.option("--method", type=click.Choice(METHODS), default="crossfade", show_default=True,
              help="crossfade both clips over the window, or inertialize: switch at once "
                   "and decay the offset with a quintic (Bollo 2018).")
@click.option("--up", type=click.Choice(["auto", "y", "z"]), default="auto", show_default=True,
              help="Up axis of the files (the root is blended in the ground plane).")
@json_option
@format_option
@precision_option
@nonroot_option
def blend(inputs, output, weight, weights, align, target_joint, target_pos, at_frame, power,
          transition, at, frames, curve, method, up, as_json, fmt, precision, nonroot_positions):
    """Blend two or more clips of the same skeleton, or join two with a transition.

    Joint rotations are blended as quaternions (slerp for two clips, Markley's
    average for more); the root is blended in the heading frame (height, speed in the
    facing direction, turning rate), so two walks facing different ways give a walk.
    Clips of different lengths are blended at the same phase and the result lasts
    their weighted mean duration. Without --weight, --weights, a target or
    --transition the clips get equal weights. The weights used are printed on stderr
    (--json prints a report on stdout).

    \b
    Example:
      mocapcli blend walk.bvh walk_tired.bvh -o half.bvh --weight 0.5
      mocapcli blend walk.bvh walk_fast.bvh run.bvh -o mix.bvh --weights 1,1,2
      mocapcli blend a.bvh b.bvh c.bvh -o reach.bvh --target-joint RightHand \\
          --target-pos 30,140,25 --at-frame 40
      mocapcli blend walk.bvh run.bvh -o walk_run.bvh --transition --at 60 --frames 15
    """
    if as_json and output == "-":
        raise click.UsageError("--json prints on stdout; write the motion to a file with -o")
    motions = [load_motion(p, nonroot_positions) for p in inputs]
    result = blend_motions(motions, weight=weight, weights=weights, align=align,
                           target_joint=target_joint, target_pos=target_pos, at_frame=at_frame,
                           power=power, transition=transition, at=at, frames=frames,
                           curve=curve, method=method, up=up, names=list(inputs))
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions)
    report = result.report()
    if as_json:
        echo_json({"inputs": list(inputs), "output": output, **report})
        return
    err = lambda s: click.echo(s, err=True)  # noqa: E731
    if report["mode"] == "transition":
        how = (f"crossfade ({report['curve']})" if report["method"] == "crossfade"
               else "inertialized")
        err(f"transition at frame {report['at']} over {report['frames_blended']} frames, {how}: "
            f"{report['frames']} frames")
        return
    if report["mode"] == "target":
        tp = ", ".join(f"{v:g}" for v in report["target_pos"])
        err(f"IDW weights (power {report['power']:g}) from {report['target_joint']} at frame "
            f"{report['at_frame']} to ({tp}):")
        for name, w, d in zip(inputs, report["weights"], report["distances"], strict=True):
            err(f"  {w:.6f}  {name} (distance {d:.4g})")
        err(f"blend: {report['target_joint']} is {report['blend_distance']:.4g} units from the "
            f"target at frame {report['blend_frame']}")
    else:
        pairs = zip(inputs, report["weights"], strict=True)
        err("weights: " + ", ".join(f"{name} {w:.6g}" for name, w in pairs))
    err(f"blend: {report['frames']} frames, aligned by {report['align']}")


COMMANDS = (blend,)
