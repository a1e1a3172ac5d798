"""``convert``: change format, frame range, frame rate, scale, rotation order."""

from __future__ import annotations

import click

from mocapcli.cli.common import (
    format_option,
    nonroot_option,
    output_option,
    precision_option,
    save_motion,
)
from mocapcli.cli.options import collect_kwargs, operation_options, run_operation
from mocapcli.ops.registry import operation

CONVERT = operation("convert")


@click.command()
@operation_options(CONVERT)
@output_option()
@click.option("--positions", is_flag=True,
              help="Write world joint positions (file units) instead of channels (csv/json/npz).")
@format_option
@precision_option
@nonroot_option
def convert(output, positions, fmt, precision, nonroot_positions, **params):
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
    kwargs = collect_kwargs(CONVERT, params, nonroot_positions=nonroot_positions, min_frames=0)
    result = run_operation(CONVERT, kwargs)
    assert result.motion is not None, "CONVERT produces a motion"
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions, positions=positions)


COMMANDS = (convert,)
