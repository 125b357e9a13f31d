# The default cell: a Panda between a source tote (a stock tote's 3-degree wall draft, 45-degree corner inserts) and a
# destination tote, long fingertips, 30 random objects (README: The cell an integrator would build).
# Every key here is optional; see binpick/config.py for all fields and what they mean.
seed: 0
scene:
  objects: 30
  object_set: random
perception:
  proposer: graspvdn  # graspvdn options (modality, checkpoint, width, approach) default as in binpick/perception/configs.py
motion:
  speed_frac: 1.0
