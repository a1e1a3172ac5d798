"""Regenerate tests/golden/ from configs/ (``make golden``).

Runs every ``configs/*.yaml`` (or the ones named on the command line, by file or stem)
on data-samples/ and stores its outputs under ``tests/golden/<config>/``, without the
manifest or HTML views (the manifest names the tool version; views are not results).
``tests/pipeline/test_golden.py`` re-runs the configs and compares with these files
using ``mocapcli diff`` tolerances. Run this on purpose, after a change in results
that you meant, and review ``git diff --stat tests/golden`` before committing.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"
GOLDEN = REPO / "tests" / "golden"
#: Files of a run that are not results.
NOT_GOLDEN = ("manifest.json", "*.html")


def kept(folder: Path) -> list[Path]:
    files = [p for p in sorted(folder.rglob("*")) if p.is_file()]
    return [p for p in files if not any(p.match(pattern) for pattern in NOT_GOLDEN)]


def main(argv: list[str]) -> int:
    wanted = {Path(a).stem for a in argv}
    configs = sorted(c for c in CONFIGS.glob("*.yaml") if not wanted or c.stem in wanted)
    if wanted - {c.stem for c in configs}:
        print(f"error: no such config: {', '.join(sorted(wanted - {c.stem for c in configs}))}",
              file=sys.stderr)
        return 2
    failed = []
    for config in configs:
        with tempfile.TemporaryDirectory() as tmp:
            run = subprocess.run([sys.executable, "-m", "mocapcli", "run", str(config), "-C", tmp],
                                 capture_output=True, text=True)
            if run.returncode != 0:
                print(f"FAILED  {config.relative_to(REPO)}\n{run.stderr}", file=sys.stderr)
                failed.append(config)
                continue
            dest = GOLDEN / config.stem
            shutil.rmtree(dest, ignore_errors=True)
            files = kept(Path(tmp))
            for src in files:
                target = dest / src.relative_to(tmp)
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, target)
            print(f"golden  {config.relative_to(REPO)} -> {dest.relative_to(REPO)}/ "
                  f"({len(files)} files)")
    if not wanted and GOLDEN.is_dir():
        for stale in sorted(p for p in GOLDEN.iterdir() if p.is_dir()):
            if not (CONFIGS / f"{stale.name}.yaml").is_file():
                shutil.rmtree(stale)
                print(f"removed {stale.relative_to(REPO)}/ (no such config)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
