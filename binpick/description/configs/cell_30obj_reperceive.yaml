# The default cell with in-approach re-perception: one extra look from 0.35 m above the chosen grasp,
# captured on the move. See README "Re-perception during the approach".
seed: 0
scene:
  objects: 30
  object_set: random
perception:
  proposer: graspvdn
  modality: rgbd
  reperceive:
    enabled: true
    height_m: 0.35
    looks: 1
    capture: move
