# A motion graph (Kovar, Gleicher & Pighin 2002) of the sample walk, fast walk and tired walk:
# transitions where 1/3 s windows of joint positions match (point-cloud distance after the
# best ground alignment) under the threshold, feet agreeing, the largest strongly
# connected component kept. The graph file holds the clips, so walking it needs nothing
# else; the info and the build report are JSON, the view an HTML page.
#
#   mocapcli run configs/graph.yaml                     # -> demo-out/graph/
#   mocapcli run configs/graph.yaml --set threshold=auto
#
# The same from the command line:
#   mocapcli graph build data-samples/walk.bvh data-samples/walk_fast.bvh \
#       data-samples/walk_tired.bvh -o graph.npz --threshold 0.1
#   mocapcli graph info graph.npz
#   mocapcli graph view graph.npz -o graph.html
#   mocapcli graph synth graph.npz -o wander.bvh --random --duration 20 --seed 7
#   mocapcli graph synth graph.npz -o arc.bvh --path arc.yaml
version: 1
description: A motion graph of the sample walk, fast walk and tired walk, its summary, a
  seeded random walk of it and a walk along a curved ground path.
output_dir: ../demo-out/graph

params:
  threshold: 0.1                           # m: largest transition cost (or auto)

inputs:
  walk: ../data-samples/walk.bvh
  walk_tired: ../data-samples/walk_tired.bvh
  walk_fast: ../data-samples/walk_fast.bvh

steps:
  - id: graph
    op: graph-build
    with: {clips: [walk, walk_fast, walk_tired], threshold: $threshold}
  - id: graph_info
    op: graph-info
    with: {graph: graph}
  - id: wander
    op: graph-synth                        # 20 s of walking, never a dead end
    with: {graph: graph, random: true, duration: 20, seed: 7}
  - id: arc
    op: graph-synth                        # along a 6 m curve (metres, ground plane x,z)
    with:
      graph: graph
      path: [[0, 0], [1.5, 0.2], [3, 0.8], [4.4, 1.8], [5.5, 3.2]]

outputs:
  graph: {path: graph.npz, view: true}
  build_report: {path: graph_build.json, from: graph}
  graph_info: graph_info.json
  wander: wander.bvh
  wander_report: {path: wander.json, from: wander, report: true}
  arc: arc.bvh
  arc_report: {path: arc.json, from: arc, report: true}
