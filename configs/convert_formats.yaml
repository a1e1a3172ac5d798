# One clip to every output format. The sample files are in centimetres; this writes
# metres with ZYX rotation channels, then exports BVH, NPZ, CSV and JSON.
#
#   mocapcli run configs/convert_formats.yaml -C out
version: 1
description: Scale a walk to metres, re-express its rotations as ZYX, export every format.
output_dir: ../demo-out/convert_formats

inputs:
  walk: ../data-samples/walk.bvh

steps:
  - id: first_second
    op: trim
    with: {start: 0, end: 30}
  - id: metres
    op: scale
    with: {factor: 0.01}                  # centimetres -> metres
  - id: zyx
    op: rotation-order
    with: {order: ZYX}

outputs:
  zyx: walk_m_zyx.bvh                     # BVH, 6 decimals
  arrays:                                 # local quaternions (w first) and translations
    from: zyx
    path: walk_m.npz
  positions:                              # world joint positions, metres
    from: zyx
    path: walk_positions.csv
    positions: true
    precision: 5
  channels:                               # BVH channel values (degrees) as JSON
    from: zyx
    path: walk_channels.json
    precision: 4
