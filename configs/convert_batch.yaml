# A batch: the same pipeline over every walk in data-samples/, one output folder per
# clip (demo-out/convert_batch/walk/, .../walk_fast/, ...), each with its manifest.
# The glob input makes it a batch; --each 'folder/*.bvh' does the same for any spec.
#
#   mocapcli run configs/convert_batch.yaml --jobs 2
version: 1
description: Every walk sample resampled to 30 fps, mirrored, and written with 4 decimals.
output_dir: ../demo-out/convert_batch

inputs:
  clip: {glob: "../data-samples/walk*.bvh"}

steps:
  - id: fps30
    op: convert                           # the `convert` command's edits in one step
    with: {fps: 30, mirror_axis: x}

outputs:
  fps30: {path: clip_30fps_mirrored.bvh, precision: 4}
