# Jump over a bar: the COM must be 1.30 m above the floor at 1.46 s (the apex of the
# input's flight, which reaches 1.11 m). Under the same gravity only a faster take-off
# gets that high, so the flight lasts longer and the push-off is stronger.
#   mocapcli spacetime-edit data-samples/jump.bvh --edit configs/spacetime/obstacle_jump.yaml -o over.bvh
obstacle:
  handle: com          # or left_foot / right_foot
  time: 1.46           # seconds on the input's clock
  min_height: 1.30     # metres above the floor
