# Dynamic time warping: retime clips onto a reference's timeline, and rank clips by
# similarity. Features are heading-invariant joint positions (or rotations), so the
# fast walk, which heads 20 degrees off and has its own cadence, aligns with the walk.
#
#   mocapcli run configs/dtw_align.yaml                  # -> demo-out/dtw_align/
#
# The same from the command line:
#   mocapcli dtw-align data-samples/walk.bvh data-samples/walk_fast.bvh -o fast_on_walk.bvh \
#       --band 0.2 --max-slope 3 --path fast_on_walk_path.csv
#   mocapcli dtw-search data-samples/walk_fast.bvh data-samples/ --top 4
version: 1
description: The fast and the tired walks retimed onto the walk; clips ranked by DTW cost.
output_dir: ../demo-out/dtw_align

inputs:
  walk: ../data-samples/walk.bvh
  fast: ../data-samples/walk_fast.bvh
  tired: ../data-samples/walk_tired.bvh

steps:
  - id: fast_on_walk                     # walk's frame count and frame time, fast's poses
    op: dtw-align                        # fast starts a third into a cycle: bound the slope
    with: {reference: walk, motion: fast, band: 0.2, max_slope: 3}
  - id: tired_on_walk                    # rotation features (Lee et al. joints), no band
    op: dtw-align
    with: {reference: walk, motion: tired, features: rotations}
  - id: like_fast                        # a report: clips "#k" in database order
    op: dtw-search
    with:
      query: fast
      database: [walk, tired, ../data-samples/run.bvh, ../data-samples/jump.bvh]
      top: 4

outputs:
  fast_on_walk: fast_on_walk.bvh
  fast_on_walk_report: {path: fast_on_walk.json, from: fast_on_walk, report: true}
  tired_on_walk: tired_on_walk.bvh
  like_fast: like_fast.json
