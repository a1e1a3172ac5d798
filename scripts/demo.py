"""Run every configs/*.yaml pipeline on data-samples/ (``make demo``).

Outputs go to ``demo-out/<config>/`` with a manifest.json each. When this installation
has the HTML viewer (``mocapcli view``), every motion output also gets an HTML view
beside it (``run --view``), and the demo lists them.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"
SAMPLES = REPO / "data-samples"
OUT = REPO / "demo-out"


def has_viewer() -> bool:
    from mocapcli.pipeline.runner import view_renderer

    return view_renderer() is not None


def main() -> int:
    configs = sorted(CONFIGS.glob("*.yaml"))
    if not configs:
        print(f"error: no pipelines in {CONFIGS}", file=sys.stderr)
        return 2
    if not SAMPLES.is_dir():
        print(f"error: {SAMPLES.relative_to(REPO)}/ is missing: run `make samples`",
              file=sys.stderr)
        return 2
    view = has_viewer()
    failed = []
    for config in configs:
        out = OUT / config.stem
        command = [sys.executable, "-m", "mocapcli", "run", str(config.relative_to(REPO)),
                   "-C", str(out.relative_to(REPO))] + (["--view"] if view else [])
        print(f"$ mocapcli {' '.join(command[3:])}", flush=True)
        if subprocess.run(command, cwd=REPO).returncode != 0:
            failed.append(config.name)
    print()
    print(f"results: {OUT.relative_to(REPO)}/ (one folder per config, each with manifest.json)")
    for config in configs:
        out = OUT / config.stem
        if out.is_dir():
            n = sum(1 for p in out.rglob("*") if p.is_file() and p.name != "manifest.json")
            print(f"  {out.relative_to(REPO)}/  {n} files")
    views = sorted(OUT.rglob("*.html"))
    if views:
        print("HTML views (open in a browser):")
        for v in views:
            print(f"  {v.relative_to(REPO)}")
    elif not view:
        print("HTML views: not written (this installation has no `mocapcli view`)")
    if failed:
        print(f"error: {len(failed)} pipeline(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
