"""Batch throughput: clips per second for `run --each` over the real corpus.

One pipeline (read, resample to 30 fps, mirror, write with 4 decimals: the
`configs/convert_batch.yaml` step) is run over every BVH file under
$MOCAPCLI_REAL_DATA (default ../shared/mocap), one output folder and manifest per clip,
with three executors in this one run:

  --jobs 1                  every clip in this process, one after another;
  --jobs 2                  two worker processes;
  --executor dask           a dask.distributed LocalCluster of 2 single-threaded worker
                            processes on this machine: the client sends each clip's bytes
                            and commits the outputs the workers send back (no shared
                            folders needed).

Each is timed end to end from the command line (`python -m mocapcli run`), so start-up,
validation, staging and manifests count. Prints clips/s and the speed-ups over --jobs 1.
There is no peer: no other BVH tool runs batches of edit pipelines.

Usage: python benchmarks/bench_batch.py [--repeats 1]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SPEC = """version: 1
inputs:
  clip: {path: placeholder.bvh}
steps:
  - id: fps30
    op: convert
    with: {fps: 30, mirror_axis: x}
outputs:
  fps30: {path: clip_30fps_mirrored.bvh, precision: 4}
"""


def _run(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "mocapcli", *args], check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> int:
    # LocalCluster starts worker processes: this module must be importable without
    # running the benchmark (the __main__ guard below).
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    data = Path(os.environ.get("MOCAPCLI_REAL_DATA", "../shared/mocap")).resolve()
    files = sorted(data.rglob("*.bvh"))
    if not files:
        print(f"error: no .bvh files under {data} (set MOCAPCLI_REAL_DATA)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp, "batch.yaml")
        spec.write_text(SPEC)
        each = str(data / "**" / "*.bvh")
        runs: dict[str, list[str]] = {
            "--jobs 1": ["--jobs", "1"],
            "--jobs 2": ["--jobs", "2"],
        }
        cluster = None
        try:
            from dask.distributed import LocalCluster

            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            runs["dask, 2 workers"] = ["--executor", "dask", "--scheduler",
                                       cluster.scheduler_address]
        except ImportError:
            print("dask.distributed is not installed: its row is left out "
                  "(pip install 'mocapcli[dask]')", file=sys.stderr)
        try:
            times: dict[str, float] = {}
            for name, extra in runs.items():
                best = float("inf")
                for r in range(args.repeats):
                    out = Path(tmp, f"out-{len(times)}-{r}")
                    best = min(best, _run(["run", str(spec), "--each", each, "-C", str(out),
                                           *extra]))
                times[name] = best
        finally:
            if cluster is not None:
                cluster.close()
    n = len(files)
    base = times["--jobs 1"]
    print(f"{n} real clips ({data}), best of {args.repeats}:")
    for name, t in times.items():
        print(f"  {name:<16} {t:8.2f} s  {n / t:7.2f} clips/s  x{base / t:.2f} vs --jobs 1")
    return 0


if __name__ == "__main__":
    sys.exit(main())
