# Keyframe constraints for `mocapcli warp --keys` and the `warp` pipeline step.
# Frames and times refer to the motion being warped (after any time warp).
#   world_position: [x, y, z]  where the joint should be (world, file units; IK on its chain)
#   world_offset:   [x, y, z]  how far to move it from where it is (world axes; IK)
#   rotate_deg:     [x, y, z]  rotation offset in the joint's frame, intrinsic XYZ degrees
#   position:       [x, y, z]  the joint's local translation (null leaves a component free)
# Optional per key: ease (seconds), chain (joints above it IK may turn, or an ancestor).
ease: 0.4
keys:
  - {time: 1.2, joint: RightHand, world_offset: [0, 25, 15], chain: RightShoulder}
  - {time: 0.8, joint: LeftFoot, world_offset: [0, 8, 0]}
  - {time: 2.0, joint: Head, rotate_deg: [0, 35, 0], ease: 0.5}
  - {time: 1.6, joint: Hips, world_offset: [0, -6, 0]}
