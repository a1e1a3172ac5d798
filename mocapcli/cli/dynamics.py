"""``dynamics``: inverse dynamics of a clip, with its report and per-frame table."""

from __future__ import annotations

import json

import click

from mocapcli.cli.common import check_outputs, echo_json, json_option, to_jsonable
from mocapcli.cli.options import collect_kwargs, operation_options, run_operation
from mocapcli.io.export import table_csv
from mocapcli.io.files import write_text
from mocapcli.ops.registry import operation

DYNAMICS = operation("dynamics")


@click.command("dynamics")
@operation_options(DYNAMICS)
@click.option("--report", "report_path", type=click.Path(dir_okay=False),
              help="Also write the JSON report to this file.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False),
              help="Write one row per frame to this CSV file: frame, time_s, grf_x/y/z_N "
                   "(the file's world axes), cop_x/y/z_m, tau_<joint>_<x|y|z>_Nm (each "
                   "joint's own frame), then linear and angular momentum and the total "
                   "joint power.")
@json_option
def dynamics(report_path, csv_path, as_json, **params):
    """Inverse dynamics (recursive Newton-Euler) of IN: joint torques, ground reaction and
    centre of pressure (split over the feet in contact), momenta, joint power, the
    mechanical work and the dimensionless cost of transport (work / (m g distance)).

    Trajectories are smoothed by a least-squares cubic B-spline (--smoothing, its knot
    spacing) before differentiating; angular rates come from quaternion derivatives.
    Torques are in each joint's own (child) frame; forces in the file's world axes.
    The cost of transport is the joints' positive work over the body weight times the
    centre of mass's horizontal path (none under 0.5 m). Trim a leading T-pose first:
    its jump to the motion is a huge acceleration. See docs/dynamics.md.

    \b
    Example:
      mocapcli dynamics walk.bvh
      mocapcli dynamics walk.bvh --mass 75 --report walk.json --csv walk_torques.csv
    """
    check_outputs(report_path, csv_path)
    kwargs = collect_kwargs(DYNAMICS, params, min_frames=4)
    result = run_operation(DYNAMICS, kwargs, label="inverse dynamics")
    report = {"input": params["motion"], **result.report}
    text = None
    if csv_path is not None:
        header, rows = result.raw.table()
        text = table_csv(header, rows)
    if report_path is not None:
        write_text(report_path, json.dumps(to_jsonable(report), indent=2) + "\n")
    if text is not None:
        write_text(csv_path, text)
    if as_json:
        echo_json(report)
        return
    cot = report["cost_of_transport"]
    newton = report["newton"]
    click.echo(f"{params['motion']}: {report['frames']} frames, {report['mass_kg']:g} kg, "
               f"distance {report['distance_m']:.3f} m")
    click.echo(f"  work {report['work_J']:.1f} J positive, {report['negative_work_J']:.1f} J "
               f"negative; cost of transport "
               f"{'n/a (too short a distance)' if cot is None else f'{cot:.3f}'}")
    support = report["support"]
    click.echo(f"  support: {support['single_frames']} single, {support['double_frames']} "
               f"double, {support['flight_frames']} flight frames; peak vertical GRF "
               f"{report['grf']['peak_up_bw']:.2f} body weights")
    flight = newton["flight_residual_force_rms_bw"]
    click.echo(f"  Newton: GRF - m(a_COM - g) RMS {newton['grf_minus_m_a_com_g_rms_bw']:.4f} "
               f"body weights" + ("" if flight is None else
                                  f"; flight residual RMS {flight:.3f} body weights"))


COMMANDS = (dynamics,)
