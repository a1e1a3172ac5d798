"""Peak memory of `mocapcli info` and `mocapcli convert` over the input file's size.

Issue 14 asks for at most 4x the file. The file is data-samples/walk.bvh (26 joints,
66 channels, 6 decimals) with its frame lines repeated to --megabytes (default 50),
written to a temp folder. Each command runs in a fresh Python process, which reports

  traced   the peak of tracemalloc (every Python and numpy allocation) during the
           command, after the imports;
  rss      its peak resident set size (ru_maxrss) minus its resident size after the
           imports, which also counts allocator slack and freed-but-kept pages.

Both are divided by the file's size. The command runs in-process through click's
CliRunner after the same command on a tiny clip, so that the modules it loads lazily
are loaded before measuring.

Measured on the 50 MB file (traced / rss): before issue 14, info 7.47x / 7.69x and
convert 9.63x / 10.05x; after, info 3.21x / 3.25x and convert 3.37x / 3.41x.

Usage: python benchmarks/bench_io_memory.py [--megabytes 50]
(run it from outside the checkout, or with its folder first on PYTHONPATH: the child
processes import mocapcli from the working folder first)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

SAMPLE = Path(__file__).resolve().parent.parent / "data-samples" / "walk.bvh"
TARGET = 4.0

CHILD = r"""
import json, resource, sys, tracemalloc
from click.testing import CliRunner
from mocapcli.cli import main

args, warm_args = json.loads(sys.argv[1]), json.loads(sys.argv[2])
runner = CliRunner()
assert runner.invoke(main, warm_args).exit_code == 0
def rss():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize()
before = rss()
tracemalloc.start()
result = runner.invoke(main, args)
traced = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"exit": result.exit_code, "traced": traced, "rss": peak - before}))
"""


def tiled(folder: Path, megabytes: float) -> Path:
    lines = SAMPLE.read_text().split("\n")
    at = next(i for i, line in enumerate(lines) if line.lower().startswith("frame time"))
    frames = [line for line in lines[at + 1:] if line.strip()]
    per_frame = sum(len(f) + 1 for f in frames) / len(frames)
    n = int(megabytes * 1e6 / per_frame)
    body = [frames[k % len(frames)] for k in range(n)]
    path = folder / "tiled.bvh"
    path.write_text("\n".join(lines[:at - 1] + [f"Frames: {n}", lines[at]] + body) + "\n")
    small = folder / "small.bvh"
    small.write_text("\n".join(lines[:at - 1] + ["Frames: 2", lines[at]] + frames[:2]) + "\n")
    return path


def measure(args: list[str], warm: list[str]) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(args), json.dumps(warm)],
                         check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=float, default=50.0)
    opts = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = tiled(folder, opts.megabytes)
        small = folder / "small.bvh"
        size = path.stat().st_size
        print(f"file: {size / 1e6:.1f} MB ({path.name}); target <= {TARGET:g}x")
        for name, args, warm in (
                ("info", ["info", str(path)], ["info", str(small)]),
                ("convert", ["convert", str(path), "-o", str(folder / "out.bvh")],
                 ["convert", str(small), "-o", str(folder / "out.bvh")])):
            got = measure(args, warm)
            assert got["exit"] == 0, got
            print(f"{name:8s} traced {got['traced'] / size:.2f}x   rss {got['rss'] / size:.2f}x")


if __name__ == "__main__":
    main()
