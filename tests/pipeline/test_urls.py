"""Inputs and output folders named by URL, on fsspec's in-memory store (``memory://``).

The memory store exists only in the process that made it: worker processes and dask
workers see an empty one. So these tests also show that the client does every read and
write of a URL, and the workers get bytes.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import fsspec  # in the test extra: a missing install fails here, it does not skip
import pytest
from click.testing import CliRunner
from pipeline_support import tree, write_body, write_spec

from mocapcli.cli import main
from mocapcli.errors import MocapError
from mocapcli.io import remote
from mocapcli.pipeline import runner

# The batch input, a second input and a step file, all in the store.
SPEC = """
version: 1
inputs:
  clip: ~
  other: memory://lib/extra/other.bvh
steps:
  - {id: part, op: trim, with: {start: 2, end: 20}}
  - {id: flipped, op: mirror}
  - {id: both, op: blend, with: {motions: [flipped, other, memory://lib/extra/third.bvh],
                                 weights: [1, 2, 1]}}
outputs:
  flipped: flipped.bvh
  both: both.bvh
  part: {path: part.csv, positions: true}
"""
CLIPS = {"c0": (30, 10), "c1": (25, 11), "deep/c2": (28, 12)}   # name: (frames, seed)
BROKEN = b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n"


@pytest.fixture
def memfs():
    """The process's memory store, empty before and after the test."""
    from fsspec.implementations.memory import MemoryFileSystem

    def clear() -> None:
        MemoryFileSystem.store.clear()
        MemoryFileSystem.pseudo_dirs[:] = [""]

    clear()
    yield fsspec.filesystem("memory")
    clear()


def _written(n_frames: int, seed: int) -> bytes:
    import tempfile

    with tempfile.TemporaryDirectory() as temp:
        return write_body(Path(temp, "c.bvh"), n_frames, seed).read_bytes()


def _library(fs, broken: bool = False) -> None:
    """Clips and the spec's other files in ``memory://lib``."""
    fs.pipe_file("/lib/extra/other.bvh", _written(12, 3))
    fs.pipe_file("/lib/extra/third.bvh", _written(8, 4))
    for name, (n, seed) in CLIPS.items():
        fs.pipe_file(f"/lib/clips/{name}.bvh", _written(n, seed))
    if broken:
        fs.pipe_file("/lib/clips/broken.bvh", BROKEN)


def _local_copy(fs, folder: Path) -> None:
    """The store's ``/lib`` as local files, and the spec reading them from there."""
    for path in fs.find("/lib"):
        target = folder / "lib" / path[len("/lib/"):]
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(fs.cat_file(path))
    write_spec(folder, SPEC.replace("memory://lib/", "lib/"), "local.yaml")


def mem_tree(fs, root: str) -> dict[str, bytes]:
    """Every file below ``root`` in the store (relative path -> bytes)."""
    return {p[len(root) + 1:]: bytes(fs.cat_file(p)) for p in sorted(fs.find(root))}


def _without_manifests(files: dict[str, bytes]) -> dict[str, bytes]:
    return {k: v for k, v in files.items() if not k.endswith("manifest.json")}


def _run(*args: str):
    return CliRunner().invoke(main, ["run", *args])


@pytest.fixture
def folder(tmp_path, memfs, monkeypatch):
    _library(memfs, broken=True)
    write_spec(tmp_path, SPEC)
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ------------------------------------------------------------------------- batches

@pytest.fixture(scope="module")
def cluster():
    import distributed  # in the test extra: a missing install fails here, it does not skip
    # A worker process of its own, whose memory store is not this one.
    with distributed.LocalCluster(n_workers=1, processes=True, threads_per_worker=1,
                                  dashboard_address=":0") as c:
        yield c


@pytest.mark.parametrize("how", ["jobs1", "jobs2", "dask"])
def test_batch_from_and_to_memory(folder, memfs, how, request):
    """Inputs, step files and outputs all in the store; a broken clip among them. The
    outputs are those of a local run on copies of the same files, byte for byte, and
    the manifests name the URLs."""
    extra = {"jobs1": ["--jobs", "1"], "jobs2": ["--jobs", "2"]}.get(how)
    if extra is None:
        extra = ["--executor", "dask", "--scheduler",
                 request.getfixturevalue("cluster").scheduler_address]
    result = _run("spec.yaml", "--each", "memory://lib/clips/**/*.bvh", "-C", "memory://out",
                  *extra)
    assert result.exit_code == 1, result.output
    errors = result.stderr.splitlines()
    assert len(errors) == 2, errors
    # The failed clip is named by its URL, not by a worker's copy of it.
    assert errors[0].startswith("error: memory://lib/clips/broken.bvh: "
                                "memory://lib/clips/broken.bvh:4: "), errors
    assert errors[1] == "error: 1 of 4 files failed"
    assert "ok      memory://lib/clips/deep/c2.bvh -> memory://out/deep/c2/" in result.stdout
    remote_files = mem_tree(memfs, "/out")
    assert not any(k.startswith("broken") for k in remote_files)
    assert len(remote_files) == 3 * 4                       # 3 clips x (3 outputs + manifest)

    _local_copy(memfs, folder)
    local = _run("local.yaml", "--each", "lib/clips/**/*.bvh", "-C", "local")
    assert local.exit_code == 1, local.output
    local_files = tree(folder / "local")
    assert _without_manifests(remote_files) == _without_manifests(local_files)
    manifest = json.loads(remote_files["deep/c2/manifest.json"])
    assert manifest["inputs"]["clip"]["path"] == "memory://lib/clips/deep/c2.bvh"
    assert manifest["inputs"]["other"]["path"] == "memory://lib/extra/other.bvh"
    assert manifest["files"] == {"memory://lib/extra/third.bvh": {
        "sha256": json.loads(local_files["deep/c2/manifest.json"])["files"]
        ["lib/extra/third.bvh"]["sha256"]}}
    # Nothing was staged or left in the current folder (no "memory:" folder either).
    assert sorted(p.name for p in folder.iterdir()) == ["lib", "local", "local.yaml",
                                                         "spec.yaml"]


def test_jobs_and_dask_write_the_same_bytes(folder, memfs, cluster):
    """Manifests included: where a clip ran does not show in what it wrote."""
    outs = {}
    for name, extra in (("one", ["--jobs", "1"]), ("two", ["--jobs", "2"]),
                        ("dask", ["--executor", "dask", "--scheduler",
                                  cluster.scheduler_address])):
        result = _run("spec.yaml", "--each", "memory://lib/clips/c*.bvh", "-C",
                      f"memory://{name}", *extra)
        assert result.exit_code == 0, result.output
        outs[name] = mem_tree(memfs, f"/{name}")
    assert len(outs["one"]) == 8
    assert outs["one"] == outs["two"] == outs["dask"]


def test_glob_input_in_the_spec_and_output_dir_url(tmp_path, memfs, monkeypatch):
    _library(memfs)
    write_spec(tmp_path, SPEC.replace("clip: ~", "clip: {glob: 'memory://lib/clips/*.bvh'}")
               .replace("version: 1", "version: 1\noutput_dir: memory://bucket/o/"))
    monkeypatch.chdir(tmp_path)
    result = _run("spec.yaml", "--json")
    assert result.exit_code == 0, result.output
    assert [(r["input"], r["output_dir"]) for r in json.loads(result.stdout)] == [
        ("memory://lib/clips/c0.bvh", "memory://bucket/o/c0"),
        ("memory://lib/clips/c1.bvh", "memory://bucket/o/c1")]
    assert sorted(mem_tree(memfs, "/bucket/o")) == [
        f"{c}/{f}" for c in ("c0", "c1")
        for f in ("both.bvh", "flipped.bvh", "manifest.json", "part.csv")]


def test_one_run_to_memory_and_its_dry_run(folder, memfs):
    dry = _run("spec.yaml", "--set", "inputs.clip=memory://lib/clips/c0.bvh", "-C",
               "memory://single", "--dry-run")
    assert dry.exit_code == 0, dry.output
    assert "output folder: memory://single" in dry.stdout
    assert "flipped: flipped -> memory://single/flipped.bvh (bvh, precision 6)" in dry.stdout
    assert memfs.find("/single") == []
    result = _run("spec.yaml", "--set", "inputs.clip=memory://lib/clips/c0.bvh", "-C",
                  "memory://single")
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines() == [
        "wrote memory://single/part.csv", "wrote memory://single/flipped.bvh",
        "wrote memory://single/both.bvh", "wrote memory://single/manifest.json"]
    assert len(mem_tree(memfs, "/single")) == 4


def _kill_this_process(text: str) -> str:
    os.kill(os.getpid(), signal.SIGKILL)
    return text  # not reached


class _Deadly(str):
    """A text whose unpickling SIGKILLs the process that unpickles it."""

    def __reduce__(self):
        return (_kill_this_process, (str(self),))


def test_a_dead_worker_fails_its_clip_only(folder, memfs, monkeypatch):
    """A worker process killed while it holds a clip's bytes: that clip fails (run again
    in a process of its own, which dies again), the others are uploaded."""
    read = runner._remote_job

    def deadly_for_c1(job):
        payload = read(job)
        if job.label.endswith("/c1.bvh"):
            files = tuple((rel, _Deadly(shown), data) for rel, shown, data in payload.files)
            payload = runner._RemoteJob(payload.spec, files)
        return payload

    monkeypatch.setattr(runner, "_remote_job", deadly_for_c1)
    result = _run("spec.yaml", "--each", "memory://lib/clips/c*.bvh", "-C", "memory://out",
                  "--jobs", "2")
    assert result.exit_code == 1, result.output
    assert result.stderr.splitlines()[0] == (
        "error: memory://lib/clips/c1.bvh: the worker process running it died (killed by "
        "SIGKILL; out of memory?)")
    assert sorted(mem_tree(memfs, "/out")) == [
        f"c0/{f}" for f in ("both.bvh", "flipped.bvh", "manifest.json", "part.csv")]


# -------------------------------------------------------------------------- file://

def test_file_urls_are_local_paths(tmp_path, memfs, monkeypatch):
    """file:// inputs, patterns and output folders are the local paths they name: the
    outputs and manifests equal those of the plain paths."""
    _library(memfs)
    _local_copy(memfs, tmp_path)
    monkeypatch.chdir(tmp_path)
    plain = _run("local.yaml", "--each", "lib/clips/c*.bvh", "-C", "plain")
    assert plain.exit_code == 0, plain.output
    write_spec(tmp_path, SPEC.replace("memory://lib/", f"file://{tmp_path}/lib/"), "url.yaml")
    urls = _run("url.yaml", "--each", f"file://{tmp_path}/lib/clips/c*.bvh",
                "-C", f"file://{tmp_path}/urls")
    assert urls.exit_code == 0, urls.output
    assert "ok      lib/clips/c0.bvh -> urls/c0/" in urls.stdout
    plain_tree, url_tree = tree(tmp_path / "plain"), tree(tmp_path / "urls")
    assert _without_manifests(url_tree) == _without_manifests(plain_tree)
    manifest = json.loads(url_tree["c0/manifest.json"])
    assert manifest["inputs"]["other"]["path"] == "lib/extra/other.bvh"   # as a local path
    assert not (tmp_path / "file:").exists()


# --------------------------------------------------------------------------- resume

def test_resume_against_a_memory_folder(folder, memfs, monkeypatch):
    args = ["spec.yaml", "--each", "memory://lib/clips/c*.bvh", "-C", "memory://out",
            "--resume"]
    first = _run(*args)
    assert first.exit_code == 0, first.output
    before = mem_tree(memfs, "/out")
    ran: list[str] = []
    real_run_job = runner.run_job

    def counted(job):
        ran.append(job.label)
        return real_run_job(job)

    monkeypatch.setattr(runner, "run_job", counted)
    again = _run(*args)
    assert again.exit_code == 0, again.output
    assert ran == []
    assert "skipped memory://lib/clips/c1.bvh -> memory://out/c1/ (up to date)" in again.stdout
    assert mem_tree(memfs, "/out") == before

    memfs.pipe_file("/lib/clips/c1.bvh", _written(33, 99))      # a changed input
    memfs.pipe_file("/out/c0/both.bvh", b"tampered")            # a damaged output
    third = _run(*args, "--json")
    assert third.exit_code == 0, third.output
    assert sorted(ran) == ["memory://lib/clips/c0.bvh", "memory://lib/clips/c1.bvh"]
    after = mem_tree(memfs, "/out")
    assert after["c0/both.bvh"] == before["c0/both.bvh"]
    assert after["c1/flipped.bvh"] != before["c1/flipped.bvh"]

    memfs.pipe_file("/lib/extra/third.bvh", _written(9, 5))     # a changed step file
    ran.clear()
    assert _run(*args).exit_code == 0
    assert sorted(ran) == ["memory://lib/clips/c0.bvh", "memory://lib/clips/c1.bvh"]


# ---------------------------------------------------------------- what is uploaded

def test_a_failing_run_uploads_nothing(folder, memfs):
    result = _run("spec.yaml", "--set", "inputs.clip=memory://lib/clips/broken.bvh", "-C",
                  "memory://out")
    assert result.exit_code == 2
    assert result.stderr.startswith("error: memory://lib/clips/broken.bvh:4: ")
    assert len(result.stderr.splitlines()) == 1
    assert memfs.find("/out") == []


def test_an_upload_stopped_part_way_leaves_no_manifest(folder, memfs, monkeypatch):
    """The old manifest goes first and the new one last: a folder whose upload failed
    has no manifest (not the old one describing other files), and --resume reruns it."""
    args = ["spec.yaml", "--set", "inputs.clip=memory://lib/clips/c0.bvh", "-C", "memory://out"]
    assert _run(*args).exit_code == 0
    real_put = remote.put
    calls: list[int] = []

    def failing_put(pairs):
        calls.append(len(pairs))
        if len(calls) == 2:                            # the manifest's upload
            raise MocapError("cannot write: connection reset", path=pairs[0][1])
        real_put(pairs)

    monkeypatch.setattr(remote, "put", failing_put)
    failed = _run(*args, "--set", "steps.part.with.end=15")
    assert failed.exit_code == 2
    assert failed.stderr == "error: memory://out/manifest.json: cannot write: connection reset\n"
    assert sorted(mem_tree(memfs, "/out")) == ["both.bvh", "flipped.bvh", "part.csv"]


def test_an_upload_that_does_not_read_back_is_an_error(folder, memfs, monkeypatch):
    monkeypatch.setattr(remote, "size", lambda url: 1)
    result = _run("spec.yaml", "--set", "inputs.clip=memory://lib/clips/c0.bvh", "-C",
                  "memory://out")
    assert result.exit_code == 2
    assert result.stderr.startswith("error: memory://out/manifest.json: the uploaded folder "
                                    "does not hold what was uploaded (")


# --------------------------------------------------------------------------- errors

def test_without_fsspec_a_url_names_the_extra(folder, monkeypatch):
    monkeypatch.setitem(sys.modules, "fsspec", None)       # import fails as if not installed
    monkeypatch.setitem(sys.modules, "fsspec.core", None)
    local = folder / "lib.bvh"
    write_body(local, 20, seed=1)
    write_spec(folder, "version: 1\ninputs: {clip: lib.bvh}\noutputs: {clip: c.bvh}\n", "l.yaml")
    out = _run("l.yaml", "-C", "memory://out")
    assert out.exit_code == 2
    assert out.stderr == ("error: memory://out: URLs need fsspec, which is not installed: "
                          "pip install 'mocapcli[remote]'\n")
    spec_input = _run("spec.yaml", "--set", "inputs.clip=lib.bvh", "-C", "o")
    assert spec_input.exit_code == 2
    assert spec_input.stderr == (
        "error: spec.yaml:4: input 'other': memory://lib/extra/other.bvh: URLs need fsspec, "
        "which is not installed: pip install 'mocapcli[remote]'\n")
    each = _run("l.yaml", "--each", "s3://bucket/*.bvh", "-C", "o")
    assert each.exit_code == 2
    assert each.stderr.startswith("error: s3://bucket/*.bvh: URLs need fsspec")
    convert = CliRunner().invoke(main, ["convert", "memory://lib/clips/c0.bvh", "-o", "x.bvh"])
    assert convert.exit_code == 2
    assert convert.stderr == ("error: memory://lib/clips/c0.bvh: URLs need fsspec, which is "
                              "not installed: pip install 'mocapcli[remote]'\n")
    assert not (folder / "o").exists() and not (folder / "x.bvh").exists()


def test_unknown_protocol(folder):
    result = _run("spec.yaml", "--each", "memory://lib/clips/c0.bvh", "-C", "nosuch://out")
    assert result.exit_code == 2
    assert result.stderr == ("error: nosuch://out: unknown protocol (Protocol not known: "
                             "nosuch)\n")
    spec_input = _run("spec.yaml", "--each", "memory://lib/clips/c0.bvh", "--set",
                      "inputs.other=nosuch://x/o.bvh", "-C", "memory://out")
    assert spec_input.exit_code == 2
    assert spec_input.stderr == ("error: spec.yaml: --set inputs.other=nosuch://x/o.bvh: "
                                 "input 'other': nosuch://x/o.bvh: unknown protocol (Protocol "
                                 "not known: nosuch)\n")
    assert not (folder / "nosuch:").exists()


def test_a_store_without_its_package(folder):
    """fsspec knows the protocol but its package is not installed (s3fs here)."""
    try:
        import s3fs  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.fail("this test expects s3fs not to be installed")
    result = _run("spec.yaml", "--each", "memory://lib/clips/c0.bvh", "-C", "s3://bucket/o")
    assert result.exit_code == 2
    assert result.stderr == "error: s3://bucket/o: Install s3fs to access S3 (for s3:// URLs)\n"


def test_missing_remote_files(folder, memfs):
    missing = _run("spec.yaml", "--each", "memory://lib/clips/c0.bvh", "--set",
                   "inputs.other=memory://lib/nope.bvh", "-C", "memory://out")
    assert missing.exit_code == 2
    assert missing.stderr == ("error: spec.yaml: --set inputs.other=memory://lib/nope.bvh: "
                              "input 'other': no such file 'memory://lib/nope.bvh'\n")
    folder_input = _run("spec.yaml", "--each", "memory://lib/clips/c0.bvh", "--set",
                        "inputs.other=memory://lib/extra", "-C", "memory://out")
    assert folder_input.exit_code == 2
    assert "input 'other': 'memory://lib/extra' is a folder, not a file" in folder_input.stderr
    step_file = _run("spec.yaml", "--each", "memory://lib/clips/c0.bvh", "--set",
                     "steps.both.with.motions=[flipped, memory://lib/gone.bvh]",
                     "--set", "steps.both.with.weights=[1, 1]", "-C", "memory://out")
    assert step_file.exit_code == 2
    assert "no such file 'memory://lib/gone.bvh'" in step_file.stderr
    no_match = _run("spec.yaml", "--each", "memory://lib/none/*.bvh", "-C", "memory://out")
    assert no_match.exit_code == 2
    assert no_match.stderr == "error: spec.yaml: --each: no files match 'memory://lib/none/*.bvh'\n"
    convert = CliRunner().invoke(main, ["convert", "memory://lib/gone.bvh", "-o", "x.bvh"])
    assert convert.exit_code == 2
    assert convert.stderr == "error: memory://lib/gone.bvh: no such file\n"
    assert memfs.find("/out") == [] and not (folder / "x.bvh").exists()


def test_what_cannot_be_a_url(folder, memfs):
    out_url = _run("spec.yaml", "--each", "memory://lib/clips/c0.bvh", "--set",
                   "outputs.flipped=memory://x/f.bvh", "-C", "o")
    assert out_url.exit_code == 2
    assert "output 'flipped': path 'memory://x/f.bvh' must be relative to the output folder " \
        "(a URL names the folder: -C URL or output_dir: URL)" in out_url.stderr
    memfs.pipe_file("/specs/spec.yaml", (folder / "spec.yaml").read_bytes())
    spec_url = _run("memory://specs/spec.yaml")
    assert spec_url.exit_code == 2
    assert spec_url.stderr.startswith("error: memory://specs/spec.yaml: a spec is read from "
                                      "a local file")
    write_body(folder / "here.bvh", 20, seed=1)
    mixed = _run("spec.yaml", "--each", "here.bvh", "--each", "memory://lib/clips/c0.bvh",
                 "-C", "memory://out")
    assert mixed.exit_code == 2
    assert mixed.stderr == ("error: spec.yaml: a batch's files must all be local files, or "
                            "all URLs of one protocol\n")
    assert memfs.find("/out") == [] and not (folder / "o").exists()


# ------------------------------------------------------------------ single commands

def test_commands_read_and_write_urls(folder, memfs):
    """A command's input and output may be URLs too (read into bytes, written in one
    upload): the same bytes as through local files."""
    to_local = CliRunner().invoke(main, ["convert", "memory://lib/clips/c0.bvh", "-o", "c0.bvh",
                                         "--fps", "15"])
    assert to_local.exit_code == 0, to_local.output
    to_url = CliRunner().invoke(main, ["convert", "memory://lib/clips/c0.bvh", "-o",
                                       "memory://conv/c0.bvh", "--fps", "15"])
    assert to_url.exit_code == 0, to_url.output
    assert bytes(memfs.cat_file("/conv/c0.bvh")) == (folder / "c0.bvh").read_bytes()


def test_a_data_file_by_url(tmp_path, memfs, monkeypatch):
    """A data parameter's YAML file may be a URL: read (with the spec's size limit) and
    hashed when the spec is checked, as a local one is."""
    keys = b"keys:\n  - {time: 0.3, joint: Head, rotate_deg: [0, 20, 0]}\n"
    memfs.pipe_file("/cfg/keys.yaml", keys)
    (tmp_path / "keys.yaml").write_bytes(keys)
    write_body(tmp_path / "walk.bvh", 30, seed=2)
    text = ("version: 1\ninputs: {walk: walk.bvh}\n"
            "steps:\n  - {id: bent, op: warp, with: {keys: KEYS}}\noutputs: {bent: bent.bvh}\n")
    write_spec(tmp_path, text.replace("KEYS", "memory://cfg/keys.yaml"), "url.yaml")
    write_spec(tmp_path, text.replace("KEYS", "keys.yaml"), "local.yaml")
    monkeypatch.chdir(tmp_path)
    for name in ("url", "local"):
        result = _run(f"{name}.yaml", "-C", name)
        assert result.exit_code == 0, result.output
    assert (tmp_path / "url/bent.bvh").read_bytes() == (tmp_path / "local/bent.bvh").read_bytes()
    manifest = json.loads((tmp_path / "url/manifest.json").read_bytes())
    assert list(manifest["data_files"]) == ["memory://cfg/keys.yaml"]
    memfs.pipe_file("/cfg/big.yaml", b"#" * (2 << 20))
    write_spec(tmp_path, text.replace("KEYS", "memory://cfg/big.yaml"), "big.yaml")
    big = _run("big.yaml", "-C", "big")
    assert big.exit_code == 2
    assert "memory://cfg/big.yaml: larger than 1024 KiB" in big.stderr
