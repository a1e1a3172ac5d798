# Marker map for OpenSim's walking5 capture (walking5.c3d, std_walking5_markers.trc):
# Vicon Nexus lower-body markers with the joint-centre virtual markers the lab computed
# (LHJC, LKJC, LAJC: hip, knee and ankle centres). A joint is the mean of its markers.
joints:
  Pelvis: {markers: [LASI, RASI, LPSI, RPSI]}
  LeftHip: {parent: Pelvis, markers: LHJC}
  LeftKnee: {parent: LeftHip, markers: LKJC}
  LeftAnkle: {parent: LeftKnee, markers: LAJC}
  LeftToe: {parent: LeftAnkle, markers: [LMT1, LMT2]}
  LeftHeel: {parent: LeftAnkle, markers: LCAL}
  RightHip: {parent: Pelvis, markers: RHJC}
  RightKnee: {parent: RightHip, markers: RKJC}
  RightAnkle: {parent: RightKnee, markers: RAJC}
  RightToe: {parent: RightAnkle, markers: [RMT1, RMT2]}
  RightHeel: {parent: RightAnkle, markers: RCAL}
  Trunk: {parent: Pelvis, markers: [T10, STRN]}
  Thorax: {parent: Trunk, markers: [C7, CLAV]}
