# Retargeting (Gleicher 1998; Choi & Ko 2000; Kovar et al. 2002 footskate cleanup): the
# sample walk moved onto a taller character with other proportions and mixamorig: names,
# and onto the walker's own skeleton with 25 % longer legs. Joints are matched by role
# (the walker's heuristic roles to the built-in Mixamo map), bone orientations are
# transferred relative to a common T-pose stance, the hips' path is scaled by the leg
# ratio, and every heel and toe plant is held on the ground by whole-leg IK with smooth
# blends in and out. The reports (contact errors, foot skating, IK residuals, unmapped
# joints) go to the manifest.
#
#   mocapcli run configs/retarget.yaml                  # -> demo-out/retarget/
#   mocapcli run configs/retarget.yaml --set blend=0.3
#
# The same from the command line:
#   mocapcli retarget-ik data-samples/walk.bvh --to data-samples/target_tall.bvh -o tall.bvh
#   mocapcli retarget-ik data-samples/walk.bvh --scale-bones '*UpLeg=1.25' '*Leg=1.25' -o legs.bvh
version: 1
description: The sample walk on a taller Mixamo-named character, and with longer legs.
output_dir: ../demo-out/retarget

params:
  blend: 0.2                               # seconds each plant blends in and out over

inputs:
  walk: ../data-samples/walk.bvh
  tall: ../data-samples/target_tall.bvh

steps:
  - id: walk_tall
    op: retarget-ik
    with: {motion: walk, to: tall, blend: $blend}
  - id: walk_tall_raw                      # rotation transfer and root scaling only
    op: retarget-ik
    with: {motion: walk, to: tall, contacts: false}
  - id: long_legs
    op: retarget-ik
    with:
      motion: walk
      scale_bones: {"*UpLeg": 1.25, "*Leg": 1.25}   # thigh and shin bones
      blend: $blend

outputs:
  walk_tall: walk_tall.bvh
  walk_tall_raw: walk_tall_raw.bvh
  long_legs: walk_long_legs.bvh
