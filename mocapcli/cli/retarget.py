"""``retarget-ik`` and ``contacts``: moving motion between skeletons, foot contacts."""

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

RETARGET = operation("retarget-ik")
CONTACTS = operation("contacts")


@click.command("retarget-ik")
@operation_options(RETARGET)
@click.argument("extra", nargs=-1, metavar="[JOINT=FACTOR...]")
@output_option()
@json_option
@format_option
@precision_option
@nonroot_option
def retarget_ik(extra, output, as_json, fmt, precision, nonroot_positions, **params):
    """Retarget a motion to another skeleton (or other proportions), keeping foot plants.

    Joints are matched through humanoid roles (built-in maps for CMU, its 3dsMax and
    Daz variants, Bandai Namco, Mixamo, Reallusion CC3, LaFAN1/Geno and MocapBank
    rigs, then structural heuristics). World-space bone orientations are transferred
    relative to a canonical T-pose stance built for both rigs, so T- vs A-pose rests
    and odd local axes do not matter. The root path is scaled by the leg-length ratio.
    Detected heel and toe plants are held on the ground (IK, smooth blend in and out);
    --pin adds more constraints. The output has the TARGET's skeleton, channel layout
    and frame time (the input is resampled if needed).

    \b
    Example:
      mocapcli retarget-ik walk.bvh --to target_tall.bvh -o walk_tall.bvh
      mocapcli retarget-ik walk.bvh --to tall.bvh --map map.yaml --pin LeftHand:40-80 -o out.bvh
      mocapcli retarget-ik walk.bvh --scale-bones '*UpLeg=1.3' '*Leg=1.3' -o long_legs.bvh
    """
    if extra and not params["scale_bones"]:
        raise click.UsageError(f"unexpected argument {extra[0]!r} (JOINT=FACTOR pairs follow "
                               "--scale-bones)")
    # Several JOINT=FACTOR pairs may follow one --scale-bones.
    params["scale_bones"] = tuple(params["scale_bones"]) + tuple(extra)
    if params["to"] is None and not params["scale_bones"]:
        raise click.UsageError("give --to TARGET.bvh or --scale-bones JOINT=FACTOR")
    if params["to"] is not None and params["scale_bones"]:
        raise click.UsageError("--to and --scale-bones exclude each other")
    kwargs = collect_kwargs(RETARGET, params, nonroot_positions=nonroot_positions)
    result = run_operation(RETARGET, kwargs)
    input, to = params["motion"], params["to"]
    assert result.motion is not None, "RETARGET produces a motion"
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions)
    rep = result.report
    if as_json:
        echo_json({"input": input, "target": to, "output": output, **rep})
        return
    click.echo(f"{input} -> {output}: {rep['frames']} frames at {rep['frame_time']!r} s"
               + (" (resampled)" if rep["resampled"] else ""), err=True)
    click.echo(f"rigs: {rep['rigs']['source']} -> {rep['rigs']['target']}, "
               f"{rep['mapped_joints']} joints mapped, scale {rep['scale']:.6g}", err=True)
    if rep["unmapped_target"]:
        click.echo(f"target joints not driven: {', '.join(rep['unmapped_target'][:12])}"
                   + (" ..." if len(rep['unmapped_target']) > 12 else ""), err=True)
    if "plant_error_m" in rep:
        sk8 = rep["foot_skating_m_s"]
        click.echo(f"contacts: {rep['contacts'].get('phases', 0)} phases; plant error max "
                   f"{rep['plant_error_m']['max'] * 1000:.3g} mm; planted-foot speed median/max "
                   f"{sk8['output']['median'] * 100:.3g}/{sk8['output']['max'] * 100:.3g} cm/s "
                   f"(source {sk8['source']['median'] * 100:.3g}/"
                   f"{sk8['source']['max'] * 100:.3g})", err=True)


@click.command("contacts")
@operation_options(CONTACTS)
@json_option
@nonroot_option
def contacts(as_json, nonroot_positions, **params):
    """List foot contact phases: which heel or toe is planted, when, and where.

    A point is planted while it is low (above its own planted level by less than
    --height metres) and slow (--speed m/s), with hysteresis; short contacts are
    dropped and short gaps closed. Positions are in the file's units.

    \b
    Example:
      mocapcli contacts walk.bvh
      mocapcli contacts run.bvh --speed 0.3 --json | jq '.phases[] | .start'
    """
    kwargs = collect_kwargs(CONTACTS, params, nonroot_positions=nonroot_positions)
    found = run_operation(CONTACTS, kwargs).raw
    input = params["motion"]
    rep = found.report()
    if as_json:
        echo_json({"file": input, **rep})
        return
    u = found.units
    click.echo(f"{input}: {rep['frames']} frames, {u.describe()}")
    for name, p in rep["points"].items():
        click.echo(f"  {name} ({p['side'] or '?'} {p['role']}): {p['phases']} phases, planted "
                   f"{100 * p['planted_fraction']:.0f}% of frames")
    if not rep["phases"]:
        click.echo("no contacts found")
        return
    click.echo(f"{'joint':24s} {'start':>6s} {'end':>6s} {'secs':>7s}  position "
               f"({u.unit})  drift (cm)")
    for ph in rep["phases"]:
        pos = " ".join(f"{x:9.4g}" for x in ph["position"])
        click.echo(f"{ph['joint']:24s} {ph['start']:6d} {ph['end']:6d} {ph['duration_s']:7.3f}  "
                   f"{pos}  {100 * ph['drift_m']:.2f}")


COMMANDS = (retarget_ik, contacts)

__all__ = ["retarget_ik", "contacts", "COMMANDS"]
