"""Dask batches whose workers do not see the client's files: the input bytes travel to
the worker and the output bytes come back, committed on the client."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from pipeline_support import tree, write_body, write_spec

from mocapcli.pipeline import runner
from mocapcli.pipeline.spec import load_spec

# The batch input, a second input and a step file (motions), so every kind of file the
# worker must be sent is exercised; the data file travels inside the spec.
SPEC = """
version: 1
inputs:
  clip: placeholder.bvh
  other: extra/other.bvh
steps:
  - {id: part, op: trim, with: {start: 2, end: 20}}
  - {id: flipped, op: mirror}
  - {id: both, op: blend, with: {motions: [flipped, other, extra/third.bvh], weights: [1, 2, 1]}}
outputs:
  flipped: flipped.bvh
  both: both.bvh
  part: {path: part.csv, positions: true}
"""


@pytest.fixture(scope="module")
def cluster():
    import distributed  # in the test extra: a missing install fails here, it does not skip
    # Worker processes of their own (not threads of this one), as on a real cluster.
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=":0") as c:
        yield c


def _folder(root: Path) -> Path:
    src = root / "src"
    write_body(src / "placeholder.bvh", 30, seed=9)
    write_body(src / "extra/other.bvh", 12, seed=3)
    write_body(src / "extra/third.bvh", 8, seed=4)
    # The batch files sit outside the spec's folder (reached by ../ from it).
    library = root / "library"
    for i, n in enumerate((30, 25)):
        write_body(library / f"c{i}.bvh", n, seed=10 + i)
    (library / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    write_spec(src, SPEC)
    return src


def test_workers_never_read_the_clients_files(cluster, tmp_path, monkeypatch):
    """The client's spec and clip folders are renamed away once the bytes are read and
    before any job is submitted: a worker that opened a client path would fail its clip. The dask
    outputs must still be byte-identical to a ``--jobs 1`` run's."""
    src = _folder(tmp_path)
    monkeypatch.chdir(tmp_path)
    spec = load_spec(str(src / "spec.yaml"))
    clips = [str(tmp_path / f"library/{n}.bvh") for n in ("c0", "c1", "broken")]
    local = runner.run_batch(runner.batch_jobs(spec, clips, out_dir=tmp_path / "local"))
    assert [r.ok for r in local] == [True, True, False]

    jobs = runner.batch_jobs(spec, clips, out_dir=tmp_path / "dask")
    read = runner._remote_job
    seen: list[str] = []

    def read_then_hide(job):
        payload = read(job)
        seen.append(job.label)
        if len(seen) == len(jobs):
            shutil.move(src, tmp_path / "hidden")
            shutil.move(tmp_path / "library", tmp_path / "hidden-library")
        return payload

    monkeypatch.setattr(runner, "_remote_job", read_then_hide)
    remote = runner.run_batch(jobs, executor="dask", scheduler=cluster.scheduler_address)
    assert not src.exists() and not (tmp_path / "library").exists()
    assert [r.ok for r in remote] == [True, True, False]
    assert tree(tmp_path / "dask") == tree(tmp_path / "local")
    assert len(tree(tmp_path / "local")) == 8          # 2 clips x (3 outputs + manifest)
    # The failure names the client's file, not the worker's temporary copy.
    assert remote[2].error == local[2].error, (remote[2].error, local[2].error)
    assert "library/broken.bvh:4" in (remote[2].error or ""), remote[2].error
    assert "mocapcli-remote-" not in (remote[2].error or "")


def test_a_spec_folder_holding_no_input(cluster, tmp_path):
    """Every input reached by ../ from a spec folder that holds none of them: the worker
    must still make that folder, or the kernel cannot resolve ../ through it."""
    spec_dir, library = tmp_path / "specs" / "deep", tmp_path / "library"
    write_body(library / "c0.bvh", 20, seed=5)
    write_spec(spec_dir, "version: 1\ninputs:\n  clip: ../../library/c0.bvh\n"
                         "steps:\n  - {id: part, op: trim, with: {start: 1, end: 10}}\n"
                         "outputs:\n  part: part.bvh\n")
    spec = load_spec(str(spec_dir / "spec.yaml"))
    clips = [str(library / "c0.bvh")]
    local = runner.run_batch(runner.batch_jobs(spec, clips, out_dir=tmp_path / "local"))
    remote = runner.run_batch(runner.batch_jobs(spec, clips, out_dir=tmp_path / "dask"),
                              executor="dask", scheduler=cluster.scheduler_address)
    assert [r.ok for r in local] == [True] and [r.ok for r in remote] == [True], remote
    assert tree(tmp_path / "dask") == tree(tmp_path / "local")
