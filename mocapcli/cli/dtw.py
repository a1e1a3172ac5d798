"""``dtw-align`` and ``dtw-search``: dynamic time warping of motions."""

from __future__ import annotations

from pathlib import Path

import click

from mocapcli.cli.common import (
    check_outputs,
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
from mocapcli.errors import MocapError, SpecError
from mocapcli.io.files import STDIO, write_bytes, write_text
from mocapcli.ops.dtw import (
    FEATURE_KINDS,
    ROTATION_METRICS,
    STEP_PATTERNS,
    align,
    cost_matrix,
    search,
)
from mocapcli.ops.dtw.align import DEFAULT_ALPHA, DEFAULT_SMOOTHING_S
from mocapcli.pipeline.spec import load_yaml_lines


def read_joint_map(path: str | None) -> dict[str, str] | None:
    """A YAML mapping ``reference joint: other joint`` (both names as in the files)."""
    if path is None:
        return None
    data, _ = load_yaml_lines(path)
    if not isinstance(data, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
        raise SpecError("a joint map must be a YAML mapping of joint names "
                        "(reference joint: other joint)", path=path)
    return data


def _joints(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise MocapError("--joints needs at least one joint name")
    return names


def dtw_options(f):
    """Options shared by both commands (feature and DP settings)."""
    options = [
        click.option("--features", type=click.Choice(FEATURE_KINDS), default="positions",
                     show_default=True,
                     help="Per-frame features: world joint positions in the heading frame "
                          "(metres), or joint rotations (Lee et al. 2002 joints and weights)."),
        click.option("--alpha", type=click.FloatRange(min=0), default=DEFAULT_ALPHA,
                     show_default=True,
                     help="Weight of the velocity term, s^2: D = d(pose) + alpha d(velocity)."),
        click.option("--joints", "joints", metavar="A,B,...",
                     help="Comma-separated feature joints (reference names) "
                          "[default: pelvis, chest, head, hips, knees, ankles, toes, "
                          "shoulders, elbows, wrists; for rotations Lee et al.'s set]."),
        click.option("--map", "map_path", type=click.Path(dir_okay=False),
                     help="YAML mapping 'reference joint: other joint' for clips with "
                          "different skeletons (default: same names, then body roles)."),
        click.option("--step-pattern", type=click.Choice(STEP_PATTERNS), default="symmetric2",
                     show_default=True,
                     help="symmetric2 weights diagonal steps 2 and normalizes by n + m; "
                          "symmetric1 weights every cell 1 (normalized by path length)."),
        click.option("--band", type=click.FloatRange(min=0), default=None,
                     help="Sakoe-Chiba band radius as a fraction of the longer clip, slanted "
                          "along the diagonal (e.g. 0.1)."),
        click.option("--max-slope", type=click.IntRange(min=1), default=None,
                     help="At most this many consecutive horizontal or vertical path steps."),
        click.option("--rotation-metric", type=click.Choice(ROTATION_METRICS),
                     default="chordal", show_default=True,
                     help="With --features rotations: 4 sin^2(angle/2) (one matrix product, "
                          "= angle^2 to 4th order) or the exact squared geodesic angle."),
    ]
    for option in reversed(options):
        f = option(f)
    return units_options(f)


@click.command("dtw-align")
@input_argument("reference")
@input_argument("input")
@output_option()
@dtw_options
@click.option("--smoothing", type=click.FloatRange(min=0), default=DEFAULT_SMOOTHING_S,
              show_default=True,
              help="Knot spacing of the warp curve, seconds of REF (at least one frame).")
@click.option("--path", "path_csv", type=click.Path(dir_okay=False),
              help="Also write the raw path and the warp curve to this CSV file "
                   "(ref_frame, in_frame, local_cost, warp).")
@click.option("--plot", "plot_file", type=click.Path(dir_okay=False),
              help="Also draw the cost matrix with the path to this PNG/SVG/PDF "
                   "(needs the plot extra).")
@json_option
@format_option
@precision_option
@nonroot_option
def dtw_align(reference, input, output, features, alpha, joints, map_path, step_pattern, band,
              max_slope, rotation_metric, units, up, smoothing, path_csv, plot_file, as_json,
              fmt, precision, nonroot_positions):
    """Time-align IN onto REF's timeline by dynamic time warping.

    The output is IN retimed (slerp between frames) along a smooth, strictly
    increasing warp curve fitted to the DTW path: it has REF's frame count and frame
    time and IN's skeleton. Features are heading-invariant, so clips walking in other
    directions or places align. Prints the normalized path cost (squared metres, or
    squared radians for rotations, velocity term included).

    Without --band the whole cost matrix is kept (about 10 bytes per cell of
    REF x (REF + IN) frames: 0.5 GB for two 5000-frame clips); a band keeps only its
    cells.

    \b
    Example:
      mocapcli dtw-align walk.bvh walk_fast.bvh -o fast_on_walk.bvh
      mocapcli dtw-align a.bvh b.bvh -o b_aligned.bvh --band 0.1 --path path.csv --json
      mocapcli dtw-align walk.bvh walk_fast.bvh -o aligned.bvh --plot dtw.png
    """
    if as_json and output == STDIO:
        raise MocapError("--json prints on stdout: write the motion to a file, not '-'")
    check_outputs(output, path_csv, plot_file)
    if plot_file is not None:
        from mocapcli.viz.plot import format_for, plot_dtw, require_matplotlib

        plot_format = format_for(plot_file)
        require_matplotlib()
    joint_map = read_joint_map(map_path)
    ref, mot = (load_motion(p, nonroot_positions, min_frames=2) for p in (reference, input))
    with progress("aligning") as bar:
        result = align(ref, mot, features=features, alpha=alpha, joints=_joints(joints),
                       joint_map=joint_map, step_pattern=step_pattern, band=band,
                       max_slope=max_slope, rotation_metric=rotation_metric,
                       smoothing=smoothing, units=units, up=up, progress=bar)
    plot_bytes = None
    if plot_file is not None:
        cost = cost_matrix(ref, mot, features=features, alpha=alpha, joints=_joints(joints),
                           joint_map=joint_map, rotation_metric=rotation_metric, units=units,
                           up=up)
        plot_bytes = plot_dtw(cost, result.path, None, fmt=plot_format,
                              labels=(Path(reference).name, Path(input).name),
                              title=f"DTW cost {result.cost:.4g} ({features})")
    # Everything is computed (and every destination checked) before the first write.
    save_motion(result.motion, output, fmt=fmt, precision=precision,
                nonroot_positions=nonroot_positions)
    if path_csv is not None:
        write_text(path_csv, _path_csv(result))
    if plot_bytes is not None:
        write_bytes(plot_file, plot_bytes)
    report = result.report()
    if as_json:
        echo_json({"reference": reference, "input": input, "output": output, **report})
        return
    click.echo(f"cost: {result.cost:.6g} ({report['feature_units'].split(',')[0]}^2 per "
               f"frame pair, {step_pattern}, normalized by {report['normalization']}); "
               f"path {report['path_length']} steps, local slope "
               f"{report['min_local_slope']:.3g}..{report['max_local_slope']:.3g}",
               err=output == STDIO)


def _path_csv(result) -> str:
    lines = ["ref_frame,in_frame,local_cost,warp"]
    for (i, j), d in zip(result.path.tolist(), result.local_costs.tolist(), strict=True):
        lines.append(f"{i},{j},{d:.9g},{result.warp[i]:.9g}")
    return "\n".join(lines) + "\n"


def _clip_files(paths: tuple[str, ...], query: str) -> list[str]:
    files: list[str] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            found = sorted(f for f in path.rglob("*") if f.is_file() and f.suffix.lower() == ".bvh")
            files.extend(str(f) for f in found)
        elif path.is_file():
            files.append(str(path))
        else:
            raise MocapError("no such file or folder", path=p)
    me = Path(query).resolve() if query != STDIO else None
    unique, seen = [], set()
    for f in files:
        key = Path(f).resolve()
        if key != me and key not in seen:
            seen.add(key)
            unique.append(f)
    if not unique:
        raise MocapError("no BVH clips to search (folders are searched for *.bvh; the query "
                         "itself is left out)")
    return unique


@click.command("dtw-search")
@input_argument("query")
@click.argument("database", nargs=-1, required=True, type=click.Path())
@click.option("--subsequence", is_flag=True,
              help="Find the best-matching segment inside each clip (free start and end).")
@click.option("--top", type=click.IntRange(min=1), default=10, show_default=True,
              help="Number of matches listed.")
@click.option("--per-clip", type=click.IntRange(min=1), default=1, show_default=True,
              help="With --subsequence: up to this many non-overlapping segments per clip.")
@dtw_options
@click.option("--no-prune", "no_prune", is_flag=True,
              help="Run the full DP on every clip (same result, slower; for checking).")
@json_option
@nonroot_option
def dtw_search(query, database, subsequence, top, per_clip, features, alpha, joints, map_path,
               step_pattern, band, max_slope, rotation_metric, units, up, no_prune, as_json,
               nonroot_positions):
    """Rank clips (files or folders of .bvh) by DTW distance to QUERY.

    Whole clips are compared by their normalized DTW cost; with --subsequence each
    clip's best segment is found (start and end frames reported, cost per query
    frame). Clips are visited in order of an LB_Keogh lower bound, and those that
    cannot enter the top K are skipped: the ranking is exactly the one a full search
    gives (--no-prune). The query file itself is left out of the database.

    \b
    Example:
      mocapcli dtw-search walk.bvh clips/ --top 5
      mocapcli dtw-search step.bvh long_takes/ --subsequence --per-clip 3 --json
    """
    files = _clip_files(database, query)
    joint_map = read_joint_map(map_path)
    q = load_motion(query, nonroot_positions, min_frames=2)
    clips = [(f, load_motion(f, nonroot_positions, min_frames=2)) for f in files]
    with progress("searching") as bar:
        result = search(q, clips, subsequence=subsequence, top=top, per_clip=per_clip,
                        features=features, alpha=alpha, joints=_joints(joints),
                        joint_map=joint_map, step_pattern=step_pattern, band=band,
                        max_slope=max_slope, rotation_metric=rotation_metric, units=units,
                        up=up, prune=not no_prune, progress=bar)
    for name, reason in result.skipped:
        click.echo(f"warning: skipped {name}: {reason}", err=True)
    if as_json:
        echo_json({"query": query, **result.report()})
        return
    width = max([len(m.name) for m in result.matches] + [4])
    click.echo(f"{'rank':>4}  {'cost':>12}  {'file':<{width}}  frames")
    for m in result.matches:
        click.echo(f"{m.rank:>4}  {m.cost:>12.6g}  {m.name:<{width}}  "
                   f"{m.start}-{m.end} of {m.frames}")
    click.echo(f"searched {result.clips} clips: {result.dtw_runs} DTW runs, "
               f"{result.pruned} skipped by the lower bound, {result.abandoned} abandoned early"
               + (f", {len(result.skipped)} not comparable" if result.skipped else ""))


COMMANDS = (dtw_align, dtw_search)
