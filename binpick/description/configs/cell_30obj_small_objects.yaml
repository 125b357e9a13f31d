# The far-view scenario of the re-perception benchmark: objects at 0.6 of their size, seen from the
# usual 0.6 m observation height, so the first look is coarse. Add --reperceive to look again up close.
seed: 0
scene:
  objects: 30
  object_set: random
  scale: 0.6
