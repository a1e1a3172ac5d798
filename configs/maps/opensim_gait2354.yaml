# Marker map for OpenSim's Gait2354 example walk (subject01_walk1.trc). The set has no
# joint-centre markers and no knee or ankle markers: the thighs and shanks carry
# three-marker tracking clusters. Their centroids stand in for the segments here, so the
# thigh and shank "bones" (pelvis to thigh cluster, thigh to shank cluster) slide with
# the knee angle; the arms and trunk use landmarks near the joints.
joints:
  Pelvis: {markers: [R.ASIS, L.ASIS, V.Sacral]}
  RightThigh: {parent: Pelvis, markers: [R.Thigh.Upper, R.Thigh.Front, R.Thigh.Rear]}
  RightShank: {parent: RightThigh, markers: [R.Shank.Upper, R.Shank.Front, R.Shank.Rear]}
  RightHeel: {parent: RightShank, markers: R.Heel}
  RightToe: {parent: RightHeel, markers: [R.Toe.Tip, R.Toe.Lat, R.Toe.Med]}
  LeftThigh: {parent: Pelvis, markers: [L.Thigh.Upper, L.Thigh.Front, L.Thigh.Rear]}
  LeftShank: {parent: LeftThigh, markers: [L.Shank.Upper, L.Shank.Front, L.Shank.Rear]}
  LeftHeel: {parent: LeftShank, markers: L.Heel}
  LeftToe: {parent: LeftHeel, markers: [L.Toe.Tip, L.Toe.Lat, L.Toe.Med]}
  Chest: {parent: Pelvis, markers: Sternum}
  Head: {parent: Chest, markers: [R.Temple, L.Temple, Top.Head]}
  RightShoulder: {parent: Chest, markers: R.Acromium}
  RightElbow: {parent: RightShoulder, markers: R.Elbow}
  RightWrist: {parent: RightElbow, markers: [R.Wrist.Med, R.Wrist.Lat]}
  LeftShoulder: {parent: Chest, markers: L.Acromium}
  LeftElbow: {parent: LeftShoulder, markers: L.Elbow}
  LeftWrist: {parent: LeftElbow, markers: [L.Wrist.Med, L.Wrist.Lat]}
