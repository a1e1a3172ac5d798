"""``check`` speed on 10k frames. No peer checks motion quality this way, so this prints
mocapcli's own time per 1,000 frames and its ratio to ``info`` (the cheapest command)
on the same file, both with and without reading the file. The bar (issue 18): a check
of 10,000 frames in under a second.

    python benchmarks/bench_check.py [FOLDER]   # FOLDER: $MOCAPCLI_REAL_DATA by default
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from timing import best  # benchmarks/timing.py (scripts run from this folder)

from mocapcli.io.bvh import read_bvh, write_bvh
from mocapcli.ops.check import check
from mocapcli.ops.inspect import summarize
from mocapcli.ops.timing import concatenate

FILE = "fairmotion/01_01.bvh"   # CMU 01_01, 2752 frames at 120 Hz, 31 joints
FRAMES = 10_000
#: The issue's bar for a check of 10k frames (s).
BAR_S = 1.0



def main() -> int:
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else os.environ.get("MOCAPCLI_REAL_DATA", ""))
    path = folder / FILE
    if not path.is_file():
        print(f"error: need {FILE} under {folder} (set MOCAPCLI_REAL_DATA)", file=sys.stderr)
        return 2
    m = read_bvh(str(path))
    m = concatenate([m] * (FRAMES // m.n_frames + 1)).frames(slice(0, FRAMES))
    with tempfile.TemporaryDirectory() as tmp:
        long_file = str(Path(tmp) / "long.bvh")
        write_bvh(m, long_file)
        t_check = best(lambda: check(m, profile="walk", fail=False), runs=5)
        t_info = best(lambda: summarize(m), runs=5)
        t_check_file = best(lambda: check(read_bvh(long_file), profile="walk", fail=False),
                            runs=5)
        t_info_file = best(lambda: summarize(read_bvh(long_file)), runs=5)
    k = m.n_frames / 1000
    print(f"clip: {m.n_frames} frames x {m.skeleton.n_joints} joints at {m.fps:.0f} fps "
          f"(CMU 01_01 repeated)")
    print(f"check:            {t_check * 1e3:8.1f} ms  ({t_check / k * 1e3:6.1f} ms per 1k "
          f"frames; bar {BAR_S * 1e3:.0f} ms: {'met' if t_check < BAR_S else 'MISSED'})")
    print(f"info:             {t_info * 1e3:8.1f} ms  ({t_info / k * 1e3:6.1f} ms per 1k frames)")
    print(f"check / info:     {t_check / t_info:8.1f}x")
    print(f"read + check:     {t_check_file * 1e3:8.1f} ms  ({t_check_file / k * 1e3:6.1f} ms "
          "per 1k frames)")
    print(f"read + info:      {t_info_file * 1e3:8.1f} ms  ({t_info_file / k * 1e3:6.1f} ms "
          "per 1k frames)")
    print(f"read + check / read + info: {t_check_file / t_info_file:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
