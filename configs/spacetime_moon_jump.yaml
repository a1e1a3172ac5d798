# Spacetime edit (Popovic & Witkin 1999): the sample jump on the Moon, flights six times longer.
# The edit itself is configs/spacetime/moon.yaml; the same from the command line:
#   mocapcli spacetime-edit data-samples/jump.bvh --edit configs/spacetime/moon.yaml \
#       -o moon_jump.bvh --report moon_jump.json
#
#   mocapcli run configs/spacetime_moon_jump.yaml           # -> demo-out/spacetime_moon_jump/
version: 1
description: The sample jump on the Moon, with a six times longer flight that lands further on.
output_dir: ../demo-out/spacetime_moon_jump

inputs:
  clip: ../data-samples/jump.bvh

steps:
  - id: moon_jump
    op: spacetime-edit
    with: {edit: spacetime/moon.yaml}   # an edit file, or the mapping inline

outputs:
  moon_jump: moon_jump.bvh
  # The physics report (mass model, phases, residuals): add
  # moon_jump_report: {path: moon_jump.json, from: moon_jump, report: true}
