"""``retarget-ik`` and ``contacts``: moving motion between skeletons, foot contacts."""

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
    progress,
    save_motion,
    units_options,
)
from mocapcli.errors import SpecError
from mocapcli.ops import contacts as contacts_ops
from mocapcli.ops.retarget import DEFAULT_BLEND, parse_scale_bones
from mocapcli.ops.retarget import retarget as retarget_motion
from mocapcli.pipeline.spec import load_yaml_lines

_MATCH_MODES = ("auto", "heuristic", "names")


def _load_map(path: str) -> dict:
    """A YAML joint map ``{source joint: target joint or null}``."""
    data, _ = load_yaml_lines(path)
    if isinstance(data, dict) and set(data) == {"map"}:
        data = data["map"]
    if not isinstance(data, dict) or not data:
        raise SpecError("a joint map must be a mapping of source joint names to target "
                        "joint names (or null)", path=path)
    for k, v in data.items():
        if not isinstance(k, str) or not (v is None or isinstance(v, str)):
            raise SpecError(f"joint map entry {k!r}: {v!r} must map a joint name to a joint "
                            "name or null", path=path)
    return data


def _contact_thresholds(f):
    f = click.option("--min-duration", type=click.FloatRange(min=0),
                     default=contacts_ops.DEFAULT_MIN_DURATION, show_default=True,
                     help="Shortest contact kept, seconds.")(f)
    f = click.option("--speed", type=click.FloatRange(min=0), default=contacts_ops.DEFAULT_SPEED,
                     show_default=True, help="A point slower than this (m/s) may be planted.")(f)
    f = click.option("--height", type=click.FloatRange(min=0),
                     default=contacts_ops.DEFAULT_HEIGHT, show_default=True,
                     help="A point lower than this (metres above its planted level) may be "
                          "planted.")(f)
    return f


@click.command("retarget-ik")
@input_argument()
@click.argument("extra", nargs=-1, metavar="[JOINT=FACTOR...]")
@click.option("--to", "to", type=click.Path(dir_okay=False),
              help="Target BVH: its skeleton, channel layout and frame time are used.")
@output_option()
@click.option("--map", "map_", default="auto", show_default=True,
              metavar="auto|heuristic|names|MAP.yaml",
              help="Joint correspondence: built-in rig maps plus structure (auto), structure "
                   "only (heuristic), identical names (names), or a YAML file mapping source "
                   "joints to target joints.")
@click.option("--pin", "pins", multiple=True, metavar="JOINT[:START-END]",
              help="Hold a target joint at one point over output frames START-END "
                   "(inclusive; default all). Repeatable.")
@click.option("--no-contacts", is_flag=True,
              help="Pure rotation transfer and root scaling: no foot plants, no IK.")
@click.option("--scale-bones", "scale_bones", multiple=True, metavar="JOINT=FACTOR",
              help="Retarget to the input's own skeleton with these bones scaled (the bones "
                   "below JOINT; shell wildcards allowed). Several pairs may follow.")
@_contact_thresholds
@click.option("--blend", type=click.FloatRange(min=0), default=DEFAULT_BLEND,
              show_default=True, help="Seconds over which plants and pins blend in and out.")
@click.option("--tolerance", type=click.FloatRange(min=0, min_open=True), default=1e-4,
              show_default=True, help="IK position tolerance, metres.")
@click.option("--iterations", "max_iterations", type=click.IntRange(min=1), default=30,
              show_default=True, help="IK iteration cap per frame.")
@units_options
@click.option("--target-units", default="auto", show_default=True,
              help="Length unit of the target file (as --units).")
@click.option("--target-up", type=click.Choice(["auto", "y", "z"]), default="auto",
              show_default=True, help="Up axis of the target file.")
@json_option
@format_option
@precision_option
@nonroot_option
def retarget_ik(input, extra, to, output, map_, pins, no_contacts, scale_bones, height, speed,
                min_duration, blend, tolerance, max_iterations, units, up, target_units,
                target_up, as_json, fmt, precision, nonroot_positions):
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
    if extra and not scale_bones:
        raise click.UsageError(f"unexpected argument {extra[0]!r} (JOINT=FACTOR pairs follow "
                               "--scale-bones)")
    factors = parse_scale_bones(list(scale_bones) + list(extra)) if scale_bones else None
    if to is None and not factors:
        raise click.UsageError("give --to TARGET.bvh or --scale-bones JOINT=FACTOR")
    if to is not None and factors:
        raise click.UsageError("--to and --scale-bones exclude each other")
    if map_ in _MATCH_MODES:
        joint_map, match = None, map_
    else:
        joint_map, match = _load_map(map_), "auto"
    motion = load_motion(input, nonroot_positions, min_frames=1)
    target = load_motion(to, nonroot_positions, min_frames=1) if to is not None else None
    with progress("retarget-ik") as bar:
        result = retarget_motion(
            motion, target, joint_map=joint_map, match=match, scale_bones=factors,
            contacts=not no_contacts, pins=pins, units=units, up=up,
            target_units=target_units, target_up=target_up, height=height, speed=speed,
            min_duration=min_duration, blend=blend, tolerance=tolerance,
            max_iterations=max_iterations, progress=bar)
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
@input_argument()
@json_option
@_contact_thresholds
@click.option("--hysteresis", type=click.FloatRange(min=1), default=contacts_ops.DEFAULT_HYSTERESIS,
              show_default=True, help="Exit thresholds are this multiple of the entry ones.")
@click.option("--min-gap", type=click.FloatRange(min=0), default=contacts_ops.DEFAULT_MIN_GAP,
              show_default=True, help="Gaps between contacts shorter than this (s) are closed.")
@click.option("--joints", default=None, metavar="A,B,...",
              help="Contact joints to test (default: heel and toe of each foot found by name).")
@units_options
@nonroot_option
def contacts(input, as_json, height, speed, min_duration, hysteresis, min_gap, joints, units,
             up, nonroot_positions):
    """List foot contact phases: which heel or toe is planted, when, and where.

    A point is planted while it is low (above its own planted level by less than
    --height metres) and slow (--speed m/s), with hysteresis; short contacts are
    dropped and short gaps closed. Positions are in the file's units.

    \b
    Example:
      mocapcli contacts walk.bvh
      mocapcli contacts run.bvh --speed 0.3 --json | jq '.phases[] | .start'
    """
    motion = load_motion(input, nonroot_positions, min_frames=1)
    names = [j.strip() for j in joints.split(",") if j.strip()] if joints else None
    found = contacts_ops.detect(motion, joints=names, units=units, up=up, height=height,
                                speed=speed, hysteresis=hysteresis, min_duration=min_duration,
                                min_gap=min_gap)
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
