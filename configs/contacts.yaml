# Foot contacts of the sample clips: each heel (ankle joint) and toe is planted while it
# is low (within 3 cm of its own planted level) and slow (under 0.2 m/s), with
# hysteresis; the phases (start and end frames, plant positions, drift) are written as
# JSON. The run has short toe contacts and flight phases, the jump two long stances.
#
#   mocapcli run configs/contacts.yaml                  # -> demo-out/contacts/
#   mocapcli run configs/contacts.yaml --set speed=0.3
#
# The same from the command line:
#   mocapcli contacts data-samples/walk.bvh --json
version: 1
description: Heel and toe contact phases of the sample walk, run and jump.
output_dir: ../demo-out/contacts

params:
  speed: 0.2                               # m/s below which a low point is planted

inputs:
  walk: ../data-samples/walk.bvh
  run: ../data-samples/run.bvh
  jump: ../data-samples/jump.bvh

steps:
  - id: walk_contacts
    op: contacts
    with: {motion: walk, speed: $speed}
  - id: run_contacts
    op: contacts
    with: {motion: run, speed: $speed}
  - id: jump_contacts
    op: contacts
    with: {motion: jump, speed: $speed}

outputs:
  walk_contacts: walk_contacts.json
  run_contacts: run_contacts.json
  jump_contacts: jump_contacts.json
