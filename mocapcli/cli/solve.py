"""``solve``: marker or joint positions to a skeleton motion."""

from __future__ import annotations

import click

from mocapcli.cli.common import (
    echo_json,
    format_option,
    json_option,
    output_option,
    precision_option,
    save_motion,
)
from mocapcli.cli.options import collect_kwargs, operation_options, run_operation
from mocapcli.io.files import check_path
from mocapcli.io.positions import read_positions
from mocapcli.ops.registry import operation

SOLVE = operation("solve")


@click.command()
@click.argument("positions_file", metavar="POSITIONS", type=click.Path(dir_okay=False))
@operation_options(SOLVE)
@output_option()
@json_option
@format_option
@precision_option
def solve(positions_file, output, as_json, fmt, precision, **params):
    """Solve a skeleton motion from marker or joint positions.

    POSITIONS is an .npy array or the 'positions' of an .npz, shaped (frames, joints, 3)
    in the order of --skeleton's joints with End Sites (what convert --positions
    writes); a CSV with NAME_x, NAME_y, NAME_z columns; a TRC file; a C3D file (needs
    pip install 'mocapcli[c3d]'); or YAML. Bone lengths are fitted (median over
    frames) unless --skeleton gives them; missing frames are filled and reported.
    Prints the fit (on stderr; --json prints the report on stdout).

    \b
    Example:
      mocapcli convert walk.bvh -o joints.npz --positions
      mocapcli solve joints.npz -o back.bvh --skeleton walk.bvh
      mocapcli solve smpl_joints.npy -o out.bvh --map smpl22 --units m --frame-time 0.05
      mocapcli solve trial.c3d -o out.bvh --map markers.yaml
    """
    if as_json and output == "-":
        raise click.UsageError("--json prints on stdout; write the motion to a file with -o")
    check_path(positions_file)
    markers = read_positions(positions_file, frame_time=params.get("frame_time"))
    kwargs = collect_kwargs(SOLVE, params)
    kwargs["positions"] = markers
    result = run_operation(SOLVE, kwargs)
    assert result.motion is not None, "SOLVE produces a motion"
    save_motion(result.motion, output, fmt=fmt, precision=precision)
    report = result.report
    if as_json:
        echo_json({"input": positions_file, "output": output, **report})
        return
    _print_report(report)


def _print_report(report: dict) -> None:
    err = lambda s: click.echo(s, err=True)  # noqa: E731
    res = report["residual"]
    units = report["units"]
    unit = "cm" if units["output_metres_per_unit"] == 0.01 else "units"
    err(f"solve: {report['frames']} frames, {report['observed_joints']} of "
        f"{report['joints']} joints observed ({report['map']} map, {report['skeleton']} "
        f"skeleton); joint-position residual RMS {res['rms']:.3g} {unit}, max "
        f"{res['max']:.3g} {unit}")
    spread = report.get("bone_spread")
    if spread:
        err(f"bone lengths: median over frames; spread (IQR / length) median "
            f"{spread['median_relative']:.3g}, max {spread['max_relative']:.3g}")
    gaps = report["gaps"]
    if gaps["frames_filled"]:
        joints = ", ".join(f"{k} {v['frames']}" for k, v in gaps["joints"].items())
        err(f"gaps filled: {gaps['frames_filled']} joint-frames ({joints})")
COMMANDS = (solve,)
