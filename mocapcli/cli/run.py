"""``run``: run a YAML pipeline, once or over a batch of files."""

from __future__ import annotations

import json
import os
import re

import click

from mocapcli.cli.common import echo_json, json_option, progress
from mocapcli.errors import CheckFailed, SpecError
from mocapcli.pipeline import runner
from mocapcli.pipeline.spec import Spec, load_spec
from mocapcli.pipeline.steps import REQUIRED, STEPS

_NAME_PREFIX = re.compile(r"^([A-Za-z_][A-Za-z0-9_-]*)=(.+)$")


def _list_ops(ctx: click.Context, _param, value: bool) -> None:
    if not value or ctx.resilient_parsing:
        return
    for name in sorted(STEPS):
        step = STEPS[name]
        click.echo(f"{name}: {step.help}" + (f" [{step.produces}]" if step.produces != "motion"
                                             else ""))
        for p in step.params:
            kind = p.kind + (f" {'|'.join(p.choices)}" if p.choices else "")
            default = "required" if p.default is REQUIRED else f"default {json.dumps(p.default)}"
            if p.name == step.motion_param:
                default = "default: the previous step"
            low = ">" if p.open_minimum else ">="
            bounds = "".join([f", {low} {p.minimum:g}" if p.minimum is not None else "",
                              f", <= {p.maximum:g}" if p.maximum is not None else ""])
            text = p.described()
            click.echo(f"    {p.name} ({kind}{bounds}; {default}){': ' + text if text else ''}")
    ctx.exit(0)


@click.command()
@click.option("--list-ops", is_flag=True, expose_value=False, is_eager=True, callback=_list_ops,
              help="List every step op with its parameters, and exit.")
@click.argument("spec", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a spec value: steps.ID.with.PARAM=VALUE, inputs.NAME=PATH, "
                   "outputs.NAME=PATH, or NAME=VALUE for a declared param. VALUE is YAML "
                   "(0.7 is a number, '\"0.7\"' a string). Repeatable.")
@click.option("--dry-run", is_flag=True,
              help="Validate and print the resolved plan; run and write nothing.")
@click.option("-C", "--out-dir", type=click.Path(file_okay=False),
              help="Output folder (default: the spec's output_dir, relative to the spec).")
@click.option("--each", "each", multiple=True, metavar="[INPUT=]PATTERN",
              help="Run once per file matching PATTERN (quote it; ** recurses), with that "
                   "file as INPUT (default: the first input). Each file gets its own "
                   "folder OUT/<name>/ with its own manifest. Repeatable.")
@click.option("-j", "--jobs", type=click.IntRange(min=0), default=1, show_default=True,
              help="Worker processes for a batch (0: one per CPU).")
@click.option("--executor", type=click.Choice(runner.EXECUTORS), default="local",
              show_default=True,
              help="Where a batch runs: local processes, or a dask.distributed cluster "
                   "(extra mocapcli[dask]).")
@click.option("--scheduler", metavar="ADDRESS",
              help="The dask scheduler for --executor dask, e.g. tcp://10.0.0.5:8786.")
@click.option("--view", is_flag=True,
              help="Also write an HTML view beside every motion output.")
@click.option("--resume", is_flag=True,
              help="In a batch, skip each file whose folder's manifest already matches "
                   "the spec, its inputs' sha256 and its outputs (reported as skipped).")
@json_option
def run(spec, overrides, dry_run, out_dir, each, jobs, executor, scheduler, view, resume,
        as_json):
    """Run a YAML pipeline: named inputs, a list of steps, named outputs.

    The whole spec is checked before anything runs (errors name the spec's line and
    exit 2). Outputs and a manifest.json (sha256 of the spec, inputs and outputs, the
    resolved parameters and reports of every step) are written atomically: a failing
    run leaves the output folder as it was. Paths in the spec are relative to the spec
    file; outputs are relative to the output folder.

    A batch (--each, or a glob: input) runs the pipeline once per file; a failing file
    is reported and the others go on; the exit code is 1 if any failed.

    \b
    Example:
      mocapcli run configs/convert_basics.yaml -C out
      mocapcli run spec.yaml --set steps.half.with.s=0.7 --dry-run
      mocapcli run spec.yaml --each 'clips/**/*.bvh' -C out --jobs 4
      mocapcli run spec.yaml -C out && mocapcli diff out/x.bvh golden/x.bvh --tol-deg 0.01
      mocapcli run --list-ops
    """
    each_input, patterns = _each_patterns(each)
    parsed = load_spec(spec, overrides, view=view,
                       each_input=(each_input or True) if each else None)
    if executor == "dask" and not each and parsed.batch_input is None:
        raise SpecError("--executor dask runs batches: add --each PATTERN or a glob: input",
                        path=spec)
    if each or parsed.batch_input is not None:
        _run_batch(parsed, each_input, patterns, out_dir, jobs, executor, scheduler, dry_run,
                   as_json, resume)
        return
    if resume:
        raise SpecError("--resume skips the up-to-date files of a batch: add --each PATTERN "
                        "or a glob: input", path=spec)
    plan = runner.plan(parsed, out_dir)
    if dry_run:
        description = runner.describe(plan)
        if as_json:
            echo_json(description)
        else:
            _print_plan(description)
        return
    result = runner.run(plan, progress=progress)
    if as_json:
        echo_json({"output_dir": result.out_dir, "files": list(result.files),
                   "manifest": result.manifest})
        return
    for rel in result.files:
        click.echo(f"wrote {runner.show_path(os.path.join(result.out_dir, rel))}")


def _each_patterns(each) -> tuple[str | None, list[str]]:
    """The input named by ``INPUT=`` prefixes (one at most) and the patterns."""
    input_name, patterns = None, []
    for item in each:
        match = _NAME_PREFIX.match(item)
        pattern = item
        if match:
            name, pattern = match.groups()
            if input_name not in (None, name):
                raise SpecError("--each: every pattern must feed the same input")
            input_name = name
        patterns.append(pattern)
    return input_name, patterns


def _run_batch(spec: Spec, input_name, patterns, out_dir, jobs, executor, scheduler, dry_run,
               as_json, resume):
    files: list[str] | None = None
    if patterns:
        files = []
        for pattern in patterns:
            found = sorted(p for p in _glob(pattern) if os.path.isfile(p))
            if not found:
                raise SpecError(f"--each: no files match {pattern!r}", path=spec.source)
            files.extend(f for f in found if f not in files)
        if input_name is None:
            input_name = spec.inputs[0].name
    batch = runner.batch_jobs(spec, files, input_name=input_name, out_dir=out_dir)
    if dry_run:
        description = runner.describe(runner.plan(batch[0].spec, batch[0].out_dir))
        varied = input_name or (spec.batch_input.name if spec.batch_input else
                                spec.inputs[0].name)
        description["output_dir"] = runner.plan(spec, out_dir).out_dir
        description["inputs"][varied] = {"batch": [j.label for j in batch]}
        description["batch"] = [{"input": j.label, "output_dir": j.out_dir} for j in batch]
        if as_json:
            echo_json(description)
        else:
            _print_plan(description)
            click.echo(f"batch: {len(batch)} files, each into its own folder")
            for job in batch:
                click.echo(f"  {job.label} -> {runner.show_path(job.out_dir)}/")
        return
    workers = jobs or os.cpu_count() or 1
    with progress("run") as bar:
        results = runner.run_batch(batch, workers=workers, executor=executor,
                                   scheduler=scheduler, progress=bar, resume=resume)
    failed = [r for r in results if not r.ok]
    if as_json:
        echo_json([{"input": r.label, "output_dir": r.out_dir, "ok": r.ok, "error": r.error,
                    "files": list(r.files), "skipped": r.skipped} for r in results])
    else:
        for r in results:
            if r.skipped:
                click.echo(f"skipped {r.label} -> {runner.show_path(r.out_dir)}/ (up to date)")
            elif r.ok:
                click.echo(f"ok      {r.label} -> {runner.show_path(r.out_dir)}/")
            else:
                click.echo(f"FAILED  {r.label}", err=False)
    for r in failed:
        click.echo(f"error: {r.label}: {r.error}", err=True)
    if failed:
        raise CheckFailed(f"{len(failed)} of {len(results)} files failed")
    if not as_json:
        skipped = sum(r.skipped for r in results)
        click.echo(f"{len(results)} files done" + (f" ({skipped} skipped, up to date)"
                                                   if skipped else ""))


def _glob(pattern: str) -> list[str]:
    import glob

    return glob.glob(os.path.expanduser(pattern), recursive=True)


def _print_plan(d: dict) -> None:
    click.echo(f"spec:    {d['spec']} (sha256 {d['sha256'][:12]})")
    if d["overrides"]:
        click.echo("set:     " + ", ".join(d["overrides"]))
    if d["params"]:
        click.echo("params:  " + ", ".join(f"{k}={json.dumps(v)}" for k, v in d["params"].items()))
    click.echo(f"output folder: {runner.show_path(d['output_dir'])}")
    click.echo("inputs:")
    for name, i in d["inputs"].items():
        if "batch" in i:
            click.echo(f"  {name}: each of the {len(i['batch'])} batch files")
        else:
            click.echo(f"  {name}: {i.get('path') or i['glob']}")
    click.echo("steps:")
    for n, s in enumerate(d["steps"], 1):
        args = ", ".join(f"{k}={json.dumps(v)}" for k, v in s["with"].items())
        click.echo(f"  {n}. {s['id']} = {s['op']}({args})")
    click.echo("outputs:")
    for name, o in d["outputs"].items():
        extra = [o["format"]]
        if "precision" in o:
            extra.append(f"precision {o['precision']}")
        for flag in ("positions", "report"):
            if o.get(flag):
                extra.append(flag)
        where = runner.show_path(o["path"]) if "batch" not in d else \
            os.path.join("<file>", os.path.relpath(o["path"], d["batch"][0]["output_dir"]))
        click.echo(f"  {name}: {o['from']} -> {where} ({', '.join(extra)})")
        if o.get("view"):
            click.echo(f"  {name}: view -> {runner.show_path(o['view'])}")


COMMANDS = (run,)
