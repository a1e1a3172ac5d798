"""Motion graph construction: mocapcli ``graph build`` vs fairmotion's ``motion_graph`` task.

Both build a graph from the same clips, Bandai-Namco dataset-2 (25 clips, one skeleton,
4521 frames at 30 fps, in ``$MOCAPCLI_REAL_DATA/bandai-namco/dataset-2``), each in a
fresh process that reports

  build    seconds to construct the graph and reduce it to its largest strongly
           connected component, after the clips are loaded (loading is reported apart),
           wall clock and CPU (fairmotion's workers included; on a shared machine the
           CPU time is the steadier figure);
  peak     the process's peak resident set size (ru_maxrss, MB; for fairmotion plus its
           worker processes', which do the comparisons), imports and clips included;
  finished whether the construction ran to the end, or the error that stopped it.

fairmotion (0.0.4, ``fairmotion.tasks.motion_graph``) runs with the defaults of its
``main.py`` (base length 1.5 s, blend 0.5 s, threshold 5.0, its weights), Y-up axes
and the clips scaled to metres (``scale=0.01``: its weights and threshold are for
metres), with one worker. It pins torch 1.4, which does not install on current Pythons:
install it in a separate venv without dependencies, plus what the motion-graph task
really imports::

    python3 -m venv /work/venv-fairmotion
    /work/venv-fairmotion/bin/pip install fairmotion --no-deps
    /work/venv-fairmotion/bin/pip install numpy scipy tqdm networkx matplotlib

As released it cannot build a graph: ``Skeleton.num_end_effectors`` reads
``joint.child_joint`` (for ``child_joints``) and every construction stops with
"'Joint' object has no attribute 'child_joint'" (fairmotion issue #83). The benchmark
reports that, then runs it again with that one line patched in memory, to have a time
and a memory figure to compare with.

mocapcli builds its graph at frame resolution (every frame a possible cut point, Kovar's
local minima), fairmotion at node resolution (one node per 1.5 s, every pair of nodes
compared at 4 frames); the node and edge counts are printed beside the times. mocapcli
then builds the same clips repeated 10 times (``--repeat``; 250 clips, 45,210 frames,
about 10^9 window pairs) to show how its cost grows: time about quadratic in the frames,
peak memory nearly flat (the distance matrix is never held, only a tile of it).

Usage: python benchmarks/bench_graph.py [--fairmotion-python /work/venv-fairmotion/bin/python]
       [--repeat 10] [--jobs 1] [--timeout 3600]
(run it with the checkout first on PYTHONPATH; MOCAPCLI_REAL_DATA must point at the corpus)

Measured on a shared 2-core machine (see the last run's figures in the module's report,
printed at the end).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

FAIRMOTION_PYTHON = "/work/venv-fairmotion/bin/python"
FOLDER = "bandai-namco/dataset-2"

OURS = r"""
import glob, json, resource, sys, time
from mocapcli.io.bvh import read_bvh
from mocapcli.ops.graph.build import graph_build

folder, repeat, jobs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
files = sorted(glob.glob(folder + "/*.bvh"))
t0 = time.perf_counter()
loaded = [(f.rsplit("/", 1)[-1][:-4], read_bvh(f)) for f in files]
load_s = time.perf_counter() - t0
clips = {f"{name}~{k}": m for k in range(repeat) for name, m in loaded}
t0, c0 = time.perf_counter(), time.process_time()
built = graph_build(clips, threshold="auto", jobs=jobs)
build_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
r = built.report
print(json.dumps({"clips": len(clips), "frames": r["frames"], "load_s": load_s,
                  "build_s": build_s, "cpu_s": cpu_s, "nodes": r["nodes"], "edges": r["edges"],
                  "transitions": r["transitions"], "threshold_m": r["threshold_m"],
                  "pairs": r["distance_statistics"]["pairs"], "finished": True,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

FAIRMOTION = r"""
import glob, json, resource, sys, time, traceback
folder, workers, patched = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "patched"
files = sorted(glob.glob(folder + "/*.bvh"))
out = {"clips": len(files)}
try:
    from fairmotion.core import velocity
    from fairmotion.data import bvh
    from fairmotion.tasks.motion_graph import motion_graph as graph
    from fairmotion.utils import utils
    if patched:
        # Skeleton.num_end_effectors reads j.child_joint, a typo of child_joints.
        from fairmotion.core import motion as fm_motion

        def num_end_effectors(self):
            self.end_effectors = [j for j in self.joints if len(j.child_joints) == 0]
            return len(self.end_effectors)

        fm_motion.Skeleton.num_end_effectors = num_end_effectors
    y, z = utils.str_to_axis("y"), utils.str_to_axis("z")
    t0 = time.perf_counter()
    # Bandai's files are in centimetres; fairmotion's weights and threshold are for metres.
    motions = [bvh.load(f, scale=0.01, v_up_skel=y, v_face_skel=z, v_up_env=y)
               for f in files]
    skel = motions[0].skel
    with_velocity = []
    for m in motions:
        m.set_skeleton(skel)
        with_velocity.append(velocity.MotionWithVelocity.from_motion(m))
    out["load_s"] = time.perf_counter() - t0
    out["frames"] = int(sum(m.num_frames() for m in with_velocity))
    def cpu():
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        return time.process_time() + kids.ru_utime + kids.ru_stime

    t0, c0 = time.perf_counter(), cpu()
    mg = graph.MotionGraph(motions=with_velocity, motion_files=files, skel=skel,
                           base_length=1.5, blend_length=0.5, verbose=False)
    mg.construct(w_joints=None, w_joint_pos=8.0, w_joint_vel=2.0, w_root_pos=0.5,
                 w_root_vel=1.5, w_ee_pos=3.0, w_ee_vel=1.0, w_trajectory=1.0,
                 diff_threshold=5.0, num_workers=workers)
    mg.reduce(method="scc")
    out.update(build_s=time.perf_counter() - t0, cpu_s=cpu() - c0, nodes=mg.graph.number_of_nodes(),
               edges=mg.graph.number_of_edges(), finished=True)
except Exception as err:
    out.update(finished=False, error=f"{type(err).__name__}: {err}")
own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
workers_peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
out["peak_rss_mb"] = (own + workers_peak) / 1024
print(json.dumps(out))
"""


def child(python: str, script: str, args: list[str], timeout: float) -> dict:
    try:
        run = subprocess.run([python, "-c", script, *args], capture_output=True, text=True,
                             timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"finished": False, "error": f"did not finish in {timeout:g} s"}
    except OSError as err:
        return {"finished": False, "error": f"cannot run {python}: {err}"}
    lines = [line for line in run.stdout.splitlines() if line.startswith("{")]
    if run.returncode != 0 or not lines:
        tail = (run.stderr.strip().splitlines() or ["(no output)"])[-1]
        return {"finished": False, "error": f"exit {run.returncode}: {tail}"}
    return json.loads(lines[-1])


def show(label: str, r: dict) -> None:
    if not r.get("finished"):
        extra = f", peak {r['peak_rss_mb']:.0f} MB" if "peak_rss_mb" in r else ""
        print(f"{label:<34} did not finish: {r.get('error')}{extra}")
        return
    print(f"{label:<34} {r['frames']:>6} frames  build {r['build_s']:>8.2f} s "
          f"(cpu {r['cpu_s']:>8.2f} s)  "
          f"peak {r['peak_rss_mb']:>6.0f} MB  {r['nodes']:>6} nodes  {r['edges']:>7} edges"
          f"  (load {r['load_s']:.1f} s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fairmotion-python", default=FAIRMOTION_PYTHON)
    parser.add_argument("--repeat", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--timeout", type=float, default=3600.0)
    parser.add_argument("--skip-fairmotion", action="store_true")
    args = parser.parse_args()
    data = os.environ.get("MOCAPCLI_REAL_DATA")
    if not data:
        sys.exit("set MOCAPCLI_REAL_DATA to the corpus folder")
    folder = str(Path(data, FOLDER).resolve())
    results = {}
    results["ours"] = child(sys.executable, OURS, [folder, "1", str(args.jobs)], args.timeout)
    show("mocapcli graph build", results["ours"])
    if not args.skip_fairmotion:
        for mode in ("as released", "patched"):
            key = f"fairmotion {mode}"
            results[key] = child(args.fairmotion_python, FAIRMOTION,
                                 [folder, "1", mode.split()[0]], args.timeout)
            show(key, results[key])
    key = f"mocapcli x{args.repeat}"
    results[key] = child(sys.executable, OURS, [folder, str(args.repeat), str(args.jobs)],
                         args.timeout)
    show(f"mocapcli graph build, clips x{args.repeat}", results[key])
    ours, fm = results["ours"], results.get("fairmotion patched", {})
    if ours.get("finished") and fm.get("finished"):
        print(f"fairmotion (patched) / mocapcli: build time {fm['build_s'] / ours['build_s']:.1f}x"
              f" (cpu {fm['cpu_s'] / ours['cpu_s']:.1f}x), peak memory "
              f"{fm['peak_rss_mb'] / ours['peak_rss_mb']:.1f}x")
    big = results[key]
    if ours.get("finished") and big.get("finished"):
        print(f"mocapcli x{args.repeat} / x1: frames {big['frames'] / ours['frames']:.0f}x, "
              f"window pairs {big['pairs'] / ours['pairs']:.0f}x, build time "
              f"{big['build_s'] / ours['build_s']:.0f}x (cpu {big['cpu_s'] / ours['cpu_s']:.0f}x), "
              f"peak memory "
              f"{big['peak_rss_mb'] / ours['peak_rss_mb']:.2f}x")
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
