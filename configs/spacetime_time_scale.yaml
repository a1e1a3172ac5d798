# Spacetime edit (Popovic & Witkin 1999): the sample run 25% slower, with higher flights.
# The edit itself is configs/spacetime/slow_run.yaml; the same from the command line:
#   mocapcli spacetime-edit data-samples/run.bvh --edit configs/spacetime/slow_run.yaml \
#       -o time_scale.bvh --report time_scale.json
#
#   mocapcli run configs/spacetime_time_scale.yaml           # -> demo-out/spacetime_time_scale/
version: 1
description: The sample run 25% slower, with higher flights.
output_dir: ../demo-out/spacetime_time_scale

inputs:
  clip: ../data-samples/run.bvh

steps:
  - id: time_scale
    op: spacetime-edit
    with: {edit: spacetime/slow_run.yaml}   # an edit file, or the mapping inline

outputs:
  time_scale: time_scale.bvh
  # The physics report (mass model, phases, residuals): add
  # time_scale_report: {path: time_scale.json, from: time_scale, report: true}
