# Spacetime edit (Popovic & Witkin 1999): the sample jump over a bar 19 cm above its flight's apex.
# The edit itself is configs/spacetime/obstacle_jump.yaml; the same from the command line:
#   mocapcli spacetime-edit data-samples/jump.bvh --edit configs/spacetime/obstacle_jump.yaml \
#       -o obstacle_jump.bvh --report obstacle_jump.json
#
#   mocapcli run configs/spacetime_obstacle_jump.yaml           # -> demo-out/spacetime_obstacle_jump/
version: 1
description: The sample jump over a bar 19 cm above its flight's apex.
output_dir: ../demo-out/spacetime_obstacle_jump

inputs:
  clip: ../data-samples/jump.bvh

steps:
  - id: obstacle_jump
    op: spacetime-edit
    with: {edit: spacetime/obstacle_jump.yaml}   # an edit file, or the mapping inline

outputs:
  obstacle_jump: obstacle_jump.bvh
  # The physics report (mass model, phases, residuals): add
  # obstacle_jump_report: {path: obstacle_jump.json, from: obstacle_jump, report: true}
