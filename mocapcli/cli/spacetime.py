"""``spacetime-edit``: physically based motion transformation (Popovic & Witkin 1999)."""

from __future__ import annotations

import json
import time

import click

from mocapcli.cli.common import (
    check_outputs,
    echo_json,
    format_option,
    json_option,
    nonroot_option,
    precision_option,
    save_motion,
    to_jsonable,
)
from mocapcli.cli.options import collect_kwargs, operation_options, run_operation
from mocapcli.core.units import UP_AXES
from mocapcli.errors import CheckFailed, MocapError, SpecError
from mocapcli.io.files import write_text
from mocapcli.io.yamlfile import line_of, load_yaml_lines
from mocapcli.ops.registry import operation
from mocapcli.ops.spacetime import EditSpec, list_contacts, parse_edit

SPACETIME = operation("spacetime-edit")
#: The edit parameter, which the command takes as a file (--edit) rather than inline.
_EDIT = SPACETIME.param("edit")
assert _EDIT is not None, "spacetime-edit declares an edit parameter"


def _read_edit(path: str | None) -> tuple[EditSpec, dict[str, int]]:
    """The edit file parsed, and the line of every key path in it (for errors found
    while solving)."""
    if path is None:
        return parse_edit(None), {}
    data, lines = load_yaml_lines(path)
    try:
        return parse_edit(data), lines
    except SpecError as err:
        raise err.located(path, line_of(lines, err.key)) from None


def _located(err: SpecError, path: str | None, lines: dict[str, int]) -> MocapError:
    """An error the solver found in the edit, at the edit file's line of its key (still
    a SpecError: ``located`` keeps the class, though it is declared to return MocapError)."""
    return err if path is None else err.located(path, line_of(lines, err.key))


def _print_contacts(info: dict) -> None:
    u = info["units"]
    click.echo(f"units {u['unit']} ({u['metres_per_unit']:g} m/unit, {u['unit_source']}), "
               f"up {u['up'].upper()} ({u['up_source']}); {info['frames']} frames at "
               f"{1 / info['frame_time']:.6g} fps; floor at {info['floor_m']:.3f} m")
    click.echo("footprints (edit: footprints[].index):")
    for fp in info["footprints"]:
        pos = ", ".join(f"{v:.3f}" for v in fp["position_m"])
        click.echo(f"  {fp['index']:3d}  {fp['foot']:<12} frames {fp['start_frame']}-"
                   f"{fp['end_frame']} ({fp['start_s']:.3f}-{fp['end_s']:.3f} s)  at [{pos}] m")
    click.echo("phases (edit: phases[].index):")
    for p in info["phases"]:
        prints = ", ".join(str(k) for k in p["footprints"]) or "-"
        click.echo(f"  {p['index']:3d}  {p['support']:<7} {p['start_s']:.3f}-{p['end_s']:.3f} s "
                   f"({p['duration_s']:.3f} s)  footprints {prints}")


def _print_summary(report: dict, seconds: float) -> None:
    err = lambda s: click.echo(s, err=True)  # noqa: E731
    u = report["units"]
    g = report["gravity_m_s2"]
    c = report["contacts"]
    err(f"units {u['unit']} ({u['unit_source']}), up {u['up'].upper()} ({u['up_source']}); "
        f"mass {report['mass_model']['total_mass_kg']:g} kg; {len(c['footprints'])} "
        f"footprints, {c['flights']} flights")
    f = report["fit"]
    err(f"fit: COM rms {f['com_rms_m'] * 1000:.3g} mm, max {f['com_max_m'] * 1000:.3g} mm "
        f"(frame {f['com_max_frame']}); peak ground force {f['max_vertical_force_N']:.0f} N")
    for fl in f["flights"]:
        if "input_acceleration_m_s2" in fl:
            acc = fl["input_acceleration_m_s2"][UP_AXES[u["up"]]]
            err(f"  input flight {fl['phase']}: vertical acceleration {acc:.3f} m/s^2 "
                f"({fl['input_vertical_error'] * 100:+.2f}% vs {g['input']:g})")
    o = report["output"]
    t = report["edit"]["timing"]
    err(f"edit: gravity {g['input']:g} -> {g['output']:g} m/s^2; duration "
        f"{t['input_boundaries_s'][-1]:.3f} s -> {t['output_boundaries_s'][-1]:.3f} s, "
        f"{o['frames']} frames")
    for fl in o["flights"]:
        if "acceleration_m_s2" in fl:
            acc = fl["acceleration_m_s2"][UP_AXES[u["up"]]]
            err(f"  flight {fl['phase']}: {fl['duration_s']:.3f} s, vertical acceleration "
                f"{acc:.4f} m/s^2 ({fl['vertical_error'] * 100:+.3f}%), COM apex "
                f"{fl['apex_height_m']:.3f} m above the floor")
    moved = [fp for fp in o["footprints"] if fp["moved_m"] > 1e-6]
    for fp in moved[:6]:
        err(f"  footprint {fp['index']} ({fp['foot']}) moved {fp['moved_m']:.3f} m, landed "
            f"within {fp.get('error_m', 0.0) * 1000:.3g} mm")
    if len(moved) > 6:
        worst = max(fp.get("error_m", 0.0) for fp in moved)
        err(f"  ... and {len(moved) - 6} more footprints moved, all landed within "
            f"{worst * 1000:.3g} mm")
    for ob in o["obstacles"]:
        err(f"  obstacle: {ob['handle']} at least {ob['lowest_m']:.3f} m high around "
            f"{ob['input_time_s']:g} s (input clock), asked {ob['min_height_m']:g} m: "
            f"{'cleared' if ob['cleared'] else 'NOT cleared'}")
    err(f"output: planted feet within {o['stance_foot_error_m'] * 1000:.3g} mm of their "
        f"footprints, COM within {o['com_error_max_m'] * 1000:.3g} mm of its target "
        f"({seconds:.2f} s)")
    for note in report["edit"]["notes"]:
        err(f"note: {note}")


@click.command("spacetime-edit")
@operation_options(SPACETIME, skip=("edit",))
@click.option("--edit", "edit_path", type=click.Path(dir_okay=False),
              help=_EDIT.described().capitalize() + ".")
@click.option("-o", "--output", "output", type=click.Path(dir_okay=False, allow_dash=True),
              help="Output file (.bvh, .npz, .csv or .json; '-' for stdout as BVH).")
@click.option("--report", "report_path", type=click.Path(dir_okay=False, allow_dash=True),
              help="Write the JSON report here: mass model (so anyone can recompute the "
                   "COM), contact phases, fit and edit residuals, output checks.")
@click.option("--list-contacts", "list_only", is_flag=True,
              help="Only show the footprints and phases an edit can refer to.")
@json_option
@format_option
@precision_option
@nonroot_option
def spacetime_edit_command(edit_path, output, report_path, list_only, as_json, fmt, precision,
                           nonroot_positions, **params):
    """Edit a motion's physics: gravity, footprints, timing, obstacles, body.

    The motion is simplified to its centre of mass and feet, a spacetime problem that
    reproduces it is fitted (ballistic flights, ground forces inside the friction cone,
    legs within reach), the edit changes that problem and it is solved again, and the
    change is mapped back onto the full body by IK (Popovic & Witkin 1999). Flights
    whose gravity or duration change follow exact parabolas; planted feet stay on
    their (edited) footprints. Prints what it did on stderr; exits 1, after writing
    the output and report, if a solver did not converge or a tolerance was missed.

    \b
    Example:
      mocapcli spacetime-edit jump.bvh --list-contacts
      echo 'gravity: 1.62' > moon.yaml
      mocapcli spacetime-edit jump.bvh --edit moon.yaml -o moon_jump.bvh --report moon.json
      mocapcli spacetime-edit run.bvh --edit configs/spacetime/wide_steps.yaml -o wide.bvh
    """
    spec, lines = _read_edit(edit_path)
    kwargs = collect_kwargs(SPACETIME, params, nonroot_positions=nonroot_positions, min_frames=2,
                            skip=("edit",))
    input = params["motion"]
    if list_only:
        try:
            info = list_contacts(kwargs["motion"], units=kwargs["units"], up=kwargs["up"],
                                 mass=kwargs["mass"], edit=spec,
                                 contact_height=kwargs["contact_height"],
                                 contact_speed=kwargs["contact_speed"])
        except SpecError as err:
            raise _located(err, edit_path, lines) from None
        if as_json:
            echo_json({"input": input, **info})
        else:
            _print_contacts(info)
        return
    if output is None:
        raise click.UsageError("give -o/--output (or --list-contacts)")
    if as_json and output == "-":
        raise click.UsageError("--json prints on stdout; write the motion to a file with -o")
    check_outputs(output, report_path)
    start = time.perf_counter()
    try:
        # The command writes what it made before failing (exit 1): not strict.
        result = run_operation(SPACETIME, {**kwargs, "edit": spec, "strict": False}).raw
    except SpecError as err:
        raise _located(err, edit_path, lines) from None
    seconds = time.perf_counter() - start
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions)
    report = {"input": input, "output": output, "edit_file": edit_path, **result.report}
    if report_path is not None:
        write_text(report_path, json.dumps(to_jsonable(report), indent=2) + "\n")
    if as_json:
        echo_json(report)
    else:
        _print_summary(result.report, seconds)
    if not result.converged:
        raise CheckFailed("spacetime-edit did not converge: " + "; ".join(result.problems)
                          + f" (output and report written; residuals in "
                          f"{report_path or 'the --report file'})", report=report)


COMMANDS = (spacetime_edit_command,)
