# The same push-off under the Moon's gravity: every flight keeps its take-off
# velocity and lasts until it lands (about six times longer), later footprints move
# on by the extra travel, and stances adapt (feet cannot pull: the COM may not fall
# faster than 1.62 m/s^2 while they are down).
#   mocapcli spacetime-edit data-samples/jump.bvh --edit configs/spacetime/moon.yaml -o moon.bvh
gravity: 1.62
