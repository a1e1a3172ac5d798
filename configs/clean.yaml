# Clean-up filters on the sample clips. `clean` applies the filters it is given in one
# fixed order (despike, smooth, fix-feet, floor, root-motion, loop, reduce), whatever
# order they are written in; each
# filter is also a step of its own. Smoothing filters rotations in log-quaternion
# space relative to a moving reference (no flips at 180 degrees) and positions apart.
#
#   mocapcli run configs/clean.yaml                     # -> demo-out/clean/
#   mocapcli run configs/clean.yaml --set cutoff=butterworth:4
#
# The same from the command line:
#   mocapcli clean data-samples/walk.bvh -o walk_clean.bvh --despike \
#       --smooth butterworth:6 --floor 0
version: 1
description: Despike, smooth and floor the sample walk; smooth the run; floor the jump;
  a game-ready loop of the fast walk (feet fixed, in place, looped, keys reduced).
output_dir: ../demo-out/clean

params:
  cutoff: butterworth:6                    # the walk's filter (KIND:ARGS)

inputs:
  walk: ../data-samples/walk.bvh
  run: ../data-samples/run.bvh
  jump: ../data-samples/jump.bvh
  fast: ../data-samples/walk_fast.bvh

steps:
  - id: walk_clean
    op: clean
    with: {motion: walk, floor: 0, smooth: $cutoff, despike: true}
  - id: run_smooth
    op: smooth
    with:
      motion: run
      smooth: {kind: savgol, window: 21}  # 21 frames at 60 fps, a cubic fit
  - id: jump_floor
    op: floor
    with: {motion: jump, floor: 0.02}      # metres along the up axis
  - id: fast_loop
    op: clean
    with: {motion: fast, fix_feet: true, root_motion: in-place, loop: auto, reduce: 0.5}
  - id: fast_feet
    op: fix-feet                           # the same filter as its own step
    with: {motion: fast}

outputs:
  walk_clean: walk_clean.bvh
  run_smooth: run_smooth.bvh
  jump_floor: jump_floor.bvh
  fast_loop: fast_loop.bvh
  fast_loop_report: {path: fast_loop.json, from: fast_loop, report: true}  # each filter's report
  fast_feet: fast_feet.bvh
