# Motion blending: per-joint quaternion slerp (two clips) or Markley's average (more),
# with the root blended in the heading frame, so differently timed or oriented walks
# blend into a walk. Clips of different lengths are blended at the same phase.
#
#   mocapcli run configs/blend.yaml                     # -> demo-out/blend/
#   mocapcli run configs/blend.yaml --set tiredness=0.8
#
# The same from the command line:
#   mocapcli blend data-samples/walk.bvh data-samples/walk_tired.bvh -o half.bvh --weight 0.3
version: 1
description: A walk made 30% tired, a three-way style mix, and a blend to a hand target.
output_dir: ../demo-out/blend

params:
  tiredness: 0.3                           # 0 = the normal walk, 1 = the tired one

inputs:
  walk: ../data-samples/walk.bvh
  tired: ../data-samples/walk_tired.bvh
  fast: ../data-samples/walk_fast.bvh

steps:
  - id: a_bit_tired
    op: blend
    with: {motions: [walk, tired], weight: $tiredness}
  - id: mix
    op: blend
    with: {motions: [walk, tired, fast], weights: [2, 1, 1]}
  - id: reach
    op: blend                              # inverse-distance weights, printed in the manifest
    with:
      motions: [walk, tired, fast]
      target_joint: RightHand
      target_pos: [-20, 100, 60]            # world position, the files' units (cm)
      at_frame: 20
      power: 2

outputs:
  a_bit_tired: walk_a_bit_tired.bvh
  mix: walk_mix.bvh
  reach: walk_reach.bvh
