# Convert-style edits chained in one pipeline: cut a walk, change its frame rate,
# mirror it left-right. Each step's motion defaults to the previous step's result.
#
#   mocapcli run configs/convert_basics.yaml               # -> demo-out/convert_basics/
#   mocapcli run configs/convert_basics.yaml --set fps=24 --dry-run
version: 1
description: Trim a walk, resample it to 60 fps and mirror it left-right.
output_dir: ../demo-out/convert_basics    # relative to this file; -C DIR overrides

params:
  fps: 60                                 # used below as $fps; --set fps=24 changes it

inputs:
  walk: ../data-samples/walk.bvh          # relative to this file

steps:
  - id: part
    op: trim
    with: {start: 10, end: -10}           # drop 10 frames at each end
  - id: smooth
    op: resample
    with: {fps: $fps}                     # slerp between frames
  - id: mirrored
    op: mirror
    with: {axis: x}                       # swap Left*/Right* joints

outputs:
  smooth: walk_${fps}fps.bvh
  mirrored: walk_mirrored.bvh
