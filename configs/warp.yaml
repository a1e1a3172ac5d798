# Motion warping (Witkin & Popovic 1995) on the sample walk. First a time warp slows the
# first second down to 1.5 s and catches up by 2.5 s; then keys reshape the result: the
# right hand reaches up and forward, the left foot steps higher, the head looks aside and
# the hips dip. Every key is a local edit that fades in and out over its ease window, so
# the walk outside those windows is exactly the time-warped input.
#
#   mocapcli run configs/warp.yaml                      # -> demo-out/warp/
#   mocapcli run configs/warp.yaml --set ease=0.6
#
# The same edits from the command line:
#   mocapcli warp data-samples/walk.bvh -o reach.bvh --time '1.5:1,2.5:2' \
#       --keys configs/keys/walk_edits.yaml
version: 1
description: Slow a walk down at the start, then warp it to keyframe constraints.
output_dir: ../demo-out/warp

params:
  ease: 0.4                                # seconds each key fades in and out over

inputs:
  walk: ../data-samples/walk.bvh

steps:
  - id: slowed
    op: warp
    with:
      time_keys: [[0, 0], [1.5, 1.0], [2.5, 2.0]]   # output s -> source s, monotone PCHIP
  - id: edited
    op: warp
    with:
      keys: keys/walk_edits.yaml            # relative to this file
      ease: $ease

outputs:
  slowed: walk_slowed.bvh
  edited: walk_edited.bvh
