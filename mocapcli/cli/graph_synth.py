"""``graph synth``: new motion from a motion graph (the ``graph-synth`` operation).

Its options come from the operation's declaration (:mod:`mocapcli.ops.graph.synth`).
The one thing the shell adds: ``--path`` takes a CSV file (read here, as text, and
parsed by the declaration's own parser) as well as a YAML file of points.
"""

from __future__ import annotations

import click

from mocapcli.cli.common import (
    check_outputs,
    echo_json,
    format_option,
    json_option,
    output_option,
    precision_option,
    save_motion,
)
from mocapcli.cli.options import collect_kwargs, file_dest, operation_options, run_operation
from mocapcli.errors import SpecError
from mocapcli.io.files import decode_text, read_bytes
from mocapcli.ops.graph.path import parse_path
from mocapcli.ops.registry import operation

__all__ = ["COMMAND", "synth"]

SYNTH = operation("graph-synth")
_PATH = next(p for p in SYNTH.params if p.name == "path")


@click.command("synth")
@operation_options(SYNTH)
@output_option()
@json_option
@format_option
@precision_option
def synth(output, as_json, fmt, precision, **params):
    """Synthesize motion by walking a motion graph GRAPH (.npz): one of --random, --labels,
    --path or --to chooses the walk; transitions are blended (crossfade or inertialize)
    with the feet held by IK. --json prints every transition used (source clip and
    frame, cost) and the mode's measures. What the graph cannot do (a label it lacks, a
    path it cannot follow) is refused with what it can, and nothing is written.

    \b
    Example:
      mocapcli graph synth library.npz -o walk.bvh --random --duration 60 --seed 1
      mocapcli graph synth library.npz -o mix.bvh --labels walk:4s,run:3s,walk:4s
      mocapcli graph synth library.npz -o s.bvh --path s-curve.csv --json
      mocapcli graph synth library.npz -o there.bvh --to 4,6 --facing 90
    """
    check_outputs(None if output == "-" else output)
    if as_json and output == "-":
        raise click.UsageError("--json prints on stdout; write the motion to a file with -o")
    path_file = params.get(file_dest(_PATH))
    skip: tuple[str, ...] = ()
    path_value = None
    if path_file is not None and path_file.lower().endswith(".csv"):
        try:
            path_value = parse_path(decode_text(read_bytes(path_file, text=True)))
        except SpecError as err:
            raise err.located(path_file) from None
        skip = ("path",)
    kwargs = collect_kwargs(SYNTH, params, skip=skip)
    if skip:
        kwargs["path"] = path_value
    result = run_operation(SYNTH, kwargs)
    assert result.motion is not None
    save_motion(result.motion, output, fmt=fmt, precision=precision)
    report = result.report
    if as_json:
        echo_json({"graph": params.get("graph"), "output": output, **report})
        return
    click.echo(f"graph synth ({report['mode']}): {report['frames']} frames "
               f"({report['duration_s']:.1f} s), {len(report['transitions'])} transitions "
               f"-> {output}", err=True)
    if report["mode"] == "labels":
        for s in report["switches"]:
            click.echo(f"  {s['label']} asked at {s['asked_s']:.2f} s, at {s['at_s']:.2f} s",
                       err=True)
    elif report["mode"] in ("path", "to"):
        r = report["path"]
        click.echo(f"  path deviation mean {r['deviation_mean_m']:.3f} m, max "
                   f"{r['deviation_max_m']:.3f} m; added yaw rate up to "
                   f"{r['added_yaw_rate_max_deg_s']:.1f} deg/s", err=True)


COMMAND = synth
