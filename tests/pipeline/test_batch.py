"""Batch runs: one folder per input, a bad file among good ones, processes, dask."""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from pipeline_support import tree, write_body, write_spec

from mocapcli.cli import main
from mocapcli.errors import MocapError, SpecError
from mocapcli.io import bvh
from mocapcli.pipeline import runner
from mocapcli.pipeline.spec import load_spec

SPEC = """
version: 1
inputs:
  clip: placeholder.bvh
steps:
  - {id: part, op: trim, with: {start: 2, end: 20}}
  - {id: flipped, op: mirror}
outputs:
  flipped: flipped.bvh
  part: {path: part.csv, positions: true}
"""


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    write_body(tmp_path / "placeholder.bvh", 30, seed=9)
    for i, n in enumerate((30, 25, 40)):
        write_body(tmp_path / f"clips/c{i}.bvh", n, seed=10 + i)
    (tmp_path / "clips/broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    write_spec(tmp_path, SPEC)
    return tmp_path


def _single(folder: Path, clip: str, out: Path) -> dict[str, bytes]:
    spec = load_spec(str(folder / "spec.yaml")).with_input("clip", str(folder / clip))
    runner.run(runner.plan(spec, out))
    return tree(out)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_one_bad_file_among_good_ones(folder, monkeypatch, jobs):
    monkeypatch.chdir(folder)
    result = CliRunner().invoke(main, ["run", "spec.yaml", "--each", "clips/*.bvh", "-C", "out",
                                       "--jobs", jobs])
    assert result.exit_code == 1, result.output
    assert "error: clips/broken.bvh: clips/broken.bvh:4: " in result.stderr
    assert result.stderr.splitlines()[-1] == "error: 1 of 4 files failed"
    assert "ok      clips/c0.bvh -> out/c0/" in result.stdout
    assert "FAILED  clips/broken.bvh" in result.stdout
    out = folder / "out"
    assert sorted(p.name for p in out.iterdir()) == ["c0", "c1", "c2"]
    for i in range(3):
        expected = _single(folder, f"clips/c{i}.bvh", folder / f"single{i}")
        got = tree(out / f"c{i}")
        assert sorted(got) == ["flipped.bvh", "manifest.json", "part.csv"]
        assert got == expected  # same bytes, manifests included
    manifest = json.loads((out / "c1/manifest.json").read_text())
    assert manifest["inputs"]["clip"]["path"] == "clips/c1.bvh"
    assert not list(folder.rglob(".mocapcli-run-*"))


def test_glob_input_runs_as_a_batch(folder, monkeypatch):
    spec = write_spec(folder, SPEC.replace("clip: placeholder.bvh",
                                           "clip: {glob: \"clips/c*.bvh\"}"), "globbed.yaml")
    monkeypatch.chdir(folder)
    result = CliRunner().invoke(main, ["run", str(spec.name), "-C", "gout", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert [r["input"] for r in report] == ["clips/c0.bvh", "clips/c1.bvh", "clips/c2.bvh"]
    assert all(r["ok"] and r["error"] is None for r in report)
    assert sorted(p.name for p in (folder / "gout").iterdir()) == ["c0", "c1", "c2"]


@pytest.mark.parametrize("placeholder", ["~", "not/there.bvh"])
def test_the_varied_input_can_be_a_placeholder(folder, monkeypatch, placeholder):
    spec = write_spec(folder, """
        version: 1
        inputs:
          ref: placeholder.bvh
          clip: PLACEHOLDER
        steps:
          - {id: part, op: trim, with: {motion: clip, end: 10}}
        outputs: {part: part.bvh}
        """.replace("PLACEHOLDER", placeholder), "each.yaml")
    monkeypatch.chdir(folder)
    result = CliRunner().invoke(main, ["run", spec.name, "--each", "clip=clips/c1.bvh",
                                       "-C", "pout"])
    assert result.exit_code == 0, result.output
    assert sorted(tree(folder / "pout")) == ["c1/manifest.json", "c1/part.bvh"]
    # Without --each the placeholder is an error at its line.
    result = CliRunner().invoke(main, ["run", spec.name, "-C", "none"])
    assert result.exit_code == 2
    message = "has no path" if placeholder == "~" else "no such file"
    assert result.stderr.startswith("error: each.yaml:4: input 'clip'")
    assert message in result.stderr
    result = CliRunner().invoke(main, ["run", spec.name, "--each", "nope=clips/c1.bvh"])
    assert result.exit_code == 2
    assert result.stderr == "error: each.yaml: --each: no input named 'nope'; inputs: ref, clip\n"


def test_nested_files_keep_their_folders(folder, monkeypatch):
    write_body(folder / "lib/a/take.bvh", 22, seed=20)
    write_body(folder / "lib/b/take.bvh", 23, seed=21)
    monkeypatch.chdir(folder)
    result = CliRunner().invoke(main, ["run", "spec.yaml", "--each", "clip=lib/**/*.bvh",
                                       "-C", "nout"])
    assert result.exit_code == 0, result.output
    assert sorted(tree(folder / "nout")) == [
        "a/take/flipped.bvh", "a/take/manifest.json", "a/take/part.csv",
        "b/take/flipped.bvh", "b/take/manifest.json", "b/take/part.csv"]


def test_batch_dry_run_lists_the_files(folder, monkeypatch):
    monkeypatch.chdir(folder)
    result = CliRunner().invoke(main, ["run", "spec.yaml", "--each", "clips/c*.bvh", "-C", "o",
                                       "--dry-run"])
    assert result.exit_code == 0, result.output
    assert "batch: 3 files, each into its own folder" in result.stdout
    assert "output folder: o\n" in result.stdout
    assert "  flipped: flipped -> <file>/flipped.bvh (bvh, precision 6)" in result.stdout
    assert "  clips/c2.bvh -> o/c2/" in result.stdout
    assert not (folder / "o").exists()


def test_each_with_no_match(folder, monkeypatch):
    monkeypatch.chdir(folder)
    result = CliRunner().invoke(main, ["run", "spec.yaml", "--each", "nothing/*.bvh"])
    assert result.exit_code == 2
    assert result.stderr == "error: spec.yaml: --each: no files match 'nothing/*.bvh'\n"


def test_each_names_an_unknown_input(folder):
    spec = load_spec(str(folder / "spec.yaml"))
    with pytest.raises(SpecError, match="--each: no input named 'walk'; inputs: clip"):
        runner.batch_jobs(spec, [str(folder / "clips/c0.bvh")], input_name="walk")


def test_a_bug_in_one_job_is_a_failed_result(folder):
    spec = load_spec(str(folder / "spec.yaml"))
    jobs = runner.batch_jobs(spec, [str(folder / "clips/c0.bvh")], out_dir=folder / "o")
    bad = runner.Job(jobs[0].spec, jobs[0].out_dir, "x.bvh")
    object.__setattr__(bad, "spec", None)  # run() will fail with AttributeError
    [result] = runner.run_batch([bad])
    assert not result.ok
    assert result.error.startswith("internal error: AttributeError: ")


def _kill_this_process(label: str) -> str:
    os.kill(os.getpid(), signal.SIGKILL)
    return label  # not reached


class _Deadly(str):
    """A job label whose unpickling SIGKILLs the process that unpickles it: a worker
    process dies as if the OOM killer had taken it, every time that clip is sent."""

    def __reduce__(self):
        return (_kill_this_process, (str(self),))


def test_a_dead_worker_fails_its_clip_only(folder):
    # Before: BrokenProcessPool propagated out of run_batch and no result was given.
    spec = load_spec(str(folder / "spec.yaml"))
    clips = [str(folder / f"clips/c{i}.bvh") for i in range(3)]
    jobs = runner.batch_jobs(spec, clips, out_dir=folder / "o")
    deadly = runner.Job(jobs[1].spec, jobs[1].out_dir, _Deadly(jobs[1].label))
    jobs = [jobs[0], deadly, jobs[2]]
    results = runner.run_batch(jobs, workers=2)
    assert [r.ok for r in results] == [True, False, True]
    assert results[1].error == ("the worker process running it died (killed by SIGKILL; "
                                "out of memory?)")
    assert sorted(tree(folder / "o")) == ["c0/flipped.bvh", "c0/manifest.json", "c0/part.csv",
                                          "c2/flipped.bvh", "c2/manifest.json", "c2/part.csv"]
    assert not list(folder.rglob(".mocapcli-run-*"))
    assert not list(folder.rglob("*.tmp"))


# -------------------------------------------------------------------------- dask

def test_dask_run_equals_local_run(folder, monkeypatch):
    import distributed  # in the test extra: a missing install fails here, it does not skip
    monkeypatch.chdir(folder)
    local = CliRunner().invoke(main, ["run", "spec.yaml", "--each", "clips/c*.bvh", "-C",
                                      "local"])
    assert local.exit_code == 0, local.output
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=2,
                                  dashboard_address=":0") as cluster:
        result = CliRunner().invoke(main, [
            "run", "spec.yaml", "--each", "clips/*.bvh", "-C", "dask", "--executor", "dask",
            "--scheduler", cluster.scheduler_address])
    assert result.exit_code == 1, result.output  # broken.bvh fails there too
    assert "error: clips/broken.bvh: " in result.stderr
    assert tree(folder / "dask") == tree(folder / "local")
    assert len(tree(folder / "local")) == 9


def test_dask_missing_names_the_extra(folder, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails as if not installed
    monkeypatch.chdir(folder)
    result = CliRunner().invoke(main, ["run", "spec.yaml", "--each", "clips/c0.bvh",
                                       "--executor", "dask", "--scheduler", "tcp://x:1"])
    assert result.exit_code == 2
    assert result.stderr == ("error: --executor dask needs dask.distributed: "
                             "pip install 'mocapcli[dask]'\n")
    assert not (folder / "c0").exists()


def test_dask_needs_a_scheduler(folder):
    import distributed  # noqa: F401 - required (test extra), so a missing install fails

    spec = load_spec(str(folder / "spec.yaml"))
    jobs = runner.batch_jobs(spec, [str(folder / "clips/c0.bvh")], out_dir=folder / "o")
    with pytest.raises(MocapError, match="--executor dask needs --scheduler ADDRESS"):
        runner.run_batch(jobs, executor="dask")


# --------------------------------------------------------------------- real data

@pytest.mark.realdata
def test_batch_over_real_dialects_equals_direct_calls(real_data, tmp_path, monkeypatch):
    """Real files in several dialects (per-joint orders, position channels on every joint,
    tabs, CRLF/mixed line endings), batched in two processes: each output equals the
    library calls on that file."""
    from conftest import real_file

    from mocapcli.io.export import motion_bytes
    from mocapcli.ops import timing, transform

    names = ["bandai-namco/dataset-1/dataset-1_walk_happy_001.bvh",
             "yuki-koyama-bvh11/scaled_131_03.bvh",
             "deep-motion-editing-xia/sexy_01_001.bvh",
             "fairmotion/01_01.bvh"]
    clips = tmp_path / "clips"
    clips.mkdir()
    for name in names:
        src = real_file(real_data, name)
        (clips / src.name).symlink_to(src)
    write_spec(tmp_path, """
        version: 1
        inputs: {clip: ~}
        steps:
          - {id: part, op: trim, with: {start: 5, end: 125}}
          - {id: slow, op: resample, with: {fps: 24}}
          - {id: zyx, op: rotation-order, with: {order: XZY}}
        outputs:
          zyx: out.bvh
        """, "real.yaml")
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["run", "real.yaml", "--each", "clips/*.bvh", "-C", "out",
                                       "--jobs", "2"])
    assert result.exit_code == 0, result.output
    for name in names:
        motion = bvh.read_bvh(str(real_file(real_data, name)))
        expected = transform.rotation_order(timing.resample(timing.trim(motion, 5, 125), 24),
                                            "XZY")
        got = (tmp_path / "out" / Path(name).stem / "out.bvh").read_bytes()
        assert got == motion_bytes(expected, "bvh"), name


# ------------------------------------------------------------------------- resume

def test_resume_runs_only_what_changed(folder, monkeypatch):
    monkeypatch.chdir(folder)
    args = ["run", "spec.yaml", "--each", "clips/c*.bvh", "-C", "out", "--resume"]
    first = CliRunner().invoke(main, args)
    assert first.exit_code == 0, first.output
    assert "skipped" not in first.stdout
    before = tree(folder / "out")

    ran: list[str] = []
    real_run_job = runner.run_job

    def counted(job):
        ran.append(job.label)
        return real_run_job(job)

    monkeypatch.setattr(runner, "run_job", counted)
    again = CliRunner().invoke(main, args)
    assert again.exit_code == 0, again.output
    assert ran == []
    assert "skipped clips/c1.bvh -> out/c1/ (up to date)" in again.stdout
    assert again.stdout.splitlines()[-1] == "3 files done (3 skipped, up to date)"
    assert tree(folder / "out") == before

    write_body(folder / "clips/c1.bvh", 33, seed=99)         # a changed input
    (folder / "out/c2/flipped.bvh").write_bytes(b"tampered") # a damaged output
    third = CliRunner().invoke(main, args + ["--json"])
    assert third.exit_code == 0, third.output
    assert sorted(ran) == ["clips/c1.bvh", "clips/c2.bvh"]
    assert [r["skipped"] for r in json.loads(third.stdout)] == [True, False, False]
    after = tree(folder / "out")
    assert {k: v for k, v in after.items() if k.startswith("c0")} == \
        {k: v for k, v in before.items() if k.startswith("c0")}
    assert {k: v for k, v in after.items() if k.startswith("c1")} != \
        {k: v for k, v in before.items() if k.startswith("c1")}
    assert after == {**before, **{k: v for k, v in after.items() if k.startswith("c1")}}


def test_resume_reruns_when_the_spec_changes(folder, monkeypatch):
    monkeypatch.chdir(folder)
    args = ["run", "spec.yaml", "--each", "clips/c0.bvh", "-C", "out", "--resume"]
    assert CliRunner().invoke(main, args).exit_code == 0
    changed = CliRunner().invoke(main, args + ["--set", "steps.part.with.end=10"])
    assert changed.exit_code == 0, changed.output
    assert "ok      clips/c0.bvh -> out/c0/" in changed.stdout


def test_resume_is_for_batches(folder, monkeypatch):
    monkeypatch.chdir(folder)
    result = CliRunner().invoke(main, ["run", "spec.yaml", "-C", "out", "--resume"])
    assert result.exit_code == 2
    assert "--resume skips the up-to-date files of a batch" in result.stderr
