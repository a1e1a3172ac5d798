"""``convert``: change format, frame range, frame rate, scale, rotation order."""

from __future__ import annotations

import click

from mocapcli.cli.common import (
    format_option,
    input_argument,
    load_motion,
    nonroot_option,
    output_option,
    precision_option,
    save_motion,
)
from mocapcli.ops.transform import convert as convert_motion


@click.command()
@input_argument()
@output_option()
@click.option("--trim", metavar="START:END",
              help="Keep frames START..END-1 (either side optional; negative counts from the end).")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True),
              help="Resample to this frame rate (slerp between frames).")
@click.option("--scale", "scale_factor", type=click.FloatRange(min=0, min_open=True),
              help="Multiply all lengths by this factor (e.g. 0.01 for cm -> m).")
@click.option("--mirror", "mirror_axis", type=click.Choice(["x", "y", "z"]),
              help="Mirror across the plane normal to this axis and swap left/right joints.")
@click.option("--rotation-order", "order",
              type=click.Choice(["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"], case_sensitive=False),
              help="Re-express every joint's rotation channels in this intrinsic order.")
@click.option("--positions", is_flag=True,
              help="Write world joint positions (file units) instead of channels (csv/json/npz).")
@format_option
@precision_option
@nonroot_option
def convert(input, output, trim, fps, scale_factor, mirror_axis, order, positions, fmt,
            precision, nonroot_positions):
    """Convert a BVH file to BVH, NPZ, CSV or JSON, optionally editing it.

    Edits apply in this order: --trim, --fps, --scale, --mirror, --rotation-order.
    BVH output keeps the input's joints, channel layout, End Sites and frame time.
    CSV/JSON hold BVH channel values (degrees) unless --positions is given; NPZ holds
    local quaternions (w first) and translations.

    \b
    Example:
      mocapcli convert walk.bvh -o walk.npz
      mocapcli convert walk.bvh -o part.bvh --trim 100:400 --fps 30
    """
    motion = load_motion(input, nonroot_positions)
    motion = convert_motion(motion, trim=trim, fps=fps, scale_factor=scale_factor,
                            mirror_axis=mirror_axis, order=order.upper() if order else None)
    save_motion(motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions, positions=positions)


COMMANDS = (convert,)
