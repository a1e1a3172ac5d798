# Retime the fast walk onto the normal walk's timeline (same frame count and frame
# time as walk.bvh), e.g. before blending the two frame by frame.
version: 1
inputs:
  walk: ../data-samples/walk.bvh
  fast: ../data-samples/walk_fast.bvh
steps:
  - id: fast_on_walk
    op: dtw-align
    with:
      reference: walk
      motion: fast
      features: positions
      band: 0.2
outputs:
  fast_on_walk: ../demo-out/dtw_align/fast_on_walk.bvh
