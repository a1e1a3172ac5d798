# Walk with the feet 15 cm further apart: every left footprint moves 7.5 cm to the
# walker's left, every right one 7.5 cm to the right; the COM follows the support.
#   mocapcli spacetime-edit data-samples/walk.bvh --edit configs/spacetime/wide_steps.yaml -o wide.bvh
widen: 0.15
