# Motion QA in a pipeline: mirror the sample walk and check that the edit keeps it clean
# (walk profile), and check the sample run (run profile, with a stricter pop threshold).
# Each check step writes its report; a check that fails makes the run exit 1 and write
# nothing, so a CI job fails on an edit that degrades a motion. `fail: false` on a step
# records the report without failing.
#
#   mocapcli run configs/check.yaml                  # -> demo-out/check/
#   mocapcli run configs/check.yaml --set steps.run_check.with.max.pop=1   # fails, exit 1
#
# The same from the command line:
#   mocapcli check data-samples/walk.bvh --profile walk
version: 1
description: Mirror the sample walk and check it (walk profile); check the sample run (run profile).
output_dir: ../demo-out/check

inputs:
  walk: ../data-samples/walk.bvh
  run: ../data-samples/run.bvh

steps:
  - id: walk_mirrored
    op: mirror
    with: {motion: walk, axis: x}
  - id: walk_check
    op: check
    with: {motion: walk_mirrored, profile: walk}
  - id: run_check
    op: check
    with: {motion: run, profile: run, max: {pop: 10}}

outputs:
  walk_mirrored: walk_mirrored.bvh
  walk_check: walk_check.json
  run_check: run_check.json
