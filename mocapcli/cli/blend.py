"""``blend``: weighted blends, blends to a target, transitions."""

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

BLEND = operation("blend")


@click.command()
@operation_options(BLEND)
@output_option()
@json_option
@format_option
@precision_option
@nonroot_option
def blend(output, as_json, fmt, precision, nonroot_positions, **params):
    """Blend two or more clips of the same skeleton, or join two with a transition.

    Joint rotations are blended as quaternions (slerp for two clips, Markley's
    average for more); the root is blended in the heading frame (height, speed in the
    facing direction, turning rate), so two walks facing different ways give a walk.
    Clips of different lengths are blended at the same phase and the result lasts
    their weighted mean duration. Without --weight, --weights, a target or
    --transition the clips get equal weights. The weights used are printed on stderr
    (--json prints a report on stdout). A transition enters the second clip at its
    frame that best matches the first at --at (Kovar's point-cloud distance, among
    frames with the same feet on the ground; --b-start FRAME chooses it) and holds
    the feet planted through the window with leg IK.

    \b
    Example:
      mocapcli blend walk.bvh walk_tired.bvh -o half.bvh --weight 0.5
      mocapcli blend walk.bvh walk_fast.bvh run.bvh -o mix.bvh --weights 1,1,2
      mocapcli blend a.bvh b.bvh c.bvh -o reach.bvh --target-joint RightHand \\
          --target-pos 30,140,25 --at-frame 40
      mocapcli blend walk.bvh run.bvh -o walk_run.bvh --transition --at 60 --frames 15
      mocapcli blend walk.bvh run.bvh -o walk_run.bvh --transition --at 60 --frames 15 \\
          --b-start 0
    """
    if as_json and output == "-":
        raise click.UsageError("--json prints on stdout; write the motion to a file with -o")
    inputs = params["motions"]
    kwargs = collect_kwargs(BLEND, params, nonroot_positions=nonroot_positions, min_frames=0)
    result = run_operation(BLEND, {**kwargs, "names": list(inputs)})
    assert result.motion is not None, "BLEND produces a motion"
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions)
    report = result.report
    if as_json:
        echo_json({"inputs": list(inputs), "output": output, **report})
        return
    err = lambda s: click.echo(s, err=True)  # noqa: E731
    if report["mode"] == "transition":
        how = (f"crossfade ({report['curve']})" if report["method"] == "crossfade"
               else "inertialized")
        err(f"transition at frame {report['at']} over {report['frames_blended']} frames, {how}: "
            f"{report['frames']} frames")
        chosen = "best match" if report["b_start_chosen"] else "given"
        dist = report["match_distance_m"]
        far = (f", point-cloud distance {dist * 100:.1f} cm over "
               f"{report['match_window_frames']} frames" if dist is not None else "")
        err(f"entry: frame {report['b_start']} of {inputs[1]} ({chosen}{far})")
        if report["plants_held"]:
            lo, hi = report["feet_held_frames"]
            err(f"feet: {report['plants_held']} plants held on frames {lo}..{hi - 1} "
                f"(largest plant error {report['plant_error_m'] * 1000:.1f} mm)")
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
