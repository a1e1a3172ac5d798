# Transitions: play a walk, then a run moved so that it starts where the walk is and
# faces the way it faces. The run is entered at its frame that best matches the walk at
# the switch (b_start: auto, the default; a frame number forces one), and the feet stay
# planted through the window. A crossfade blends both clips over the window with a C2
# (quintic) weight; inertialization (Bollo 2018) switches at once and decays the pose
# offset to zero with a quintic that ends with zero velocity and acceleration.
#
#   mocapcli run configs/transition.yaml                # -> demo-out/transition/
#
# The same from the command line:
#   mocapcli blend data-samples/walk.bvh data-samples/run.bvh -o walk_run.bvh \
#       --transition --at 40 --frames 15 --method inertialize
version: 1
description: Walk to run, crossfaded and inertialized.
output_dir: ../demo-out/transition

params:
  at: 40                                   # frame of the walk where the run takes over
  frames: 15                               # length of the transition

inputs:
  walk: ../data-samples/walk.bvh
  run: ../data-samples/run.bvh

steps:
  - id: crossfade
    op: blend
    with: {motions: [walk, run], transition: true, at: $at, frames: $frames, curve: quintic}
  - id: inertialized
    op: blend
    with: {motions: [walk, run], transition: true, at: $at, frames: $frames,
           method: inertialize}

outputs:
  crossfade: walk_run_crossfade.bvh
  inertialized: walk_run_inertialized.bvh
