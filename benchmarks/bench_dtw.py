"""mocapcli DTW vs dtaidistance 2.5.1 (C) vs fastdtw 0.3.4, side by side in one process.

Features are real: world joint positions (15 key joints, heading frame, metres) plus
velocities (alpha = 0.01), 90 values per frame, from CMU clips on the Daz rig
(`$MOCAPCLI_REAL_DATA/jaanga-cookbook/bvh-cmu-daz`, 120 fps) played one after another;
the second sequence is the first one time-warped (tau(s) = s + 0.08 sin(2 pi s), slerp).
Sizes: 300 x 300, 2000 x 2000 and 5000 x 5000 frames, without a band and with a 10 %
Sakoe-Chiba band (dtaidistance `window = r + 1` allows the same cells for equal lengths),
and the issue's 2000 x 2200 (the warped copy stretched by linear interpolation), no band.

What is compared
  distance  accumulated cost only (symmetric1, squared Euclidean frame distance; mocapcli's
            includes computing the cost matrix); dtaidistance `dtw_ndim.distance_fast`
            (it returns the square root: checked equal).
  path      with the warping path: mocapcli `dtw(..., path=True)`; dtaidistance
            `dtw_ndim.warping_paths_fast` + `dtw.best_path` (full n x m matrix, so only
            without a band, up to 2000).
  fastdtw   `fastdtw(x, y, radius=1, dist=2)` (approximate, Euclidean not squared), 300 only.
Times are the best of several runs, the contenders taking turns in each (wall clock;
the machine may be shared); peak memory
of the mocapcli path run is measured with tracemalloc.

Both sides run on one core: dtaidistance's `distance_fast` is single-threaded, and the
script limits the BLAS behind mocapcli's matrix products to one thread unless
OPENBLAS_NUM_THREADS (or OMP_NUM_THREADS) is set. (On a shared 2-core machine, two BLAS
threads also make the timings of many small products swing by 2x.)

Run: MOCAPCLI_REAL_DATA=/path/to/mocap python benchmarks/bench_dtw.py
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from mocapcli.core.motion import Motion  # noqa: E402
from mocapcli.io.bvh import read_bvh  # noqa: E402
from mocapcli.ops import dtw as D  # noqa: E402
from mocapcli.ops.timing import concatenate, sample  # noqa: E402

ALPHA = 0.01
SIZES = (300, 2000, 5000)
BAND = 0.1


def features(total: int):
    root = Path(os.environ.get("MOCAPCLI_REAL_DATA", "")) / "jaanga-cookbook" / "bvh-cmu-daz"
    files = sorted(root.glob("*.bvh"))
    if not files:
        sys.exit("set MOCAPCLI_REAL_DATA to the real-data folder (needs bvh-cmu-daz)")
    clips = [read_bvh(str(f)) for f in files]
    long = concatenate(clips)
    while long.n_frames < total:
        long = concatenate([long, long])
    long = long.frames(slice(0, total))
    s = np.linspace(0.0, 1.0, total)
    rot, tr = sample(long, (s + 0.08 * np.sin(2 * np.pi * s)) * (total - 1))
    warped = Motion(long.skeleton, rot, tr, long.frame_time)
    fa, fb = D.feature_pair(long, warped)
    return fa.stacked(ALPHA), fb.stacked(ALPHA), len(files)


def race(functions, repeats):
    """Best time and last result of each function, running them in turn in every
    repetition so that a change of machine load hits all of them alike."""
    times = [[] for _ in functions]
    outs = [None] * len(functions)
    for _ in range(repeats):
        for k, f in enumerate(functions):
            t = time.perf_counter()
            outs[k] = f()
            times[k].append(time.perf_counter() - t)
    return [(min(ts), out) for ts, out in zip(times, outs, strict=True)]


def peak_mb(f):
    tracemalloc.start()
    f()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


def row(x, y, band) -> None:
    """One line of the table: both libraries on the same features and band."""
    from dtaidistance import dtw, dtw_ndim

    n, m = len(x), len(y)
    reps = 15 if n <= 300 else 7 if n <= 2200 else 3
    window = None if band is None else int(band * n) + 1
    fns = [lambda: D.dtw_distance(x, y, step_pattern="symmetric1", band=band),
           lambda: D.dtw(D.SquaredEuclidean(x, y), step_pattern="symmetric1", band=band,
                         path=True),
           lambda: dtw_ndim.distance_fast(x, y, window=window)]
    if band is None and n <= 2000:
        def their_path():
            _, paths = dtw_ndim.warping_paths_fast(x, y)
            return dtw.best_path(paths)
        fns.append(their_path)
    results = race(fns, reps)
    (t_ours, ours), (t_path, res), (t_dtai, theirs) = results[:3]
    if len(results) == 4:
        t_dpath = results[3][0]
        dpath, pratio = f"{t_dpath * 1e3:9.1f}", f"{t_dpath / t_path:6.1f}"
    else:
        dpath, pratio = f"{'-':>9}", f"{'-':>6}"
    mem = peak_mb(lambda: D.dtw(D.SquaredEuclidean(x, y), step_pattern="symmetric1",
                                band=band, path=True))
    agree = abs(ours - theirs ** 2) <= 1e-9 * ours and abs(res.total - ours) <= 1e-9 * ours
    print(f"{n:>5}x{m:<5} {band or '-':>5} | {t_ours * 1e3:9.1f} {t_path * 1e3:9.1f} | "
          f"{t_dtai * 1e3:9.1f} {dpath} | {t_dtai / t_ours:6.1f} {pratio} | "
          f"{mem:7.1f}  {'yes' if agree else 'NO'}")


def main() -> None:
    from fastdtw import fastdtw

    x_all, y_all, n_files = features(max(SIZES))
    print(f"features: {x_all.shape[1]} values per frame from {n_files} CMU/Daz clips; "
          f"second sequence = time-warped copy; BLAS threads: "
          f"{os.environ.get('OPENBLAS_NUM_THREADS')}\n")
    header = (f"{'size':>11} {'band':>5} | {'mocapcli':>9} {'+path':>9} | {'dtaidist.':>9} "
              f"{'+path':>9} | {'ratio':>6} {'path':>6} | {'peak MB':>7}  agree")
    print(header)
    print("-" * len(header))
    for n in SIZES:
        for band in (None, BAND):
            row(x_all[:n], y_all[:n], band)
    # The issue's own reference problem: 2000 x 2200 frames, no band (dtaidistance's
    # window is not slanted, so no banded comparison for unequal lengths).
    s = np.linspace(0.0, 1.0, 2200)
    y_long = np.stack([np.interp(s * 1999, np.arange(2000), col) for col in y_all[:2000].T], 1)
    row(x_all[:2000], y_long, None)
    x, y = x_all[:300], y_all[:300]
    (t_fast, _), (t_ours, _), (t_band, _) = race(
        [lambda: fastdtw(x, y, radius=1, dist=2), lambda: D.dtw(D.SquaredEuclidean(x, y)),
         lambda: D.dtw(D.SquaredEuclidean(x, y), band=BAND)], 15)
    print(f"\nfastdtw (radius 1, approximate) 300x300: {t_fast * 1e3:.1f} ms; mocapcli exact with "
          f"path {t_ours * 1e3:.1f} ms ({t_fast / t_ours:.1f}x), with a {BAND} band "
          f"{t_band * 1e3:.1f} ms ({t_fast / t_band:.1f}x)")
    print("ratio = dtaidistance time / mocapcli time (distance only); path = the same with paths")


if __name__ == "__main__":
    main()
