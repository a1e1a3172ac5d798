# Spacetime edit (Popovic & Witkin 1999): the sample walk with its footprints 15 cm further apart.
# The edit itself is configs/spacetime/wide_steps.yaml; the same from the command line:
#   mocapcli spacetime-edit data-samples/walk.bvh --edit configs/spacetime/wide_steps.yaml \
#       -o wide_steps.bvh --report wide_steps.json
#
#   mocapcli run configs/spacetime_wide_steps.yaml           # -> demo-out/spacetime_wide_steps/
version: 1
description: The sample walk with wider steps, its footprints 15 cm further apart.
output_dir: ../demo-out/spacetime_wide_steps

inputs:
  clip: ../data-samples/walk.bvh

steps:
  - id: wide_steps
    op: spacetime-edit
    with: {edit: spacetime/wide_steps.yaml}   # an edit file, or the mapping inline

outputs:
  wide_steps: wide_steps.bvh
  # The physics report (mass model, phases, residuals): add
  # wide_steps_report: {path: wide_steps.json, from: wide_steps, report: true}
